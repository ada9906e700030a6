"""Building an :class:`~app.robot.rmp.driver.RmpDriver` from command-line options or settings.

The service calls :func:`add_rmp_arguments` on its ``serve`` parser and
:func:`make_rmp_driver` for ``--driver rmp-serial`` / ``--driver rmp-can``::

    abbra serve --driver rmp-serial --serial-port /dev/ttyUSB0
    abbra serve --driver rmp-can --can-interface socketcan --can-channel can0

``args_or_settings`` may be an ``argparse.Namespace`` or any object (a pydantic settings
model, a dataclass) with the same attribute names; missing attributes take the defaults.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

from app.robot.driver import Pose, RobotDriver
from app.robot.rmp.constants import DEFAULT_TURN_COUNTS_PER_RADPS, RmpModel
from app.robot.rmp.driver import RmpConfig, RmpDriver
from app.robot.rmp.shaping import ShapingLimits
from app.robot.rmp.transport import CanTransport, SerialTransport

RMP_KINDS = ("rmp-serial", "rmp-can")
DEFAULT_START_POSE = (2.0, 2.0, 0.0)
"""Odometry starts here: the service's default robot pose in ``default_world()``."""


def add_rmp_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the Segway RMP options (used with ``--driver rmp-serial`` or ``rmp-can``)."""
    g = parser.add_argument_group("Segway RMP (--driver rmp-serial | rmp-can)")
    g.add_argument(
        "--serial-port",
        default=None,
        metavar="PATH",
        help="USB serial port of the RMP, e.g. /dev/ttyUSB0 (rmp-serial)",
    )
    g.add_argument(
        "--can-interface",
        default="socketcan",
        metavar="NAME",
        help="python-can interface (socketcan, pcan, kvaser, virtual, ...)",
    )
    g.add_argument(
        "--can-channel", default="can0", metavar="NAME", help="CAN channel, e.g. can0 (rmp-can)"
    )
    g.add_argument(
        "--rmp-model",
        default=RmpModel.RMP200.value,
        choices=[m.value for m in RmpModel],
        help="RMP model (sets scale factors)",
    )
    g.add_argument(
        "--turn-scale",
        type=float,
        default=DEFAULT_TURN_COUNTS_PER_RADPS,
        metavar="COUNTS_PER_RADPS",
        help="turn command counts per rad/s (default 446.9 = 7.8 per deg/s; "
        "calibrate on your robot)",
    )
    g.add_argument(
        "--turn-sign",
        type=int,
        default=1,
        choices=(1, -1),
        help="-1 if the robot turns the wrong way",
    )
    g.add_argument(
        "--rmp-max-speed",
        type=float,
        default=1.0,
        metavar="MPS",
        help="speed limit applied by the driver (m/s)",
    )
    g.add_argument(
        "--rmp-max-accel",
        type=float,
        default=1.0,
        metavar="MPS2",
        help="acceleration limit applied by the driver (m/s^2; braking may be twice that)",
    )
    g.add_argument(
        "--rmp-start-pose",
        default=None,
        metavar="X,Y,HEADING",
        help="where the robot stands in the map at start, metres and radians "
        f"(default {DEFAULT_START_POSE[0]:g},{DEFAULT_START_POSE[1]:g},{DEFAULT_START_POSE[2]:g},"
        " the default world's start)",
    )
    g.add_argument(
        "--rmp-keep-power",
        action="store_true",
        help="do not send the 0x0412 shutdown when the service stops",
    )


def _get(source: Any, name: str, default: Any) -> Any:
    if isinstance(source, dict):
        value = source.get(name, default)
    else:
        value = getattr(source, name, default)
    return default if value is None else value


def parse_pose(text: str) -> Pose:
    """``"x,y,heading"`` (metres, radians) -> :class:`Pose`; ``ValueError`` naming the option."""
    parts = [p.strip() for p in str(text).split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise ValueError(f"--rmp-start-pose: expected X,Y,HEADING (three numbers), got {text!r}")
    return Pose(values[0], values[1], values[2])


def make_rmp_driver(kind: str, args_or_settings: Any, *, pose: Pose | None = None) -> RobotDriver:
    """An :class:`RmpDriver` for ``kind`` "rmp-serial" or "rmp-can"; clear errors otherwise.

    ``pose`` (e.g. a scenario's robot pose) is where odometry starts; without it the
    ``rmp_start_pose`` option, else :data:`DEFAULT_START_POSE`.
    """
    if kind not in RMP_KINDS:
        raise ValueError(f"driver: {kind!r} is not an RMP driver (expected one of {RMP_KINDS})")
    src = args_or_settings
    try:
        model = RmpModel(str(_get(src, "rmp_model", RmpModel.RMP200.value)).lower())
    except ValueError:
        names = ", ".join(m.value for m in RmpModel)
        raise ValueError(
            f"--rmp-model: unknown model {_get(src, 'rmp_model', '')!r} (one of {names})"
        ) from None
    turn_sign = int(_get(src, "turn_sign", 1))
    if turn_sign not in (1, -1):
        raise ValueError(f"--turn-sign: {turn_sign} must be 1 or -1")
    turn_scale = float(_get(src, "turn_scale", DEFAULT_TURN_COUNTS_PER_RADPS))
    if not turn_scale > 0:
        raise ValueError(f"--turn-scale: {turn_scale} must be > 0 counts per rad/s")
    max_speed = float(_get(src, "rmp_max_speed", 1.0))
    if not max_speed > 0:
        raise ValueError(f"--rmp-max-speed: {max_speed} must be > 0 m/s")
    max_accel = float(_get(src, "rmp_max_accel", 1.0))
    if not max_accel > 0:
        raise ValueError(f"--rmp-max-accel: {max_accel} must be > 0 m/s^2")
    config = RmpConfig(
        model=model,
        turn_counts_per_radps=turn_scale,
        turn_sign=turn_sign,
        limits=ShapingLimits(
            max_speed_mps=max_speed, max_accel_mps2=max_accel, max_decel_mps2=2.0 * max_accel
        ),
        power_off_on_close=not bool(_get(src, "rmp_keep_power", False)),
    )
    if pose is None:
        start = _get(src, "rmp_start_pose", None)
        if isinstance(start, Pose):
            pose = start
        elif isinstance(start, tuple | list):
            pose = parse_pose(",".join(str(v) for v in start))
        elif start is not None:
            pose = parse_pose(str(start))
        else:
            pose = Pose(*DEFAULT_START_POSE)
    if kind == "rmp-serial":
        port = _get(src, "serial_port", None)
        if not port:
            raise ValueError(
                "--serial-port: required with --driver rmp-serial (e.g. --serial-port /dev/ttyUSB0)"
            )
        return RmpDriver(SerialTransport(str(port)), config, pose=pose)
    interface = str(_get(src, "can_interface", "socketcan"))
    channel = str(_get(src, "can_channel", "can0"))
    if not interface:
        raise ValueError("--can-interface: required with --driver rmp-can (e.g. socketcan)")
    if not channel:
        raise ValueError("--can-channel: required with --driver rmp-can (e.g. can0)")
    return RmpDriver(CanTransport(interface, channel), config, pose=pose)
