"""A Segway RMP (50/100/200/400) driver over CAN or USB serial, with an emulator.

Layers, from the wire up: :mod:`constants` (protocol numbers), :mod:`codec` (sans-I/O:
commands to frames, frames to typed status, the USB framing), :mod:`odometry` and
:mod:`shaping` (pure state machines), :mod:`transport` (python-can / pyserial I/O only),
:mod:`config` and :mod:`driver` (the :class:`~app.robot.driver.RobotDriver` for the
runtime), :mod:`emulator_core` and :mod:`emulator` (the other end of the wire) and
:mod:`factory` (CLI options). :mod:`messages` holds the decoded status types, :mod:`report`
the fault list and status summary the driver reads from them. The
emulator is not imported here, so ``python -m app.robot.rmp.emulator`` runs it cleanly.
"""

from __future__ import annotations

from app.robot.rmp.config import RmpConfig
from app.robot.rmp.constants import RmpModel
from app.robot.rmp.driver import RmpDriver
from app.robot.rmp.factory import add_rmp_arguments, make_rmp_driver
from app.robot.rmp.shaping import ShapingLimits
from app.robot.rmp.transport import CanTransport, LinkError, SerialTransport

__all__ = [
    "CanTransport",
    "LinkError",
    "RmpConfig",
    "RmpDriver",
    "RmpModel",
    "SerialTransport",
    "ShapingLimits",
    "add_rmp_arguments",
    "make_rmp_driver",
]
