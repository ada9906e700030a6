"""The metric-graph world: times from a node or from part-way along a segment."""

from __future__ import annotations

import numpy as np
import pytest

from app.bench.graph import Position, head_for, step_towards

M = np.array([[0.0, 10.0, 1.0], [10.0, 0.0, 20.0], [1.0, 20.0, 0.0]])


def test_times_from_a_node_are_the_matrix_row() -> None:
    assert Position.at(0).times_to(M).tolist() == [0, 10, 1]
    assert Position.at(0).node == 0


def test_part_way_along_a_segment_the_robot_may_turn_around() -> None:
    pos = step_towards(head_for(Position.at(0), 1, M), 2.0)  # 2 along 0 -> 1, 8 to go
    assert pos.node is None
    times = pos.times_to(M)
    assert times[1] == 8.0  # straight on
    assert times[0] == 2.0  # back
    assert times[2] == 3.0  # back to 0, then 0 -> 2 (not 8 + 20)
    assert pos.waypoint(2, M) == (0, 2.0)
    turned = head_for(pos, 0, M)
    assert (turned.a, turned.b, turned.remaining) == (1, 0, 2.0)
    assert turned.times_to(M)[1] == 8.0  # the segment keeps its length


def test_stepping_past_the_segment_end_stops_at_the_node() -> None:
    pos = head_for(Position.at(0), 2, M)
    assert step_towards(pos, 5.0) == Position.at(2)
    with pytest.raises(ValueError, match="forward"):
        step_towards(pos, -1.0)


def test_waypoint_that_is_not_a_segment_end_is_refused() -> None:
    pos = step_towards(head_for(Position.at(0), 1, M), 2.0)
    with pytest.raises(ValueError, match="not an end"):
        head_for(pos, 2, M)
