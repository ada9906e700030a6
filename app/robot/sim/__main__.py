"""``python -m app.robot.sim``: print the simulation's speed-up over real time."""

from __future__ import annotations

from app.robot.sim.bench import main

main()
