"""Scenarios: TOML descriptions of a world, a robot and timed task requests, run headless.

``loader`` parses and checks the files (DESIGN.md's format), ``runner`` runs them in simulated
time through the same cycle as the service (SimDriver + Library + Arbiter), ``plots`` draws the
paper's two kinds of figures, ``cli`` adds ``abbra scenario list | run``. The bundled files
``paper-1.1`` ... ``paper-3.5`` lay out the paper's fourteen experiments.
"""

from app.scenarios.loader import Scenario, ScenarioError, TaskDef, load_scenario, parse_scenario
from app.scenarios.runner import RunResult, run_scenario

__all__ = [
    "RunResult",
    "Scenario",
    "ScenarioError",
    "TaskDef",
    "load_scenario",
    "parse_scenario",
    "run_scenario",
]
