"""The ``abbra`` command line: one entry point, one sub-command module per area.

Each area registers its verbs through a ``register(subparsers)`` function that adds a
parser with ``set_defaults(func=...)``; ``func(args) -> int`` returns the exit status.
Heavy imports (FastAPI, pymunk, matplotlib) stay inside those functions so ``abbra --help``
is quick.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

#: Modules that provide ``register(subparsers)``, in the order ``--help`` lists them.
COMMAND_MODULES = (
    "app.serve",  # serve
    "app.fleet.cli",  # agent, fleet
    "app.scenarios.cli",  # scenario list | run
    "app.client.cli",  # task add | list | cancel, watch
    "app.bench.cli",  # bench tsptw | auction | all ...
    "app.recording.cli",  # replay
    "app.robot.ros2.cli",  # ros2-sim
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="abbra",
        description="ABBRA: auction behavior-based task arbitration for service robots.",
    )
    from app import __version__

    parser.add_argument("--version", action="version", version=f"abbra {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMAND_MODULES:
        module = importlib.import_module(name)
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        status: int = args.func(args)
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # The reader went away (``abbra scenario list | head``): not an error of ours. Point
        # stdout at /dev/null so the interpreter's final flush does not complain either.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    return status


if __name__ == "__main__":
    sys.exit(main())
