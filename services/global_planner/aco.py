"""Traditional and improved ACO on an occupancy grid (paper sections 3.1–3.2).

:func:`plan_aco` prepares the tables (allowed moves, η^β, the initial
pheromone of Eq 3.5), runs the compiled colony of :mod:`.aco_kernel`, and
returns an :class:`ACOResult` with the metrics of the paper's Tables 1–2.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from common.geometry import MOVE_DCOL, MOVE_DROW
from common.grid import Cell, OccupancyGrid
from services.global_planner.aco_kernel import (
    WORK_FIELDS,
    allowed_moves,
    heuristic_table,
    run_colony,
)
from services.global_planner.aco_params import ACOParams
from services.global_planner.rng import seed_state

MAX_ACO_CELLS = 4_000_000
MAX_ACO_PATH_ENTRIES = 50_000_000
"""The colony keeps N paths of up to one entry per cell (int32); beyond 4 M
cells, or N × cells beyond 50 M entries (200 MB), a plan request is refused
with a clear error rather than exhausting memory."""


@dataclass(frozen=True)
class ACOResult:
    """What one colony run found, with the metrics of Tables 1–2."""

    path: list[Cell]
    length: float
    history: list[float]
    """Best-so-far length after each iteration (Figures 5 and 7)."""
    iteration_best: list[float]
    """Length of the iteration-best ant (inf when none arrived)."""
    arrived_per_iteration: list[int]
    convergence_iteration: int | None
    """1-based first iteration whose best-so-far equals the final length."""
    runtime_s: float
    work: dict[str, int] = field(default_factory=dict)
    """What the colony did (:data:`~.aco_kernel.WORK_FIELDS`: ant walks, steps, ...)."""


def convergence_iteration(history: list[float]) -> int | None:
    """First 1-based iteration at which the best-so-far length reached its final value."""
    if not history or not np.isfinite(history[-1]):
        return None
    final = history[-1]
    for t, value in enumerate(history):
        if abs(value - final) <= 1e-9:
            return t + 1
    return None


def initial_pheromone(
    grid: OccupancyGrid, params: ACOParams, seed_path: list[Cell] | None
) -> np.ndarray:
    """τ on every directed edge: τ_init, or ρ·τ_init inside the A* region R (Eq 3.5).

    R is the seed path's cells and their 8 neighbours; an edge i → j is boosted
    when both i and j lie in R.
    """
    rows, cols = grid.shape
    tau = np.full((rows * cols, 8), params.tau_init)
    if not (params.astar_seed and seed_path):
        return tau
    region = np.zeros((rows + 2, cols + 2), dtype=np.bool_)
    for r, c in seed_path:
        region[r : r + 3, c : c + 3] = True  # padded by one: rows r-1..r+1
    region = region[1:-1, 1:-1]
    in_r = region.ravel()
    rr, cc = np.divmod(np.arange(rows * cols), cols)
    for m in range(8):
        jr, jc = rr + MOVE_DROW[m], cc + MOVE_DCOL[m]
        inside = (jr >= 0) & (jr < rows) & (jc >= 0) & (jc < cols)
        j = np.where(inside, jr * cols + jc, 0)
        boost = in_r & inside & in_r[j]
        tau[boost, m] = params.rho * params.tau_init
    if params.min_max:
        np.clip(tau, params.tau_min, params.tau_max, out=tau)
    return tau


def plan_aco(
    grid: OccupancyGrid,
    start: Cell,
    goal: Cell,
    params: ACOParams,
    seed: int,
    seed_path: list[Cell] | None = None,
) -> ACOResult:
    """Run the colony from ``start`` to ``goal``.

    ``seed_path`` is the A* path L_0 of Eq 3.5 (needed when ``params.astar_seed``);
    callers check reachability first (:mod:`.planner` does).  ``runtime_s``
    covers the table set-up and the colony, not JIT compilation.
    """
    params.validate()
    rows, cols = grid.shape
    if rows * cols > MAX_ACO_CELLS:
        raise ValueError(
            f"map of {rows}x{cols} cells is too large for ACO (limit {MAX_ACO_CELLS} cells)"
        )
    if params.ants * rows * cols > MAX_ACO_PATH_ENTRIES:
        raise ValueError(
            f"{params.ants} ants on {rows}x{cols} cells need too much memory "
            f"(ants x cells limit {MAX_ACO_PATH_ENTRIES})"
        )
    began = time.perf_counter()
    start_i = start[0] * cols + start[1]
    goal_i = goal[0] * cols + goal[1]
    allowed = allowed_moves(grid.blocked, params.allow_corner_cutting)
    eta_beta = heuristic_table(
        allowed, cols, goal_i, params.beta, params.sigma, params.goal_heuristic
    )
    tau = initial_pheromone(grid, params, seed_path)
    work = np.zeros(len(WORK_FIELDS), dtype=np.int64)
    flat_path, history, iteration_best, arrived = run_colony(
        allowed,
        eta_beta,
        tau,
        cols,
        start_i,
        goal_i,
        params.iterations,
        params.ants,
        params.alpha,
        params.evaporation,
        params.q,
        params.best_worst,
        params.min_max,
        params.tau_min,
        params.tau_max,
        params.stagnation_iterations,
        params.shortcut,
        seed_state(seed),
        work,
    )
    runtime_s = time.perf_counter() - began
    path = [(int(i) // cols, int(i) % cols) for i in flat_path]
    history_l = [float(h) for h in history]
    return ACOResult(
        path=path,
        length=float(history_l[-1]) if history_l else float("inf"),
        history=history_l,
        iteration_best=[float(h) for h in iteration_best],
        arrived_per_iteration=[int(a) for a in arrived],
        convergence_iteration=convergence_iteration(history_l),
        runtime_s=runtime_s,
        work=dict(zip(WORK_FIELDS, (int(count) for count in work), strict=True)),
    )


def warm_up() -> None:
    """Compile (or load from cache) every ACO kernel on a 3×3 map."""
    grid = OccupancyGrid(np.zeros((3, 3), dtype=bool))
    plan_aco(grid, (0, 0), (2, 2), ACOParams(iterations=1, ants=1), seed=0, seed_path=[(0, 0)])
