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


@dataclass(frozen=True, eq=False)
class TrajectoryBatch:
    """The admissible trajectories of one step: their velocities and rollout results."""

    v_mps: np.ndarray
    w_rps: np.ndarray
    end_x_m: np.ndarray
    end_y_m: np.ndarray
    end_theta_rad: np.ndarray
    min_clearance_m: np.ndarray

    @classmethod
    def of(
        cls, v_mps: np.ndarray, w_rps: np.ndarray, rollout: Rollout, index: np.ndarray
    ) -> TrajectoryBatch:
        """The samples ``index`` of a rollout of (v_mps, w_rps)."""
        return cls(
            v_mps[index],
            w_rps[index],
            rollout.end_x_m[index],
            rollout.end_y_m[index],
            rollout.end_theta_rad[index],
            rollout.min_clearance_m[index],
        )

    def __len__(self) -> int:
        return int(self.v_mps.shape[0])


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
