"""The built-in critics, π and the maximum of Eq 4.7 in one compiled pass.

Each built-in critic is a few numpy calls over the admissible trajectories, then π
(:func:`~services.local_planner.critics.base.normalise`) and the weighted sum: about a
dozen array allocations and as many Python calls a control step, more than the terms'
own arithmetic at a few hundred trajectories.  :func:`score_and_select` computes the same
raw terms in the same floating-point order (heading Eq 4.3 φ, clearance δ, velocity ϑ,
δ_t Eq 4.5, δ_g Eq 4.6, the moving way), normalises them and returns the first maximum of
G = Σ c_i · π(term_i) (Eq 4.7).  The critic classes stay the reference:
``tests/local_planner/test_fused_scoring.py`` checks that both pick the same sample with
the same scores, and :class:`~services.local_planner.dwa.DWAPlanner` uses this pass only
when every critic it has is a built-in one (:func:`fusable`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from services.local_planner.critics.base import Critic, StepContext, TrajectoryBatch
from services.local_planner.critics.clearance import ClearanceCritic
from services.local_planner.critics.global_path import GlobalPathCritic
from services.local_planner.critics.heading import HeadingCritic
from services.local_planner.critics.moving_way import MovingWayCritic, moving_ways
from services.local_planner.critics.passive_safety import PassiveSafetyCritic
from services.local_planner.critics.target_distance import TargetDistanceCritic
from services.local_planner.critics.velocity import VelocityCritic

FUSED_TERMS = ("heading", "clearance", "velocity", "target_distance", "global_path", "moving_way")
"""The terms the pass computes, in the order of Eq 4.7 and of :func:`build_critics`."""
FUSED_CRITICS: tuple[type, ...] = (
    HeadingCritic,
    ClearanceCritic,
    VelocityCritic,
    TargetDistanceCritic,
    GlobalPathCritic,
    MovingWayCritic,
)


@njit(cache=True, nogil=True)
def score_and_select(
    index: np.ndarray,
    v_mps: np.ndarray,
    end_x_m: np.ndarray,
    end_y_m: np.ndarray,
    end_theta_rad: np.ndarray,
    min_clearance_m: np.ndarray,
    weights: np.ndarray,
    heading_xy: np.ndarray,
    distance_xy: np.ndarray,
    clearance_cap_m: float,
    nodes_xy: np.ndarray,
    ways: np.ndarray,
    way_reach_s: float,
    way_cap_m: float,
) -> tuple[int, np.ndarray, np.ndarray, float]:
    """The first maximum of Σ c_i · π(term_i) over the samples ``index`` (Eq 4.7).

    ``weights`` (6,) in :data:`FUSED_TERMS` order, 0 for a term that is not scored this
    step.  ``ways``: the packed moving rows of the moving-way term (already filtered).
    Returns the position of the maximum in ``index``, the raw and the normalised terms
    there (6,), and its total.
    """
    n = index.shape[0]
    raw = np.zeros((6, n))
    two_pi = 2.0 * math.pi
    for k in range(n):
        i = index[k]
        ex, ey = end_x_m[i], end_y_m[i]
        if weights[0] > 0.0:
            bearing = math.atan2(heading_xy[1] - ey, heading_xy[0] - ex)
            raw[0, k] = math.pi - abs((bearing - end_theta_rad[i] + math.pi) % two_pi - math.pi)
        if weights[1] > 0.0:
            raw[1, k] = min(min_clearance_m[i], clearance_cap_m)
        raw[2, k] = v_mps[i]
        if weights[3] > 0.0:
            raw[3, k] = -math.hypot(ex - distance_xy[0], ey - distance_xy[1])
        if weights[4] > 0.0 and nodes_xy.shape[0] > 0:
            nearest_sq = math.inf
            for j in range(nodes_xy.shape[0]):
                dx, dy = ex - nodes_xy[j, 0], ey - nodes_xy[j, 1]
                nearest_sq = min(nearest_sq, dx * dx + dy * dy)
            raw[4, k] = -math.sqrt(nearest_sq)
        if weights[5] > 0.0:
            gap = way_cap_m
            for j in range(ways.shape[0]):
                radius = ways[j, 5] if ways[j, 4] == 0.0 else ways[j, 5] * math.sqrt(2.0)
                dx, dy = ways[j, 2] * way_reach_s, ways[j, 3] * way_reach_s
                length_sq = dx * dx + dy * dy
                if length_sq <= 0.0:
                    continue
                ax, ay = ways[j, 0], ways[j, 1]
                t = min(max(((ex - ax) * dx + (ey - ay) * dy) / length_sq, 0.0), 1.0)
                gap = min(gap, math.hypot(ex - (ax + t * dx), ey - (ay + t * dy)) - radius)
            raw[5, k] = gap
    low, span = np.zeros(6), np.zeros(6)  # span 0: every candidate scores the same (π = 1)
    for term in range(6):
        if weights[term] > 0.0 and n > 0:
            lo, hi = raw[term].min(), raw[term].max()
            if hi - lo > 1e-12 * max(1.0, abs(hi), abs(lo)):  # normalise's tolerance
                low[term], span[term] = lo, hi - lo
    best, best_total = 0, -math.inf
    for k in range(n):
        total = 0.0
        for term in range(6):
            if weights[term] > 0.0:
                norm = 1.0 if span[term] == 0.0 else (raw[term, k] - low[term]) / span[term]
                total = total + weights[term] * norm
        if total > best_total:
            best, best_total = k, total
    raw_best, norm_best = np.zeros(6), np.zeros(6)
    for term in range(6):
        if weights[term] > 0.0:
            raw_best[term] = raw[term, best]
            norm_best[term] = (
                1.0 if span[term] == 0.0 else (raw[term, best] - low[term]) / span[term]
            )
    return best, raw_best, norm_best, best_total


@dataclass(frozen=True)
class FusedSelection:
    """:func:`score_and_select`'s answer: the chosen sample and its scored terms."""

    position: int
    """Where the chosen sample is in the batch's ``index``."""
    raw: dict[str, float]
    normalised: dict[str, float]
    total: float


