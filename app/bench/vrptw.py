"""VRPTW instances in the LKH-3 CVRPTW text format, and their best-known costs.

A file has a header of ``KEY : value`` lines (``NAME``, ``DIMENSION`` = customers + 1,
``VEHICLES``, ``CAPACITY``, ``SERVICE_TIME``, ``SCALE``, ``EDGE_WEIGHT_TYPE``), then the
sections ``NODE_COORD_SECTION`` (id x y), ``DEMAND_SECTION`` (id demand),
``TIME_WINDOW_SECTION`` (id ready due) and ``DEPOT_SECTION`` (the depot id, then -1), and
``EOF``. The depot's window is the planning horizon.

The best-known cost comes from a ``NAME.N.K.COST.tour`` file beside the instance
``NAME.N.K.vrptw``: ``COST`` divided by the file's ``SCALE`` (an ``EXACT_2D`` file with no
``SCALE`` line: 1000). With several tours the cheapest counts. The vehicle count ``K`` is the
third dot-separated part of the file name (``R101.100.20.vrptw`` → 20), else ``VEHICLES``.
Every error names the file and the line.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from app.bench.instances import InstanceError, instance_files

SECTIONS = ("NODE_COORD_SECTION", "DEMAND_SECTION", "TIME_WINDOW_SECTION", "DEPOT_SECTION")


@dataclass(frozen=True)
class VrptwInstance:
    name: str
    """The file name without ``.vrptw`` (``R101.100.20``)."""
    robots: int
    """Vehicle count: from the file name, else the ``VEHICLES`` line."""
    depot: tuple[float, float]
    points: tuple[tuple[float, float], ...]
    """Customer locations (customer ``i`` is ``points[i]``; the depot is not in here)."""
    ready: tuple[float, ...]
    due: tuple[float, ...]
    service: tuple[float, ...]
    horizon: float
    """The depot's due time."""
    scale: float
    best_known: float | None = None

    @property
    def n_tasks(self) -> int:
        return len(self.points)

    @property
    def klass(self) -> str:
        """Solomon's class: C1, C2, R1, R2, RC1 or RC2 (the name's letters and first digit)."""
        letters = "".join(ch for ch in self.name if ch.isalpha())
        rest = self.name[len(letters) :]
        return letters + rest[:1]


def _num(tok: str, path: Path, line_no: int) -> float:
    try:
        v = float(tok)
    except ValueError:
        raise InstanceError(f"{path}:{line_no}: {tok!r} is not a number") from None
    if v != v or v in (float("inf"), float("-inf")):
        raise InstanceError(f"{path}:{line_no}: {tok!r} is not a finite number")
    return v


def parse_vrptw(text: str, path: Path | str = "<string>") -> VrptwInstance:
    """Parse one instance; raises :class:`InstanceError` naming ``path`` and the line."""
    path = Path(path)
    header: dict[str, str] = {}
    rows: dict[str, list[tuple[int, list[str]]]] = {s: [] for s in SECTIONS}
    section: str | None = None
    for no, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        if line == "EOF":
            break
        if line in SECTIONS:
            section = line
            continue
        if section is None:
            if ":" not in line:
                raise InstanceError(f"{path}:{no}: expected 'KEY : value', got {line!r}")
            key, value = line.split(":", 1)
            header[key.strip().upper()] = value.strip()
            continue
        rows[section].append((no, line.split()))
    if "DIMENSION" not in header:
        raise InstanceError(f"{path}:1: no DIMENSION line")
    try:
        dim = int(header["DIMENSION"])
    except ValueError:
        raise InstanceError(
            f"{path}: DIMENSION {header['DIMENSION']!r} is not an integer"
        ) from None
    coords: dict[int, tuple[float, float]] = {}
    for no, toks in rows["NODE_COORD_SECTION"]:
        if len(toks) != 3:
            raise InstanceError(f"{path}:{no}: expected 'id x y', got {' '.join(toks)!r}")
        coords[int(_num(toks[0], path, no))] = (_num(toks[1], path, no), _num(toks[2], path, no))
    windows: dict[int, tuple[float, float]] = {}
    for no, toks in rows["TIME_WINDOW_SECTION"]:
        if len(toks) != 3:
            raise InstanceError(f"{path}:{no}: expected 'id ready due', got {' '.join(toks)!r}")
        ready, due = _num(toks[1], path, no), _num(toks[2], path, no)
        if due < ready:
            raise InstanceError(f"{path}:{no}: due time {due:g} is before ready time {ready:g}")
        windows[int(_num(toks[0], path, no))] = (ready, due)
    depots = [int(_num(t[0], path, no)) for no, t in rows["DEPOT_SECTION"]]
    depot_id = depots[0] if depots and depots[0] != -1 else 1
    ids = list(range(1, dim + 1))
    for name, table in (("NODE_COORD_SECTION", coords), ("TIME_WINDOW_SECTION", windows)):
        missing = [i for i in ids if i not in table]
        if missing:
            raise InstanceError(f"{path}: {name} has no row for node {missing[0]} of {dim}")
    service = _num(header.get("SERVICE_TIME", "0"), path, 0)
    if "SCALE" in header:
        scale = _num(header["SCALE"], path, 0)
    else:
        scale = 1000.0 if header.get("EDGE_WEIGHT_TYPE", "").upper() == "EXACT_2D" else 1.0
    customers = [i for i in ids if i != depot_id]
    name = path.name[: -len(".vrptw")] if path.name.endswith(".vrptw") else path.name
    parts = name.split(".")
    robots = int(parts[2]) if len(parts) >= 3 and parts[2].isdigit() else 0
    if robots <= 0:
        robots = int(_num(header.get("VEHICLES", "0"), path, 0))
    if robots <= 0:
        raise InstanceError(f"{path}: no vehicle count (file name NAME.N.K or a VEHICLES line)")
    return VrptwInstance(
        name=name,
        robots=robots,
        depot=coords[depot_id],
        points=tuple(coords[i] for i in customers),
        ready=tuple(windows[i][0] for i in customers),
        due=tuple(windows[i][1] for i in customers),
        service=tuple(service for _ in customers),
        horizon=windows[depot_id][1],
        scale=scale if scale > 0 else 1.0,
    )


def tour_cost(path: Path) -> float | None:
    """The raw cost in a ``NAME.N.K.COST.tour`` file name (``None`` when it has none)."""
    parts = path.name.split(".")
    if len(parts) < 5 or parts[-1] != "tour":
        return None
    try:
        return float(parts[-2])
    except ValueError:
        return None


def best_known(instance_path: Path, scale: float) -> float | None:
    """The cheapest ``.tour`` beside ``instance_path`` with the same ``NAME.N.K`` stem, over
    ``scale``; ``None`` when there is none."""
    stem = instance_path.name[: -len(".vrptw")]
    costs = [
        c
        for f in instance_path.parent.glob(f"{stem}.*.tour")
        if f.name.count(".") == stem.count(".") + 2 and (c := tour_cost(f)) is not None
    ]
    return min(costs) / scale if costs else None


def load_vrptw(path: Path | str) -> VrptwInstance:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise InstanceError(f"{path}: cannot read ({exc.strerror})") from None
    inst = parse_vrptw(text, path)
    bk = best_known(path, inst.scale)
    if bk is None:
        return inst
    from dataclasses import replace

    return replace(inst, best_known=bk)


def vrptw_files(paths: Iterable[Path | str]) -> list[Path]:
    """Instance files named by ``paths`` (files, or folders of ``*.vrptw``), sorted per folder."""
    return instance_files(paths, ".vrptw")
