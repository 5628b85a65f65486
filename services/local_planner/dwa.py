"""The dynamic window approach, traditional (section 4.1) and improved (section 4.2).

One control step, in the order of the paper:

1. the window V_r ∩ V_a around the current velocity and its (v, w) samples (Eq 4.2);
2. the rollout of every sample over the prediction window (Eq 4.1), with
   clearance against the known map and the predicted moving obstacles;
3. rejection: a trajectory that collides anywhere in the window, or fails V_b
   (Eq 4.2), is removed;
4. evaluation of the survivors, G = Σ c_i · π(term_i) (Eq 4.3 / 4.7), and the
   maximum is the command.  If nothing survives the command is maximum braking
   (``DWAResult.admissible`` is False: the named "no valid control" case).

What the caller tracks (decisions stated here, used by the services):

* improved DWA: ``target_xy`` is the current sub-goal of the *pruned* path
  (a :class:`SubgoalTracker` on it), the initial heading is Eq 4.4
  (:func:`initial_heading`), and ``path_nodes_xy`` are the nodes of the
  unpruned global path not yet reached (``SubgoalTracker.nodes_ahead()`` of a
  tracker on the unpruned path), for δ_g;
* traditional DWA: ``target_xy`` is the current node of the *unpruned* global
  cell path, tracked node by node, from a fixed initial heading; δ_t and δ_g are
  off (c4 = c5 = 0), so ``path_nodes_xy`` is ignored.

δ_t (Eq 4.5) measures the distance to the same ``target_xy`` the heading term
aims at.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from common.grid import OccupancyGrid
from common.obstacles import MovingObstacleEstimate
from common.robot import Pose, RobotLimits
from services.local_planner.config import MOVING_WAY_CAP_M, DWAConfig
from services.local_planner.critics import (
    clearance_critic,
    global_path_critic,
    heading_critic,
    moving_way_critic,
    normalise,
    target_distance_critic,
    velocity_critic,
)
from services.local_planner.distance_field import ClearanceField, build_clearance_field
from services.local_planner.rollout import (
    MOVING_SHAPE_DISC,
    Rollout,
    RolloutFn,
    arc_poses,
    contact_times_s,
    pack_moving,
    pose_clearance_m,
    ramp_step,
    rollout,
)
from services.local_planner.window import (
    braking_admissible,
    braking_command,
    dynamic_window,
    sample_velocities,
)

COLLISION_COURSE_POLICY = "delay contact"
"""Decision (a moving obstacle on a collision course): a command is admissible
only if braking right after it is not run into (:func:`contact_times_s`, over
the window plus ``rest_threat_horizon_s``).  When no command is, and braking
now would be hit too (the obstacle drives into the robot), braking is no
escape: the robot takes the sample whose braking plan is touched latest —
it moves out of the obstacle's way — with the most room; otherwise it brakes."""

ESCAPE_V_SAMPLES = 7
ESCAPE_W_SAMPLES = 9
ESCAPE_HOLDS_S = (1.0, 2.0, 3.0)
"""The escape search (see :meth:`DWAPlanner._escape_plan_grid`): 7 × 9 target
velocities over the whole (v, w) range, each held 1, 2 or 3 s: 189 plans,
only evaluated when nothing in the window is safe."""

TERM_NAMES = (
    "heading", "clearance", "velocity", "target_distance", "global_path", "moving_way",
)  # fmt: skip


@dataclass(frozen=True)
class TermScores:
    """One value per evaluation term of Eq 4.7 (0 for a term whose weight is 0)."""

    heading: float = 0.0
    clearance: float = 0.0
    velocity: float = 0.0
    target_distance: float = 0.0
    global_path: float = 0.0
    moving_way: float = 0.0


