"""Service settings: one pydantic-settings model, read from ``ABBRA_*`` environment variables.

Nothing is read at import time: :func:`get_settings` builds the settings on first call and
caches them, so tests build their own :class:`Settings` (or clear the cache) and pass it to
``create_app(settings)``. The command line (``abbra serve``) overrides fields explicitly.

Times are seconds on the robot's clock unless a name says otherwise; ``speed`` is how many
robot seconds pass per wall second (simulation only).
"""

from __future__ import annotations

import ipaddress
import math
from functools import lru_cache
from typing import Literal

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

DriverName = Literal["sim", "rmp-can", "rmp-serial", "ros2", "fake"]


class Settings(BaseSettings):
    """Everything ``abbra serve`` can be told; every field also reads ``ABBRA_<NAME>``."""

    model_config = SettingsConfigDict(env_prefix="ABBRA_", extra="ignore")

    host: str = "127.0.0.1"
    port: int = Field(default=8000, ge=0, le=65535)
    driver: DriverName = "sim"
    scenario: str | None = None
    """A bundled scenario name or a TOML path whose world (and robot) the sim starts in."""
    scenario_tasks: bool = True
    """With ``scenario``: also request its tasks on its timetable."""
    map: str | None = None
    """A ROS ``map_server`` YAML (or a bundled map's name) that becomes the world, in the
    map's own frame (:mod:`app.robot.mapfile`)."""
    start_pose: str | None = None
    """``X,Y,HEADING`` where the simulated robot starts (default: on a map, the free cell
    nearest (0, 0); else the default world's start)."""
    db: str = "abbra.db"
    """SQLite file; ``:memory:`` keeps nothing across restarts (tests)."""
    loop_host: Literal["process", "thread"] = "process"
    """Where the served control loop runs: a process of its own (the web server cannot delay
    its wake-ups) or a thread of the server's (always so with an in-memory store)."""
    speed: float = Field(default=1.0, gt=0.0, le=1000.0)
    rate_hz: float = Field(default=20.0, gt=0.0, le=1000.0)
    """Control cycles per robot second."""
    api_token: SecretStr | None = None
    """``ABBRA_API_TOKEN``: when set, mutating requests and the stream need it as a bearer."""
    insecure: bool = False
    """Allow binding a non-loopback host without a token."""
    map_known: bool = True
    late_policy: Literal["drop", "escalate"] = "drop"
    bidding: Literal["paper", "plus"] = "paper"
    """How tasks bid unless their request says: ``paper`` (eqs. 5-7 as published) or
    ``plus`` (ABBRA-plus, :mod:`app.behaviors.plus_lookahead`)."""
    max_active_tasks: int = Field(default=1000, ge=1)
    rate_limit_per_s: float = Field(default=2000.0, gt=0.0)
    """Mutating requests per second per client (token bucket)."""
    rate_burst: int | None = Field(default=None, ge=1)
    """Requests a client may send at once before the rate applies; default: one second's
    worth (``rate_limit_per_s``)."""
    trust_proxy: bool = False
    """Read the client's address from ``X-Forwarded-For`` (only behind a proxy you run)."""
    allow_origins: list[str] = Field(default_factory=list)
    """Browser origins besides the service's own that may change things (``--allow-origin``)."""
    header_timeout_s: float = Field(default=10.0, gt=0.0, le=300.0)
    """A request must arrive whole within this long of its first byte."""
    ws_max_bytes: int = Field(default=64 * 1024, ge=1024)
    """Largest WebSocket frame the stream takes (it only takes small control messages)."""
    max_streams_per_client: int = Field(default=64, ge=1)
    """Open stream connections per client address."""
    max_body_bytes: int = Field(default=64 * 1024, ge=256)
    max_batch_bytes: int = Field(default=4 * 1024 * 1024, ge=256)
    """Body limit of ``POST /api/v1/tasks:batch``."""
    watchdog_periods: int = Field(default=5, ge=2)
    """Stop the robot when no cycle completed within this many periods..."""
    watchdog_min_s: float = Field(default=0.25, gt=0.0)
    """... and at least this many wall seconds (a busy shared machine is not a stall)."""
    stream_queue: int = Field(default=256, ge=4)
    record_dir: str | None = None
    """``--record DIR``: record every cycle to rotating MCAP files there."""
    record_max_mb: float = Field(default=256.0, gt=0.0)
    """A recording file is closed and the next one started past this size..."""
    record_max_s: float = Field(default=3600.0, gt=0.0)
    """... or past this span of robot time."""
    foxglove: bool = False
    """``--foxglove``: serve the recording's channels live to the Foxglove app."""
    foxglove_host: str = "127.0.0.1"
    foxglove_port: int = Field(default=8765, ge=0, le=65535)
    """Messages buffered per WebSocket client before the oldest are dropped."""
    stream_hz: float = Field(default=10.0, gt=0.0)
    """At most this many auction and robot messages per wall second on the stream."""
    stream_all_events: bool = False
    """Also send ``won``/``lost`` task events on the stream (always in the event log)."""
    metrics_every_s: float = Field(default=1.0, gt=0.0)
    """Wall seconds between ``metrics`` messages."""
    max_batch_cycles: int = Field(default=50, ge=1)
    """With ``speed`` > 1, at most this many cycles run back to back per wall tick."""
    recent_tasks: int = Field(default=1000, ge=1)
    """Finished tasks kept in memory (older ones are read from the store)."""
    store_unsaved_limit: int = Field(default=10_000, ge=1)
    """Tasks whose latest state the store could not commit yet, kept to be written again
    (one entry per task); past it the oldest are dropped (logged, counted in /metrics)."""
    max_batch_tasks: int = Field(default=1000, ge=1)
    """Most task bodies in one ``POST /api/v1/tasks:batch``."""
    loop_priority: int = Field(default=50, ge=0, le=99)
    """Real-time (``SCHED_FIFO``) priority of the loop thread where the OS allows it, as
    ros2_control's node does; 0, or no permission: ordinary scheduling."""
    command_window_s: float = Field(default=0.003, ge=0.0, le=0.05)
    """No command work starts this close before a paced wake-up (it waits for the tick)."""
    switch_interval_s: float = Field(default=0.001, gt=0.0, le=0.1)
    """While the loop thread runs: how long another thread may keep the interpreter lock
    once the loop thread asks for it (Python's default is 5 ms, more than a 2 ms budget)."""
    min_tick_s: float = Field(default=0.01, gt=0.0)
    """Shortest wall sleep between ticks; faster speeds run several cycles per tick."""
    seed: int = 1
    web_dir: str | None = None
    """Dashboard folder; default: ``web/`` of the source tree, or ``./web``."""
    # -- the Segway RMP driver (``driver`` rmp-serial | rmp-can; app.robot.rmp.factory) --
    serial_port: str | None = None
    can_interface: str = "socketcan"
    can_channel: str = "can0"
    rmp_model: str = "rmp200"
    turn_scale: float | None = Field(default=None, gt=0.0)
    """Turn command counts per rad/s (default: the driver's calibration)."""
    turn_sign: Literal[1, -1] = 1
    rmp_max_speed: float = Field(default=1.0, gt=0.0)
    rmp_max_accel: float = Field(default=1.0, gt=0.0)
    rmp_start_pose: str | None = None
    """``X,Y,HEADING`` where odometry starts (default: the default world's start)."""
    rmp_keep_power: bool = False
    # -- ROS 2 (``driver`` ros2; app.robot.ros2.factory) ----------------------------------
    ros_namespace: str = ""
    ros_domain_id: int | None = Field(default=None, ge=0, le=232)
    """DDS domain; default ``ROS_DOMAIN_ID`` from the environment, else 0."""
    ros_cmd_vel_topic: str | None = None
    ros_odom_topic: str | None = None
    ros_scan_topic: str | None = None
    ros_map_topic: str | None = None
    ros_tf_topic: str | None = None
    ros_interface: str = "lo"
    ros_peers: str | None = None
    """Comma-separated unicast discovery peers (default 127.0.0.1; empty: multicast)."""
    ros_max_speed: float = Field(default=1.0, gt=0.0)
    ros_max_accel: float = Field(default=1.0, gt=0.0)
    ros_max_turn_rate: float = Field(default=1.5, gt=0.0)

    @field_validator("start_pose", mode="before")
    @classmethod
    def _pose_as_text(cls, v: object) -> object:
        """A parsed ``(x, y, heading)`` (``abbra agent --start-pose``) reads as its text."""
        if isinstance(v, tuple | list) and len(v) == 3:
            return ",".join(str(float(x)) for x in v)
        return v

    @field_validator("api_token", mode="before")
    @classmethod
    def _empty_token_is_none(cls, v: object) -> object:
        if isinstance(v, str) and v and not v.strip():
            raise ValueError("ABBRA_API_TOKEN: a token of only whitespace is no secret")
        return None if v in ("", None) else v

    @property
    def burst(self) -> int:
        return self.rate_burst or max(1, math.ceil(self.rate_limit_per_s))

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def token(self) -> str | None:
        return self.api_token.get_secret_value() if self.api_token is not None else None


def is_loopback(host: str) -> bool:
    """Whether ``host`` only listens on this machine (``localhost``, 127.0.0.0/8, ::1)."""
    if host in ("localhost", "ip6-localhost"):
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    """The process's settings from the environment, built once on first use."""
    return Settings()
