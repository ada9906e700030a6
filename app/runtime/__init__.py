"""The runtime: the imperative shell that owns the driver and runs the auction loop.

``Runtime`` (``loop``) runs one cycle at a time (read, snapshot, arbiter step, write,
publish) at a fixed period; ``TaskDesk`` (``desk``) keeps every task's record and event log;
``Hub`` (``hub``) fans stream messages out to bounded per-client queues; ``clock`` holds the
simulated and real clocks and the drift-free ``Pacer``; ``factory`` builds it all from
settings (driver, world, behavior library, store).
"""

from app.runtime.clock import Pacer, RealClock, SimulatedClock
from app.runtime.desk import TaskDesk
from app.runtime.hub import Hub, Subscriber
from app.runtime.intake import RequestError, TaskRequest
from app.runtime.loop import Runtime
from app.runtime.registry import TaskRecord, TaskRegistry

__all__ = [
    "Hub",
    "Pacer",
    "RealClock",
    "RequestError",
    "Runtime",
    "SimulatedClock",
    "Subscriber",
    "TaskDesk",
    "TaskRecord",
    "TaskRegistry",
    "TaskRequest",
]
