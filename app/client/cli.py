"""The ``abbra task | watch | estop | release`` verbs: scripts' way to use a running service.

Each verb is a thin shell over :class:`~app.client.AbbraClient`: parse, check the input
locally (a bad field gets a message naming it and exit status 2, like argparse's own errors),
make one call, print the answer readably (or as JSON with ``--json``). Errors from the service
are printed as ``abbra: HTTP 404 on GET ...: task not found``; the exit status is 2 when the
service rejected the input (400/413/422), 1 for anything else (not found, unauthorised,
unreachable). Every verb takes ``--url`` (default ``$ABBRA_URL`` or http://127.0.0.1:8000) and
``--token`` (default ``$ABBRA_API_TOKEN``).

    abbra task add goto --x 3 --y 4 --deadline 120 --label kitchen
    abbra task add find --object green --deadline-at 2026-12-14T18:00:00Z --preferred
    abbra task list --status active
    abbra task add goto --x 3 --y 4 --wait      # exit 0 once completed, 1 if missed/failed
    abbra watch --types auction,task
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Callable
from typing import Any

from app.client.payloads import KINDS, STATUSES

STREAM_TYPES = ("snapshot", "auction", "robot", "task", "metrics")
EXIT_OK, EXIT_ERROR, EXIT_USAGE = 0, 1, 2

Handler = Callable[[argparse.Namespace, Any], int]


def _common() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    group = common.add_argument_group("connection")
    group.add_argument(
        "--url", default=None, help="service address (default: $ABBRA_URL or http://127.0.0.1:8000)"
    )
    group.add_argument("--token", default=None, help="API token (default: $ABBRA_API_TOKEN)")
    group.add_argument(
        "--timeout", type=float, default=10.0, metavar="S", help="HTTP timeout in seconds"
    )
    common.add_argument("--json", action="store_true", help="print the service's JSON answer")
    return common


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    common = _common()

    task = subparsers.add_parser("task", help="add, list, get or cancel tasks on a running service")
    verbs = task.add_subparsers(dest="task_command", metavar="VERB")
    verbs.required = True

    add = verbs.add_parser("add", parents=[common], help="request a task")
    add.add_argument("kind", choices=KINDS, help="what to do")
    add.add_argument("--x", type=float, help="target x in metres (goto, drop)")
    add.add_argument("--y", type=float, help="target y in metres (goto, drop)")
    add.add_argument("--object", help="object or colour marker name (visit, find, pick)")
    when = add.add_mutually_exclusive_group()
    when.add_argument("--deadline", type=float, metavar="S", help="deadline, seconds from now")
    when.add_argument(
        "--deadline-at",
        metavar="ISO",
        help="absolute deadline: ISO 8601 on the service clock (GET /api/v1/time), UTC if no zone",
    )
    add.add_argument(
        "--preferred", action="store_true", help="a preferred deadline (default: critical)"
    )
    add.add_argument(
        "--start-by",
        action="store_true",
        help="the deadline is when it must start, not finish (the paper's phase 2)",
    )
    add.add_argument(
        "--late-policy",
        choices=("drop", "escalate"),
        help="when a critical deadline stops fitting: drop the task or keep bidding harder",
    )
    add.add_argument("--label", help="a name for the task")
    add.add_argument("--requester", help="who asks")
    add.add_argument("--idempotency-key", metavar="KEY", help="makes a retried add safe")
    add.add_argument(
        "--wait", action="store_true", help="then wait until it ends (exit 0 only if completed)"
    )
    add.add_argument(
        "--wait-timeout", type=float, default=600.0, metavar="S", help="give up waiting after S s"
    )
    add.set_defaults(func=_verb(_task_add))

    listing = verbs.add_parser("list", parents=[common], help="list tasks")
    listing.add_argument("--status", help=f"only these ({', '.join(STATUSES)}; comma-separated)")
    listing.add_argument("--limit", type=int, help="at most this many (default: all)")
    listing.set_defaults(func=_verb(_task_list))

    get = verbs.add_parser("get", parents=[common], help="show one task")
    get.add_argument("id")
    get.add_argument("--events", action="store_true", help="also print its event log")
    get.set_defaults(func=_verb(_task_get))

    wait = verbs.add_parser("wait", parents=[common], help="wait until tasks end")
    wait.add_argument("ids", nargs="+", metavar="ID")
    wait.add_argument(
        "--wait-timeout", type=float, default=600.0, metavar="S", help="give up after S seconds"
    )
    wait.set_defaults(func=_verb(_task_wait))

    cancel = verbs.add_parser("cancel", parents=[common], help="cancel a task")
    cancel.add_argument("id")
    cancel.set_defaults(func=_verb(_task_cancel))

    watch = subparsers.add_parser("watch", parents=[common], help="print the live stream")
    watch.add_argument(
        "--types", help=f"only these message types, comma-separated ({', '.join(STREAM_TYPES)})"
    )
    watch.add_argument("--count", type=int, metavar="N", help="stop after N messages")
    watch.add_argument(
        "--idle-timeout", type=float, metavar="S", help="fail when nothing arrives for S seconds"
    )
    watch.set_defaults(func=_verb(_watch))

    estop = subparsers.add_parser("estop", parents=[common], help="emergency stop the robot")
    estop.set_defaults(func=_verb(_estop))
    release = subparsers.add_parser("release", parents=[common], help="release the emergency stop")
    release.set_defaults(func=_verb(_release))


# -- plumbing -------------------------------------------------------------------------------


def _verb(handler: Handler) -> Callable[[argparse.Namespace], int]:
    """Wrap a handler: build the client, turn errors into messages and exit statuses."""

    def run(args: argparse.Namespace) -> int:
        from app.client.client import TOKEN_ENV, AbbraClient, default_url
        from app.client.errors import ApiError, ServerUnreachable

        try:
            if not math.isfinite(args.timeout) or args.timeout <= 0:
                raise ValueError("--timeout: must be a positive number of seconds")
            url = args.url or default_url()
            if not url.startswith(("http://", "https://")):
                raise ValueError(f"--url: must start with http:// or https://, got {url!r}")
            token = args.token if args.token is not None else os.environ.get(TOKEN_ENV)
            with AbbraClient(url, token=token or None, timeout_s=args.timeout) as client:
                return handler(args, client)
        except ValueError as err:
            return _fail(str(err), EXIT_USAGE)
        except ApiError as err:
            return _fail(str(err), EXIT_USAGE if err.is_validation else EXIT_ERROR)
        except ServerUnreachable as err:
            return _fail(str(err), EXIT_ERROR)
        except TimeoutError:
            return _fail("no message from the stream before --idle-timeout", EXIT_ERROR)

    return run


def _fail(message: str, status: int) -> int:
    print(f"abbra: {message}", file=sys.stderr)
    return status


def _show(args: argparse.Namespace, value: Any, text: str) -> None:
    print(json.dumps(value, indent=2) if args.json else text, flush=True)


def _finite_option(name: str, value: float | None) -> float | None:
    if value is not None and not math.isfinite(value):
        raise ValueError(f"{name}: must be a finite number, got {value}")
    return value


# -- verbs ----------------------------------------------------------------------------------


def _task_add(args: argparse.Namespace, client: Any) -> int:
    from app.client.format import task_line

    x = _finite_option("--x", args.x)
    y = _finite_option("--y", args.y)
    if (x is None) != (y is None):
        raise ValueError("--x/--y: give both coordinates of the target")
    if args.kind in ("goto", "drop") and x is None:
        raise ValueError(f"--x/--y: kind {args.kind!r} needs a target (--x X --y Y)")
    if args.kind in ("visit", "find", "pick") and not args.object:
        raise ValueError(f"--object: kind {args.kind!r} needs an object name")
    deadline = _finite_option("--deadline", args.deadline)
    if deadline is not None and deadline <= 0:
        raise ValueError(f"--deadline: must be positive (seconds from now), got {deadline:g}")
    for flag, given in (("--preferred", args.preferred), ("--start-by", args.start_by)):
        if given and deadline is None and args.deadline_at is None:
            raise ValueError(f"{flag}: needs --deadline or --deadline-at")
    extra = {"late_policy": args.late_policy} if args.late_policy else {}
    if args.start_by:
        extra["reading"] = "start"
    if args.wait:
        _wait_timeout(args)  # a bad timeout is refused before the task exists
    try:
        task = client.create_task(
            args.kind,
            target=(x, y) if x is not None and y is not None else None,
            object=args.object,
            deadline_s=deadline,
            deadline_at=args.deadline_at,
            constraint="preferred" if args.preferred else None,
            label=args.label,
            requester=args.requester,
            idempotency_key=args.idempotency_key,
            extra=extra or None,
        )
    except ValueError as err:
        raise ValueError(_option_name(str(err))) from None
    _show(args, task, f"created {task_line(task)}")
    if not args.wait:
        return EXIT_OK
    return _wait_and_show(args, client, [str(task["id"])])


def _wait_and_show(args: argparse.Namespace, client: Any, ids: list[str]) -> int:
    """Wait for ``ids`` to end; print each; exit 0 only when every one completed."""
    from app.client.format import task_line

    try:
        done = client.wait_for(ids, timeout_s=_wait_timeout(args))
    except TimeoutError as err:
        return _fail(f"--wait-timeout: {err}", EXIT_ERROR)
    for task_id in ids:
        _show(args, done[task_id], f"ended {task_line(done[task_id])}")
    return EXIT_OK if all(t.get("status") == "completed" for t in done.values()) else EXIT_ERROR


def _wait_timeout(args: argparse.Namespace) -> float:
    timeout_s = _finite_option("--wait-timeout", args.wait_timeout)
    if timeout_s is None or timeout_s <= 0:
        raise ValueError("--wait-timeout: must be a positive number of seconds")
    return timeout_s


def _task_wait(args: argparse.Namespace, client: Any) -> int:
    return _wait_and_show(args, client, list(args.ids))


def _option_name(message: str) -> str:
    """``deadline_at: ...`` -> ``--deadline-at: ...`` so the message names the CLI option."""
    head, sep, rest = message.partition(":")
    options = {"deadline_at": "--deadline-at", "deadline_s": "--deadline", "target.x": "--x"}
    options |= {"target.y": "--y", "object": "--object", "label": "--label"}
    options |= {"requester": "--requester"}
    return f"{options[head]}{sep}{rest}" if sep and head in options else message


def _task_list(args: argparse.Namespace, client: Any) -> int:
    from app.client.format import task_table
    from app.client.payloads import check_status

    try:
        status = check_status(args.status)
    except ValueError as err:
        raise ValueError(f"--{err}") from None
    if args.limit is not None and args.limit <= 0:
        raise ValueError(f"--limit: must be positive, got {args.limit}")
    if args.limit is None:
        tasks = client.all_tasks(status)
    else:
        tasks = client.list_tasks(status, limit=args.limit)
    _show(args, tasks, task_table(tasks))
    return EXIT_OK


def _task_get(args: argparse.Namespace, client: Any) -> int:
    from app.client.format import task_line

    task = client.get_task(args.id)
    if not args.events:
        _show(args, task, task_line(task))
        return EXIT_OK
    events = client.task_events(args.id)
    lines = [task_line(task)]
    for event in events:
        detail = f"  {event['detail']}" if event.get("detail") else ""
        lines.append(
            f"  #{event.get('seq', '-')} {event.get('at') or '-'} {event.get('kind', '-')}{detail}"
        )
    _show(args, {"task": task, "events": events}, "\n".join(lines))
    return EXIT_OK


def _task_cancel(args: argparse.Namespace, client: Any) -> int:
    from app.client.format import task_line

    task = client.cancel_task(args.id)
    _show(args, task, f"cancelled {task_line(task)}" if task else f"cancelled {args.id}")
    return EXIT_OK


def _watch(args: argparse.Namespace, client: Any) -> int:
    from app.client.format import message_line

    types: set[str] | None = None
    if args.types:
        types = {part.strip() for part in args.types.split(",") if part.strip()}
        unknown = sorted(types - set(STREAM_TYPES))
        if unknown or not types:
            raise ValueError(
                f"--types: unknown type(s) {', '.join(unknown) or '(none given)'}; "
                f"choose from {', '.join(STREAM_TYPES)}"
            )
    if args.count is not None and args.count <= 0:
        raise ValueError(f"--count: must be positive, got {args.count}")
    idle = _finite_option("--idle-timeout", args.idle_timeout)
    if idle is not None and idle <= 0:
        raise ValueError("--idle-timeout: must be a positive number of seconds")
    seen = 0
    with client.stream(types=types, open_timeout_s=args.timeout) as stream:
        while args.count is None or seen < args.count:
            message = stream.recv(timeout_s=idle)
            if message is None:
                return _fail("the service closed the stream", EXIT_ERROR)
            seen += 1
            line = (
                json.dumps(message, separators=(",", ":")) if args.json else message_line(message)
            )
            print(line, flush=True)
    return EXIT_OK


def _estop(args: argparse.Namespace, client: Any) -> int:
    robot = client.estop()
    _show(args, robot, f"emergency stop: robot mode {robot.get('mode', 'estopped')}")
    return EXIT_OK


def _release(args: argparse.Namespace, client: Any) -> int:
    robot = client.release()
    _show(args, robot, f"released: robot mode {robot.get('mode', 'running')}")
    return EXIT_OK
