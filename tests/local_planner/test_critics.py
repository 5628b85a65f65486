"""Each evaluation term on hand cases (Eq 4.3, 4.5, 4.6) and the normalisation π."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.local_planner.critics import (
    clearance_critic,
    global_path_critic,
    heading_critic,
    normalise,
    target_distance_critic,
    velocity_critic,
)


def test_heading_is_pi_when_the_end_pose_points_at_the_target() -> None:
    scores = heading_critic(
        np.array([0.0, 0.0, 0.0]),
        np.array([0.0, 0.0, 0.0]),
        np.array([math.pi / 4, 0.0, -3 * math.pi / 4]),
        (1.0, 1.0),
    )
    assert scores == pytest.approx([math.pi, 3 * math.pi / 4, 0.0])
    assert int(np.argmax(scores)) == 0


def test_heading_deviation_wraps_around_pi() -> None:
    # target straight west; headings just either side of ±π are both 0.01 rad off
    scores = heading_critic(
        np.zeros(2), np.zeros(2), np.array([math.pi - 0.01, -math.pi + 0.01]), (-1.0, 0.0)
    )
    assert scores == pytest.approx([math.pi - 0.01, math.pi - 0.01])


def test_clearance_counts_up_to_the_cap_only() -> None:
    assert clearance_critic(np.array([0.3, 1.9, 2.5, np.inf]), 2.0).tolist() == [0.3, 1.9, 2.0, 2.0]


def test_velocity_prefers_faster() -> None:
    assert velocity_critic(np.array([0.2, 0.9])).tolist() == [0.2, 0.9]


def test_target_distance_prefers_the_trajectory_ending_nearer_the_target() -> None:
    scores = target_distance_critic(np.array([1.0, 4.0]), np.array([0.0, 4.0]), (4.0, 0.0))
    assert scores == pytest.approx([-3.0, -4.0])
    assert int(np.argmax(scores)) == 0


def test_global_path_uses_the_nearest_node_ahead_for_each_end_point() -> None:
    nodes = np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 1.0]])
    scores = global_path_critic(np.array([2.0, 3.0, 0.0]), np.array([0.5, 1.0, 3.0]), nodes)
    assert scores == pytest.approx([-0.5, 0.0, -math.hypot(1.0, 3.0)])


def test_global_path_without_nodes_is_neutral() -> None:
    assert global_path_critic(np.ones(3), np.ones(3), np.empty((0, 2))).tolist() == [0, 0, 0]


def test_normalise_maps_each_term_onto_zero_to_one() -> None:
    assert normalise(np.array([2.0, 4.0, 3.0])).tolist() == [0.0, 1.0, 0.5]
    assert normalise(np.array([-3.0, -1.0])).tolist() == [0.0, 1.0]


def test_normalise_gives_all_ones_when_the_term_cannot_tell_candidates_apart() -> None:
    assert normalise(np.array([2.0, 2.0, 2.0])).tolist() == [1.0, 1.0, 1.0]
    assert normalise(np.array([7.0])).tolist() == [1.0]
    assert normalise(np.array([])).size == 0


def test_moving_way_scores_the_way_ahead_of_an_obstacle_only() -> None:
    from services.local_planner.critics import moving_way_critic

    # A disc at (10, 5) moving east at 0.4 m/s: its way is y = 5 from x = 10 to 13.6 (9 s).
    moving = np.array([[10.0, 5.0, 0.4, 0.0, 0.0, 0.4]])
    end_x = np.array([12.0, 12.0, 14.0, 8.0, 12.0])
    end_y = np.array([5.0, 5.8, 5.1, 5.0, 9.0])
    scores = moving_way_critic(end_x, end_y, moving, 3.0, 6.0, 1.5)
    assert scores[0] == pytest.approx(-0.4)  # on its way: inside its size
    assert scores[1] == pytest.approx(0.4)  # 0.8 m beside its way, less its radius
    assert scores[2] == pytest.approx(np.hypot(0.4, 0.1) - 0.4)  # past the end of its way
    assert scores[3] == pytest.approx(1.5)  # behind it: not its way (capped)
    assert scores[4] == pytest.approx(1.5)  # capped
    standing = np.array([[10.0, 5.0, 0.0, 0.0, 0.0, 0.4]])
    assert np.all(moving_way_critic(end_x, end_y, standing, 3.0, 6.0, 1.5) == 1.5)


def test_each_critic_plugin_scores_its_term_on_the_batch_after_prepare() -> None:
    import dataclasses

    from common.obstacles import MovingObstacleEstimate
    from common.robot import Pose
    from services.local_planner.config import PlannerConfig
    from services.local_planner.critics import (
        StepContext,
        TrajectoryBatch,
        build_critics,
        moving_way_critic,
    )
    from services.local_planner.rollout import MOVING_COLUMNS, Rollout, pack_moving

    rolled = Rollout(
        end_x_m=np.array([1.0, 2.0, 9.0, 3.0]),
        end_y_m=np.array([0.5, 0.0, 9.0, -0.5]),
        end_theta_rad=np.array([0.3, 0.0, 9.0, -0.3]),
        min_clearance_m=np.array([0.4, 2.5, 0.0, 1.0]),
        free_arc_m=np.full(4, np.inf),
        collided=np.array([False, False, True, False]),
    )
    v, w = np.array([0.2, 0.8, 9.0, 1.2]), np.array([0.1, 0.0, 9.0, -0.1])
    batch = TrajectoryBatch(v, w, rolled, np.array([0, 1, 3]))  # sample 2 collided
    assert batch.v_mps.tolist() == [0.2, 0.8, 1.2] and len(batch.subset(v[[0, 1, 3]] > 0.5)) == 2
    nodes = np.array([[2.0, 1.0], [4.0, 1.0]])
    step = StepContext(
        pose=Pose(0.0, 0.0, 0.0),
        field=None,  # type: ignore[arg-type]  # no critic reads the map
        moving=np.empty((0, MOVING_COLUMNS)),
        collision_distance_m=0.1,
        target_xy=(5.0, 1.0),
        target_distance_xy=(5.0, 1.0),
        path_nodes_xy=nodes,
        plans=None,  # type: ignore[arg-type]
    )
    critics = {critic.name: critic for critic in build_critics(PlannerConfig.improved())}
    for critic in critics.values():
        critic.prepare(step)
    ends = (batch.end_x_m, batch.end_y_m)
    expected = {
        "heading": heading_critic(*ends, batch.end_theta_rad, (5.0, 1.0)),
        "clearance": clearance_critic(batch.min_clearance_m, 2.0),
        "velocity": velocity_critic(batch.v_mps),
        "target_distance": target_distance_critic(*ends, (5.0, 1.0)),
        "global_path": global_path_critic(*ends, nodes),
    }
    for name, scores in expected.items():
        assert critics[name].score(batch) == pytest.approx(scores), name
    assert critics["moving_way"].score(batch) is None  # nothing moves: no term this step
    assert critics["passive_safety"].reject(batch) is None  # nothing moves: all admitted
    moving = pack_moving([MovingObstacleEstimate(0, 2.0, 2.0, 0.0, -0.4, "disc", 0.3)])
    critics["moving_way"].prepare(dataclasses.replace(step, moving=moving))
    assert critics["moving_way"].score(batch) == pytest.approx(
        moving_way_critic(*ends, moving, 3.0, 6.0, 1.5)
    )
