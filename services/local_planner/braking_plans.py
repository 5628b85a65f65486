"""Braking plans: hold a command, brake to a stop, stand; when is such a plan first touched?

This is the test behind passive safety and the fallbacks of the DWA (beyond
the paper).  A *plan* (v, w, hold) holds (v, w) for ``hold`` rollout steps —
ramping toward it from the current velocity at the acceleration limits when
the plan starts elsewhere — then brakes both speeds to zero and stands for
``braking_plan.rest_horizon_s`` more.  Its first contact time is found by
:func:`services.local_planner.rollout.contact_times_s` against the known map
and the moving obstacles, predicted at their observed velocity and, for
``turn_back_horizon_s``, also turning back now (a back-and-forth route ends).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from common.robot import Pose, RobotLimits
from services.local_planner.config import BrakingPlanConfig, WindowConfig
from services.local_planner.distance_field import ClearanceField
from services.local_planner.rollout import contact_times_s


class Plan(NamedTuple):
    """Hold (v, w) for ``hold_steps`` rollout steps, then brake and stand."""

    v_mps: float
    w_rps: float
    hold_steps: int


def with_turn_back(moving: np.ndarray, horizon_s: float) -> np.ndarray:
    """The packed obstacles plus each sensed one (a row that holds from now on, not a leg
    of an announced route) turning back now, that prediction held ``horizon_s``."""
    if horizon_s <= 0.0 or moving.shape[0] == 0:
        return moving
    turned = moving[(moving[:, 7] == 0.0) & np.isinf(moving[:, 6])].copy()
    turned[:, 2:4] *= -1.0
    turned[:, 6] = np.minimum(turned[:, 6], horizon_s)
    return np.ascontiguousarray(np.vstack([moving, turned]))


class BrakingPlans:
    """First contact times of braking plans from one pose, for one control step."""

    def __init__(
        self,
        window: WindowConfig,
        braking: BrakingPlanConfig,
        limits: RobotLimits,
        pose: Pose,
        field: ClearanceField,
        moving: np.ndarray,
        collision_distance_m: float,
    ) -> None:
        self._window = window
        self._limits = limits
        self._pose = pose
        self._field = field
        self._moving = with_turn_back(moving, braking.turn_back_horizon_s)
        self._collision_m = collision_distance_m
        self._rest_steps = round(braking.rest_horizon_s / window.rollout_step_s)

    def contact_s(
        self,
        v_mps: np.ndarray,
        w_rps: np.ndarray,
        hold_steps: int | None = None,
        ramp: bool = False,
        rollout_clear: bool = False,
    ) -> np.ndarray:
        """First contact time of each sample's plan (inf: never touched).

        ``hold_steps`` None holds for the whole prediction window (a window
        sample's plan); with ``ramp`` the plan starts at the current velocity.
        ``rollout_clear`` says this step's rollout found every sample free over
        the window, so the held poses skip their (identical) map queries.
        """
        window, limits, pose = self._window, self._limits, self._pose
        hold = window.rollout_steps if hold_steps is None else hold_steps
        total = max(hold, window.rollout_steps) + self._rest_steps
        return contact_times_s(
            pose.x, pose.y, pose.theta, v_mps, w_rps, window.rollout_step_s, hold, total,
            limits.decel_mps2, limits.yaw_accel_rps2, self._field, self._moving,
            self._collision_m, 0.0,
            start_vw=(pose.v, pose.w) if ramp else None, accel_mps2=limits.accel_mps2,
            static_clear_steps=min(hold, window.rollout_steps) if rollout_clear else 0,
        )  # fmt: skip

    def brake_now_contact_s(self) -> float:
        """First contact time of braking right now from the current velocity."""
        pose = self._pose
        return float(self.contact_s(np.array([pose.v]), np.array([pose.w]), hold_steps=0)[0])

    def plan_contacts_s(self, plans: list[Plan]) -> np.ndarray:
        """First contact time of each plan, ramping from the current velocity."""
        contact = np.full(len(plans), np.inf)
        holds = np.array([plan.hold_steps for plan in plans], dtype=np.int64)
        v = np.array([plan.v_mps for plan in plans], dtype=np.float64)
        w = np.array([plan.w_rps for plan in plans], dtype=np.float64)
        for hold in np.unique(holds):
            group = np.flatnonzero(holds == hold)
            contact[group] = self.contact_s(v[group], w[group], hold_steps=int(hold), ramp=True)
        return contact
