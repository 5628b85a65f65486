"""What every critic sees and the small protocol it implements (Nav2 DWB's critic, adapted).

A critic scores one thing.  Once per control step the planner calls
``prepare(step)`` with the :class:`StepContext` (pose, targets, known map,
predicted moving obstacles); then ``score(batch)`` returns one raw value per
admissible trajectory of the :class:`TrajectoryBatch`, higher is better, or
None when the term has nothing to say this step; ``reject(batch)``, when a
critic has it, returns which trajectories it admits (True) or None for all.
The planner removes rejected trajectories before scoring (never scores them
low), normalises each term with :func:`normalise` (π) and maximises
G = Σ c_i · π(term_i) (Eq 4.3 / 4.7).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Protocol

import numpy as np

from common.robot import Pose
from services.local_planner.braking_plans import BrakingPlans
from services.local_planner.distance_field import ClearanceField
from services.local_planner.rollout import Rollout


@dataclass(frozen=True, eq=False)
class StepContext:
    """One control step's inputs, shared by the critics and the fallbacks.

    ``target_xy`` is what the heading term aims at, ``target_distance_xy`` what
    δ_t measures to (the same point unless the caller says otherwise),
    ``path_nodes_xy`` (n, 2) the global-path nodes ahead of the robot (δ_g).
    ``moving`` are the packed moving obstacles that can matter this step and
    ``plans`` tests braking plans against them.
    """

    pose: Pose
    field: ClearanceField
    moving: np.ndarray
    collision_distance_m: float
    target_xy: tuple[float, float]
    target_distance_xy: tuple[float, float]
    path_nodes_xy: np.ndarray
    plans: BrakingPlans


class TrajectoryBatch:
    """The admissible trajectories of one step: their velocities and rollout results.

    ``index`` picks them out of the step's samples (``v_mps``, ``w_rps``) and
    their ``rollout``; each array is taken on first use, so a critic that only
    needs the velocities (passive safety) costs no end-pose copies.
    """

    def __init__(
        self, v_mps: np.ndarray, w_rps: np.ndarray, rollout: Rollout, index: np.ndarray
    ) -> None:
        self._v, self._w, self._rollout, self.index = v_mps, w_rps, rollout, index

    def subset(self, keep: np.ndarray) -> TrajectoryBatch:
        """The trajectories of this batch for which ``keep`` is True."""
        return TrajectoryBatch(self._v, self._w, self._rollout, self.index[keep])

    def __len__(self) -> int:
        return int(self.index.shape[0])

    @property
    def rollout(self) -> Rollout:
        """The rollout of every sample of the step (``index`` picks this batch's)."""
        return self._rollout

    @property
    def all_v_mps(self) -> np.ndarray:
        """The linear velocity of every sample of the step (``index`` picks this batch's)."""
        return self._v

    @cached_property
    def v_mps(self) -> np.ndarray:
        return np.asarray(self._v[self.index])

    @cached_property
    def w_rps(self) -> np.ndarray:
        return np.asarray(self._w[self.index])

    @cached_property
    def end_x_m(self) -> np.ndarray:
        return np.asarray(self._rollout.end_x_m[self.index])

    @cached_property
    def end_y_m(self) -> np.ndarray:
        return np.asarray(self._rollout.end_y_m[self.index])

    @cached_property
    def end_theta_rad(self) -> np.ndarray:
        return np.asarray(self._rollout.end_theta_rad[self.index])

    @cached_property
    def min_clearance_m(self) -> np.ndarray:
        return np.asarray(self._rollout.min_clearance_m[self.index])


class Critic(Protocol):
    """One evaluation term, or one rejection rule, of the DWA."""

    name: str
    """The term's name in :class:`services.local_planner.dwa.TermScores`."""
    weight: float
    """c_i of Eq 4.7 (0 for a critic that only rejects)."""

    def prepare(self, step: StepContext) -> None:
        """Take this step's inputs (called once per step, before any batch)."""

    def score(self, batch: TrajectoryBatch) -> np.ndarray | None:
        """Raw scores, higher is better, one per trajectory; None: no term this step."""

    def reject(self, batch: TrajectoryBatch) -> np.ndarray | None:
        """Which trajectories this critic admits (True); None admits them all."""


class ScoringCritic:
    """Base of the critics that only score: ``prepare`` keeps the step, nothing is rejected."""

    name = ""
    weight = 0.0

    def __init__(self) -> None:
        self.step: StepContext | None = None

    def prepare(self, step: StepContext) -> None:
        self.step = step

    def reject(self, batch: TrajectoryBatch) -> np.ndarray | None:
        return None

    def context(self) -> StepContext:
        assert self.step is not None, "prepare() comes first"
        return self.step


def normalise(raw_scores: np.ndarray) -> np.ndarray:
    """π: min–max normalisation of one term over the admissible candidates to [0, 1].

    Per term, as in Fox et al. 1997, so each term's weight, not its units,
    sets its influence.  Decision: when every candidate scores the same the term
    cannot tell them apart and every candidate gets 1 (each is as good as the
    best); 0 would pick the same winner, since a constant term never changes it.
    """
    raw = np.asarray(raw_scores, dtype=np.float64)
    if raw.size == 0:
        return raw.copy()
    low, high = float(raw.min()), float(raw.max())
    if high - low <= 1e-12 * max(1.0, abs(high), abs(low)):
        return np.ones_like(raw)
    return (raw - low) / (high - low)
