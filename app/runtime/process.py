"""The control loop in a process of its own: the web server cannot delay its wake-ups.

In one CPython process the web server's garbage collections hold the interpreter lock for
tens of milliseconds, and the loop thread waits (measured: docs/loop-process.md, which also
describes the protocol). The child holds only the robot: the loop on its
:class:`~app.runtime.thread.LoopThread`, the driver, the store's writer, the recording, and
its end of the socket, served on the loop's own event loop.

One socket pair, length-prefixed pickles: commands go to the child; after each tick (and
with each answer) the child sends what changed since the state it last sent, and the parent
rebuilds a frozen :class:`~app.runtime.state.CycleState` and tells its listeners. The child
stops the robot (zero velocity last) when the socket ends or the parent asks; the parent
reports the loop not running (``/healthz`` 503, commands 503) when the child ends.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import itertools
import logging
import multiprocessing
import os
import pickle
import signal
import socket
import struct
import time
from multiprocessing.connection import Connection
from typing import TYPE_CHECKING, Any

from app.arbiter.step_report import AuctionRecord, BestBids
from app.runtime.commands import Command
from app.runtime.errors import Unavailable
from app.runtime.state import CycleState, Listeners, TaskEvent
from app.settings import Settings
from app.store import Store

if TYPE_CHECKING:
    from app.runtime.factory import Served

log = logging.getLogger("abbra.runtime")

START_TIMEOUT_S = 120.0
TOP_BIDS = 100
"""Bids per auction the child sends each tick (the stream's); all of them on request."""
SUMMARY_EVERY_S = 0.5
MERGED = ("tasks", "recent", "auctions")
WHOLE = tuple(f.name for f in dataclasses.fields(CycleState) if f.name not in (*MERGED, "events"))
HEADER = struct.Struct("!i")  # multiprocessing.connection's: the parent reads "ready" with it


def frame(message: Any) -> bytes:
    data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    return HEADER.pack(len(data)) + data


async def read_frame(reader: asyncio.StreamReader) -> bytes:
    """One message's pickle (``IncompleteReadError``: the other end is gone)."""
    (n,) = HEADER.unpack(await reader.readexactly(HEADER.size))
    return await reader.readexactly(n)


class LoopProcess(Listeners):
    """The parent's side: a loop handle (``state``, ``call``) and the loop's static parts.

    :meth:`start` spawns the child and waits for its word (blocking: a thread, or before the
    server runs); :meth:`attach` then reads and writes the socket on the web server's event
    loop, so no second thread takes the interpreter lock from it at every message."""

    def __init__(self, settings: Settings) -> None:
        super().__init__()
        self.settings = settings
        self.store = Store(settings.db)  # for reads only: the child writes
        self.monotonic = time.monotonic
        self.started = False
        self.state = CycleState(t=0.0, cycle=0, clock_t=0.0)
        self.resources: list[str] = []
        self.world: Any = None
        self.clock: Any = None
        self._summary: dict[str, Any] = {}
        self._ids = itertools.count()
        self._pending: dict[int, asyncio.Future[Any]] = {}
        self._sock: socket.socket | None = None
        self._writer: asyncio.StreamWriter | None = None
        self._reading: asyncio.Task[None] | None = None
        self._process: Any = None

    def summary(self) -> dict[str, Any]:
        return self._summary

    def start(self) -> None:
        """Start the child; returns once its loop runs, or raises what stopped it."""
        if self.started:
            return
        ctx = multiprocessing.get_context("spawn")  # a fresh interpreter: only the robot's heap
        self._sock, child_end = socket.socketpair()
        self._process = ctx.Process(
            target=child_main, args=(self.settings, child_end), name="abbra-loop"
        )
        self._process.start()
        child_end.close()
        try:  # the first message, read on a duplicate (the rest stays for attach)
            with Connection(os.dup(self._sock.fileno())) as conn:
                if not conn.poll(START_TIMEOUT_S):
                    raise TimeoutError(f"no word for {START_TIMEOUT_S:g} s")
                kind, info = conn.recv()
        except (OSError, EOFError) as exc:
            self._process.kill()
            raise RuntimeError(f"the control loop process did not start ({exc})") from exc
        if kind != "ready":  # what stopped it, raised here (ValueError for a bad scenario...)
            self._process.join(10.0)
            raise info
        for name in ("resources", "world", "clock", "state"):
            setattr(self, name, info[name])
        self._summary = info["summary"]
        self.started = True

    async def attach(self) -> None:
        """Read the child's states and answers on this event loop from now on."""
        if self._writer is None and self.started:
            reader, self._writer = await asyncio.open_connection(sock=self._sock)
            self._reading = asyncio.create_task(self._read(reader), name="abbra-loop-link")

    async def close(self, timeout_s: float = 30.0) -> None:
        """Ask the child to stop the robot and end; wait for the reader to reap it."""
        if self._writer is not None and not self._writer.is_closing():
            self._writer.write(frame(("stop",)))
        if self._reading is not None:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(asyncio.shield(self._reading), timeout_s)
        self._reap()

    def stop(self, timeout_s: float = 30.0) -> None:
        """Blocking :meth:`close` for a child no event loop reads (never attached, or closed)."""
        if self._reading is None and self._sock is not None:
            with contextlib.suppress(OSError):
                self._sock.sendall(frame(("stop",)))
            self._process.join(timeout_s)
        self._reap()

    def _reap(self) -> None:
        if self._process is not None and self._process.exitcode is None:
            log.error("the control loop process did not stop; killing it")
            self._process.kill()
            self._process.join(5.0)
        self.started = False
        self.store.close()

    async def call(self, cmd: Command) -> Any:
        """Hand ``cmd`` to the child's loop; its answer comes after the state it produced."""
        return await self._ask("call", cmd)

    async def loop_metrics(self) -> bytes:
        """The loop's Prometheus text (the child's registry)."""
        text: bytes = await self._ask("metrics", None)
        return text

    async def _ask(self, kind: str, payload: Any) -> Any:
        writer = self._writer
        if not self.started or writer is None or writer.is_closing():
            raise Unavailable("the control loop is not running")
        key = next(self._ids)
        fut = self._pending[key] = asyncio.get_running_loop().create_future()
        writer.write(frame((kind, key, payload)))  # buffered by the transport: never blocks
        return await asyncio.shield(fut)  # a caller that gives up does not lose the answer

    async def _read(self, reader: asyncio.StreamReader) -> None:
        try:
            while True:
                self._apply(*pickle.loads(await read_frame(reader)))
        except (asyncio.IncompleteReadError, ConnectionError):
            pass  # the end, a reset: the child is gone either way
        except Exception:  # unreadable: end the link, and the child stops the robot
            log.exception("loop process: a message from the loop could not be read")
        finally:
            self.started = False
            if self._writer is not None:
                self._writer.close()
            await asyncio.to_thread(self._process.join, 30.0)  # the one waiter
            code = self._process.exitcode
            self.state = dataclasses.replace(
                self.state, running=False, fault=f"loop process: ended (exit code {code})"
            )
            for key in list(self._pending):
                gone = Unavailable("the control loop is not running (its process ended)")
                self._settle(key, False, gone)

    def _settle(self, key: int, ok: bool, value: Any) -> None:
        fut = self._pending.pop(key)
        if not fut.done():
            fut.set_result(value) if ok else fut.set_exception(value)

    def _apply(
        self, delta: dict[str, Any], cycle: bool, extra: dict[str, Any], replies: list[Any]
    ) -> None:
        """A state from the child, then the answers that waited for it."""
        parts: dict[str, Any] = {}
        for name in MERGED:
            if name not in delta:
                continue  # the same mapping as before
            changed, gone = delta.pop(name)
            merged = parts[name] = dict(getattr(self.state, name))
            for key in gone:
                del merged[key]
            merged.update(changed)
        self.state = state = dataclasses.replace(self.state, **delta, **parts)
        if "world" in extra:
            self.world = extra["world"]
        if "summary" in extra:
            self._summary = extra["summary"]
        for key, ok, value in replies:
            self._settle(key, ok, value)
        if cycle:
            self.tell(state)


# -- the child ---------------------------------------------------------------------------
def child_main(settings: Settings, sock: socket.socket) -> None:
    """The loop process: build the loop, run it with the parent's socket on its event loop."""
    from app.runtime.factory import Served
    from app.runtime.thread import realtime

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C stops the parent, which stops us
    # Every thread made from here on (the store's writer, workers) inherits real-time
    # scheduling below the loop thread's: one holding the interpreter lock when the loop
    # thread wakes is never itself waiting for a CPU behind the web server.
    realtime(max(1, settings.loop_priority - 10) if settings.loop_priority else 0)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s:%(name)s: %(message)s")
    try:
        served = Served(settings, companion=lambda served: Link(served, sock).serve())
        served.thread.start()
    except Exception as exc:  # a bad driver, scenario or store: the parent says it
        try:
            sock.sendall(frame(("failed", exc)))
        except Exception:  # not picklable
            sock.sendall(frame(("failed", RuntimeError(f"{type(exc).__name__}: {exc}"))))
        return
    try:
        served.thread.join()  # until the link ends: the parent asked, or went away
    finally:
        served.stop()


class Link:
    """The child's end of the socket, on the loop's event loop: commands in, state out."""

    def __init__(self, served: Served, sock: socket.socket) -> None:
        self.control = control = served.control
        self.sock = sock
        self._writer: asyncio.StreamWriter | None = None
        self._sent: CycleState = control.state
        self._world = control.world
        self._events: list[TaskEvent] = []
        self._cycled = False
        self._replies: list[tuple[int, bool, Any]] = []
        self._flushing: asyncio.Future[None] | None = None  # the delta on its way
        self._next_summary = 0.0

    async def serve(self) -> None:
        """Say ready, then answer the parent until it says stop or goes away."""
        control = self.control
        self.control.add_listener(self.cycle)
        reader, self._writer = await asyncio.open_connection(sock=self.sock)
        first = dataclasses.replace(self._sent, auctions=_light(self._sent.auctions), events=())
        self._write(("ready", {
            "resources": control.resources, "world": control.world, "clock": control.clock,
            "state": first, "summary": control.summary(),
        }))  # fmt: skip
        tasks: set[asyncio.Task[None]] = set()
        try:
            while True:
                try:
                    data = await read_frame(reader)
                except (asyncio.IncompleteReadError, ConnectionError):
                    log.warning("the web server went away: stopping the robot")
                    return
                await control.clear_of_wakeup()  # unpickling a big batch takes milliseconds
                kind, *rest = pickle.loads(data)
                if kind == "stop":
                    return
                task = asyncio.create_task(self._answer(kind, *rest))
                tasks.add(task)
                task.add_done_callback(tasks.discard)
        finally:
            control.remove_listener(self.cycle)
            self._writer.close()

    async def _answer(self, kind: str, key: int, payload: Any) -> None:
        try:
            if kind == "metrics":
                await self.control.clear_of_wakeup()
                value: Any = await self.control.loop_metrics()
            else:
                value = await self.control.call(payload)
        except Exception as exc:
            self._replies.append((key, False, exc))
        else:
            self._replies.append((key, True, value))
        self._soon()

    def cycle(self, state: CycleState) -> None:
        """The loop's listener: this cycle's events go with the next state sent."""
        self._events.extend(state.events)
        self._cycled = True
        self._soon()

    def _soon(self) -> None:
        if self._flushing is None:
            self._flushing = asyncio.ensure_future(self._flush())

    async def _flush(self) -> None:
        """One delta for everything since the last one, with the answers waiting for it
        (one pickle: a record in both is sent once)."""
        await self.control.clear_of_wakeup()  # pickling a big delta takes milliseconds
        self._flushing = None
        new, old = self.control.state, self._sent
        delta: dict[str, Any] = {
            f: getattr(new, f) for f in WHOLE if getattr(new, f) is not getattr(old, f)
        }
        for name in MERGED:
            was, now = getattr(old, name), getattr(new, name)
            if now is was:
                continue  # the table hands out the same copy until something changes
            changed = {k: r for k, r in now.items() if was.get(k) is not r}
            gone = [k for k in was if k not in now]
            delta[name] = (_light(changed) if name == "auctions" else changed, gone)
        delta["events"] = tuple(self._events)
        extra: dict[str, Any] = {}
        if self.control.world is not self._world:
            self._world = extra["world"] = self.control.world
        mono = time.monotonic()
        if mono >= self._next_summary:
            self._next_summary = mono + SUMMARY_EVERY_S
            extra["summary"] = self.control.summary()
        replies, self._replies = self._replies, []
        try:
            self._write((delta, self._cycled, extra, replies))
        except Exception as exc:  # an answer that cannot be pickled: say so instead
            failed = [(key, False, Unavailable(f"answer: {exc}")) for key, _, _ in replies]
            self._write((delta, self._cycled, extra, failed))
        self._sent, self._events, self._cycled = new, [], False

    def _write(self, message: tuple[Any, ...]) -> None:
        data = frame(message)  # raises before anything is written
        if self._writer is not None and not self._writer.is_closing():
            self._writer.write(data)  # buffered by the transport: never blocks a cycle


def _light(auctions: Any) -> dict[str, AuctionRecord]:
    """Each round with its best bids only (built here; the parent reads no bid tables)."""
    top = {name: BestBids(rec.bids.top(TOP_BIDS)) for name, rec in auctions.items()}
    return {
        name: dataclasses.replace(rec, bids=top[name], input=None, outcome=None)
        for name, rec in auctions.items()
    }
