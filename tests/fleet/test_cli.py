"""``abbra agent`` and ``abbra serve --robots`` refuse bad options with exit status 2 and a
message naming the option, before starting anything."""

from __future__ import annotations

import pytest

from app.cli import main


@pytest.mark.parametrize(
    ("argv", "names"),
    [
        (["agent", "--nats", "nats://127.0.0.1:1", "--robot-id", "a.b"], "robot-id"),
        (
            [
                "agent",
                "--nats",
                "nats://127.0.0.1:1",
                "--robot-id",
                "a",
                "--driver",
                "rmp-can",
                "--speed",
                "2",
            ],
            "--speed",
        ),
        (
            [
                "agent",
                "--nats",
                "nats://127.0.0.1:1",
                "--robot-id",
                "a",
                "--db",
                ":memory:",
                "--scenario",
                "no-such-scenario",
            ],
            "no-such-scenario",
        ),
        (["serve", "--robots", "1"], "--robots"),
        (["fleet", "--nats", "nats://127.0.0.1:1", "--host", "0.0.0.0"], "--host"),
    ],
)
def test_bad_fleet_options_exit_2_naming_the_option(
    argv: list[str], names: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    assert names in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv",
    [
        ["fleet", "--nats", "nats://127.0.0.1:1", "--rate-limit", "5", "--rate-burst", "7"],
        ["serve", "--robots", "2", "--rate-limit", "5", "--rate-burst", "7"],
    ],
)
def test_rate_limit_options_reach_the_fleet_services_settings(argv: list[str]) -> None:
    from app.cli import build_parser
    from app.serve import server_overrides

    got = server_overrides(build_parser().parse_args(argv))
    assert got["rate_limit_per_s"] == 5.0 and got["rate_burst"] == 7
