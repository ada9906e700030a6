"""Reading recordings back: decoded JSON messages, one file or a directory of rotated ones.

Uses ``mcap.reader.make_reader`` (the summary's indexes when the file has them, a plain
scan otherwise), messages in log-time order.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import orjson
from mcap.reader import make_reader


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
            reader = make_reader(stream)
            for schema, channel, msg in reader.iter_messages(
                topics=wanted, start_time=start_ns, end_time=end_ns, log_time_order=True
            ):
                yield Recorded(
                    topic=channel.topic,
                    schema=schema.name if schema is not None else "",
                    log_time_ns=msg.log_time,
                    message=orjson.loads(msg.data),
                )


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