@dataclass(frozen=True, eq=False)
class DWAResult:
    """The outcome of one DWA step.

    ``admissible`` False means no sampled trajectory survived; ``v_mps`` /
    ``w_rps`` are then the maximum-braking command and the scores are zeros.
    ``trajectory`` is the (steps + 1, 3) array of predicted poses (x, y, θ) of
    the command, for display.  ``raw_scores`` are the chosen sample's critic
    values, ``normalised_scores`` the same after π, and ``total_score`` is
    Σ c_i · normalised_i.
    """

    v_mps: float
    w_rps: float
    admissible: bool
    trajectory: np.ndarray
    samples_evaluated: int
    admissible_count: int
    raw_scores: TermScores
    normalised_scores: TermScores
    total_score: float
    collision_distance_m: float
    evasive: bool = False
    """True when no trajectory was free over the window but stopping would be
    hit by a moving obstacle, so the command is the best evasion instead."""
    threatened: bool = False
    """True when braking right after this command would be run into by a
    moving obstacle (the command is not passively safe)."""
    continued: bool = False
    """True when the command follows a remembered or searched braking plan
    rather than a window sample (see :meth:`DWAPlanner._commit` and
    :meth:`DWAPlanner._escape_plan_grid`)."""


def initial_heading(
    start_xy_m: tuple[float, float], first_subgoal_xy_m: tuple[float, float]
) -> float:
    """Eq 4.4: the heading from the start to the first sub-goal, φ = atan2(y1 − ys, x1 − xs)."""
    return math.atan2(first_subgoal_xy_m[1] - start_xy_m[1], first_subgoal_xy_m[0] - start_xy_m[0])


class SubgoalTracker:
    """Which node of a path the robot is heading for.

    The current node advances when the robot is within ``acceptance_radius_m``
    of it, or has passed it: its projection onto the segment leading into the
    node (for the first node, the segment leaving it) lies beyond the node.
    The last node is never passed this way; the caller decides when the goal
    is reached.
    """

    def __init__(self, nodes_xy_m: np.ndarray, acceptance_radius_m: float) -> None:
        nodes = np.asarray(nodes_xy_m, dtype=np.float64).reshape(-1, 2)
        if nodes.shape[0] == 0:
            raise ValueError("a SubgoalTracker needs at least one node")
        self._nodes = nodes
        self._radius_m = float(acceptance_radius_m)
        self._index = 0

    @property
    def index(self) -> int:
        return self._index

    @property
    def current_xy_m(self) -> tuple[float, float]:
        node = self._nodes[self._index]
        return (float(node[0]), float(node[1]))

    @property
    def is_final(self) -> bool:
        return self._index == self._nodes.shape[0] - 1

    def nodes_ahead(self) -> np.ndarray:
        """The nodes from the current one to the end (a view)."""
        return self._nodes[self._index :]

    def _reached_or_passed(self, x_m: float, y_m: float) -> bool:
        node = self._nodes[self._index]
        if math.hypot(x_m - node[0], y_m - node[1]) <= self._radius_m:
            return True
        if self._nodes.shape[0] == 1:
            return False
        # beyond the node along the segment into it (the first node: the one leaving it)
        i = self._index
        along = self._nodes[1] - node if i == 0 else node - self._nodes[i - 1]
        return float(np.dot((x_m - node[0], y_m - node[1]), along)) > 0.0

    def update(self, x_m: float, y_m: float) -> int:
        """Advance past every reached or passed node; returns the current index."""
        while not self.is_final and self._reached_or_passed(x_m, y_m):
            self._index += 1
        return self._index


def nodes_within_lookahead(path_nodes_xy_m: np.ndarray, lookahead_m: float) -> np.ndarray:
    """The leading nodes whose distance along the path from the first node is ≤ ``lookahead_m``."""
    nodes = np.asarray(path_nodes_xy_m, dtype=np.float64).reshape(-1, 2)
    if nodes.shape[0] <= 1:
        return nodes
    along_m = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(nodes, axis=0).T))))
    return nodes[along_m <= lookahead_m]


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


