"""Reading recordings back: decoded JSON messages, one file or a directory of rotated ones.

Uses ``mcap.reader.make_reader`` (the summary's indexes), messages in log-time order. A
file without a summary (still being written, or cut short by a crash) is read as a stream
up to its last whole chunk.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import orjson
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader


@dataclass(frozen=True, slots=True)
class Recorded:
    topic: str
    schema: str
    log_time_ns: int
    message: dict[str, Any]


def recording_files(path: str | Path) -> list[Path]:
    """``path`` itself, or the ``.mcap`` files in it (a ``--record DIR``), in name order."""
    p = Path(path)
    if p.is_dir():
        return sorted(p.glob("*.mcap"))
    if not p.exists():
        raise FileNotFoundError(f"no such recording: {p}")
    return [p]


def read_messages(
    path: str | Path,
    topics: Iterable[str] | None = None,
    start_ns: int | None = None,
    end_ns: int | None = None,
) -> Iterator[Recorded]:
    """Every message on ``topics`` (all when ``None``), decoded, file after file."""
    wanted = list(topics) if topics is not None else None
    for f in recording_files(path):
        with open(f, "rb") as stream:
            try:
                complete = make_reader(stream).get_summary() is not None
            except (McapError, ValueError, EOFError, struct.error):
                complete = False
            stream.seek(0)
            if complete:
                found = make_reader(stream).iter_messages(
                    topics=wanted, start_time=start_ns, end_time=end_ns, log_time_order=True
                )
            else:
                found = _whole_chunks(stream, wanted, start_ns, end_ns)
            for schema, channel, msg in found:
                yield Recorded(
                    topic=channel.topic,
                    schema=schema.name if schema is not None else "",
                    log_time_ns=msg.log_time,
                    message=orjson.loads(msg.data),
                )


def _whole_chunks(
    stream: Any, topics: list[str] | None, start_ns: int | None, end_ns: int | None
) -> Iterator[Any]:
    """A summary-less file as a stream, stopping quietly where it was cut."""
    reader = NonSeekingReader(stream, validate_crcs=False)
    it = reader.iter_messages(
        topics=topics, start_time=start_ns, end_time=end_ns, log_time_order=False
    )
    while True:
        try:
            item = next(it)
        except StopIteration:
            return
        except (McapError, ValueError, EOFError, struct.error):
            return  # the cut: everything before it was whole
        yield item


def channel_schemas(path: str | Path) -> dict[str, tuple[str, str, str]]:
    """Per topic: (message encoding, schema name, schema encoding), from each file's summary."""
    out: dict[str, tuple[str, str, str]] = {}
    for f in recording_files(path):
        with open(f, "rb") as stream:
            summary = make_reader(stream).get_summary()
        if summary is None:
            continue
        for ch in summary.channels.values():
            s = summary.schemas.get(ch.schema_id)
            out[ch.topic] = (ch.message_encoding, s.name if s else "", s.encoding if s else "")
    return out
