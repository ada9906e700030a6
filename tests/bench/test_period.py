"""``abbra bench period``: its phase list and its table (the measuring needs a server: by hand)."""

from __future__ import annotations

import argparse

import pytest

from app.bench.period import PHASES, _phases, render


def test_phases_parse_and_refuse_unknown_names() -> None:
    assert _phases("held, load") == ("held", "load")
    with pytest.raises(argparse.ArgumentTypeError, match="unknown phases \\['fast'\\]"):
        _phases("held,fast")
    with pytest.raises(argparse.ArgumentTypeError):
        _phases(" , ")


def test_render_shows_every_phase_with_its_share_of_the_nominal_rate() -> None:
    phases = [
        {"name": name, "seconds": 8.0, "cycles_per_s": 390.0, "cycles_share_pct": 97.5,
         "overruns": 3, "watchdog_trips": 0.0, "active_tasks": 1000}
        for name in PHASES
    ]  # fmt: skip
    text = render({"speed": 20.0, "nominal_cycles_per_s": 400.0, "phases": phases})
    lines = text.splitlines()
    assert lines[0].startswith("ABBRA loop period: --speed 20, nominal 400 cycles")
    assert len(lines) == 2 + len(PHASES)
    for name, line in zip(PHASES, lines[2:], strict=True):
        assert line.split()[0] == name and "97.5" in line and "1000" in line
    assert "-" in lines[2].split()  # posts/s only in the load phase
