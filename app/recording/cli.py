"""``abbra replay FILE.mcap [--json] [--at T]``: re-decide a recording, or explain a cycle.

Without ``--at``: every round in ``/arbiter/input`` is run again; the exit status is 0 when
every replayed winner matches the recording, 1 when some differ, 2 when the file cannot be
read. With ``--at T``: the auctions of the cycle nearest to robot time ``T`` as tables
(``--json``: as the recorded messages).
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "replay", help="re-run the arbiter on a recording (.mcap file or --record directory)"
    )
    p.add_argument("file", metavar="FILE.mcap", help="a recording, or a directory of them")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument(
        "--at",
        type=float,
        metavar="T",
        help="print every auction of the cycle nearest to robot time T (seconds)",
    )
    p.set_defaults(func=cmd_replay)


def cmd_replay(args: argparse.Namespace) -> int:
    from mcap.exceptions import McapError

    from app.recording.replay import explain, format_table, replay

    try:
        if args.at is not None:
            auctions = explain(args.file, args.at)
            if args.json:
                sys.stdout.write(json.dumps({"t": args.at, "auctions": auctions}) + "\n")
            else:
                print(format_table(auctions))
            return 0
        report = replay(args.file)
    except (OSError, McapError, ValueError, KeyError) as exc:
        print(f"abbra replay: {args.file}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2
    data = report.to_dict()
    data["file"] = args.file
    if args.json:
        sys.stdout.write(json.dumps(data) + "\n")
    else:
        print(
            f"{args.file}: {report.cycles} cycles, {report.rounds} rounds replayed, "
            f"{report.differences} differences"
            + (f", {report.undecidable} rounds it could not decide" if report.undecidable else "")
        )
        for d in report.listed:
            print(
                f"  cycle {d['cycle']} t={d['t']:.3f} {d['resource']}: recorded "
                f"{d['recorded']}, replayed {d['replayed']}"
            )
    return 0 if report.differences == 0 and report.undecidable == 0 else 1
