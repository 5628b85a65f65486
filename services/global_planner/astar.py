"""A* on the 8-connected occupancy grid (paper section 2.2, Eq 2.2-2.3).

``f(n) = g(n) + h(n)`` (Eq 2.2) with ``g`` the cost from the start and ``h`` the
Euclidean distance to the goal (Eq 2.3), cell size 1.  Moves and step costs
(1 and sqrt(2)) come from :mod:`common.geometry`; by default a diagonal step
needs both orthogonal neighbours free (no corner cutting, as in the MovingAI
benchmarks), ``allow_corner_cutting=True`` drops that condition.

Tie breaking (deterministic): the open list is a binary min-heap over flat cell
indices ``row * cols + col`` ordered by the total order

    smaller f, then larger g, then smaller flat index.

Preferring the larger g among equal f expands the node nearer the goal first,
which keeps the many equal-f plateaus of octile grids from being flooded; the
flat index makes the order total, so the expansion order, and hence the path,
is a pure function of the inputs.  A node's parent changes only on a strictly
smaller g, so among equally short ways into a node the first one found, in move
order N, NE, E, SE, S, SW, W, NW, is kept.  A node whose g improves after it was
expanded is re-inserted (it cannot happen with the consistent Euclidean
heuristic except through floating-point rounding; handling it costs nothing).

:func:`astar_reference` is a plain ``heapq`` version with the same order, kept to
test the compiled kernel.  :func:`octile_distance_field` runs Dijkstra from the
goal over the same moves (the move relation is symmetric), for optimality and
reachability checks.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from numba import njit

from common.geometry import MOVE_COST, MOVE_DCOL, MOVE_DROW, step_allowed
from common.grid import Cell, OccupancyGrid

NO_TARGET = -1  # target index meaning "expand everything" (Dijkstra field)


@njit(cache=True)
def _euclid(dr: int, dc: int) -> float:
    """Euclidean heuristic h (Eq 2.3) for a cell offset; sqrt of an exact integer, so the
    compiled and the reference search compute bit-identical f values."""
    return math.sqrt(dr * dr + dc * dc)


@njit(cache=True)
def _before(a: int, b: int, f: np.ndarray, g: np.ndarray) -> bool:
    """Heap order: ``a`` pops before ``b`` (smaller f, then larger g, then smaller index)."""
    if f[a] != f[b]:
        return bool(f[a] < f[b])
    if g[a] != g[b]:
        return bool(g[a] > g[b])
    return a < b


@njit(cache=True)
def _sift_up(heap: np.ndarray, pos: np.ndarray, i: int, f: np.ndarray, g: np.ndarray) -> None:
    node = heap[i]
    while i > 0:
        parent = (i - 1) // 2
        if not _before(node, heap[parent], f, g):
            break
        heap[i] = heap[parent]
        pos[heap[i]] = i
        i = parent
    heap[i] = node
    pos[node] = i


@njit(cache=True)
def _sift_down(
    heap: np.ndarray, pos: np.ndarray, size: int, i: int, f: np.ndarray, g: np.ndarray
) -> None:
    node = heap[i]
    while True:
        child = 2 * i + 1
        if child >= size:
            break
        if child + 1 < size and _before(heap[child + 1], heap[child], f, g):
            child += 1
        if not _before(heap[child], node, f, g):
            break
        heap[i] = heap[child]
        pos[heap[i]] = i
        i = child
    heap[i] = node
    pos[node] = i


@njit(cache=True)
def _best_first(
    blocked: np.ndarray, source: int, target: int, allow_corner_cutting: bool
) -> tuple[np.ndarray, np.ndarray]:
    """A* from ``source`` to ``target`` (flat indices); Dijkstra over all cells if ``target < 0``.

    Returns ``(g, parent)``: cost from the source (inf if not reached) and the
    predecessor flat index (-1 for none).  With a target, search stops when the
    target is popped, so only ``g[target]`` and its parent chain are final.
    """
    rows = blocked.shape[0]
    cols = blocked.shape[1]
    n = rows * cols
    g = np.full(n, np.inf)
    f = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    pos = np.full(n, -1, dtype=np.int64)  # heap slot, -1 when not in the heap
    heap = np.empty(n, dtype=np.int64)
    goal_r = target // cols
    goal_c = target % cols
    use_h = target >= 0

    g[source] = 0.0
    f[source] = _euclid(source // cols - goal_r, source % cols - goal_c) if use_h else 0.0
    heap[0] = source
    pos[source] = 0
    size = 1
    while size > 0:
        node = heap[0]
        pos[node] = -1
        size -= 1
        if size > 0:
            heap[0] = heap[size]
            pos[heap[0]] = 0
            _sift_down(heap, pos, size, 0, f, g)
        if node == target:
            break
        r = node // cols
        c = node % cols
        for k in range(8):
            if not step_allowed(blocked, r, c, k, allow_corner_cutting):
                continue
            nr = r + MOVE_DROW[k]
            nc = c + MOVE_DCOL[k]
            m = nr * cols + nc
            g_new = g[node] + MOVE_COST[k]
            if g_new >= g[m]:
                continue
            g[m] = g_new
            f[m] = g_new + (_euclid(nr - goal_r, nc - goal_c) if use_h else 0.0)
            parent[m] = node
            if pos[m] < 0:  # new or re-opened: append
                heap[size] = m
                pos[m] = size
                size += 1
            _sift_up(heap, pos, pos[m], f, g)  # f only decreased: sifting up suffices
    return g, parent


@njit(cache=True, nogil=True)
def _astar_kernel(
    blocked: np.ndarray, source: int, target: int, allow_corner_cutting: bool
) -> np.ndarray:
    """The flat-index path source..target inclusive, empty if the target is unreachable."""
    g, parent = _best_first(blocked, source, target, allow_corner_cutting)
    if not np.isfinite(g[target]):
        return np.empty(0, dtype=np.int64)
    count = 1
    node = target
    while node != source:
        node = parent[node]
        count += 1
    path = np.empty(count, dtype=np.int64)
    node = target
    for i in range(count - 1, -1, -1):
        path[i] = node
        node = parent[node]
    return path


def astar(
    grid: OccupancyGrid, start: Cell, goal: Cell, allow_corner_cutting: bool = False
) -> list[Cell] | None:
    """Shortest 8-connected cell path ``start..goal`` inclusive (Eq 2.2-2.3).

    Returns None if the goal is unreachable.  Raises :class:`common.grid.GridError`
    if start or goal is off the map or blocked.
    """
    grid.require_free(start, "start")
    grid.require_free(goal, "goal")
    cols = grid.cols
    flat = _astar_kernel(
        grid.blocked,
        start[0] * cols + start[1],
        goal[0] * cols + goal[1],
        bool(allow_corner_cutting),
    )
    if flat.size == 0:
        return None
    return [(int(i) // cols, int(i) % cols) for i in flat]


def octile_distance_field(
    grid: OccupancyGrid, goal: Cell, allow_corner_cutting: bool = False
) -> np.ndarray:
    """Shortest 8-connected path cost from every cell to ``goal``; inf where unreachable or blocked.

    Dijkstra from the goal over the same moves as :func:`astar`; the move
    relation is symmetric, so cost to the goal equals cost from it.
    """
    grid.require_free(goal, "goal")
    g, _ = _best_first(
        grid.blocked, goal[0] * grid.cols + goal[1], NO_TARGET, bool(allow_corner_cutting)
    )
    return g.reshape(grid.shape)


def astar_reference(
    grid: OccupancyGrid, start: Cell, goal: Cell, allow_corner_cutting: bool = False
) -> list[Cell] | None:
    """Plain-Python A* (``heapq``, lazy deletion), same tie order as :func:`astar`; for tests."""
    grid.require_free(start, "start")
    grid.require_free(goal, "goal")
    blocked = grid.blocked
    rows, cols = grid.shape
    moves = list(zip(MOVE_DROW.tolist(), MOVE_DCOL.tolist(), MOVE_COST.tolist(), strict=True))

    def allowed(r: int, c: int, dr: int, dc: int) -> bool:
        nr, nc = r + dr, c + dc
        if not (0 <= nr < rows and 0 <= nc < cols) or blocked[nr, nc]:
            return False
        if dr and dc and not allow_corner_cutting:
            return not (blocked[r, nc] or blocked[nr, c])
        return True

    source = start[0] * cols + start[1]
    target = goal[0] * cols + goal[1]
    g = {source: 0.0}
    parent = {source: -1}
    heap = [(_euclid(start[0] - goal[0], start[1] - goal[1]), -0.0, source)]
    while heap:
        _, neg_g, node = heapq.heappop(heap)
        if -neg_g != g[node]:
            continue  # stale entry
        if node == target:
            path = []
            while node != -1:
                path.append((node // cols, node % cols))
                node = parent[node]
            return path[::-1]
        r, c = divmod(node, cols)
        for dr, dc, cost in moves:
            if not allowed(r, c, dr, dc):
                continue
            m = (r + dr) * cols + (c + dc)
            g_new = g[node] + cost
            if g_new >= g.get(m, math.inf):
                continue
            g[m] = g_new
            parent[m] = node
            f_new = g_new + _euclid(r + dr - goal[0], c + dc - goal[1])
            heapq.heappush(heap, (f_new, -g_new, m))
    return None
