"""A* (8-connected, no corner cutting), supercover line of sight and path shortening."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from markerservo.planning import astar, line_of_sight, octile, shorten_path, supercover
from markerservo.planning.astar import connected, path_length_cells


def _grid(text: str) -> np.ndarray:
    return np.array([[ch == "#" for ch in row.strip()] for row in text.strip().splitlines()])


def _check_moves(path: list[tuple[int, int]], blocked: np.ndarray) -> None:
    for (r0, c0), (r1, c1) in itertools.pairwise(path):
        assert max(abs(r1 - r0), abs(c1 - c0)) == 1
        assert not blocked[r1, c1]
        if r1 != r0 and c1 != c0:  # diagonal: both orthogonal cells must be free
            assert not blocked[r0, c1] and not blocked[r1, c0]


def test_empty_grid_path_is_octile_optimal() -> None:
    blocked = np.zeros((20, 30), bool)
    path = astar(blocked, (2, 3), (15, 27))
    assert path is not None and path[0] == (2, 3) and path[-1] == (15, 27)
    _check_moves(path, blocked)
    assert path_length_cells(path) == pytest.approx(octile((2, 3), (15, 27)))


def test_the_only_route_through_a_corner_is_refused() -> None:
    # Two blocked cells touch at a corner; the diagonal between them is the only way.
    blocked = _grid(
        """
        ..#
        .#.
        #..
        """
    )
    # Walls: (0,2), (1,1), (2,0). From (0,0) to (2,2) every route cuts a corner.
    assert astar(blocked, (0, 0), (2, 2)) is None
    assert not connected(blocked, (0, 0), (2, 2))


def test_a_corner_is_detoured_not_cut() -> None:
    blocked = _grid(
        """
        .....
        .#...
        .....
        """
    )
    path = astar(blocked, (0, 0), (2, 2))
    assert path is not None
    _check_moves(path, blocked)
    # Cutting past the block would be 2 diagonals (2.83); every diagonal next to the
    # block touches its corner, so the legal route is 4 straight steps.
    assert path_length_cells(path) == pytest.approx(4.0)
    assert all(r == r1 or c == c1 for (r, c), (r1, c1) in itertools.pairwise(path))


def test_detour_around_a_wall_is_optimal() -> None:
    blocked = np.zeros((30, 30), bool)
    blocked[5:30, 15] = True  # a wall with a gap at the top
    path = astar(blocked, (25, 2), (25, 28))
    assert path is not None
    _check_moves(path, blocked)
    assert any(r < 5 for r, c in path if c == 15)
    # Optimal: to the gap's corner cells and down again (octile legs through (4, 14..16)).
    best = octile((25, 2), (4, 14)) + 2 + octile((4, 16), (25, 28))
    assert path_length_cells(path) == pytest.approx(best)


def test_no_path_and_blocked_ends() -> None:
    blocked = np.zeros((200, 200), bool)
    blocked[:, 100] = True
    assert astar(blocked, (10, 10), (10, 190)) is None
    assert astar(blocked, (10, 100), (10, 190)) is None  # start blocked
    assert astar(blocked, (5, 5), (5, 5)) == [(5, 5)]
    with pytest.raises(ValueError):
        astar(blocked, (-1, 0), (5, 5))


def test_supercover_includes_both_cells_at_a_corner_crossing() -> None:
    cells = supercover((0, 0), (2, 2))
    assert cells[0] == (0, 0) and cells[-1] == (2, 2)
    assert {(0, 1), (1, 0), (1, 1), (1, 2), (2, 1)} <= set(cells)
    # A shallow line touches every column once and steps rows between them.
    shallow = supercover((0, 0), (1, 4))
    assert [c for _, c in shallow] == sorted(c for _, c in shallow)
    assert set(shallow) == {(0, 0), (0, 1), (0, 2), (1, 2), (1, 3), (1, 4)}


def test_line_of_sight_respects_a_corner() -> None:
    blocked = np.zeros((5, 5), bool)
    blocked[1, 2] = True
    assert not line_of_sight(blocked, (0, 0), (2, 4))  # passes through cell (1, 2)
    assert line_of_sight(blocked, (0, 0), (0, 4))
    blocked2 = np.zeros((3, 3), bool)
    blocked2[0, 1] = True
    assert not line_of_sight(blocked2, (0, 0), (1, 1))  # touches the blocked corner cell


def test_shortening_keeps_clearance_and_drops_waypoints() -> None:
    blocked = np.zeros((60, 60), bool)
    blocked[10:60, 20] = True
    blocked[0:50, 40] = True
    path = astar(blocked, (55, 5), (5, 55))
    assert path is not None
    short = shorten_path(path, blocked)
    assert short[0] == path[0] and short[-1] == path[-1]
    assert len(short) <= 6 < len(path)  # two cells round each wall end
    for a, b in itertools.pairwise(short):
        assert line_of_sight(blocked, a, b)
    assert path_length_cells(short) <= path_length_cells(path) + 1e-9
