"""TSPTW instances and best-known costs, read from the López-Ibáñez & Blum matrix format.

An instance file is plain text:

* line 1: ``N``, the number of nodes including the depot (node 0);
* the next ``N`` lines: the ``N x N`` travel-time matrix (row ``i``, column ``j`` is the time
  from ``i`` to ``j``, service time at ``i`` included);
* the next ``N`` lines: the earliest and latest service start time of node 0, 1, ..., N-1.

A best-known file has one line per instance: file name, best-known cost (total travel time of
the closed tour), constraint violations, then the visiting order. Lines starting with ``#``
are comments.

Every error names the file and the line, so a broken download is easy to find.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


class InstanceError(ValueError):
    """A malformed instance or best-known file (the message names the file and line)."""


@dataclass(frozen=True)
class Instance:
    """One TSPTW instance: node 0 is the depot, nodes 1..N-1 are the customers (tasks)."""

    name: str
    """File name without ``.txt`` (``n20w20.001``)."""
    matrix: FloatArray
    """``matrix[i, j]``: travel time from node i to node j (service time at i included)."""
    earliest: FloatArray
    latest: FloatArray

    @property
    def n_nodes(self) -> int:
        return int(self.matrix.shape[0])

    @property
    def n_tasks(self) -> int:
        return self.n_nodes - 1

    def tour_cost(self, order: Sequence[int], *, closed: bool = True) -> float:
        """Travel time of depot -> order... (-> depot when ``closed``)."""
        path = [0, *order, 0] if closed else [0, *order]
        return float(sum(self.matrix[a, b] for a, b in pairwise(path)))


def _numbers(text: str, path: Path, line_no: int, want: int | None) -> list[float]:
    try:
        values = [float(tok) for tok in text.split()]
    except ValueError as exc:
        raise InstanceError(f"{path}:{line_no}: not a number ({exc})") from None
    if want is not None and len(values) != want:
        raise InstanceError(f"{path}:{line_no}: expected {want} numbers, found {len(values)}")
    for v in values:
        if v != v or v in (float("inf"), float("-inf")):
            raise InstanceError(f"{path}:{line_no}: {v!r} is not a finite number")
    return values


def parse_instance(text: str, path: Path | str = "<string>") -> Instance:
    """Parse the matrix format; raises :class:`InstanceError` naming ``path`` and the line."""
    path = Path(path)
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines()) if ln.strip()]
    if not lines:
        raise InstanceError(f"{path}:1: empty file, expected the number of nodes")
    first_no, first = lines[0]
    head = first.split()
    if len(head) != 1 or not head[0].isdigit() or int(head[0]) < 2:
        raise InstanceError(
            f"{path}:{first_no}: expected the number of nodes (an integer >= 2), got {first!r}"
        )
    n = int(head[0])
    if len(lines) < 1 + 2 * n:
        last = lines[-1][0]
        raise InstanceError(
            f"{path}:{last}: file ends early: {n} nodes need {2 * n} more lines "
            f"(matrix and windows), found {len(lines) - 1}"
        )
    matrix = np.array([_numbers(ln, path, no, n) for no, ln in lines[1 : 1 + n]], dtype=np.float64)
    windows = [_numbers(ln, path, no, 2) for no, ln in lines[1 + n : 1 + 2 * n]]
    for no, ln in lines[1 : 1 + n]:
        if any(v < 0 for v in _numbers(ln, path, no, n)):
            raise InstanceError(f"{path}:{no}: negative travel time")
    for (no, _), (e, lt) in zip(lines[1 + n : 1 + 2 * n], windows, strict=True):
        if lt < e:
            raise InstanceError(f"{path}:{no}: latest time {lt} is before earliest time {e}")
    extra = [no for no, ln in lines[1 + 2 * n :] if ln.strip()]
    if extra:
        raise InstanceError(f"{path}:{extra[0]}: unexpected data after the {n} time windows")
    np.fill_diagonal(matrix, 0.0)
    arr = np.array(windows, dtype=np.float64)
    name = path.name[:-4] if path.name.endswith(".txt") else path.name
    return Instance(name=name, matrix=matrix, earliest=arr[:, 0].copy(), latest=arr[:, 1].copy())


def load_instance(path: Path | str) -> Instance:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise InstanceError(f"{path}: cannot read ({exc.strerror})") from None
    return parse_instance(text, path)


def instance_files(paths: Iterable[Path | str], suffix: str = ".txt") -> list[Path]:
    """Instance files named by ``paths`` (files, or folders of ``*{suffix}``), sorted per
    folder. ``best_known_*`` and ``README*`` files in a folder are skipped."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(
                f
                for f in p.glob(f"*{suffix}")
                if not f.name.startswith("best_known") and not f.name.upper().startswith("README")
            )
            if not found:
                raise InstanceError(f"{p}: folder has no instance files (*{suffix})")
            out.extend(found)
        elif p.is_file():
            out.append(p)
        else:
            raise InstanceError(f"{p}: no such file or folder")
    return out


def parse_best_known(text: str, path: Path | str = "<string>") -> dict[str, float]:
    """``{instance name: best-known cost}``; names are stored without ``.txt``."""
    path = Path(path)
    out: dict[str, float] = {}
    for i, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        parts = stripped.split("#", 1)[0].split()
        if len(parts) < 2:
            raise InstanceError(f"{path}:{i}: expected 'name cost ...', got {stripped!r}")
        try:
            cost = float(parts[1])
        except ValueError:
            raise InstanceError(f"{path}:{i}: cost {parts[1]!r} is not a number") from None
        name = parts[0][:-4] if parts[0].endswith(".txt") else parts[0]
        out[name] = cost
    return out


def load_best_known(path: Path | str) -> dict[str, float]:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise InstanceError(f"{path}: cannot read ({exc.strerror})") from None
    return parse_best_known(text, path)


def best_known_for(files: Iterable[Path], extra: Path | str | None = None) -> dict[str, float]:
    """Best-known costs for ``files``: ``best_known_*.txt`` beside each file's folder (the
    folder's parent, as in ``data/tsptw/``) or in the folder itself, plus ``extra``."""
    out: dict[str, float] = {}
    seen: set[Path] = set()
    for f in files:
        folder = f.parent
        for cand in (
            folder.parent / f"best_known_{folder.name}.txt",
            *sorted(folder.glob("best_known_*.txt")),
        ):
            if cand.is_file() and cand not in seen:
                seen.add(cand)
                out.update(load_best_known(cand))
    if extra is not None:
        out.update(load_best_known(extra))
    return out
