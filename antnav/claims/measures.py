"""Measurements beyond the tables: the colony's convergence, late improvements, heading
change, distance from the path, compute per mission, and the colonies run again."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from antnav.experiment_command import MapRuns
    from antnav.navigation import NavigationOutcome
    from services.global_planner.aco import ACOResult
    from services.global_planner.aco_params import ACOParams

LATE_ITERATION = 10
"""Best-so-far improvements after this iteration are "late" (convergence evidence)."""
CORNER_CUT = 2.0 - math.sqrt(2.0)
"""What replacing two orthogonal steps by one diagonal saves (cell size 1)."""
INITIAL_TURN_S = 10.0
"""The start phase in which the heading change is measured (§4.2.2, Figures 8–9)."""


def colony_convergence_iteration(iteration_best: Sequence[float]) -> int | None:
    """1-based first iteration from which the iteration-best length stays at its last value:
    the colony's convergence (all later iterations' best ants as long as the last one's)."""
    if not iteration_best or not math.isfinite(iteration_best[-1]):
        return None
    last = iteration_best[-1]
    t = len(iteration_best)
    while t > 0 and abs(iteration_best[t - 1] - last) <= 1e-9:
        t -= 1
    return t + 1


def late_improvements(history: Sequence[float]) -> tuple[int, int]:
    """Best-so-far improvements after :data:`LATE_ITERATION`: how many, and how many of
    them are whole multiples of :data:`CORNER_CUT` (corner cuts of a staircase)."""
    late = cuts = 0
    for t in range(max(1, LATE_ITERATION), len(history)):
        gain = history[t - 1] - history[t]
        if gain > 1e-9:
            late += 1
            cuts += abs(gain / CORNER_CUT - round(gain / CORNER_CUT)) < 1e-6
    return late, cuts


def heading_change_rad(trajectory: Sequence[Sequence[float]], until_s: float = math.inf) -> float:
    """Σ |Δθ| (wrapped) over the trajectory's samples ``[t, x, y, θ, v, w]`` up to ``until_s``."""
    rows = np.asarray([row for row in trajectory if row[0] <= until_s + 1e-9], dtype=float)
    if len(rows) < 2:
        return 0.0
    dtheta = np.diff(rows[:, 3])
    return float(np.abs(np.arctan2(np.sin(dtheta), np.cos(dtheta))).sum())


def mean_distance_to_path_m(
    trajectory: Sequence[Sequence[float]], path_xy: Sequence[tuple[float, float]]
) -> float:
    """Mean distance (m) of the trajectory's positions from the polyline ``path_xy``."""
    points = np.asarray([row[1:3] for row in trajectory], dtype=float)
    nodes = np.asarray(path_xy, dtype=float)
    if len(nodes) == 1:
        return float(np.linalg.norm(points - nodes[0], axis=1).mean())
    a, b = nodes[:-1], nodes[1:]
    ab = b - a
    length2 = np.maximum((ab**2).sum(axis=1), 1e-12)
    ap = points[:, None, :] - a[None, :, :]
    t = np.clip((ap * ab[None]).sum(axis=2) / length2[None], 0.0, 1.0)
    nearest = a[None] + t[..., None] * ab[None]
    return float(np.linalg.norm(points[:, None, :] - nearest, axis=2).min(axis=1).mean())


def total_compute_ms(outcome: NavigationOutcome) -> float:
    """The local planner's wall-clock compute over the mission (ms), global planning excluded."""
    decisions = max(1, outcome.steps + (1 if outcome.reached else 0))
    return outcome.compute_ms_per_step * decisions


def colony_runs(res: MapRuns, name: str, params: ACOParams | None = None) -> list[ACOResult]:
    """The colonies of ``res.runs[name]`` again, same seeds, for their iteration-best lengths
    (checked to repeat the planned history); with ``params``, that variant instead (a
    diagnostic ablation, not a planner antnav offers)."""
    from services.global_planner.aco import plan_aco
    from services.global_planner.astar import astar
    from services.global_planner.planner import params_for

    start, goal = (0, 0), (res.grid.rows - 1, res.grid.cols - 1)
    seed_path = astar(res.grid, start, goal)
    colonies = []
    for seed, planned in enumerate(res.runs[name]):
        again = plan_aco(res.grid, start, goal, params or params_for(name), seed, seed_path)
        if params is None and again.history != planned.history:
            raise RuntimeError(f"{res.size} {name} seed {seed}: the colony did not repeat")
        colonies.append(again)
    return colonies
