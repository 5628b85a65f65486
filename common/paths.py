"""Path metrics and redundant-node deletion (paper Tables 1-2 metrics, section 4.2.1).

A path is a list of cells ``(row, col)``; its polyline joins the cell centres,
cell size 1.  "Clear" always means :func:`common.geometry.segment_is_clear`:
the segment touches no blocked cell's closed square.

Redundant-node deletion (section 4.2.1; the printed Algorithm 2 is garbled, so
the intent "keep a node only where line of sight to a later node is blocked"
is implemented three ways, each at least as short as the one before):

* :func:`prune_greedy`: from each kept node jump to the farthest later node in
  sight (the usual reading of Algorithm 2; the floor the others must beat).
* :func:`prune_path`: the shortest subsequence of the path's nodes (dynamic
  programming), then the shortest polyline over free cell centres inside a
  corridor around the path, whichever is shorter.
* :func:`shortest_polyline`: the globally shortest polyline over free cell
  centres (visibility graph), the target the pruned paths are measured against.

Consecutive nodes of the input path are always accepted as a segment even if
the exact test rejects them (a corner-cutting diagonal step from a planner run
with corner cutting allowed), so pruning never fails on a path a planner made.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from common.geometry import segment_is_clear
from common.grid import Cell, GridError


def path_length(path: Sequence[Cell]) -> float:
    """Sum of the Euclidean lengths of the path's segments (cell size 1); 0 for < 2 nodes."""
    return float(sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in itertools.pairwise(path)))


def turning_points(path: Sequence[Cell]) -> int:
    """Number of interior nodes where the direction of travel changes (Tables 1-2).

    Repeated nodes (zero-length segments) are ignored; a node between two
    segments of the same direction (cross product 0, dot product > 0) is not a
    turn however the straight run is split; a reversal counts as a turn.
    """
    nodes = [path[0]] if path else []
    for cell in path[1:]:
        if tuple(cell) != tuple(nodes[-1]):
            nodes.append(cell)
    turns = 0
    for a, b, c in zip(nodes, nodes[1:], nodes[2:], strict=False):
        d1 = (b[0] - a[0], b[1] - a[1])
        d2 = (c[0] - b[0], c[1] - b[1])
        straight = d1[0] * d2[1] - d1[1] * d2[0] == 0 and d1[0] * d2[0] + d1[1] * d2[1] > 0
        turns += not straight
    return turns


def _as_arrays(path: Sequence[Cell]) -> tuple[np.ndarray, np.ndarray]:
    cells = np.asarray(path, dtype=np.int64).reshape(-1, 2)
    return np.ascontiguousarray(cells[:, 0]), np.ascontiguousarray(cells[:, 1])


def _cells(rows: np.ndarray, cols: np.ndarray, keep: np.ndarray) -> list[Cell]:
    return [(int(rows[i]), int(cols[i])) for i in keep]


