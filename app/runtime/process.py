"""The control loop in a process of its own: the web server cannot delay its wake-ups.

In one CPython process the loop thread waits whenever another thread holds the interpreter
lock, and the cyclic garbage collector holds it for tens of milliseconds at a time in a
server with FastAPI, pydantic and thousands of requests' objects alive (measured:
docs/loop-process.md). So ``abbra serve`` runs the loop in a child process, which holds
only the robot: :class:`~app.runtime.control.ControlLoop` paced by
:class:`~app.runtime.thread.LoopThread`, the driver, the store's writer, the recording.

The two talk over one pipe. The parent sends commands; the child answers each after the
state the command produced. After each tick the child sends what changed since the last
state it sent (task records by identity: records are immutable; the small fields whole;
each auction's best bids), and the parent rebuilds a frozen
:class:`~app.runtime.state.CycleState` from it and calls its listeners (the stream feed).
The parent reads old tasks from the same SQLite file (its own reader connection).

Safety: the child stops the robot (zero velocity last) when the parent goes away (end of
the pipe) or asks it to stop; the parent reports the loop not running (``/healthz`` 503,
commands 503) when the child goes away.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import dataclasses
import functools
import itertools
import logging
import multiprocessing
import queue
import signal
import threading
import time
from collections.abc import Callable, Iterable
from typing import Any

from prometheus_client import generate_latest

from app.arbiter.round_record import AuctionRecord
from app.runtime.commands import Command
from app.runtime.errors import Unavailable
from app.runtime.state import CycleState
from app.settings import Settings
from app.store import Store

log = logging.getLogger("abbra.runtime")

START_TIMEOUT_S = 120.0
TOP_BIDS = 100
"""Bids per auction the child sends each tick (the stream's); all of them on request."""
SUMMARY_EVERY_S = 0.5
WHOLE = tuple(
    f.name
    for f in dataclasses.fields(CycleState)
    if f.name not in ("tasks", "recent", "auctions", "events")
)

Listener = Callable[[CycleState], None]


class LoopProcess:
    """The parent's side: a loop handle (``state``, ``call``) and the loop's static parts."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.store = Store(settings.db)  # for reads only: the child writes
        self.monotonic = time.monotonic
        self.started = False
        self.state = CycleState(t=0.0, cycle=0, clock_t=0.0)
        self.resources: list[str] = []
        self.world: Any = None
        self.clock: Any = None
        self.foxglove_port: int | None = None
        self._summary: dict[str, Any] = {}
        self._listeners: list[Listener] = []
        self._ids = itertools.count()
        self._pending: dict[int, tuple[asyncio.AbstractEventLoop, asyncio.Future[Any]]] = {}
        self._send_lock = threading.Lock()
        self._conn: Any = None
        self._process: Any = None

    def add_listener(self, fn: Listener) -> None:
        self._listeners.append(fn)

    def remove_listener(self, fn: Listener) -> None:
        with contextlib.suppress(ValueError):
            self._listeners.remove(fn)

    def summary(self) -> dict[str, Any]:
        return self._summary

    def start(self) -> None:
        """Start the child; returns once its loop runs, or raises what stopped it."""
        ctx = multiprocessing.get_context("spawn")  # a fresh interpreter: only the robot's heap
        self._conn, child_end = ctx.Pipe()
        self._process = ctx.Process(
            target=child_main, args=(self.settings, child_end), name="abbra-loop"
        )
        self._process.start()
        child_end.close()
        if not self._conn.poll(START_TIMEOUT_S):
            self._process.kill()
            raise RuntimeError("the control loop process did not start")
        kind, info = self._conn.recv()
        if kind != "ready":
            self._process.join(10.0)
            raise RuntimeError(f"the control loop did not start: {info}")
        for name in ("resources", "world", "clock", "state", "foxglove_port"):
            setattr(self, name, info[name])
        self._summary = info["summary"]
        self.started = True
        threading.Thread(target=self._read, name="abbra-loop-reader", daemon=True).start()

    def stop(self, timeout_s: float = 30.0) -> None:
        """Ask the child to stop the robot and end; wait for it."""
        with contextlib.suppress(Exception):
            self._send(("stop",))
        if self._process is not None:
            self._process.join(timeout_s)
            if self._process.is_alive():
                log.error("the control loop process did not stop; killing it")
                self._process.kill()
        self.started = False
        self.store.close()

    async def call(self, cmd: Command) -> Any:
        """Hand ``cmd`` to the child's loop; its answer after the state it produced."""
        return await self._ask("call", cmd)

    async def loop_metrics(self) -> bytes:
        """The loop's Prometheus text (the child's registry)."""
        text: bytes = await self._ask("metrics", None)
        return text

    async def _ask(self, kind: str, payload: Any) -> Any:
        if not self.started:
            raise Unavailable("the control loop is not running")
        loop = asyncio.get_running_loop()
        fut: asyncio.Future[Any] = loop.create_future()
        key = next(self._ids)
        self._pending[key] = (loop, fut)
        try:
            self._send((kind, key, payload))
        except (OSError, ValueError) as exc:
            self._pending.pop(key, None)
            raise Unavailable(f"the control loop is not running ({exc})") from exc
        return await asyncio.shield(fut)

    def _send(self, message: tuple[Any, ...]) -> None:
        with self._send_lock:
            self._conn.send(message)

    # -- the reader thread ----------------------------------------------------------------
    def _read(self) -> None:
        while True:
            try:
                message = self._conn.recv()
            except Exception:  # EOF, a reset: the child is gone either way
                break
            if message[0] == "state":
                self._apply(*message[1:])
            else:
                _, key, ok, value = message
                loop, fut = self._pending.pop(key)
                with contextlib.suppress(RuntimeError):  # the caller's loop has closed
                    loop.call_soon_threadsafe(_settle, fut, ok, value)
        self.started = False
        code = self._process.exitcode if self._process is not None else None
        self.state = dataclasses.replace(
            self.state, running=False, fault=f"loop process: ended (exit code {code})"
        )
        for key in list(self._pending):
            loop, fut = self._pending.pop(key)
            gone = Unavailable("the control loop is not running (its process ended)")
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(_settle, fut, False, gone)

    def _apply(self, delta: dict[str, Any], cycle: bool, extra: dict[str, Any]) -> None:
        old = self.state
        parts: dict[str, Any] = {n: _merged(getattr(old, n), *delta.pop(n)) for n in MERGED}
        self.state = state = dataclasses.replace(old, **delta, **parts)
        if "world" in extra:
            self.world = extra["world"]
        if "summary" in extra:
            self._summary = extra["summary"]
        if cycle:
            for fn in self._listeners:
                try:
                    fn(state)
                except Exception:
                    log.exception("cycle listener %r failed", fn)


MERGED = ("tasks", "recent", "auctions")


def _merged(old: dict[str, Any], changed: dict[str, Any], gone: Iterable[str]) -> dict[str, Any]:
    new = dict(old)
    for key in gone:
        del new[key]
    new.update(changed)
    return new


def _settle(fut: asyncio.Future[Any], ok: bool, value: Any) -> None:
    if not fut.done():
        if ok:
            fut.set_result(value)
        else:
            fut.set_exception(value)


# -- the child ---------------------------------------------------------------------------
def child_main(settings: Settings, conn: Any) -> None:
    """The loop process: build and run the loop, answer the pipe until it ends."""
    from app.recording.service import Recording
    from app.runtime.factory import build_loop
    from app.runtime.thread import LoopThread

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C stops the parent, which stops us
    logging.basicConfig(level=logging.INFO, format="%(levelname)s:%(name)s: %(message)s")
    try:
        control = build_loop(settings)
        recording = Recording(control, settings)
        control.add_listener(recording)
        outbox = Outbox(conn, control)
        control.add_listener(outbox.cycle)
        thread = LoopThread(control)
        thread.start()
    except BaseException as exc:
        conn.send(("failed", f"{type(exc).__name__}: {exc}"))
        return
    live = recording.live
    conn.send(("ready", {
        "resources": control.resources, "world": control.world, "clock": control.clock,
        "state": outbox.first(control.state), "summary": control.metrics.summary(),
        "foxglove_port": None if live is None else live.port,
    }))  # fmt: skip
    outbox.start()
    try:
        while True:
            kind, *rest = conn.recv()
            if kind == "stop":
                break
            key, payload = rest
            if kind == "metrics":
                outbox.reply(key, True, generate_latest(control.metrics.registry))
            else:
                try:
                    fut = thread.submit(payload)
                except Unavailable as exc:
                    outbox.reply(key, False, exc)
                else:
                    fut.add_done_callback(functools.partial(outbox.answered, key))
    except (EOFError, OSError):
        log.warning("the web server went away: stopping the robot")
    finally:
        thread.stop()
        recording.close()
        outbox.close()


class Outbox:
    """The child's sender thread: states (as deltas) and answers, in order, over the pipe.

    The loop thread only queues (a full pipe never blocks a cycle); states queued back to
    back go as one delta, carrying every cycle's task events."""

    def __init__(self, conn: Any, control: Any) -> None:
        self.conn = conn
        self.control = control
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._run, name="abbra-outbox", daemon=True)
        self._sent: CycleState | None = None
        self._world = control.world
        self._next_summary = 0.0

    def first(self, state: CycleState) -> CycleState:
        self._sent = state
        return dataclasses.replace(state, auctions=_light(state.auctions), events=())

    def start(self) -> None:
        self._thread.start()

    def close(self) -> None:
        self._queue.put(None)
        self._thread.join(5.0)

    def cycle(self, state: CycleState) -> None:
        """The loop's listener (on its thread)."""
        self._queue.put(("cycle", state))

    def answered(self, key: int, fut: concurrent.futures.Future[Any]) -> None:
        """A command's answer (on the loop's thread), after the state it produced."""
        self._queue.put(("state", self.control.state))
        exc = fut.exception()
        self.reply(key, exc is None, fut.result() if exc is None else exc)

    def reply(self, key: int, ok: bool, value: Any) -> None:
        self._queue.put(("reply", key, ok, value))

    def _run(self) -> None:
        states: list[tuple[str, CycleState]] = []
        while True:
            item = self._queue.get()
            if item is not None and item[0] != "reply":
                states.append(item)
                if not self._queue.empty():
                    continue  # more may be states: coalesce them
            if states:
                self._send_state(states)
                states = []
            if item is None:
                return
            if item[0] == "reply":
                self._send(item)

    def _send_state(self, states: list[tuple[str, CycleState]]) -> None:
        new, old = states[-1][1], self._sent
        assert old is not None
        self._sent = new
        events = tuple(e for kind, s in states if kind == "cycle" for e in s.events)
        delta: dict[str, Any] = {
            f: getattr(new, f) for f in WHOLE if getattr(new, f) is not getattr(old, f)
        }
        for name in ("tasks", "recent"):
            was, now = getattr(old, name), getattr(new, name)
            changed = {k: r for k, r in now.items() if was.get(k) is not r}
            delta[name] = (changed, [k for k in was if k not in now])
        changed_auctions = {k: r for k, r in new.auctions.items() if old.auctions.get(k) is not r}
        delta["auctions"] = (
            _light(changed_auctions),
            [k for k in old.auctions if k not in new.auctions],
        )
        delta["events"] = events
        extra: dict[str, Any] = {}
        if self.control.world is not self._world:
            self._world = extra["world"] = self.control.world
        mono = time.monotonic()
        if mono >= self._next_summary:
            self._next_summary = mono + SUMMARY_EVERY_S
            extra["summary"] = self.control.metrics.summary()
        self._send(("state", delta, any(kind == "cycle" for kind, _ in states), extra))

    def _send(self, message: tuple[Any, ...]) -> None:
        try:
            self.conn.send(message)
        except (OSError, ValueError):
            pass  # the parent is gone: the main thread stops the robot
        except Exception as exc:  # e.g. an answer that cannot be pickled: say so instead
            if message[0] != "state":
                self.conn.send((message[0], message[1], False, Unavailable(f"answer: {exc}")))
            else:
                log.exception("state not sent")


def _light(auctions: Any) -> dict[str, AuctionRecord]:
    """Each round with its best bids only (built here; the parent reads no bid tables)."""
    return {
        name: AuctionRecord(
            rec.resource,
            rec.t,
            rec.winner,
            rec.winner_task,
            tuple(rec.top(TOP_BIDS)),
            count=rec.bid_count,
        )
        for name, rec in auctions.items()
    }