class FusedScoring:
    """The scoring critics of one planner as one compiled pass (see the module docstring)."""

    def __init__(self, critics: Sequence[Critic]) -> None:
        self._weights = np.zeros(len(FUSED_TERMS))
        self._path: GlobalPathCritic | None = None
        self._way: MovingWayCritic | None = None
        self._clearance_cap_m = math.inf
        for critic in critics:
            if isinstance(critic, FUSED_CRITICS):
                self._weights[FUSED_TERMS.index(critic.name)] = critic.weight
            if isinstance(critic, ClearanceCritic):
                self._clearance_cap_m = critic.cap_m
            elif isinstance(critic, GlobalPathCritic):
                self._path = critic
            elif isinstance(critic, MovingWayCritic):
                self._way = critic

    def select(self, step: StepContext, batch: TrajectoryBatch) -> FusedSelection:
        """The maximum of Eq 4.7 over ``batch`` (after every critic's ``prepare(step)``)."""
        weights = self._weights
        ways = np.empty((0, 8))
        reach_s, way_cap_m = 0.0, 0.0
        if self._way is not None:
            ways = moving_ways(step.moving)
            reach_s = self._way.window_s + self._way.horizon_s
            way_cap_m = self._way.cap_m
            if ways.shape[0] == 0:  # the term is silent this step (MovingWayCritic.score)
                weights = weights.copy()
                weights[FUSED_TERMS.index("moving_way")] = 0.0
        nodes = self._path.nodes if self._path is not None else np.empty((0, 2))
        rollout = batch.rollout
        best, raw, norm, total = score_and_select(
            batch.index, batch.all_v_mps, rollout.end_x_m, rollout.end_y_m,
            rollout.end_theta_rad, rollout.min_clearance_m, weights,
            np.asarray(step.target_xy, dtype=np.float64),
            np.asarray(step.target_distance_xy, dtype=np.float64),
            self._clearance_cap_m, nodes, ways, reach_s, way_cap_m,
        )  # fmt: skip
        scored = [t for t, name in enumerate(FUSED_TERMS) if weights[t] > 0.0]
        return FusedSelection(
            position=int(best),
            raw={FUSED_TERMS[t]: float(raw[t]) for t in scored},
            normalised={FUSED_TERMS[t]: float(norm[t]) for t in scored},
            total=float(total),
        )


def fusable(critics: Sequence[Critic]) -> bool:
    """Whether every critic is a built-in one (the others only have their Python path)."""
    return all(type(c) in (*FUSED_CRITICS, PassiveSafetyCritic) for c in critics)


def warm_up() -> None:
    """Compile :func:`score_and_select` (cached on disk after the first run)."""
    ones = np.ones(2)
    score_and_select(
        np.arange(2), ones, ones, ones, ones, ones, np.ones(6), ones, ones, 1.0,
        np.ones((1, 2)), np.array([[0.0, 0.0, 1.0, 0.0, 0.0, 0.3, np.inf, 0.0]]), 1.0, 1.0,
    )  # fmt: skip


__all__ = ["FUSED_TERMS", "FusedScoring", "FusedSelection", "fusable", "score_and_select"]
