"""Recording and replay: every cycle to MCAP, every decision re-run, Foxglove live.

``schemas`` names the channels and their JSON schemas; ``frame`` turns one cycle into
channel messages; ``writer`` holds the MCAP files and the recorder thread; ``reader`` and
``replay`` read files back, re-decide every round and explain a cycle; ``live`` serves the
same channels over the Foxglove WebSocket protocol; ``winners`` keeps the history of winner
changes for ``GET /api/v1/auctions``.
"""

from app.recording.frame import Frame, Scan, frame_messages, map_message
from app.recording.reader import read_messages, recording_files
from app.recording.replay import explain, format_table, replay
from app.recording.schemas import CHANNELS
from app.recording.writer import McapFile, Recorder, RotatingMcap

__all__ = [
    "CHANNELS",
    "Frame",
    "McapFile",
    "Recorder",
    "RotatingMcap",
    "Scan",
    "explain",
    "format_table",
    "frame_messages",
    "map_message",
    "read_messages",
    "recording_files",
    "replay",
]
