"""``--driver ros2`` on the command lines: ``abbra serve`` and a fleet's ``abbra agent``."""

from __future__ import annotations

import pytest

from app.cli import build_parser, main
from app.fleet.cli import agent_settings
from app.robot.ros2 import Ros2Driver
from app.robot.setup import make_robot
from app.runtime.factory import make_library
from app.serve import settings_from_args


def test_serve_options_build_the_ros2_driver_on_an_open_world() -> None:
    args = build_parser().parse_args(
        ["serve", "--driver", "ros2", "--ros-namespace", "base", "--ros-domain-id", "17",
         "--ros-scan-topic", "/front/scan", "--ros-max-speed", "0.5"]
    )  # fmt: skip
    setup = make_robot(settings_from_args(args))
    assert isinstance(setup.driver, Ros2Driver)
    cfg = setup.driver.config
    assert (cfg.domain_id, cfg.topic("cmd_vel"), cfg.topic("scan")) == (
        17,
        "rt/base/cmd_vel",
        "rt/front/scan",
    )
    assert cfg.limits.max_speed_mps == 0.5 and setup.max_speed_mps == 0.5
    assert not setup.map_known and setup.world.contains(-50.0, 80.0)
    assert make_library(setup).map_source is setup.driver  # type: ignore[attr-defined]


def test_an_agent_takes_the_same_ros2_options() -> None:
    args = build_parser().parse_args(
        ["agent", "--nats", "nats://127.0.0.1:1", "--robot-id", "r1", "--db", ":memory:",
         "--driver", "ros2", "--ros-namespace", "r1", "--ros-domain-id", "5"]
    )  # fmt: skip
    driver = make_robot(agent_settings(args)).driver
    assert isinstance(driver, Ros2Driver)
    assert (driver.config.domain_id, driver.config.topic("odom")) == (5, "rt/r1/odom")


@pytest.mark.parametrize(
    ("argv", "names"),
    [
        (["serve", "--driver", "ros2", "--speed", "3"], "--speed"),
        (["serve", "--driver", "ros2", "--ros-interface", "nosuch0", "--db", ":memory:"],
         "--ros-interface"),
        (["serve", "--driver", "ros2", "--ros-domain-id", "999"], "--ros-domain-id"),
    ],
)  # fmt: skip
def test_bad_ros2_options_exit_2_naming_the_option(
    argv: list[str], names: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    assert names in capsys.readouterr().err
