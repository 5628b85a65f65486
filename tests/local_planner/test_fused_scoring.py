"""The compiled scoring pass against the critics' numpy code, its reference."""

from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np
import pytest

from common.grid import OccupancyGrid
from common.obstacles import MovingObstacleEstimate
from common.robot import Pose, RobotLimits
from services.local_planner.config import PlannerConfig
from services.local_planner.critics import build_critics
from services.local_planner.critics.fused import fusable
from services.local_planner.dwa import DWAPlanner, DWAResult


def random_step(
    rng: np.random.Generator,
) -> tuple[Pose, OccupancyGrid, list[MovingObstacleEstimate], tuple[float, float], np.ndarray]:
    blocked = rng.random((16, 16)) < 0.15
    blocked[6:10, 6:10] = False
    moving = []
    for i in range(int(rng.integers(0, 5))):
        x, y, vx, vy = rng.uniform(3, 13), rng.uniform(3, 13), *rng.uniform(-0.6, 0.6, 2)
        shape: Literal["disc", "square"] = "disc" if rng.random() < 0.5 else "square"
        size = float(rng.uniform(0.2, 0.5))
        moving.append(MovingObstacleEstimate(i, float(x), float(y), vx, vy, shape, size))
    pose = Pose(
        float(rng.uniform(7, 9)), float(rng.uniform(7, 9)), float(rng.uniform(-np.pi, np.pi)),
        float(rng.uniform(0.0, 0.9)), float(rng.uniform(-0.5, 0.5)),
    )  # fmt: skip
    target = (float(rng.uniform(0, 16)), float(rng.uniform(0, 16)))
    nodes = rng.uniform(0, 16, size=(int(rng.integers(0, 8)), 2))
    return pose, OccupancyGrid(blocked), moving, target, nodes


def assert_same(fused: DWAResult, reference: DWAResult) -> None:
    assert (fused.v_mps, fused.w_rps) == (reference.v_mps, reference.w_rps)
    assert fused.admissible == reference.admissible
    assert fused.admissible_count == reference.admissible_count
    for name in ("raw_scores", "normalised_scores"):
        got = dataclasses.asdict(getattr(fused, name))
        want = dataclasses.asdict(getattr(reference, name))
        assert got == pytest.approx(want, rel=1e-12, abs=1e-12), name
    assert fused.total_score == pytest.approx(reference.total_score, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("preset", ["improved", "traditional"])
def test_the_compiled_pass_picks_the_sample_the_critics_pick(preset: str) -> None:
    config = PlannerConfig.improved() if preset == "improved" else PlannerConfig.traditional()
    fused = DWAPlanner(config, RobotLimits())
    reference = DWAPlanner(config, RobotLimits(), fused_scoring=False)
    rng = np.random.default_rng(11)
    scored = 0
    for _ in range(150):
        pose, grid, moving, target, nodes = random_step(rng)
        got = fused.compute_velocity_command(pose, grid, moving, target, nodes)
        want = reference.compute_velocity_command(pose, grid, moving, target, nodes)
        assert_same(got, want)
        scored += got.admissible and got.fallback is None
    assert scored >= 100  # most steps went through the selection, not a fallback


def test_a_silent_moving_way_term_scores_zero_in_both() -> None:
    """No moving obstacle: the moving-way term says nothing (None), so it is not summed."""
    config = PlannerConfig.improved()
    fused = DWAPlanner(config, RobotLimits())
    reference = DWAPlanner(config, RobotLimits(), fused_scoring=False)
    grid = OccupancyGrid(np.zeros((10, 10), dtype=bool))
    pose = Pose(2.0, 2.0, 0.3, 0.5, 0.0)
    got = fused.compute_velocity_command(pose, grid, [], (8.5, 8.5), np.array([[3.5, 3.5]]))
    want = reference.compute_velocity_command(pose, grid, [], (8.5, 8.5), np.array([[3.5, 3.5]]))
    assert_same(got, want)
    assert got.raw_scores.moving_way == 0.0
    assert got.normalised_scores.velocity > 0.0


def test_only_built_in_critics_are_fused() -> None:
    critics = build_critics(PlannerConfig.improved())
    assert fusable(critics)

    class Stranger:
        name, weight = "stranger", 1.0

    assert not fusable([*critics, Stranger()])  # type: ignore[list-item]
