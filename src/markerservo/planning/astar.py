"""A* on an occupancy grid, 8-connected without corner cutting, then line-of-sight shortening
(seed 002 step 4: "apply A* giving this maze, robot's position as start and target's as end").

Why hand-written (with ``heapq``): of the maintained grid A* libraries, ``pyastar2d`` (C++)
charges a diagonal step the same as a straight one and always allows corner cutting;
``pathfinding`` has the right rule (``DiagonalMovement.only_when_no_obstacle``) but is pure
Python like this module, and would be a new dependency; scikit-image's ``MCP`` cuts corners;
``networkx`` is slower than this. The search here is cheap next to the mapping anyway (see
``benchmarks/bench_planning.py``), and two things keep it so:

* no-corner-cutting 8-connectivity has the same connected regions as 4-connectivity (a
  diagonal step is only allowed when both orthogonal cells are free, so they connect the
  two cells too), so ``scipy.ndimage.label`` answers "is there any path?" in C before the
  search starts: a layout with no path fails in milliseconds without a search;
* the grid is padded with a blocked border and flattened, so neighbours are index offsets.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Iterator, Sequence

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

Cell = tuple[int, int]
SQRT2 = math.sqrt(2.0)

_FOUR = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)


def octile(a: Cell, b: Cell) -> float:
    """The octile distance (cells): exact path length on an empty 8-connected grid."""
    dr, dc = abs(a[0] - b[0]), abs(a[1] - b[1])
    return float(max(dr, dc) + (SQRT2 - 1.0) * min(dr, dc))


def connected(blocked: NDArray[np.bool_], start: Cell, goal: Cell) -> bool:
    """Whether ``goal`` is reachable from ``start`` (4-connectivity; see module docstring)."""
    labels, _ = ndimage.label(~np.asarray(blocked, dtype=bool), structure=_FOUR)
    a = int(labels[start])
    return a != 0 and a == int(labels[goal])


def astar(blocked: NDArray[np.bool_], start: Cell, goal: Cell) -> list[Cell] | None:
    """Shortest 8-connected path of free cells from ``start`` to ``goal``, both included.

    A diagonal step is allowed only if both orthogonal cells it passes are free (no
    corner cutting); costs 1 and sqrt(2); octile heuristic (admissible and consistent, so
    the path is optimal). ``None`` when there is no path or an end is blocked.
    """
    grid = np.asarray(blocked, dtype=bool)
    rows, cols = grid.shape
    for name, cell in (("start", start), ("goal", goal)):
        if not (0 <= cell[0] < rows and 0 <= cell[1] < cols):
            raise ValueError(f"{name} cell {cell} is outside the {rows}x{cols} grid")
    if grid[start] or grid[goal]:
        return None
    if start == goal:
        return [start]
    if not connected(grid, start, goal):
        return None
    w = cols + 2
    free = np.pad(~grid, 1, constant_values=False).ravel().tolist()  # list: fast scalar reads
    s = (start[0] + 1) * w + start[1] + 1
    g = (goal[0] + 1) * w + goal[1] + 1
    gr, gc = divmod(g, w)
    straight = (1, -1, w, -w)
    # Diagonal offset with the two orthogonal offsets it must not cut.
    diagonal = ((w + 1, 1, w), (w - 1, -1, w), (-w + 1, 1, -w), (-w - 1, -1, -w))
    k = SQRT2 - 1.0
    inf = math.inf
    cost = [inf] * len(free)
    parent = [-1] * len(free)
    cost[s] = 0.0
    closed = bytearray(len(free))
    heap: list[tuple[float, float, int]] = [(0.0, 0.0, s)]
    while heap:
        _f, neg_g, cur = heapq.heappop(heap)
        if closed[cur]:
            continue
        if cur == g:
            break
        closed[cur] = 1
        base = -neg_g
        for off in straight:
            n = cur + off
            if free[n] and not closed[n]:
                ng = base + 1.0
                if ng < cost[n]:
                    cost[n] = ng
                    parent[n] = cur
                    nr, nc = divmod(n, w)
                    dr, dc = abs(nr - gr), abs(nc - gc)
                    h = dr + dc + (k - 1.0) * min(dr, dc)
                    # Ties on f broken towards larger g (deeper nodes): fewer expansions.
                    heapq.heappush(heap, (ng + h, -ng, n))
        for off, a, b in diagonal:
            n = cur + off
            if free[n] and free[cur + a] and free[cur + b] and not closed[n]:
                ng = base + SQRT2
                if ng < cost[n]:
                    cost[n] = ng
                    parent[n] = cur
                    nr, nc = divmod(n, w)
                    dr, dc = abs(nr - gr), abs(nc - gc)
                    h = dr + dc + (k - 1.0) * min(dr, dc)
                    heapq.heappush(heap, (ng + h, -ng, n))
    if parent[g] < 0:
        return None
    path: list[Cell] = []
    n = g
    while n != s:
        r, c = divmod(n, w)
        path.append((r - 1, c - 1))
        n = parent[n]
    path.append(start)
    path.reverse()
    return path


def path_length_cells(path: Sequence[Cell]) -> float:
    """Euclidean length of a cell path, in cells."""
    return float(sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in itertools.pairwise(path)))


def _walk(a: Cell, b: Cell) -> Iterator[Cell]:
    r, c = a
    dr, dc = b[0] - a[0], b[1] - a[1]
    nr, nc = abs(dr), abs(dc)
    sr, sc = (dr > 0) - (dr < 0), (dc > 0) - (dc < 0)
    yield r, c
    ir = ic = 0
    while ir < nr or ic < nc:
        # Compare where the next vertical and horizontal cell borders are crossed.
        decision = (1 + 2 * ic) * nr - (1 + 2 * ir) * nc
        if decision == 0:
            yield r, c + sc
            yield r + sr, c
            r, c = r + sr, c + sc
            ir, ic = ir + 1, ic + 1
        elif decision < 0:
            c += sc
            ic += 1
        else:
            r += sr
            ir += 1
        yield r, c


def supercover(a: Cell, b: Cell) -> list[Cell]:
    """Every cell the segment between the centres of ``a`` and ``b`` touches.

    Where the segment passes exactly through a cell corner, both cells beside the corner
    are included (conservative, like the no-corner-cutting rule).
    """
    return list(_walk(a, b))


def line_of_sight(blocked: NDArray[np.bool_], a: Cell, b: Cell) -> bool:
    """True when every cell the segment a-b touches is free (``blocked`` is inflated)."""
    rows, cols = blocked.shape
    return all(not (not (0 <= r < rows and 0 <= c < cols) or blocked[r, c]) for r, c in _walk(a, b))


def shorten_path(path: Sequence[Cell], blocked: NDArray[np.bool_]) -> list[Cell]:
    """Keep only the turning points (greedy string pulling): from each kept cell, walk
    along the path while the straight segment to the next cell stays in line of sight.
    Ends are kept; every kept segment crosses free cells only, so the clearance of the
    inflated grid is preserved.
    """
    pts = list(path)
    if len(pts) <= 2:
        return pts
    grid = np.asarray(blocked, dtype=bool)
    out = [pts[0]]
    i = 0
    while i < len(pts) - 1:
        j = i + 1
        while j + 1 < len(pts) and line_of_sight(grid, pts[i], pts[j + 1]):
            j += 1
        out.append(pts[j])
        i = j
    return out
