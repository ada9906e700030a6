"""The recording options of ``abbra serve`` (``--record``, ``--foxglove``...), in one place.

:func:`add_recording_arguments` adds them to a parser; :data:`RECORDING_SETTINGS` maps each
option to its :class:`~app.settings.Settings` field; :func:`refusal` is the safety rule:
the Foxglove server leaves loopback only behind the API token (or ``--insecure``).
"""

from __future__ import annotations

import argparse
from typing import Any

#: option dest -> Settings field.
RECORDING_SETTINGS = {
    "record": "record_dir",
    "record_max_mb": "record_max_mb",
    "record_max_s": "record_max_s",
    "foxglove_host": "foxglove_host",
    "foxglove_port": "foxglove_port",
}


def add_recording_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("recording and Foxglove")
    g.add_argument(
        "--record",
        metavar="DIR",
        help="record every cycle to rotating MCAP files in DIR (abbra replay reads them)",
    )
    g.add_argument(
        "--record-max-mb",
        type=float,
        metavar="MB",
        help="start a new file past this size (default 256)",
    )
    g.add_argument(
        "--record-max-s",
        type=float,
        metavar="S",
        help="start a new file past this much robot time (default 3600)",
    )
    g.add_argument(
        "--foxglove",
        action="store_true",
        help="serve the channels live to the Foxglove app (WebSocket, foxglove.sdk.v1)",
    )
    g.add_argument("--foxglove-host", metavar="HOST", help="default 127.0.0.1")
    g.add_argument("--foxglove-port", type=int, metavar="PORT", help="default 8765")


def overrides(args: argparse.Namespace) -> dict[str, Any]:
    out = {
        f: getattr(args, o)
        for o, f in RECORDING_SETTINGS.items()
        if getattr(args, o, None) is not None
    }
    if getattr(args, "foxglove", False):
        out["foxglove"] = True
    return out


def refusal(settings: Any) -> str | None:
    from app.settings import is_loopback

    if (
        settings.foxglove
        and settings.token is None
        and not settings.insecure
        and not is_loopback(settings.foxglove_host)
    ):
        return (
            f"--foxglove-host: refusing to serve Foxglove on {settings.foxglove_host} "
            "without ABBRA_API_TOKEN; set a token or pass --insecure"
        )
    return None
