"""The dynamic window approach, traditional (section 4.1) and improved (section 4.2).

One control step of :class:`DWAPlanner`, in the order of the paper:

1. the window V_r ∩ V_a around the current velocity and its (v, w) samples
   (Eq 4.2, :mod:`~services.local_planner.window`);
2. the rollout of every sample over the prediction window (Eq 4.1,
   :mod:`~services.local_planner.rollout`), with clearance against the known map
   and the predicted moving obstacles;
3. rejection: a trajectory that collides anywhere in the window, or fails V_b
   (Eq 4.2), is removed, and so is one a rejecting critic refuses (passive
   safety, an addition);
4. evaluation of the survivors by the critics (:mod:`~services.local_planner.critics`),
   G = Σ c_i · π(term_i) (Eq 4.3 / 4.7), and the maximum is the command.

If nothing survives, the ordered chain of :mod:`~services.local_planner.fallbacks`
decides; its last link is the paper's maximum braking (``DWAResult.admissible``
False: the named "no valid control" case).  Every critic and fallback beyond the
paper is switched by :class:`~services.local_planner.config.PlannerConfig`;
:meth:`PlannerConfig.paper` has none of them.

What the caller tracks (decisions used by the navigator):

* improved DWA: ``target_xy`` is the current sub-goal of the *pruned* path,
  the initial heading is Eq 4.4 (:func:`initial_heading`), and ``path_nodes_xy``
  are the nodes of the unpruned global path not yet reached, for δ_g;
* traditional DWA: ``target_xy`` is the current node of the *unpruned* global
  cell path, from a fixed initial heading; δ_t and δ_g are off (c4 = c5 = 0).

δ_t (Eq 4.5) measures the distance to the same ``target_xy`` the heading term
aims at, unless the caller gives ``goal_xy``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import msgspec
import numpy as np

from common.grid import OccupancyGrid
from common.obstacles import MovingObstacleEstimate
from common.robot import Pose, RobotLimits
from services.local_planner import peer_rows
from services.local_planner.braking_plans import BrakingPlans
from services.local_planner.config import DWAConfig, PlannerConfig, as_planner_config
from services.local_planner.critics import (
    StepContext,
    TrajectoryBatch,
    build_critics,
    nodes_within_lookahead,
)
from services.local_planner.critics.fused import FusedScoring, fusable
from services.local_planner.critics.fused import warm_up as warm_up_scoring
from services.local_planner.distance_field import ClearanceField, build_clearance_field
from services.local_planner.fallbacks import FallbackChain, FallbackContext
from services.local_planner.result import TERM_NAMES, DWAResult, ResultBuilder, TermScores
from services.local_planner.rollout import (
    MOVING_SHAPE_DISC,
    Rollout,
    RolloutFn,
    pack_moving,
    pose_clearance_m,
    ramp_step,
    rollout,
)
from services.local_planner.tracking import SubgoalTracker, initial_heading
from services.local_planner.window import braking_admissible, dynamic_window, sample_velocities


def relevant_moving(
    moving: np.ndarray, x_m: float, y_m: float, reach_m: float, window_s: float, horizon_m: float
) -> np.ndarray:
    """The packed moving obstacles that can come within ``horizon_m`` of any trajectory.

    A trajectory stays within ``reach_m`` of (x, y) and an obstacle within
    |v_obs|·window of where it is, so an obstacle farther than their sum plus
    its size plus the horizon can never lower a (horizon-capped) clearance:
    dropping it changes no result, it only saves work.
    """
    if moving.shape[0] == 0:
        return moving
    gap_m = np.hypot(moving[:, 0] - x_m, moving[:, 1] - y_m)
    size_m = moving[:, 5] * np.where(moving[:, 4] == MOVING_SHAPE_DISC, 1.0, math.sqrt(2.0))
    travel_m = np.hypot(moving[:, 2], moving[:, 3]) * window_s
    keep = gap_m - size_m - travel_m - reach_m <= horizon_m
    return np.ascontiguousarray(moving[keep])


@dataclass(frozen=True, eq=False)
class _Evaluation:
    """Steps 2–4 over one set of samples: the selection, or None with what was tried."""

    result: DWAResult | None
    v_mps: np.ndarray
    w_rps: np.ndarray
    rollout: Rollout


class DWAPlanner:
    """One DWA configuration for one robot; :meth:`compute_velocity_command` is a control step.

    ``config`` is a :class:`PlannerConfig` (a :class:`DWAConfig` is turned into
    one).  The clearance field of the known grid is cached by grid identity: the
    grid object changes only when sensed cells are added, so a step normally
    costs the rollout only.  ``rollout_fn`` selects the rollout implementation
    (the numba kernel; the plain-Python reference for benchmarks and tests).
    ``fused_scoring``: score the built-in critics in one compiled pass
    (:mod:`~services.local_planner.critics.fused`); False runs each critic's numpy
    code, the reference.
    """

    def __init__(
        self,
        config: PlannerConfig | DWAConfig,
        limits: RobotLimits,
        rollout_fn: RolloutFn = rollout,
        fused_scoring: bool = True,
    ) -> None:
        self.config = as_planner_config(config)
        self.limits = limits
        self._rollout_fn = rollout_fn
        self._critics = build_critics(self.config)
        self._fused = (
            FusedScoring(self._critics) if fused_scoring and fusable(self._critics) else None
        )
        self._fallbacks = FallbackChain(self.config, limits)
        self._results = ResultBuilder(self.config.window, limits)
        self._field_grid: OccupancyGrid | None = None
        self._field: ClearanceField | None = None

    @property
    def critic_names(self) -> list[str]:
        return [critic.name for critic in self._critics]

    @property
    def fallback_names(self) -> list[str]:
        return self._fallbacks.names

    def set_safety_margin(self, margin_m: float) -> None:
        """Use ``margin_m`` as ``collision.safety_margin_m`` from the next step on."""
        if margin_m == self.config.collision.safety_margin_m:
            return
        collision = msgspec.structs.replace(self.config.collision, safety_margin_m=margin_m)
        self.config = msgspec.structs.replace(self.config, collision=collision)
        self._field = None  # its horizon may depend on the margin

    def clearance_field(self, grid: OccupancyGrid) -> ClearanceField:
        """The (cached) clearance field of ``grid``."""
        if self._field is None or self._field_grid is not grid:
            horizon_m = max(
                self.config.critics.clearance.cap_m,
                self.limits.radius_m + self.config.collision.safety_margin_m,
            )
            self._field = build_clearance_field(grid, horizon_m)
            self._field_grid = grid
        return self._field

    def collision_distance_m(self, current_clearance_m: float) -> float:
        """Clearance at or below which a pose collides: robot radius + safety margin.

        With ``collision.margin_relief``, if the robot is already inside its
        margin but not touching, the margin shrinks to half of the slack it has
        left, so it can still drive out instead of braking forever; contact
        itself (clearance ≤ radius) is never accepted.
        """
        radius_m = self.limits.radius_m
        distance_m = radius_m + self.config.collision.safety_margin_m
        if self.config.collision.margin_relief and radius_m < current_clearance_m <= distance_m:
            distance_m = radius_m + 0.5 * (current_clearance_m - radius_m)
        return distance_m

    def compute_velocity_command(
        self,
        pose: Pose,
        known_blocked_grid: OccupancyGrid,
        moving: Sequence[MovingObstacleEstimate],
        target_xy: tuple[float, float],
        path_nodes_xy: np.ndarray | None = None,
        max_speed_mps: float | None = None,
        goal_xy: tuple[float, float] | None = None,
        predicted: np.ndarray | None = None,
    ) -> DWAResult:
        """The command (v, w) for the next control period.

        ``pose`` carries the current velocity (v, w).  ``target_xy`` is what the
        heading term aims at (and δ_t, unless ``goal_xy`` is given);
        ``path_nodes_xy`` (n, 2) are the global-path nodes ahead of the robot,
        for δ_g (see the module docstring).  ``max_speed_mps`` drops the
        samples faster than it (never the window's slowest speed): 0 turns the
        robot toward the target while braking, then in place (the navigator's
        rotate-in-place).  ``predicted``: more moving-obstacle rows, packed (the fleet's
        announced trajectories, see :mod:`.behaviours.cooperation`).
        """
        cfg = self.config
        window = dynamic_window(pose.v, pose.w, self.limits, cfg.window.control_period_s)  # 1.
        v_mps, w_rps = sample_velocities(
            window, cfg.window.v_samples, cfg.window.w_samples, pose.v, pose.w, self.limits,
            cfg.window.control_period_s,
        )  # fmt: skip
        step = self._step_context(
            pose, known_blocked_grid, moving, target_xy, path_nodes_xy, goal_xy, v_mps, predicted
        )
        for critic in self._critics:
            critic.prepare(step)
        evaluation = self._evaluate(step, v_mps, w_rps, max_speed_mps)  # 2.–4.
        result = evaluation.result
        if result is None:
            result = self._fallbacks.decide(self._fallback_context(step, evaluation, v_mps, w_rps))
        self._fallbacks.after_step(result)
        return result

    def _step_context(
        self,
        pose: Pose,
        grid: OccupancyGrid,
        moving: Sequence[MovingObstacleEstimate],
        target_xy: tuple[float, float],
        path_nodes_xy: np.ndarray | None,
        goal_xy: tuple[float, float] | None,
        v_mps: np.ndarray,
        predicted: np.ndarray | None = None,
    ) -> StepContext:
        """The field, the moving obstacles that matter and the collision distance of this step."""
        cfg = self.config
        field = self.clearance_field(grid)
        window_s = cfg.window.prediction_window_s
        packed = pack_moving(moving)
        if predicted is not None and predicted.shape[0]:
            packed = np.vstack([packed, predicted])
        packed = relevant_moving(
            packed, pose.x, pose.y, float(np.abs(v_mps).max()) * window_s,
            window_s + cfg.collision.prediction_growth_horizon_s, field.horizon_m,
        )  # fmt: skip
        collision_m = self.collision_distance_m(pose_clearance_m(field, packed, pose.x, pose.y))
        plans = BrakingPlans(
            cfg.window, cfg.braking_plan, self.limits, pose, field, packed, collision_m
        )
        return StepContext(
            pose=pose,
            field=field,
            moving=packed,
            collision_distance_m=collision_m,
            target_xy=target_xy,
            target_distance_xy=goal_xy or target_xy,
            path_nodes_xy=np.empty((0, 2)) if path_nodes_xy is None else path_nodes_xy,
            plans=plans,
        )

    def _evaluate(
        self,
        step: StepContext,
        v_mps: np.ndarray,
        w_rps: np.ndarray,
        max_speed_mps: float | None,
    ) -> _Evaluation:
        """Rollout (Eq 4.1), rejection (Eq 4.2 and the rejecting critics), selection (Eq 4.7)."""
        cfg, pose = self.config, step.pose
        if max_speed_mps is not None:
            keep = v_mps <= max(float(max_speed_mps), float(v_mps.min())) + 1e-12
            v_mps, w_rps = v_mps[keep], w_rps[keep]
        # The grown prediction first (collision.prediction_growth_horizon_s), then the
        # plain constant-velocity one; a collision under the one used always rejects.
        growth_s = cfg.collision.prediction_growth_horizon_s
        growths = (growth_s, 0.0) if step.moving.shape[0] else (0.0,)
        for growth in dict.fromkeys(growths):
            trajectories = self._rollout_fn(
                pose.x, pose.y, pose.theta, v_mps, w_rps, cfg.window.rollout_step_s,
                cfg.window.rollout_steps, step.field, step.moving, step.collision_distance_m,
                growth,
            )  # fmt: skip
            admissible = ~trajectories.collided & braking_admissible(
                v_mps, w_rps, trajectories.free_arc_m, self.limits
            )
            index = np.flatnonzero(admissible)
            if index.size:
                break
        batch = TrajectoryBatch(v_mps, w_rps, trajectories, index)
        for critic in self._critics:
            if len(batch) == 0:
                break
            rejected = critic.reject(batch)
            if rejected is not None:
                batch = batch.subset(rejected)
        if len(batch) == 0:
            return _Evaluation(None, v_mps, w_rps, trajectories)
        if self._fused is not None:
            selection = self._fused.select(step, batch)
            result = self._results.chosen(
                pose, v_mps, w_rps, batch.index, selection, step.collision_distance_m
            )
            return _Evaluation(result, v_mps, w_rps, trajectories)
        raw: dict[str, np.ndarray] = {}
        weights: dict[str, float] = {}
        for critic in self._critics:
            scores = critic.score(batch)
            if scores is not None:
                raw[critic.name], weights[critic.name] = scores, critic.weight
        result = self._results.selected(
            pose, v_mps, w_rps, batch.index, raw, weights, step.collision_distance_m
        )
        return _Evaluation(result, v_mps, w_rps, trajectories)

    def _fallback_context(
        self, step: StepContext, evaluation: _Evaluation, v_mps: np.ndarray, w_rps: np.ndarray
    ) -> FallbackContext:
        """What the fallbacks need; ``v_mps``/``w_rps`` are the uncapped samples."""
        brake_now_s = step.plans.brake_now_contact_s() if step.moving.shape[0] else math.inf
        capped = evaluation.v_mps.size != v_mps.size

        def uncapped() -> DWAResult | None:
            return self._evaluate(step, v_mps, w_rps, None).result

        return FallbackContext(
            step=step,
            v_mps=evaluation.v_mps,
            w_rps=evaluation.w_rps,
            rollout=evaluation.rollout,
            threatened=math.isfinite(brake_now_s),
            brake_now_contact_s=brake_now_s,
            uncapped=uncapped if capped else None,
            results=self._results,
        )


def warm_up() -> None:
    """Compile every numba kernel of the local planner on a tiny case (call before "ready").

    All kernels are ``cache=True``, so after the first run this loads them from
    the on-disk cache.
    """
    blocked = np.zeros((4, 4), dtype=np.bool_)
    blocked[1, 2] = True
    grid = OccupancyGrid(blocked)
    moving = [
        MovingObstacleEstimate(0, 3.5, 3.5, -0.4, 0.0, "disc", 0.3),
        MovingObstacleEstimate(1, 0.5, 3.5, 0.0, -0.4, "square", 0.3),
    ]
    planner = DWAPlanner(PlannerConfig.improved(), RobotLimits())
    pose = Pose(0.5, 0.5, 0.0, 0.2, 0.0)
    planner.compute_velocity_command(pose, grid, moving, (3.5, 0.5), np.array([[3.5, 0.5]]))
    ramp_step(0.2, 0.5, 0.05, 0.05)  # a fallback's first command calls it from Python
    peer_rows.warm_up()  # a fleet's predictions
    warm_up_scoring()  # also reached by the step above unless it found nothing admissible


__all__ = [
    "TERM_NAMES",
    "DWAPlanner",
    "DWAResult",
    "SubgoalTracker",
    "TermScores",
    "initial_heading",
    "nodes_within_lookahead",
    "relevant_moving",
    "warm_up",
]
