"""The ant colony, compiled with numba (paper Algorithm 1, Eq 3.1–3.8).

Pheromone lives on directed edges ``tau[cell, move]`` (cell = row * cols + col,
move = one of the eight of :mod:`common.geometry`).  Open point decided:
per edge, not per cell, because Eq 3.1 and 3.3 are written for path(i, j); and
directed, because every ant walks from the start to the goal, so the reverse
edge carries no information about this query.

Dead ends (open point): an ant with no unvisited neighbour backtracks one cell
(the cell it leaves stays tabu), i.e. each ant is a randomised depth-first
search.  Every ant therefore reaches the goal when it is reachable, in at most
2·cells steps, and its path (the stack) is simple.  Dropping stuck ants instead
wastes most of the colony on maps with pockets and makes the traditional ACO
fail outright on mazes.

``plain-Python`` twins of these kernels are in :mod:`.aco_reference`; a test
checks both give the same path for the same seed.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from common.geometry import MOVE_COST, MOVE_DCOL, MOVE_DROW, step_allowed
from services.global_planner.rng import next_uniform


@njit(cache=True, nogil=True)
def allowed_moves(blocked: np.ndarray, allow_corner_cutting: bool) -> np.ndarray:
    """``allowed[cell, move]``: the 8-neighbourhood of every free cell, as a table."""
    rows, cols = blocked.shape
    allowed = np.zeros((rows * cols, 8), dtype=np.bool_)
    for r in range(rows):
        for c in range(cols):
            if blocked[r, c]:
                continue
            for m in range(8):
                allowed[r * cols + c, m] = step_allowed(blocked, r, c, m, allow_corner_cutting)
    return allowed


@njit(cache=True, nogil=True)
def neighbour_table(allowed: np.ndarray, cols: int) -> np.ndarray:
    """``neighbour[cell, move]``: the cell a move leads to; where it is not allowed, the
    cell count (one past the last cell: a cell no ant ever enters, see :func:`ant_walk`)."""
    n = allowed.shape[0]
    neighbour = np.full((n, 8), n, dtype=np.int64)
    for i in range(n):
        for m in range(8):
            if allowed[i, m]:
                neighbour[i, m] = i + MOVE_DROW[m] * cols + MOVE_DCOL[m]
    return neighbour


WORK_FIELDS = ("ant walks", "steps", "backtracks", "cells weighed")
"""What ``run_colony`` counts in its ``work`` array, in this order (the benchmark's
profile): every ant started, every move forward, every step back out of a dead end,
every (cell, iteration) whose eight τ^α·η^β were computed."""


@njit(cache=True, nogil=True)
def heuristic_table(
    allowed: np.ndarray, cols: int, goal: int, beta: float, sigma: float, goal_aware: bool
) -> np.ndarray:
    """η_ij^β for every allowed edge: Eq 3.2 (1/d_ij) or, goal-aware, Eq 3.6."""
    n = allowed.shape[0]
    gr = goal // cols
    gc = goal % cols
    eta_beta = np.zeros((n, 8))
    for i in range(n):
        r = i // cols
        c = i % cols
        for m in range(8):
            if not allowed[i, m]:
                continue
            d_ij = MOVE_COST[m]
            if goal_aware:
                jr = r + MOVE_DROW[m]
                jc = c + MOVE_DCOL[m]
                d_jt = math.sqrt((jr - gr) ** 2 + (jc - gc) ** 2)
                eta = 1.0 / (sigma * d_ij + (1.0 - sigma) * d_jt)
            else:
                eta = 1.0 / d_ij
            eta_beta[i, m] = math.pow(eta, beta)
    return eta_beta


@njit(cache=True)
def ant_walk(
    neighbour: np.ndarray,
    eta_beta: np.ndarray,
    tau: np.ndarray,
    start: int,
    goal: int,
    alpha: float,
    visited: np.ndarray,
    stamp: int,
    path: np.ndarray,
    state: np.ndarray,
    edge_weight: np.ndarray,
    weighed_in: np.ndarray,
    iteration: int,
    weights: np.ndarray,
    work: np.ndarray,
) -> int:
    """One ant from ``start`` to ``goal`` by Eq 3.1 over unvisited neighbours G_i^k.

    Writes the cell path into ``path`` and returns its node count (0: no route).
    ``visited[cell] == stamp`` marks the tabu list without clearing it per ant.
    τ_ij^α · η_ij^β of a cell's eight moves is computed the first time an ant of
    ``iteration`` stands there (``weighed_in[cell] == iteration``) and kept in
    ``edge_weight`` for the iteration's other ants: τ changes only between
    iterations, so every ant draws from exactly the weights it computed itself before
    (the same floats, the same paths for a seed), and the iteration's ants, which
    crowd the same corridors, pay for ``math.pow`` once a cell instead of once a step
    (with α = 1, the paper's, not at all: τ^1 is τ to the bit).

    The step itself has no data-dependent branch: a move that is not allowed leads to
    the cell one past the last, whose ``visited`` entry never holds a stamp, and weighs 0;
    a tabu neighbour's weight is multiplied by 0; the roulette counts the running sums
    at or below the draw.  The same sums in the same order, so the same choice as
    walking the eight moves with ``if``s (the plain-Python twin), without the
    mispredicted branches that cost about a third of a step.  ``weights`` is scratch
    (2 × 8: the eight weights, their running sums); ``work`` counts steps, backtracks
    and cells weighed (:data:`WORK_FIELDS`).
    """
    outside = visited.shape[0] - 1
    backtracks = 0
    path[0] = start
    nodes = 1
    visited[start] = stamp
    current = start
    while current != goal:
        if weighed_in[current] != iteration:
            for m in range(8):
                if neighbour[current, m] == outside:
                    edge_weight[current, m] = 0.0
                elif alpha == 1.0:
                    edge_weight[current, m] = tau[current, m] * eta_beta[current, m]
                else:
                    edge_weight[current, m] = (
                        math.pow(tau[current, m], alpha) * eta_beta[current, m]
                    )
            weighed_in[current] = iteration
            work[3] += 1
        total = 0.0
        for m in range(8):
            w = edge_weight[current, m] * (visited[neighbour[current, m]] != stamp)
            weights[0, m] = w
            total += w
            weights[1, m] = total
        if total <= 0.0:
            nodes -= 1  # dead end: back up one cell, it stays tabu
            backtracks += 1
            if nodes == 0:
                break  # backed out of the start: no route
            current = path[nodes - 1]
            continue
        threshold = next_uniform(state) * total
        chosen = 0
        for m in range(7):  # the first move whose running sum passes the draw
            chosen += weights[1, m] <= threshold
        if not weights[1, chosen] > threshold:  # the draw rounded up to the total
            chosen = 7
            while weights[0, chosen] <= 0.0:  # the last move with a weight, as the twin
                chosen -= 1
        current = neighbour[current, chosen]
        visited[current] = stamp
        path[nodes] = current
        nodes += 1
    work[1] += nodes - 1 + backtracks  # each step forward added a node, each back one less
    work[2] += backtracks
    return nodes


@njit(cache=True)
def shortcut(
    allowed: np.ndarray,
    cols: int,
    path: np.ndarray,
    nodes: int,
    position: np.ndarray,
    on_path: np.ndarray,
    stamp: int,
) -> int:
    """Cut every detour of a walked path: from each kept cell jump to the latest
    later cell of the path that is one allowed move away.  Returns the new node count.

    A local search on the ant's own path, off by default (see ACOParams.shortcut).
    """
    for s in range(nodes):
        position[path[s]] = s
        on_path[path[s]] = stamp
    kept = 0
    s = 0
    while True:
        cell = path[s]
        path[kept] = cell
        kept += 1
        if s == nodes - 1:
            return kept
        furthest = s + 1
        for m in range(8):
            if allowed[cell, m]:
                nb = cell + MOVE_DROW[m] * cols + MOVE_DCOL[m]
                if on_path[nb] == stamp and position[nb] > furthest:
                    furthest = position[nb]
        s = furthest


@njit(cache=True)
def move_between(a: int, b: int, cols: int) -> int:
    """The move index taking cell ``a`` to its neighbour ``b``.

    By the index difference alone, which names one move when rows are 3 cells or more
    (the eight differences ±1, ±cols, ±cols±1 are then distinct): no integer division,
    which the colony would otherwise pay four times for every step of every path it
    measures and deposits on."""
    if cols >= 3:
        d = b - a
        for m in range(8):
            if MOVE_DROW[m] * cols + MOVE_DCOL[m] == d:
                return m
        return -1
    dr = b // cols - a // cols
    dc = b % cols - a % cols
    for m in range(8):
        if MOVE_DROW[m] == dr and MOVE_DCOL[m] == dc:
            return m
    return -1


@njit(cache=True)
def path_cost(path: np.ndarray, nodes: int, cols: int) -> float:
    """Length of a cell path with unit cells (sum of 1 and √2 steps)."""
    total = 0.0
    for s in range(nodes - 1):
        total += MOVE_COST[move_between(path[s], path[s + 1], cols)]
    return total


@njit(cache=True)
def deposit(tau: np.ndarray, path: np.ndarray, nodes: int, cols: int, amount: float) -> None:
    """Add ``amount`` to every edge the path used (Eq 3.4 and Eq 3.7)."""
    for s in range(nodes - 1):
        tau[path[s], move_between(path[s], path[s + 1], cols)] += amount


@njit(cache=True)
def update_pheromone(
    tau: np.ndarray,
    paths: np.ndarray,
    nodes: np.ndarray,
    lengths: np.ndarray,
    cols: int,
    evaporation: float,
    q: float,
    best_worst: bool,
    min_max: bool,
    tau_min: float,
    tau_max: float,
) -> None:
    """Evaporate and deposit (Eq 3.3–3.4), then best–worst (Eq 3.7), then clamp (Eq 3.8)."""
    tau *= 1.0 - evaporation
    best = -1
    worst = -1
    for k in range(paths.shape[0]):
        if nodes[k] == 0:
            continue
        deposit(tau, paths[k], nodes[k], cols, q / lengths[k])
        if best < 0 or lengths[k] < lengths[best]:
            best = k
        if worst < 0 or lengths[k] > lengths[worst]:
            worst = k
    if best_worst and best >= 0:
        deposit(tau, paths[best], nodes[best], cols, q / lengths[best])
        deposit(tau, paths[worst], nodes[worst], cols, -q / lengths[worst])
    flat = tau.ravel()
    for e in range(flat.size):
        if min_max:
            flat[e] = min(max(flat[e], tau_min), tau_max)
        elif flat[e] < 0.0:
            flat[e] = 0.0  # without Eq 3.8 no weight may go negative


@njit(cache=True, nogil=True)
def run_colony(
    allowed: np.ndarray,
    eta_beta: np.ndarray,
    tau: np.ndarray,
    cols: int,
    start: int,
    goal: int,
    iterations: int,
    ants: int,
    alpha: float,
    evaporation: float,
    q: float,
    best_worst: bool,
    min_max: bool,
    tau_min: float,
    tau_max: float,
    stagnation_iterations: int,
    shortcut_paths: bool,
    state: np.ndarray,
    work: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Algorithm 1: T iterations × N ants; ``tau`` is updated in place, and so is
    ``work`` (four int64 counters, :data:`WORK_FIELDS`).

    Returns the best-so-far cell path, the best-so-far length per iteration,
    the iteration-best length per iteration (inf when no ant arrived) and how
    many ants reached the goal per iteration.  Runs stop early only when
    ``stagnation_iterations`` > 0 and the best has not improved for that long.
    """
    n = allowed.shape[0]
    neighbour = neighbour_table(allowed, cols)
    weights = np.empty((2, 8))
    visited = np.zeros(n + 1, dtype=np.int64)  # and the cell one past the last
    position = np.zeros(n, dtype=np.int64)
    on_path = np.zeros(n, dtype=np.int64)
    paths = np.empty((ants, n), dtype=np.int32)
    nodes = np.zeros(ants, dtype=np.int64)
    lengths = np.empty(ants)
    best_path = np.empty(n, dtype=np.int32)
    best_nodes = 0
    best_length = np.inf
    best_so_far = np.full(iterations, np.inf)
    iteration_best = np.full(iterations, np.inf)
    arrived = np.zeros(iterations, dtype=np.int64)
    edge_weight = np.zeros((n, 8))
    weighed_in = np.full(n, -1, dtype=np.int64)
    stamp = 0
    since_improvement = 0
    done = iterations
    for t in range(iterations):
        improved = False
        for k in range(ants):
            stamp += 1
            nodes[k] = ant_walk(
                neighbour, eta_beta, tau, start, goal, alpha, visited, stamp, paths[k],
                state, edge_weight, weighed_in, t, weights, work,
            )  # fmt: skip
            work[0] += 1
            if nodes[k] == 0:
                continue
            if shortcut_paths:
                nodes[k] = shortcut(allowed, cols, paths[k], nodes[k], position, on_path, stamp)
            lengths[k] = path_cost(paths[k], nodes[k], cols)
            arrived[t] += 1
            if lengths[k] < iteration_best[t]:
                iteration_best[t] = lengths[k]
            if lengths[k] < best_length - 1e-12:
                best_length = lengths[k]
                best_nodes = nodes[k]
                best_path[:best_nodes] = paths[k, :best_nodes]
                improved = True
        update_pheromone(
            tau, paths, nodes, lengths, cols, evaporation, q, best_worst, min_max, tau_min, tau_max
        )
        best_so_far[t] = best_length
        since_improvement = 0 if improved else since_improvement + 1
        if stagnation_iterations > 0 and since_improvement >= stagnation_iterations:
            done = t + 1
            break
    return (
        best_path[:best_nodes].copy(),
        best_so_far[:done].copy(),
        iteration_best[:done].copy(),
        arrived[:done].copy(),
    )
