"""The arbiter is pure: nothing under app/arbiter may import I/O, clocks or asyncio."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ARBITER = Path(__file__).resolve().parents[2] / "app" / "arbiter"
FORBIDDEN = {
    "asyncio",
    "time",
    "datetime",
    "fastapi",
    "starlette",
    "uvicorn",
    "pymunk",
    "can",
    "serial",
    "sqlite3",
    "httpx",
    "socket",
    "os",
    "subprocess",
    "threading",
    "random",
    "app.api",
    "app.robot",
    "app.runtime",
    "app.store",
}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def _forbidden(name: str) -> bool:
    return any(name == f or name.startswith(f + ".") for f in FORBIDDEN)


MODULES = sorted(ARBITER.rglob("*.py"))


def test_arbiter_has_modules() -> None:
    assert len(MODULES) >= 5


@pytest.mark.parametrize("path", MODULES, ids=lambda p: p.name)
def test_arbiter_module_imports_nothing_impure(path: Path) -> None:
    bad = sorted(n for n in _imports(path) if _forbidden(n))
    assert bad == [], f"{path.name} imports {bad}"


def test_purity_check_catches_a_clock_import(tmp_path: Path) -> None:
    probe = tmp_path / "probe.py"
    probe.write_text("import time\nfrom asyncio import sleep\nfrom app.robot.sim import X\n")
    assert sorted(n for n in _imports(probe) if _forbidden(n)) == [
        "app.robot.sim",
        "asyncio",
        "time",
    ]
