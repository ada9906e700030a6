"""ABBRA on any ROS 2 base: a Cyclone DDS driver speaking ROS 2's types, QoS and topic names.

``abbra serve --driver ros2`` drives the base through :class:`Ros2Driver`;
``abbra ros2-sim`` (or ``python -m app.robot.ros2.sim``) is a small simulated base on the
same wire, so the pair runs on one machine. See DESIGN.md "ROS 2 robots".
"""

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from app.robot.driver import WorldMap
    from app.robot.ros2.config import Ros2Config, Topics
    from app.robot.ros2.driver import Ros2Driver

__all__ = ["Ros2Config", "Ros2Driver", "Topics", "WorldMap"]


def __getattr__(name: str) -> Any:
    """Import on first use: ``app.robot.ros2.options`` must not load DDS."""
    if name == "WorldMap":
        from app.robot.driver import WorldMap

        return WorldMap
    if name in ("Ros2Config", "Topics"):
        from app.robot.ros2 import config

        return getattr(config, name)
    if name == "Ros2Driver":
        from app.robot.ros2.driver import Ros2Driver

        return Ros2Driver
    raise AttributeError(name)