class DWAPlanner:
    """One DWA variant for one robot; :meth:`compute_velocity_command` is a control step.

    The clearance field of the known grid is cached by grid identity: the grid
    object changes only when sensed cells are added, so a step normally costs
    the rollout only.  ``rollout_fn`` selects the rollout implementation (the
    numba kernel; the plain-Python reference for benchmarks and tests).
    """

    def __init__(
        self, config: DWAConfig, limits: RobotLimits, rollout_fn: RolloutFn = rollout
    ) -> None:
        self.config = config
        self.limits = limits
        self._rollout_fn = rollout_fn
        self._field_grid: OccupancyGrid | None = None
        self._field: ClearanceField | None = None
        self._commitment: tuple[float, float, int] | None = None
        """(v, w, hold steps left) of the last passively safe braking plan."""
        self._pending_plan: tuple[float, float, int] | None = None
        self._escape_plans = self._escape_plan_grid()

    def clearance_field(self, grid: OccupancyGrid) -> ClearanceField:
        """The (cached) clearance field of ``grid``."""
        if self._field is None or self._field_grid is not grid:
            horizon_m = max(
                self.config.clearance_cap_m, self.limits.radius_m + self.config.safety_margin_m
            )
            self._field = build_clearance_field(grid, horizon_m)
            self._field_grid = grid
        return self._field

    def collision_distance_m(self, current_clearance_m: float) -> float:
        """Clearance at or below which a pose collides: robot radius + safety margin.

        Decision: if the robot is already inside its margin (a cell sensed late,
        a moving obstacle closing in) but not touching, the margin shrinks to
        half of the slack it has left, so it can still drive out instead of
        braking forever; contact itself (clearance ≤ radius) is never accepted.
        """
        radius_m = self.limits.radius_m
        distance_m = radius_m + self.config.safety_margin_m
        if radius_m < current_clearance_m <= distance_m:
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
    ) -> DWAResult:
        """The command (v, w) for the next control period.

        ``pose`` carries the current velocity (v, w).  ``target_xy`` is what the
        heading term and δ_t aim at; ``path_nodes_xy`` (n, 2) are the global-path
        nodes ahead of the robot, for δ_g (see the module docstring).
        ``max_speed_mps`` drops the samples faster than it (never the window's
        slowest speed): 0 turns the robot toward the target while braking,
        then in place (the navigator's rotate-in-place, see its docstring).
        Safety outranks the cap: when every capped command leaves the robot in
        a moving obstacle's way and an uncapped one does not, the cap is lifted.
        """
        args = (pose, known_blocked_grid, moving, target_xy, path_nodes_xy, goal_xy)
        result = self._command(*args, max_speed_mps)
        if max_speed_mps is not None and result.threatened:
            uncapped = self._command(*args, None)
            if not uncapped.threatened:
                result = uncapped
        if result.threatened or not result.admissible:
            field = self.clearance_field(known_blocked_grid)
            packed = pack_moving(moving)
            collision_m = result.collision_distance_m
            plans = [self._commitment] if self._commitment is not None else []
            if result.threatened:
                plans += self._escape_plans
            contact = self._plan_contacts(pose, field, packed, collision_m, plans)
            if contact.size:
                best = int(np.argmax(contact))  # the first never-touched plan, else the latest
                # a never-touched plan always beats braking; a merely later contact
                # only when a moving obstacle is the threat (a wall is not outrun)
                later = result.threatened and contact[best] > self._plan_contact_s(
                    pose, field, packed, np.array([result.v_mps]), np.array([result.w_rps]),
                    collision_m, hold_steps=0 if not result.admissible else None, ramp=True,
                )[0]  # fmt: skip
                if math.isinf(contact[best]) or later:
                    result = self._plan_result(
                        pose, plans[best], collision_m, result.samples_evaluated,
                        threatened=not math.isinf(contact[best]),
                    )  # fmt: skip
        self._commit(result)
        return result

    def _escape_plan_grid(self) -> list[tuple[float, float, int]]:
        """Plans (v, w, hold steps) over the whole velocity space, for an escape.

        Decision (beyond the paper): when no sample of the dynamic window is
        passively safe and braking would be run into, the robot looks for a
        way out that the window cannot express — speeding up toward any (v, w)
        at the acceleration limits, holding it for 1, 2 or 3 s, then braking
        (``ESCAPE_*``).  Shorter holds come first: the least committing plan.
        """
        limits = self.limits
        steps_per_s = round(1.0 / self.config.rollout_step_s)
        v_low, w_max = max(0.0, limits.min_speed_mps), limits.max_yaw_rate_rps
        v_targets = np.linspace(v_low, limits.max_speed_mps, ESCAPE_V_SAMPLES)
        w_targets = np.linspace(-w_max, w_max, ESCAPE_W_SAMPLES)
        return [
            (float(v), float(w), round(hold_s * steps_per_s))
            for hold_s in ESCAPE_HOLDS_S
            for v in v_targets[::-1]
            for w in w_targets
        ]

    def _plan_contacts(
        self,
        pose: Pose,
        field: ClearanceField,
        packed: np.ndarray,
        collision_m: float,
        plans: list[tuple[float, float, int]],
    ) -> np.ndarray:
        """First contact time of each plan (v, w, hold), ramping from the current velocity."""
        contact = np.full(len(plans), math.inf)
        holds = np.array([h for _, _, h in plans], dtype=np.int64)
        v = np.array([p[0] for p in plans], dtype=np.float64)
        w = np.array([p[1] for p in plans], dtype=np.float64)
        for hold in np.unique(holds):
            group = np.flatnonzero(holds == hold)
            contact[group] = self._plan_contact_s(
                pose, field, packed, v[group], w[group], collision_m, hold_steps=int(hold),
                ramp=True,
            )  # fmt: skip
        return contact

    def _plan_result(
        self,
        pose: Pose,
        plan: tuple[float, float, int],
        collision_m: float,
        samples: int,
        threatened: bool,
    ) -> DWAResult:
        """The first command of a ramping plan (see :meth:`_escape_plan_grid`)."""
        cfg, limits = self.config, self.limits
        dt = cfg.control_period_s
        v_target, w_target, _ = plan
        v = ramp_step(pose.v, v_target, limits.accel_mps2 * dt, limits.decel_mps2 * dt)
        w = ramp_step(pose.w, w_target, limits.yaw_accel_rps2 * dt, limits.yaw_accel_rps2 * dt)
        self._pending_plan = plan
        return replace(
            self._unscored_result(pose, v, w, samples, collision_m),
            admissible=True, evasive=threatened, threatened=threatened, continued=True,
        )  # fmt: skip

    def _commit(self, result: DWAResult) -> None:
        """Remember the braking plan that made ``result`` passively safe.

        A sample was safe because holding it for the window and then braking
        is not run into.  One period later the robot is on that plan, but the
        new samples hold for a whole window *from now*, a different plan, and
        toward a wall each of them may be unsafe.  The rest of the old plan
        (one period less of holding, then braking) is checked again against
        the current prediction and followed when no new sample is safe.
        """
        steps = max(1, round(self.config.control_period_s / self.config.rollout_step_s))
        if result.continued and not result.threatened and self._pending_plan is not None:
            v, w, hold = self._pending_plan
            self._commitment = (v, w, hold - steps) if hold > steps else None
        elif result.admissible and not result.threatened and not result.evasive:
            self._commitment = (result.v_mps, result.w_rps, self.config.rollout_steps - steps)
        else:
            self._commitment = None
        self._pending_plan = None

    def _command(
        self,
        pose: Pose,
        known_blocked_grid: OccupancyGrid,
        moving: Sequence[MovingObstacleEstimate],
        target_xy: tuple[float, float],
        path_nodes_xy: np.ndarray | None,
        goal_xy: tuple[float, float] | None,
        max_speed_mps: float | None,
    ) -> DWAResult:
        cfg, limits = self.config, self.limits
        field = self.clearance_field(known_blocked_grid)
        window = dynamic_window(pose.v, pose.w, limits, cfg.control_period_s)
        v_mps, w_rps = sample_velocities(
            window, cfg.v_samples, cfg.w_samples, pose.v, pose.w, limits, cfg.control_period_s
        )
        reach_m = float(np.abs(v_mps).max()) * cfg.prediction_window_s
        packed = relevant_moving(
            pack_moving(moving),
            pose.x,
            pose.y,
            reach_m,
            cfg.prediction_window_s + cfg.prediction_growth_horizon_s,
            field.horizon_m,
        )
        collision_m = self.collision_distance_m(pose_clearance_m(field, packed, pose.x, pose.y))
        if max_speed_mps is not None:
            keep = v_mps <= max(float(max_speed_mps), float(v_mps.min())) + 1e-12
            v_mps, w_rps = v_mps[keep], w_rps[keep]
        # Grown prediction first (PREDICTION_GROWTH_HORIZON_S), then the plain
        # constant-velocity one; a collision under the one used always rejects.
        growths = (cfg.prediction_growth_horizon_s, 0.0) if packed.shape[0] else (0.0,)
        for growth_s in dict.fromkeys(growths):
            trajectories = self._rollout_fn(
                pose.x,
                pose.y,
                pose.theta,
                v_mps,
                w_rps,
                cfg.rollout_step_s,
                cfg.rollout_steps,
                field,
                packed,
                collision_m,
                growth_s,
            )
            admissible = ~trajectories.collided & braking_admissible(
                v_mps, w_rps, trajectories.free_arc_m, limits
            )
            candidates = np.flatnonzero(admissible)
            if candidates.size:
                break
        delaying = threatened = False
        if packed.shape[0]:
            # Passive safety first: prefer commands after which braking is not run into.
            # the admissible samples first: the others only matter when none is safe
            contact_s = self._plan_contact_s(
                pose, field, packed, v_mps[candidates], w_rps[candidates], collision_m
            )
            safe = candidates[np.isinf(contact_s)]
            if safe.size:
                candidates = safe
            else:
                brake_now_s = self._plan_contact_s(
                    pose, field, packed, np.array([pose.v]), np.array([pose.w]), collision_m,
                    hold_steps=0,
                )[0]  # fmt: skip
                threatened = math.isfinite(brake_now_s)
                if not threatened:
                    candidates = candidates[:0]  # stopping is safe: brake
                else:  # stopping is no escape: delay the contact longest (out of the way)
                    contact_s = self._plan_contact_s(pose, field, packed, v_mps, w_rps, collision_m)
                    latest = float(contact_s.max())
                    if latest > brake_now_s:
                        candidates = np.flatnonzero(contact_s >= latest - 1e-9)
                        delaying = True
        if candidates.size == 0:
            return replace(
                self._braking_result(pose, v_mps.size, collision_m), threatened=threatened
            )

        raw = self._raw_terms(
            trajectories, v_mps, candidates, target_xy, path_nodes_xy, goal_xy or target_xy,
            packed,
        )  # fmt: skip
        weights = cfg.weights()
        if delaying:  # among the latest-contact samples, the most room decides
            raw = {"clearance": trajectories.min_clearance_m[candidates]}
            weights = {"clearance": 1.0}
        evasive = delaying
        normalised = {name: normalise(scores) for name, scores in raw.items()}
        total = sum(weights[name] * normalised[name] for name in raw)
        best = int(np.argmax(total))
        chosen = int(candidates[best])
        return DWAResult(
            v_mps=float(v_mps[chosen]),
            w_rps=float(w_rps[chosen]),
            admissible=True,
            trajectory=self._poses(pose, float(v_mps[chosen]), float(w_rps[chosen])),
            samples_evaluated=int(v_mps.size),
            admissible_count=int(candidates.size),
            raw_scores=TermScores(**{name: float(s[best]) for name, s in raw.items()}),
            normalised_scores=TermScores(
                **{name: float(s[best]) for name, s in normalised.items()}
            ),
            total_score=float(total[best]),
            collision_distance_m=collision_m,
            evasive=evasive,
            threatened=threatened,
        )

    def _plan_contact_s(
        self,
        pose: Pose,
        field: ClearanceField,
        packed: np.ndarray,
        v_mps: np.ndarray,
        w_rps: np.ndarray,
        collision_m: float,
        hold_steps: int | None = None,
        ramp: bool = False,
    ) -> np.ndarray:
        """First contact time of each sample's braking plan (see :func:`contact_times_s`);
        with ``ramp`` the plan speeds up from the current velocity."""
        cfg, limits = self.config, self.limits
        if cfg.turn_back_horizon_s > 0.0 and packed.shape[0]:
            turned = packed.copy()  # each obstacle also turning back now (TURN_BACK_HORIZON_S)
            turned[:, 2:4] *= -1.0
            turned[:, 6] = np.minimum(turned[:, 6], cfg.turn_back_horizon_s)
            packed = np.ascontiguousarray(np.vstack([packed, turned]))
        hold = cfg.rollout_steps if hold_steps is None else hold_steps
        rest = round(cfg.rest_threat_horizon_s / cfg.rollout_step_s)
        total = max(hold, cfg.rollout_steps) + rest
        return contact_times_s(
            pose.x, pose.y, pose.theta, v_mps, w_rps, cfg.rollout_step_s, hold, total,
            limits.decel_mps2, limits.yaw_accel_rps2, field, packed, collision_m, 0.0,
            start_vw=(pose.v, pose.w) if ramp else None, accel_mps2=limits.accel_mps2,
        )  # fmt: skip

    def _raw_terms(
        self,
        trajectories: Rollout,
        v_mps: np.ndarray,
        candidates: np.ndarray,
        target_xy: tuple[float, float],
        path_nodes_xy: np.ndarray | None,
        goal_xy: tuple[float, float],
        packed: np.ndarray,
    ) -> dict[str, np.ndarray]:
        """Raw critic scores over the admissible candidates, for the terms with weight > 0."""
        cfg = self.config
        end_x = trajectories.end_x_m[candidates]
        end_y = trajectories.end_y_m[candidates]
        critics = {
            "heading": lambda: heading_critic(
                end_x, end_y, trajectories.end_theta_rad[candidates], target_xy
            ),
            "clearance": lambda: clearance_critic(
                trajectories.min_clearance_m[candidates], cfg.clearance_cap_m
            ),
            "velocity": lambda: velocity_critic(v_mps[candidates]),
            "target_distance": lambda: target_distance_critic(end_x, end_y, goal_xy),
            "global_path": lambda: global_path_critic(
                end_x,
                end_y,
                nodes_within_lookahead(
                    np.empty((0, 2)) if path_nodes_xy is None else path_nodes_xy,
                    cfg.global_path_lookahead_m,
                ),
            ),
        }
        critics["moving_way"] = lambda: moving_way_critic(
            end_x, end_y, packed, cfg.prediction_window_s, cfg.rest_threat_horizon_s,
            MOVING_WAY_CAP_M,
        )  # fmt: skip
        weights = cfg.weights()
        return {
            name: critic()
            for name, critic in critics.items()
            if weights[name] > 0.0 and (name != "moving_way" or packed.shape[0])
        }

    def _poses(self, pose: Pose, v_mps: float, w_rps: float) -> np.ndarray:
        cfg = self.config
        return arc_poses(
            pose.x, pose.y, pose.theta, v_mps, w_rps, cfg.rollout_step_s, cfg.rollout_steps
        )

    def _braking_result(self, pose: Pose, samples: int, collision_m: float) -> DWAResult:
        v_mps, w_rps = braking_command(pose.v, pose.w, self.limits, self.config.control_period_s)
        return self._unscored_result(pose, v_mps, w_rps, samples, collision_m)

    def _unscored_result(
        self, pose: Pose, v_mps: float, w_rps: float, samples: int, collision_m: float
    ) -> DWAResult:
        """A command no critic chose (braking, a kept or searched plan): zero scores."""
        return DWAResult(
            v_mps=v_mps,
            w_rps=w_rps,
            admissible=False,
            trajectory=self._poses(pose, v_mps, w_rps),
            samples_evaluated=samples,
            admissible_count=0,
            raw_scores=TermScores(),
            normalised_scores=TermScores(),
            total_score=0.0,
            collision_distance_m=collision_m,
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
    planner = DWAPlanner(DWAConfig.improved(), RobotLimits())
    pose = Pose(0.5, 0.5, 0.0, 0.2, 0.0)
    planner.compute_velocity_command(pose, grid, moving, (3.5, 0.5), np.array([[3.5, 0.5]]))
