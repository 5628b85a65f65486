"""One entry point for every global planner: A*, traditional ACO, improved ACO.

The planner server, the CLI and the experiments all call :func:`plan`; it
validates the request, checks reachability first (so an unreachable goal is a
typed :class:`NoPathError`, never 100 iterations of lost ants), runs the
algorithm and derives the path metrics the paper reports (Tables 1–2) plus
the pruned path of section 4.2.1.

ACO's cost grows with the map: a colony is at most ``iterations × ants`` walks
of up to one step per cell, so a 200×200 map already takes seconds and a
2000×2000 one would take hours (and gigabytes of pheromone).  With
``astar_fallback=True`` (what the planner service asks), a colony over
:data:`ACO_WORK_BUDGET` or over ACO's memory limits is not run: the plan is
A*'s, its ``algorithm`` is ``"astar"`` and :attr:`PlanResult.fallback` says why
(e.g. ``aco budget exceeded on 4,000,000 cells (…): A* path``).  Without it
(``antnav plan``, the experiments) only the memory limits refuse a colony.
The rule depends on the request and the map alone, never on the clock, so a
lockstep run plans the same way on any machine.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from common.grid import Cell, GridError, OccupancyGrid
from common.messages import MAX_MAP_CELLS
from common.paths import path_length, prune_path, turning_points
from services.global_planner.aco import MAX_ACO_CELLS, MAX_ACO_PATH_ENTRIES, ACOResult, plan_aco
from services.global_planner.aco import warm_up as warm_up_aco
from services.global_planner.aco_params import ACOParams
from services.global_planner.astar import astar

Algorithm = Literal["astar", "aco", "improved-aco", "improved-aco-paper"]
ALGORITHMS: tuple[str, ...] = ("astar", "aco", "improved-aco", "improved-aco-paper")


MAX_PLAN_CELLS = MAX_MAP_CELLS
"""Largest map :func:`plan` plans on (4 000 000 cells, e.g. 2000 × 2000: the largest map
files load and messages carry).  A bigger map built in code is refused before A*
allocates its per-cell arrays."""
MAX_ITERATIONS = 10_000
"""Largest ACO ``iterations`` (the paper uses 100)."""
MAX_ANTS = 10_000
"""Largest ACO ``ants`` (the paper uses 50)."""
MAX_ANT_WALKS = 1_000_000
"""Largest ``iterations × ants`` (200 × the paper's 100 × 50): about 6 s on the 20×20 map."""
ACO_WORK_BUDGET = 100_000_000
"""Largest ``iterations × ants × cells`` a colony runs with ``astar_fallback`` (the bound on
its ant steps): about 1 s on an idle machine (the default 100 × 50 colony on a 141×141 open
map; measured 1e-8 to 1.4e-8 s per unit), well inside the local planner's 10 s plan timeout
on a busy one.  The paper's maps need 2e6 and 4.5e6."""


class NoPathError(Exception):
    """No route joins start and goal on this map (exit status 3)."""


class PlanTooLargeError(ValueError):
    """A plan beyond the planner's limits: a map over :data:`MAX_PLAN_CELLS` cells, or an
    ACO colony over :data:`MAX_ITERATIONS`, :data:`MAX_ANTS`, :data:`MAX_ANT_WALKS` or
    ACO's memory limits.  Refused before any work, so no plan runs for hours."""


def check_budget(
    grid: OccupancyGrid,
    algorithm: str,
    params: ACOParams | None,
    *,
    astar_fallback: bool = False,
) -> str | None:
    """Raise :class:`PlanTooLargeError` for a plan beyond the limits above.

    The map's size and the colony's parameters (iterations, ants, walks) are
    always limits.  What the map makes too costly for a colony (ACO's cells,
    ants × cells of memory, and with ``astar_fallback`` :data:`ACO_WORK_BUDGET`)
    is an error without ``astar_fallback``; with it, the reason to plan with A*
    instead is returned.  None: plan as asked.
    """
    cells = grid.rows * grid.cols
    if cells > MAX_PLAN_CELLS:
        raise PlanTooLargeError(
            f"a {grid.rows}×{grid.cols} map ({cells} cells) is too large to plan on "
            f"(limit {MAX_PLAN_CELLS} cells)"
        )
    if algorithm == "astar" or params is None:
        return None
    for name, value, limit in (
        ("iterations", params.iterations, MAX_ITERATIONS),
        ("ants", params.ants, MAX_ANTS),
    ):
        if value > limit:
            raise PlanTooLargeError(f"{name}={value} exceeds the limit of {limit}")
    if params.iterations * params.ants > MAX_ANT_WALKS:
        raise PlanTooLargeError(
            f"iterations × ants = {params.iterations} × {params.ants} exceeds the limit of "
            f"{MAX_ANT_WALKS}"
        )
    problem = _colony_problem(grid, params, with_work_budget=astar_fallback)
    if problem is None:
        return None
    if not astar_fallback:
        raise PlanTooLargeError(problem)
    return f"aco budget exceeded on {cells:,} cells ({problem}): A* path"


def aco_work(grid: OccupancyGrid, params: ACOParams) -> int:
    """``iterations × ants × cells``: the bound on a colony's ant steps (its cost)."""
    return params.iterations * params.ants * grid.rows * grid.cols


def _colony_problem(
    grid: OccupancyGrid, params: ACOParams, *, with_work_budget: bool
) -> str | None:
    """Why this map is too much for this colony (None: it is not)."""
    cells = grid.rows * grid.cols
    if cells > MAX_ACO_CELLS:
        return f"a {grid.rows}×{grid.cols} map exceeds ACO's {MAX_ACO_CELLS} cells"
    if params.ants * cells > MAX_ACO_PATH_ENTRIES:
        return (
            f"{params.ants} ants on {grid.rows}×{grid.cols} cells need too much memory "
            f"(ants × cells limit {MAX_ACO_PATH_ENTRIES})"
        )
    work = aco_work(grid, params)
    if with_work_budget and work > ACO_WORK_BUDGET:
        return (
            f"{params.iterations} iterations × {params.ants} ants × {cells:,} cells = "
            f"{work:,} > {ACO_WORK_BUDGET:,}"
        )
    return None


@dataclass(frozen=True)
class PlanResult:
    """A global plan with the metrics of Tables 1–2; field names are the CLI's JSON."""

    algorithm: str
    path: list[Cell]
    length: float
    pruned_path: list[Cell]
    pruned_length: float
    turning_points: int
    convergence_iteration: int | None
    history: list[float] = field(default_factory=list)
    arrived_per_iteration: list[int] = field(default_factory=list)
    runtime_s: float = 0.0
    fallback: str | None = None
    """Why an ACO request was planned with A* instead (``algorithm`` is then ``"astar"``)."""

    def to_json_dict(self) -> dict[str, object]:
        return {
            "algorithm": self.algorithm,
            "path": [list(c) for c in self.path],
            "length": self.length,
            "pruned_path": [list(c) for c in self.pruned_path],
            "pruned_length": self.pruned_length,
            "turning_points": self.turning_points,
            "convergence_iteration": self.convergence_iteration,
            "history": self.history,
            "arrived_per_iteration": self.arrived_per_iteration,
            "runtime_s": self.runtime_s,
        }


def params_for(algorithm: str, **overrides: object) -> ACOParams:
    """The ACO parameters of an algorithm name, with overrides (iterations, ants, ...)."""
    if algorithm == "aco":
        return ACOParams.traditional(**overrides)
    if algorithm == "improved-aco":
        return ACOParams.improved(**overrides)
    if algorithm == "improved-aco-paper":
        return ACOParams.improved_paper(**overrides)
    raise ValueError(f"unknown algorithm {algorithm!r}; choose one of {', '.join(ALGORITHMS)}")


def plan(
    grid: OccupancyGrid,
    start: Cell,
    goal: Cell,
    algorithm: str = "improved-aco",
    seed: int = 0,
    allow_corner_cutting: bool = False,
    aco_params: ACOParams | None = None,
    *,
    astar_fallback: bool = False,
) -> PlanResult:
    """Plan from ``start`` to ``goal``.

    Raises :class:`GridError` for a start/goal off the map or blocked,
    :class:`PlanTooLargeError` for a plan beyond the limits (:func:`check_budget`),
    :class:`ValueError` for bad parameters, :class:`NoPathError` when the goal
    is unreachable.  With ``astar_fallback`` a colony the map makes too costly is
    replaced by A* (``fallback`` says why; see the module docstring).
    ``runtime_s`` is planning time only (no JIT compile: call :func:`warm_up`
    once per process first).
    """
    if algorithm not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {algorithm!r}; choose one of {', '.join(ALGORITHMS)}")
    if algorithm != "astar":
        aco_params = aco_params or params_for(algorithm)
        aco_params.validate()
    fallback = check_budget(grid, algorithm, aco_params, astar_fallback=astar_fallback)
    if fallback is not None:
        algorithm = "astar"
    start, goal = _as_cell(start, "start"), _as_cell(goal, "goal")
    grid.require_free(start, "start")
    grid.require_free(goal, "goal")
    began = time.perf_counter()
    seed_path = astar(grid, start, goal, allow_corner_cutting=allow_corner_cutting)
    astar_s = time.perf_counter() - began
    if seed_path is None:
        raise NoPathError(f"no path from start {start} to goal {goal}")
    if algorithm == "astar" or start == goal:
        # start == goal: the one-cell path is the answer; no ant has a length to divide by.
        convergence = None if algorithm == "astar" else 1
        result = _result(grid, algorithm, seed_path, convergence, [], [], astar_s)
        return result if fallback is None else dataclasses.replace(result, fallback=fallback)
    assert aco_params is not None
    params = aco_params
    if params.allow_corner_cutting != allow_corner_cutting:
        params = _replace(params, allow_corner_cutting=allow_corner_cutting)
    aco: ACOResult = plan_aco(grid, start, goal, params, seed, seed_path)
    runtime_s = aco.runtime_s + (astar_s if params.astar_seed else 0.0)
    return _result(
        grid,
        algorithm,
        aco.path,
        aco.convergence_iteration,
        aco.history,
        aco.arrived_per_iteration,
        runtime_s,
    )


def _as_cell(cell: object, role: str) -> Cell:
    """``cell`` as a ``(row, col)`` tuple of ints; :class:`GridError` naming ``role`` if not."""
    if (
        isinstance(cell, tuple | list)
        and len(cell) == 2
        and all(isinstance(v, int | np.integer) and not isinstance(v, bool) for v in cell)
    ):
        return (int(cell[0]), int(cell[1]))
    raise GridError(f"{role} cell must be a (row, col) pair of integers, got {cell!r}"[:300])


def _replace(params: ACOParams, **changes: object) -> ACOParams:
    import msgspec

    return msgspec.structs.replace(params, **changes)


def _result(
    grid: OccupancyGrid,
    algorithm: str,
    path: list[Cell],
    convergence: int | None,
    history: list[float],
    arrived: list[int],
    runtime_s: float,
) -> PlanResult:
    pruned = prune_path(grid.blocked, path)
    return PlanResult(
        algorithm=algorithm,
        path=path,
        length=path_length(path),
        pruned_path=pruned,
        pruned_length=path_length(pruned),
        turning_points=turning_points(path),
        convergence_iteration=convergence,
        history=[h if math.isfinite(h) else None for h in history],  # type: ignore[misc]
        arrived_per_iteration=arrived,
        runtime_s=runtime_s,
    )


def warm_up() -> None:
    """Compile (or load from numba's cache) every planning kernel on a tiny map."""
    grid = OccupancyGrid(np.zeros((3, 3), dtype=bool))
    warm_up_aco()
    plan(grid, (0, 0), (2, 2), "improved-aco", aco_params=ACOParams(iterations=1, ants=1))
    plan(grid, (0, 0), (2, 2), "astar")


__all__ = [
    "ACO_WORK_BUDGET",
    "ALGORITHMS",
    "MAX_ANTS",
    "MAX_ANT_WALKS",
    "MAX_ITERATIONS",
    "MAX_PLAN_CELLS",
    "GridError",
    "NoPathError",
    "PlanResult",
    "PlanTooLargeError",
    "aco_work",
    "check_budget",
    "params_for",
    "plan",
    "warm_up",
]
