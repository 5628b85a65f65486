"""Latency compensation: a command latched a period late is seen in the odometry, and the
planner plans from where the robot will be when its own command comes into force."""

from __future__ import annotations

import math

import numpy as np
import pytest

from common.messages import MovingObstacle, Odometry, SensedObstaclesMsg, Time
from common.robot import RobotLimits
from services.local_planner.latency import LatencyCompensation, sensed_ahead
from sim.kinematics import apply_limits, arc_poses

LIMITS = RobotLimits()
PERIOD_S = 0.1


def _odom(tick: int, x: float, y: float, theta: float, v: float, w: float) -> Odometry:
    return Odometry(stamp=Time.from_seconds(tick * PERIOD_S), tick=tick, x=x, y=y, theta=theta,
                    v=v, w=w)  # fmt: skip


def _base_step(odom: Odometry, command: tuple[float, float]) -> Odometry:
    """What the simulated base does in one period with ``command`` latched."""
    v, w = apply_limits(LIMITS, odom.v, odom.w, *command, PERIOD_S)
    xs, ys, thetas = arc_poses(odom.x, odom.y, odom.theta, v, w, np.array([PERIOD_S]))
    return _odom(odom.tick + 1, float(xs[0]), float(ys[0]), float(thetas[0]), v, w)


def test_an_odometry_that_came_after_the_last_command_is_planned_from_as_it_is() -> None:
    compensation = LatencyCompensation(LIMITS, PERIOD_S)
    first = _odom(10, 1.0, 2.0, 0.3, 0.6, 0.1)
    compensation.arrived(first, at_s=1.0)
    assert compensation.carried_forward(first) == (first, 0.0)  # nothing sent yet
    compensation.sent(10, 0.55, 0.0, at_s=1.03)
    on_time = _base_step(first, (0.55, 0.0))
    compensation.arrived(on_time, at_s=1.1)
    assert compensation.carried_forward(on_time) == (on_time, 0.0)
    assert compensation.lagging_ticks == 0


def test_a_command_that_went_out_after_the_next_odometry_is_carried_forward_through() -> None:
    compensation = LatencyCompensation(LIMITS, PERIOD_S)
    odom10 = _odom(10, 1.0, 2.0, 0.3, 0.6, 0.1)
    compensation.sent(9, 0.55, 0.0, at_s=1.02)  # the answer to tick 9, after tick 10 came
    compensation.arrived(odom10, at_s=1.0)
    ahead, lead_s = compensation.carried_forward(odom10)
    assert lead_s == pytest.approx(PERIOD_S)
    expected = _base_step(odom10, (0.55, 0.0))
    assert (ahead.x, ahead.y, ahead.theta, ahead.v, ahead.w) == pytest.approx(
        (expected.x, expected.y, expected.theta, expected.v, expected.w), abs=1e-12
    )
    assert ahead.tick == 10  # the command still answers tick 10
    assert ahead.stamp.sec + ahead.stamp.nsec * 1e-9 == pytest.approx(1.1)
    assert compensation.lagging_ticks == 1


def test_an_odometry_whose_arrival_is_unknown_is_left_as_it_is() -> None:
    compensation = LatencyCompensation(LIMITS, PERIOD_S)
    compensation.sent(9, 0.55, 0.0, at_s=1.02)
    odom = _odom(10, 1.0, 2.0, 0.3, 0.6, 0.1)
    assert compensation.carried_forward(odom) == (odom, 0.0)


def test_the_moving_obstacles_are_carried_forward_by_the_same_time() -> None:
    sensed = SensedObstaclesMsg(
        stamp=Time.from_seconds(1.0), tick=10, cells=[],
        moving=[MovingObstacle(id=3, x=4.0, y=5.0, vx=0.4, vy=-0.2, shape="disc", size_m=0.3)],
    )  # fmt: skip
    ahead = sensed_ahead(sensed, 0.2)
    assert (ahead.moving[0].x, ahead.moving[0].y) == pytest.approx((4.08, 4.96))
    assert sensed_ahead(sensed, 0.0) is sensed


def _stop_distance_m(compensate: bool) -> float:
    """A robot at full speed told to brake as hard as it can, by a planner that asks one
    deceleration step below the velocity it plans from, on a base that latches every
    command a period late (each answer goes out after the next odometry came)."""
    compensation = LatencyCompensation(LIMITS, PERIOD_S)
    odom = _odom(0, 0.0, 0.0, 0.0, LIMITS.max_speed_mps, 0.0)
    held = (odom.v, 0.0)
    for _ in range(200):
        compensation.arrived(odom, at_s=odom.tick)
        planned = compensation.carried_forward(odom)[0] if compensate else odom
        command = (max(planned.v - LIMITS.decel_mps2 * PERIOD_S, 0.0), 0.0)
        compensation.sent(odom.tick, *command, at_s=odom.tick + 1.5)
        odom, held = _base_step(odom, held), command
        if odom.v == 0.0:
            break
    return math.hypot(odom.x, odom.y)


def test_braking_on_a_late_base_stops_where_braking_can_only_when_compensated() -> None:
    ideal_m = LIMITS.max_speed_mps**2 / (2.0 * LIMITS.decel_mps2)
    late_m = _stop_distance_m(compensate=False)
    compensated_m = _stop_distance_m(compensate=True)
    assert late_m > 1.8 * ideal_m  # half the deceleration: twice the distance
    assert compensated_m < ideal_m + LIMITS.max_speed_mps * PERIOD_S + 0.05  # a period late


def test_the_odometry_tells_a_late_command_even_when_the_clock_does_not() -> None:
    """On a starved machine the odometry can itself come late (it waited in the hub), after
    the answer to the tick before went out: its velocity still shows which command the base
    latched."""
    compensation = LatencyCompensation(LIMITS, PERIOD_S)
    odom9 = _odom(9, 1.0, 2.0, 0.3, 0.6, 0.1)
    compensation.arrived(odom9, at_s=0.9)
    compensation.sent(8, 0.6, 0.1, at_s=0.85)
    compensation.sent(9, 0.55, 0.0, at_s=0.99)
    odom10 = _base_step(odom9, (0.6, 0.1))  # the base latched the answer to tick 8
    compensation.arrived(odom10, at_s=1.05)  # after the answer to tick 9 went out
    ahead, lead_s = compensation.carried_forward(odom10)
    assert lead_s == pytest.approx(PERIOD_S) and ahead.v == pytest.approx(0.55)
    # the same command twice explains either way: the verdict of the tick before holds
    compensation.sent(10, 0.55, 0.0, at_s=1.2)
    odom11 = _base_step(odom10, (0.55, 0.0))
    compensation.arrived(odom11, at_s=1.15)
    assert compensation.carried_forward(odom11)[1] == pytest.approx(PERIOD_S)
    # and a velocity only the newest answer explains: on time again
    compensation.sent(11, 0.5, 0.0, at_s=1.18)
    odom12 = _base_step(odom11, (0.5, 0.0))
    compensation.arrived(odom12, at_s=1.3)
    assert compensation.carried_forward(odom12) == (odom12, 0.0)