@njit(cache=True)
def _greedy_kernel(blocked: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    n = rows.size
    keep = np.empty(n, dtype=np.int64)
    count = 0
    i = 0
    keep[count] = 0
    count += 1
    while i < n - 1:
        j = n - 1
        while j > i + 1 and not segment_is_clear(blocked, rows[i], cols[i], rows[j], cols[j]):
            j -= 1
        keep[count] = j
        count += 1
        i = j
    return keep[:count]


def prune_greedy(blocked: np.ndarray, path: Sequence[Cell]) -> list[Cell]:
    """Greedy redundant-node deletion: from each kept node jump to the farthest later node in sight.

    Falls back to the next node when none is in sight (see module docstring).
    """
    if len(path) <= 2:
        return [(row, col) for row, col in path]
    rows, cols = _as_arrays(path)
    return _cells(rows, cols, _greedy_kernel(np.asarray(blocked, dtype=np.bool_), rows, cols))


@njit(cache=True, nogil=True)
def _subsequence_kernel(blocked: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Indices of the shortest subsequence (first and last kept) whose segments are clear.

    ``best[j] = min(best[j-1] + d(j-1, j), min_{i < j-1, clear(i, j)} best[i] + d(i, j))``;
    the segment test runs only for candidates that would improve ``best[j]``.
    """
    n = rows.size
    best = np.full(n, np.inf)
    prev = np.full(n, -1, dtype=np.int64)
    best[0] = 0.0
    for j in range(1, n):
        best[j] = best[j - 1] + math.hypot(rows[j] - rows[j - 1], cols[j] - cols[j - 1])
        prev[j] = j - 1
        for i in range(j - 1):
            cand = best[i] + math.hypot(rows[j] - rows[i], cols[j] - cols[i])
            if cand < best[j] and segment_is_clear(blocked, rows[i], cols[i], rows[j], cols[j]):
                best[j] = cand
                prev[j] = i
    count = 1
    j = n - 1
    while j != 0:
        j = prev[j]
        count += 1
    keep = np.empty(count, dtype=np.int64)
    j = n - 1
    for k in range(count - 1, -1, -1):
        keep[k] = j
        j = prev[j]
    return keep


@njit(cache=True, nogil=True)
def _visibility_astar(
    blocked: np.ndarray,
    vrow: np.ndarray,
    vcol: np.ndarray,
    source: int,
    target: int,
    forced_ptr: np.ndarray,
    forced_idx: np.ndarray,
) -> np.ndarray:
    """A* over the visibility graph of the vertices ``(vrow[i], vcol[i])``.

    Edges: every clear segment between two vertices, plus the "forced" edges
    ``i -> forced_idx[forced_ptr[i]:forced_ptr[i + 1]]`` accepted without a
    test.  Weights are Euclidean lengths, the heuristic is the Euclidean
    distance to the target (consistent, so a vertex is expanded once).  The
    graph is dense, so the open vertex is chosen by a linear scan (O(V) per
    expansion, the same order as relaxing all V edges) with the same tie order
    as :mod:`services.global_planner.astar`: smaller f, larger g, smaller index.
    A segment test runs only when the edge would improve the vertex and could
    still beat the best path to the target found so far.  Returns the vertex
    indices source..target, empty if unreachable.
    """
    n = vrow.size
    g = np.full(n, np.inf)
    h = np.empty(n)
    for i in range(n):
        h[i] = math.hypot(vrow[i] - vrow[target], vcol[i] - vcol[target])
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    g[source] = 0.0
    while True:
        node = -1
        best_f = np.inf
        best_g = -1.0
        for i in range(n):
            if closed[i] or g[i] == np.inf:
                continue
            f = g[i] + h[i]
            if node < 0 or f < best_f or (f == best_f and g[i] > best_g):
                node = i
                best_f = f
                best_g = g[i]
        if node < 0:
            return np.empty(0, dtype=np.int64)
        if node == target:
            break
        closed[node] = True
        r = vrow[node]
        c = vcol[node]
        for m in range(n):
            if closed[m]:
                continue
            cand = g[node] + math.hypot(vrow[m] - r, vcol[m] - c)
            if cand >= g[m] or cand + h[m] >= g[target]:
                continue
            if segment_is_clear(blocked, r, c, vrow[m], vcol[m]):
                g[m] = cand
                parent[m] = node
        for e in range(forced_ptr[node], forced_ptr[node + 1]):
            m = forced_idx[e]
            cand = g[node] + math.hypot(vrow[m] - r, vcol[m] - c)
            if not closed[m] and cand < g[m]:
                g[m] = cand
                parent[m] = node
    count = 1
    node = target
    while node != source:
        node = parent[node]
        count += 1
    route = np.empty(count, dtype=np.int64)
    node = target
    for k in range(count - 1, -1, -1):
        route[k] = node
        node = parent[node]
    return route


def _merge_straight_runs(blocked: np.ndarray, path: list[Cell]) -> list[Cell]:
    """Drop interior nodes lying on the straight segment between their neighbours.

    Only when that merged segment is itself clear (it always is unless one
    half was an accepted corner-cutting step); the length is unchanged.
    """
    out = list(path[:1])
    for k in range(1, len(path) - 1):
        a, b, c = out[-1], path[k], path[k + 1]
        d1 = (b[0] - a[0], b[1] - a[1])
        d2 = (c[0] - b[0], c[1] - b[1])
        straight = d1[0] * d2[1] - d1[1] * d2[0] == 0 and d1[0] * d2[0] + d1[1] * d2[1] >= 0
        if not (straight and segment_is_clear(blocked, a[0], a[1], c[0], c[1])):
            out.append(b)
    if len(path) > 1:
        out.append(path[-1])
    return out


def _corridor_polyline(blocked: np.ndarray, path: Sequence[Cell], corridor: int) -> list[Cell]:
    """Shortest polyline over free cells within Chebyshev distance ``corridor`` of the path.

    The path's own consecutive steps are forced edges, so a route always exists.
    """
    rows, cols = _as_arrays(path)
    in_corridor = np.zeros(blocked.shape, dtype=np.bool_)
    for r, c in zip(rows.tolist(), cols.tolist(), strict=True):
        r_lo, r_hi = max(r - corridor, 0), min(r + corridor + 1, blocked.shape[0])
        c_lo, c_hi = max(c - corridor, 0), min(c + corridor + 1, blocked.shape[1])
        in_corridor[r_lo:r_hi, c_lo:c_hi] = True
    in_corridor &= ~blocked
    in_corridor[rows, cols] = True
    vrow, vcol = (np.ascontiguousarray(a, dtype=np.int64) for a in np.nonzero(in_corridor))
    index = np.full(blocked.shape, -1, dtype=np.int64)
    index[vrow, vcol] = np.arange(vrow.size)
    path_idx = index[rows, cols]
    pairs = np.concatenate(
        [np.stack([path_idx[:-1], path_idx[1:]], 1), np.stack([path_idx[1:], path_idx[:-1]], 1)]
    )
    pairs = pairs[np.argsort(pairs[:, 0], kind="stable")]
    forced_ptr = np.searchsorted(pairs[:, 0], np.arange(vrow.size + 1)).astype(np.int64)
    forced_idx = np.ascontiguousarray(pairs[:, 1])
    route = _visibility_astar(
        blocked, vrow, vcol, int(path_idx[0]), int(path_idx[-1]), forced_ptr, forced_idx
    )
    return _cells(vrow, vcol, route)


def prune_path(blocked: np.ndarray, path: Sequence[Cell], corridor: int = 2) -> list[Cell]:
    """Redundant-node deletion (section 4.2.1): a short polyline through the path's corridor.

    1. The shortest subsequence of the path's nodes (first and last kept) whose
       consecutive pairs are clear or consecutive in ``path``: dynamic
       programming over the nodes, O(n^2) segment tests at worst.
    2. The shortest polyline over free cell centres within Chebyshev distance
       ``corridor`` of any path cell (visibility-graph A*, the path's own steps
       always allowed); used if shorter than 1.  ``corridor=0`` allows only the
       path's own cells as vertices (still any subset and order of them).

    Never longer than :func:`prune_greedy` (its result is a candidate in step 1);
    collinear interior nodes are removed.
    """
    if len(path) <= 2:
        return [(row, col) for row, col in path]
    if corridor < 0:
        raise ValueError(f"corridor must be >= 0, got {corridor}")
    blocked = np.asarray(blocked, dtype=np.bool_)
    rows, cols = _as_arrays(path)
    best = _cells(rows, cols, _subsequence_kernel(blocked, rows, cols))
    in_corridor = _corridor_polyline(blocked, path, corridor)
    if path_length(in_corridor) < path_length(best) - 1e-9:
        best = in_corridor
    return _merge_straight_runs(blocked, best)


def shortest_polyline(
    blocked: np.ndarray, start: Cell, goal: Cell
) -> tuple[list[Cell], float] | None:
    """The globally shortest clear polyline from ``start`` to ``goal`` over cell centres.

    Returns ``(vertices, length)`` or None if the goal is unreachable (which
    happens exactly when it is unreachable 4-connected: a clear segment
    touches a 4-connected chain of free cells).  Raises
    :class:`common.grid.GridError` for an off-map or blocked start or goal.

    Every free cell is a candidate vertex.  Restricting vertices to cells next
    to an obstacle (the continuous-plane argument: a shortest path bends only
    at obstacle corners) is NOT exact here: vertices must be cell centres and
    segments may not even touch a blocked square, so a taut path often cannot
    bend at a centre next to the obstacle corner and the best bend is a centre
    further out, in free space.  Smallest example: a 5x5 map with only ``(0, 2)``
    blocked.  The straight segment ``(3, 0) -> (0, 3)`` touches that cell's corner
    point ``(0.5, 2.5)``; the shortest polyline is ``(3, 0), (2, 2), (0, 3)``
    (length 2 sqrt(5) = 4.472), bending at ``(2, 2)``, two rows from the
    obstacle, while the best one bending only at the obstacle's 8 neighbours is
    ``(3, 0), (1, 3), (0, 3)`` (4.606, 3 % longer).  Random maps show such cases
    often, so all free cells are kept.
    The cost stays moderate because a segment test stops at the first blocked
    cell and the A* skips the test for every edge that could not improve the
    result (see :func:`_visibility_astar`); see the module's tests for timings.
    """
    blocked = np.asarray(blocked, dtype=np.bool_)
    for cell, role in ((start, "start"), (goal, "goal")):
        r, c = cell
        if not (0 <= r < blocked.shape[0] and 0 <= c < blocked.shape[1]):
            raise GridError(f"{role} cell ({r}, {c}) is off the map")
        if blocked[r, c]:
            raise GridError(f"{role} cell ({r}, {c}) is blocked")
    vrow, vcol = (np.ascontiguousarray(a, dtype=np.int64) for a in np.nonzero(~blocked))
    index = np.full(blocked.shape, -1, dtype=np.int64)
    index[vrow, vcol] = np.arange(vrow.size)
    no_forced_ptr = np.zeros(vrow.size + 1, dtype=np.int64)
    no_forced_idx = np.zeros(0, dtype=np.int64)
    route = _visibility_astar(
        blocked,
        vrow,
        vcol,
        int(index[start]),
        int(index[goal]),
        no_forced_ptr,
        no_forced_idx,
    )
    if route.size == 0:
        return None
    vertices = _merge_straight_runs(blocked, _cells(vrow, vcol, route))
    return vertices, path_length(vertices)
