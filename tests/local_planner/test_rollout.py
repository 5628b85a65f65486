"""Rollout (Eq 4.1 integrated exactly): closed forms, collisions, and numba = reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from common.grid import OccupancyGrid
from common.obstacles import MovingObstacleEstimate
from services.local_planner.distance_field import build_clearance_field
from services.local_planner.rollout import (
    arc_poses,
    contact_times_reference,
    contact_times_s,
    pack_moving,
    pose_clearance_m,
    rollout,
    rollout_reference,
)

OPEN = build_clearance_field(OccupancyGrid(np.zeros((60, 60), dtype=np.bool_)), 2.0)
NO_MOVING = pack_moving([])


def test_straight_line_ends_where_the_closed_form_says() -> None:
    result = rollout(
        30.0, 30.0, 0.7, np.array([1.2]), np.array([0.0]), 0.1, 30, OPEN, NO_MOVING, 0.1
    )
    assert result.end_x_m[0] == pytest.approx(30.0 + 3.6 * math.cos(0.7), abs=1e-12)
    assert result.end_y_m[0] == pytest.approx(30.0 + 3.6 * math.sin(0.7), abs=1e-12)
    assert result.end_theta_rad[0] == 0.7
    assert not result.collided[0]
    assert result.free_arc_m[0] == math.inf


@pytest.mark.parametrize("n_steps", [1, 7, 30, 251])
def test_circle_matches_the_closed_form_arc(n_steps: int) -> None:
    v, w, theta0 = 0.5, 0.25, -0.4  # radius 2 m
    t = n_steps * 0.1
    result = rollout(
        30.0, 30.0, theta0, np.array([v]), np.array([w]), 0.1, n_steps, OPEN, NO_MOVING, 0.0
    )
    expected_x = 30.0 + v / w * (math.sin(theta0 + w * t) - math.sin(theta0))
    expected_y = 30.0 - v / w * (math.cos(theta0 + w * t) - math.cos(theta0))
    assert result.end_x_m[0] == pytest.approx(expected_x, abs=1e-12)
    assert result.end_y_m[0] == pytest.approx(expected_y, abs=1e-12)
    assert result.end_theta_rad[0] == pytest.approx(theta0 + w * t, abs=1e-12)


def test_display_poses_lie_on_the_same_arc_as_the_kernel() -> None:
    poses = arc_poses(30.0, 30.0, 0.3, 0.8, -0.3, 0.1, 30)
    assert poses.shape == (31, 3)
    assert tuple(poses[0]) == (30.0, 30.0, 0.3)
    result = rollout(
        30.0, 30.0, 0.3, np.array([0.8]), np.array([-0.3]), 0.1, 30, OPEN, NO_MOVING, 0.0
    )
    assert poses[-1, 0] == pytest.approx(result.end_x_m[0], abs=1e-12)
    assert poses[-1, 1] == pytest.approx(result.end_y_m[0], abs=1e-12)
    radius = 0.8 / 0.3
    centre = (30.0 + radius * math.sin(0.3), 30.0 - radius * math.cos(0.3))
    assert np.hypot(poses[:, 0] - centre[0], poses[:, 1] - centre[1]) == pytest.approx(radius)


def test_min_clearance_along_a_wall_is_the_exact_distance() -> None:
    blocked = np.zeros((10, 10), dtype=np.bool_)
    blocked[4, :] = True  # the row of squares y ∈ [5, 6]
    field = build_clearance_field(OccupancyGrid(blocked), 2.0)
    result = rollout(
        2.0, 4.3, 0.0, np.array([1.0]), np.array([0.0]), 0.1, 30, field, NO_MOVING, 0.1
    )
    assert result.min_clearance_m[0] == pytest.approx(0.7, abs=1e-12)
    assert not result.collided[0]


def test_a_wall_ahead_is_hit_and_the_free_arc_stops_before_it() -> None:
    blocked = np.zeros((10, 10), dtype=np.bool_)
    blocked[:, 5] = True  # squares x ∈ [5, 6]
    field = build_clearance_field(OccupancyGrid(blocked), 2.0)
    # from x = 3.0 at 1 m/s: pose k is at 3 + 0.1 k; clearance 2 − 0.1 k ≤ 0.15 first at k = 19
    result = rollout(
        3.0, 5.5, 0.0, np.array([1.0]), np.array([0.0]), 0.1, 30, field, NO_MOVING, 0.15
    )
    assert result.collided[0]
    assert result.free_arc_m[0] == pytest.approx(1.8)
    assert result.min_clearance_m[0] == pytest.approx(0.1)


def test_leaving_the_map_is_a_collision() -> None:
    field = build_clearance_field(OccupancyGrid(np.zeros((5, 5), dtype=np.bool_)), 2.0)
    # the edge is at x = 5: pose k = 5 (x ≈ 5.0) is the first within 0.05 m of it
    result = rollout(
        4.5, 2.5, 0.0, np.array([1.0]), np.array([0.0]), 0.1, 30, field, NO_MOVING, 0.05
    )
    assert result.collided[0]
    assert result.free_arc_m[0] == pytest.approx(0.4)


def test_moving_obstacles_are_predicted_at_constant_velocity() -> None:
    # A disc that is 3 m north now but drives south across the robot's straight path.
    disc = MovingObstacleEstimate(0, 32.0, 33.0, 0.0, -1.0, "disc", 0.3)
    square = MovingObstacleEstimate(1, 32.0, 33.0, 0.0, -1.0, "square", 0.3)
    for obstacle in (disc, square):
        moving = pack_moving([obstacle])
        assert pose_clearance_m(OPEN, moving, 32.0, 30.0, 0.0) == pytest.approx(2.0)
        assert pose_clearance_m(OPEN, moving, 32.0, 30.0, 3.0) == 0.0
        result = rollout(
            30.0, 30.0, 0.0, np.array([0.7]), np.array([0.0]), 0.1, 30, OPEN, moving, 0.1
        )
        assert result.collided[0]
        still = pack_moving([MovingObstacleEstimate(0, 32.0, 33.0, 0.0, 0.0, obstacle.shape, 0.3)])
        result = rollout(
            30.0, 30.0, 0.0, np.array([0.7]), np.array([0.0]), 0.1, 30, OPEN, still, 0.1
        )
        assert not result.collided[0]


def test_disc_and_square_distances_follow_their_shapes() -> None:
    disc = pack_moving([MovingObstacleEstimate(0, 30.0, 30.0, 0.0, 0.0, "disc", 0.5)])
    square = pack_moving([MovingObstacleEstimate(0, 30.0, 30.0, 0.0, 0.0, "square", 0.5)])
    assert pose_clearance_m(OPEN, disc, 31.5, 31.5) == pytest.approx(math.hypot(1.5, 1.5) - 0.5)
    assert pose_clearance_m(OPEN, square, 31.5, 31.5) == pytest.approx(math.hypot(1.0, 1.0))
    assert pose_clearance_m(OPEN, square, 30.2, 30.1) == 0.0


@pytest.mark.parametrize("seed", range(6))
def test_numba_kernel_equals_the_plain_python_reference(seed: int) -> None:
    rng = np.random.default_rng(seed)
    size = int(rng.integers(5, 25))
    grid = OccupancyGrid(rng.random((size, size)) < rng.uniform(0.0, 0.4), rng.choice([1.0, 0.5]))
    field = build_clearance_field(grid, float(rng.choice([0.5, 2.0, 4.0])))
    span = size * grid.cell_size_m
    moving = pack_moving(
        [
            MovingObstacleEstimate(
                i,
                float(rng.uniform(0, span)),
                float(rng.uniform(0, span)),
                float(rng.uniform(-0.5, 0.5)),
                float(rng.uniform(-0.5, 0.5)),
                "disc" if rng.random() < 0.5 else "square",
                float(rng.uniform(0.1, 0.8)),
            )
            for i in range(int(rng.integers(0, 5)))
        ]
    )
    n = 300
    v = rng.uniform(0.0, 1.5, n)
    w = rng.uniform(-0.35, 0.35, n)
    w[::10] = 0.0
    w[1::10] = 1e-12
    x0, y0 = rng.uniform(0, span, 2)
    args = (
        float(x0),
        float(y0),
        float(rng.uniform(-math.pi, math.pi)),
        v,
        w,
        0.1,
        30,
        field,
        moving,
    )
    collision_m = float(rng.uniform(0.0, 0.4))
    fast, slow = rollout(*args, collision_m), rollout_reference(*args, collision_m)
    assert np.array_equal(fast.collided, slow.collided)
    for name in ("end_x_m", "end_y_m", "end_theta_rad", "min_clearance_m", "free_arc_m"):
        np.testing.assert_allclose(getattr(fast, name), getattr(slow, name), rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_braking_plan_contact_kernel_equals_the_plain_python_reference(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    grid = OccupancyGrid(rng.random((16, 16)) < 0.2)
    field = build_clearance_field(grid, 2.0)
    moving = pack_moving(
        [
            MovingObstacleEstimate(
                i, float(rng.uniform(0, 16)), float(rng.uniform(0, 16)),
                float(rng.uniform(-0.5, 0.5)), float(rng.uniform(-0.5, 0.5)),
                "disc" if i % 2 else "square", float(rng.uniform(0.2, 0.6)),
            )
            for i in range(3)
        ]
    )  # fmt: skip
    v = rng.uniform(0.0, 1.5, 200)
    w = rng.uniform(-0.35, 0.35, 200)
    x0, y0 = rng.uniform(2, 14, 2)
    for hold in (0, 30):
        args = (float(x0), float(y0), 0.3, v, w, 0.1, hold, 90, 0.5, 0.9, field, moving, 0.1)
        fast, slow = contact_times_s(*args), contact_times_reference(*args)
        np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_vouched_held_poses_give_the_same_contact_times_for_the_rollouts_free_samples(
    seed: int,
) -> None:
    """Passive safety passes ``static_clear_steps`` for the samples its rollout found free:
    their contact times are the full test's (and the reference's), to the bit."""
    rng = np.random.default_rng(400 + seed)
    blocked = rng.random((16, 16)) < 0.2
    blocked[7:10, 7:10] = False  # the start's neighbourhood
    field = build_clearance_field(OccupancyGrid(blocked), 2.0)
    moving = pack_moving(
        [MovingObstacleEstimate(i, *map(float, rng.uniform(0, 16, 2)),
                                *map(float, rng.uniform(-0.5, 0.5, 2)), "disc", 0.3)
         for i in range(3)]
    )  # fmt: skip
    v = np.concatenate([rng.uniform(0.0, 1.0, 400), [0.0, 0.0]])
    w = np.concatenate([rng.uniform(-0.35, 0.35, 400), [0.0, 0.3]])
    x0, y0 = rng.uniform(7.6, 8.4, 2)
    free = ~rollout(float(x0), float(y0), 0.2, v, w, 0.1, 30, field, moving, 0.1).collided
    assert 20 < free.sum() < len(v) - 20  # both kinds, so the skip is on a real map
    args = (float(x0), float(y0), 0.2, v[free], w[free], 0.1, 30, 90, 0.5, 0.9, field, moving,
            0.1)  # fmt: skip
    vouched = contact_times_s(*args, static_clear_steps=30)
    assert np.array_equal(vouched, contact_times_s(*args))
    np.testing.assert_allclose(vouched, contact_times_reference(*args), rtol=0, atol=1e-9)


def test_vouched_held_poses_skip_their_map_queries() -> None:
    """The word is taken, not checked: a wall 1 m ahead is not seen in the vouched steps."""
    blocked = np.zeros((20, 20), dtype=np.bool_)
    blocked[:, 12] = True  # a wall from x = 12 m to 13 m
    field = build_clearance_field(OccupancyGrid(blocked), 2.0)
    args = (11.0, 10.0, 0.0, np.array([0.5]), np.array([0.0]), 0.1, 30, 90, 0.5, 0.9, field,
            NO_MOVING, 0.1)  # fmt: skip
    assert contact_times_s(*args)[0] == pytest.approx(1.8)
    assert contact_times_s(*args, static_clear_steps=30)[0] > 3.0  # found only while braking


def test_braking_plan_is_touched_when_an_obstacle_will_reach_the_stopping_point() -> None:
    field = build_clearance_field(OccupancyGrid(np.zeros((30, 30), dtype=bool)), 2.0)
    # A disc 3 m east on the robot's line, coming at 0.4 m/s: the window (3 s) is clear,
    # but the robot, braking after it, stands where the disc arrives a few seconds later.
    coming = pack_moving([MovingObstacleEstimate(0, 13.0, 15.0, -0.4, 0.0, "disc", 0.4)])
    still = contact_times_s(10.0, 15.0, 0.0, np.array([0.0]), np.array([0.0]), 0.1, 30, 90,
                            0.5, 0.9, field, coming, 0.1)  # fmt: skip
    assert 3.0 < still[0] < 9.0
    aside = contact_times_s(10.0, 13.0, 0.0, np.array([0.0]), np.array([0.0]), 0.1, 30, 90,
                            0.5, 0.9, field, coming, 0.1)  # fmt: skip
    assert np.isinf(aside[0])


@pytest.mark.parametrize("seed", range(3))
def test_ramping_plans_and_time_limited_predictions_match_the_reference(seed: int) -> None:
    rng = np.random.default_rng(200 + seed)
    field = build_clearance_field(OccupancyGrid(rng.random((16, 16)) < 0.15), 2.0)
    moving = pack_moving([MovingObstacleEstimate(0, 8.0, 8.0, 0.3, -0.2, "square", 0.4)])
    turned = moving.copy()
    turned[:, 2:4] *= -1.0
    turned[:, 6] = 3.0  # this prediction holds for 3 s only
    both = np.vstack([moving, turned])
    v = rng.uniform(0.0, 1.5, 100)
    w = rng.uniform(-0.35, 0.35, 100)
    for hold in (10, 30):
        args = (8.0, 5.0, 1.0, v, w, 0.1, hold, 90, 0.5, 0.35, field, both, 0.1)
        kwargs = {"start_vw": (0.2, -0.1), "accel_mps2": 0.2}
        fast = contact_times_s(*args, **kwargs)
        slow = contact_times_reference(*args, **kwargs)
        np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-9)


def test_a_ramping_plan_starts_from_the_current_velocity() -> None:
    field = build_clearance_field(OccupancyGrid(np.zeros((30, 30), dtype=bool)), 2.0)
    wall_free = pack_moving([])
    # From rest toward 1 m/s at 0.2 m/s² the robot covers 0.1 m in the first second,
    # not the 1 m a plan starting at 1 m/s would: a disc 0.6 m ahead is reached later.
    ahead = pack_moving([MovingObstacleEstimate(0, 10.7, 15.0, 0.0, 0.0, "disc", 0.1)])
    held = contact_times_s(10.0, 15.0, 0.0, np.array([1.0]), np.array([0.0]), 0.1, 30, 60,
                           0.5, 0.35, field, ahead, 0.1)  # fmt: skip
    ramped = contact_times_s(10.0, 15.0, 0.0, np.array([1.0]), np.array([0.0]), 0.1, 30, 60,
                             0.5, 0.35, field, ahead, 0.1, start_vw=(0.0, 0.0),
                             accel_mps2=0.2)  # fmt: skip
    assert held[0] == pytest.approx(0.55, abs=0.06)
    assert ramped[0] > 2.0
    free = contact_times_s(10.0, 15.0, 0.0, np.array([1.0]), np.array([0.0]), 0.1, 30, 60,
                           0.5, 0.35, field, wall_free, 0.1, start_vw=(0.0, 0.0),
                           accel_mps2=0.2)  # fmt: skip
    assert np.isinf(free[0])


@pytest.mark.parametrize("seed", range(4))
def test_time_windowed_legs_are_asked_only_when_they_hold_and_match_the_reference(
    seed: int,
) -> None:
    """Announced routes are many legs, each holding from one time to the next (columns 7
    and 6): the kernels look only at the legs of a pose's time (``rows_by_step``), with
    the reference's value, also for windows that begin or end exactly on a step."""
    rng = np.random.default_rng(300 + seed)
    field = build_clearance_field(OccupancyGrid(rng.random((20, 20)) < 0.1), 2.0)
    legs = []
    for leg in range(60):
        begins = float(rng.choice([0.0, 0.1 * int(rng.integers(0, 80)), rng.uniform(0, 8)]))
        lasts = float(rng.choice([0.1, 0.3, rng.uniform(0.05, 2.0), math.inf]))
        row = [*rng.uniform(2, 18, 2), *rng.uniform(-0.6, 0.6, 2), float(leg % 2),
               float(rng.uniform(0.2, 0.5)), begins + lasts, begins]  # fmt: skip
        legs.append(row)
    moving = np.array(legs, dtype=np.float64)
    v = rng.uniform(0.0, 1.5, 150)
    w = rng.uniform(-0.35, 0.35, 150)
    x0, y0 = rng.uniform(4, 16, 2)
    for growth in (0.0, 1.5):
        args = (float(x0), float(y0), 0.4, v, w, 0.1, 30, field, moving, 0.2, growth)
        fast, slow = rollout(*args), rollout_reference(*args)
        assert np.array_equal(fast.collided, slow.collided)
        np.testing.assert_allclose(fast.min_clearance_m, slow.min_clearance_m, atol=1e-9)
        np.testing.assert_allclose(fast.free_arc_m, slow.free_arc_m, atol=1e-9)
        for hold in (0, 30):
            plan = (float(x0), float(y0), 0.4, v, w, 0.1, hold, 90, 0.5, 0.9, field, moving,
                    0.2, growth)  # fmt: skip
            np.testing.assert_allclose(
                contact_times_s(*plan), contact_times_reference(*plan), rtol=0, atol=1e-9
            )
