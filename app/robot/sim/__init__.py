"""The pymunk simulation of a Segway RMP-like robot: base, pan camera, range fan, gripper.

``SimDriver(world, pose, config=SimConfig(seed=...), holding=None)`` implements the
:class:`~app.robot.driver.RobotDriver` seam; ``measure_speedup()`` reports how much faster
than real time it runs (``python -m app.robot.sim``).
"""

from __future__ import annotations

from app.robot.sim.bench import measure_speedup
from app.robot.sim.config import SimConfig
from app.robot.sim.driver import SimDriver

__all__ = ["SimConfig", "SimDriver", "measure_speedup"]
