"""MCAP files and the recorder thread that fills them, off the control loop.

:class:`McapFile` is one file: JSON-encoded channels with their JSON schemas registered
up front (``mcap.writer.Writer``, zstd chunks, a summary with statistics and indexes).
:class:`RotatingMcap` writes into a directory and starts a new file once one passes a size
or a span of robot time; each file begins with the map, so every file opens on its own.

:class:`Recorder` is what the loop talks to. :meth:`Recorder.record` only puts the item on
a bounded queue (a full queue drops the item and counts it: the loop never waits); a writer
thread turns items into frames (``convert``), frames into messages, and hands them to every
sink. Log times are robot nanoseconds, kept monotonic per channel.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import IO, Any, Protocol

import orjson
from mcap.writer import Writer

from app.recording.frame import Frame, Message, frame_messages
from app.recording.schemas import CHANNELS, MAP, schema_bytes

log = logging.getLogger("abbra.recording")

PROFILE = "abbra"

LIVE_CHUNK_BYTES = 256 << 10
"""A server's files close a chunk every few seconds of cycles: a crash loses at most that
(a file without its summary still reads up to its last whole chunk)."""


class Sink(Protocol):
    """Where encoded messages go (a file, a rotating directory, a live server)."""

    @property
    def idle(self) -> bool:
        """Nobody would read a message now (a live server with no subscriber)."""
        ...

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None: ...

    def set_map(self, data: bytes, log_time_ns: int) -> None: ...

    def close(self) -> None: ...


class McapFile:
    """One MCAP file with every ABBRA channel registered."""

    def __init__(self, path: str | Path, chunk_size: int = 1 << 20) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._stream: IO[bytes] = open(self.path, "wb")  # noqa: SIM115 (closed in close())
        self._writer = Writer(self._stream, chunk_size=chunk_size)
        self._writer.start(profile=PROFILE, library="abbra")
        self._channels: dict[str, int] = {}
        for topic, (name, _) in CHANNELS.items():
            sid = self._writer.register_schema(name, "jsonschema", schema_bytes(topic))
            self._channels[topic] = self._writer.register_channel(topic, "json", sid)
        self._seq: dict[str, int] = dict.fromkeys(CHANNELS, 0)
        self._last: dict[str, int] = dict.fromkeys(CHANNELS, 0)
        self.first_ns: int | None = None
        self.messages = 0
        self.closed = False

    idle = False

    @property
    def size_bytes(self) -> int:
        return self._stream.tell()

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        t = max(log_time_ns, self._last[topic])  # monotonic per channel
        self._last[topic] = t
        if self.first_ns is None:
            self.first_ns = t
        self._writer.add_message(self._channels[topic], log_time=t, data=data, publish_time=t,
                                 sequence=self._seq[topic])  # fmt: skip
        self._seq[topic] += 1
        self.messages += 1

    def set_map(self, data: bytes, log_time_ns: int) -> None:
        self.write(MAP, log_time_ns, data)

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        try:
            self._writer.finish()
        finally:
            self._stream.close()


class RotatingMcap:
    """``DIR/abbra-<stamp>-<n>.mcap`` files, a new one past ``max_bytes`` or ``max_s`` of
    robot time; the map is written at the start of each."""

    def __init__(self, directory: str | Path, *, stamp: str, max_bytes: int = 256 << 20,
                 max_s: float = 3600.0) -> None:  # fmt: skip
        if max_bytes <= 0 or max_s <= 0:
            raise ValueError("rotation limits must be positive")
        self.directory = Path(directory)
        self.stamp = stamp
        self.max_bytes = max_bytes
        self.max_ns = round(max_s * 1e9)
        self.files: list[Path] = []
        self._map: bytes | None = None
        self._current: McapFile | None = None

    idle = False

    def _open(self, log_time_ns: int) -> McapFile:
        path = self.directory / f"abbra-{self.stamp}-{len(self.files):04d}.mcap"
        f = McapFile(path, chunk_size=LIVE_CHUNK_BYTES)
        self.files.append(path)
        if self._map is not None:
            f.set_map(self._map, log_time_ns)
        return f

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        f = self._current
        if f is not None and (
            f.size_bytes >= self.max_bytes
            or (f.first_ns is not None and log_time_ns - f.first_ns >= self.max_ns)
        ):
            f.close()
            f = None
        if f is None:
            f = self._current = self._open(log_time_ns)
        f.write(topic, log_time_ns, data)

    def set_map(self, data: bytes, log_time_ns: int) -> None:
        self._map = data
        if self._current is None:
            self._current = self._open(log_time_ns)
        else:
            self._current.set_map(data, log_time_ns)

    def close(self) -> None:
        if self._current is not None:
            self._current.close()


_STOP = object()


class Recorder:
    """A bounded queue and a writer thread: frames in on the loop, messages out to sinks.

    ``convert`` turns what :meth:`record` was given into a :class:`Frame` (on the writer
    thread); the default takes frames as they are.
    """

    def __init__(
        self,
        sinks: Sequence[Sink],
        *,
        convert: Callable[[Any], Frame | None] | None = None,
        queue_size: int = 4096,
        lossless: bool = False,
        name: str = "abbra-recorder",
    ) -> None:
        self.sinks = list(sinks)
        self.convert = convert or (lambda item: item)
        self.lossless = lossless
        """Wait for room instead of dropping (headless runs in simulated time)."""
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=queue_size)
        self.dropped = 0
        self.frames = 0
        self.errors = 0
        self.busy_s = 0.0
        """CPU seconds the writer thread spent converting, encoding and writing."""
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    # -- the loop's side (cheap, never blocks) -------------------------------------------
    def record(self, item: Any) -> None:
        """Queue one cycle's item; drop it (and count it) when the writer is behind."""
        if self.lossless:
            self._queue.put(item)
            return
        try:
            self._queue.put_nowait(item)
        except queue.Full:
            self.dropped += 1

    __call__ = record

    def set_map(self, message: Message, t: float = 0.0) -> None:
        """Queue the map (``/map``); sinks write it once (each rotated file again)."""
        self.record(_MapItem(message, t))

    def close(self, timeout_s: float = 10.0) -> None:
        """Write everything queued, finish the files, stop the thread."""
        if self._thread.is_alive():
            self._queue.put(_STOP)
            self._thread.join(timeout_s)
        for sink in self.sinks:
            try:
                sink.close()
            except Exception:
                log.exception("closing a recording sink failed")

    # -- the writer thread ------------------------------------------------------------
    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is _STOP:
                return
            t0 = time.thread_time()
            try:
                self._write(item)
            except Exception:
                self.errors += 1
                if self.errors <= 5:
                    log.exception("recording a frame failed")
            self.busy_s += time.thread_time() - t0

    def _write(self, item: Any) -> None:
        if isinstance(item, _MapItem):
            data = orjson.dumps(item.message)
            ns = round(item.t * 1e9)
            for sink in self.sinks:
                sink.set_map(data, ns)
            return
        if all(sink.idle for sink in self.sinks):
            return  # a live server nobody watches: no frame, no JSON
        frame = self.convert(item)
        if frame is None:
            return
        self.frames += 1
        self.write_messages(round(frame.t * 1e9), frame_messages(frame))

    def write_messages(self, ns: int, messages: Iterable[tuple[str, Message]]) -> None:
        for topic, msg in messages:
            data = orjson.dumps(msg, option=orjson.OPT_SERIALIZE_NUMPY)
            for sink in self.sinks:
                sink.write(topic, ns, data)
            # Hand the interpreter over between messages: a control loop waking up now
            # waits for one message's work, not for the 5 ms switch interval.
            time.sleep(0)


class _MapItem:
    __slots__ = ("message", "t")

    def __init__(self, message: Message, t: float) -> None:
        self.message = message
        self.t = t
