"""Reading instance and best-known files: values, and errors that name file and line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from app.bench.instances import (
    InstanceError,
    best_known_for,
    instance_files,
    load_instance,
    parse_best_known,
    parse_instance,
)
from tests.bench.helpers import instance_text

TINY = instance_text([[0, 3, 4], [3, 0, 5], [4, 5, 0]], [(0, 100), (2, 10), (0, 20)])


def test_matrix_format_parses_into_matrix_and_windows() -> None:
    inst = parse_instance(TINY, "dir/n2w1.001.txt")
    assert inst.name == "n2w1.001"
    assert inst.n_tasks == 2
    assert inst.matrix.tolist() == [[0, 3, 4], [3, 0, 5], [4, 5, 0]]
    assert inst.earliest.tolist() == [0, 2, 0]
    assert inst.latest.tolist() == [100, 10, 20]
    assert inst.tour_cost([1, 2]) == 3 + 5 + 4
    assert inst.tour_cost([1, 2], closed=False) == 8


def test_trailing_spaces_and_blank_lines_are_accepted() -> None:
    text = "3   \n\n0 1 2  \n1 0 1\n2 1 0\n0 9 \n0 9\n0 9\n\n"
    assert parse_instance(text).matrix[0, 2] == 2


@pytest.mark.parametrize(
    ("text", "where", "what"),
    [
        ("", ":1:", "empty"),
        ("x\n", ":1:", "number of nodes"),
        ("2\n0 1\n1 0\n0 5\n", ":4:", "ends early"),
        ("2\n0 1\n1 0 7\n0 5\n0 5\n", ":3:", "expected 2 numbers"),
        ("2\n0 a\n1 0\n0 5\n0 5\n", ":2:", "not a number"),
        ("2\n0 1\n1 0\n0 5\n9 5\n", ":5:", "before earliest"),
        ("2\n0 -1\n1 0\n0 5\n0 5\n", ":2:", "negative"),
        ("2\n0 1\n1 0\n0 5\n0 5\n1 2\n", ":6:", "unexpected data"),
    ],
)
def test_malformed_instance_error_names_file_and_line(text: str, where: str, what: str) -> None:
    with pytest.raises(InstanceError) as err:
        parse_instance(text, "sets/bad.txt")
    assert f"bad.txt{where}" in str(err.value)
    assert what in str(err.value)


def test_missing_file_error_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(InstanceError, match=r"nope\.txt"):
        load_instance(tmp_path / "nope.txt")


def test_best_known_lines_with_comments_parse() -> None:
    text = (
        "# Instance   Cost CV Permutation\n"
        "n20w20.001.txt   378  0  16 9 19\n"
        "n60w160.001.txt  560  0  49 26  # Found by someone (2020)\n"
    )
    assert parse_best_known(text) == {"n20w20.001": 378.0, "n60w160.001": 560.0}
    with pytest.raises(InstanceError, match=r"bk.txt:2: cost 'abc'"):
        parse_best_known("# x\nn1.txt abc 0\n", "bk.txt")


def test_folder_lists_instances_and_finds_best_known_beside_it(tmp_path: Path) -> None:
    folder = tmp_path / "Tiny"
    folder.mkdir()
    (folder / "b.txt").write_text(TINY)
    (folder / "a.txt").write_text(TINY)
    (folder / "README.txt").write_text("not an instance")
    (tmp_path / "best_known_Tiny.txt").write_text("a.txt 12 0 1 2\n")
    files = instance_files([folder])
    assert [f.name for f in files] == ["a.txt", "b.txt"]
    assert best_known_for(files) == {"a": 12.0}
    extra = tmp_path / "mine.txt"
    extra.write_text("b.txt 99 0\n")
    assert best_known_for(files, extra) == {"a": 12.0, "b": 99.0}
    with pytest.raises(InstanceError, match="no such file"):
        instance_files([tmp_path / "missing"])


def test_diagonal_is_zero_even_if_the_file_says_otherwise() -> None:
    text = instance_text([[5, 1], [1, 5]], [(0, 9), (0, 9)])
    assert np.diag(parse_instance(text).matrix).tolist() == [0, 0]
