"""The compiled rows of an announced trajectory equal the numpy reference's, to the bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.local_planner.kernels import MOVING_COLUMNS
from services.local_planner.peer_rows import announced_rows, announced_rows_kernel
from services.local_planner.peer_rows_reference import announced_rows_reference


def _random_route(rng: np.random.Generator) -> np.ndarray:
    """A route like a DWA's arc, or a jagged one, with repeated poses now and then."""
    n = int(rng.integers(1, 32))
    x, y = rng.uniform(-20.0, 20.0, 2).tolist()
    theta = float(rng.uniform(-math.pi, math.pi))
    v, w = rng.uniform(-0.5, 1.5), rng.uniform(-1.5, 1.5)
    poses = []
    for _ in range(n):
        poses.append((x, y, theta))
        if rng.random() < 0.15:
            continue  # standing: a leg of no length
        step = v * 0.1 + (rng.normal(0.0, 0.05) if rng.random() < 0.3 else 0.0)
        x, y, theta = x + step * math.cos(theta), y + step * math.sin(theta), theta + w * 0.1
    return np.array(poses)


@pytest.mark.parametrize("seed", range(6))
def test_the_kernel_equals_the_reference_to_the_bit(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(400):
        poses = _random_route(rng)
        stamp_s = float(rng.uniform(0.0, 100.0))
        step_s = float(rng.choice([0.1, 0.05, rng.uniform(0.01, 0.5)]))
        # now: before the announcement, within it, at a pose's time, or after it all
        span = step_s * (len(poses) - 1)
        now_s = stamp_s + float(rng.choice([
            rng.uniform(-0.3, 0.0), rng.uniform(0.0, span + 1e-9),
            step_s * int(rng.integers(0, len(poses))), span + rng.uniform(0.0, 1.0),
        ]))  # fmt: skip
        size_m = float(rng.uniform(0.1, 0.5))
        decel = float(rng.choice([0.0, 0.5, rng.uniform(0.01, 3.0)]))
        legs = int(rng.integers(1, 7))
        expected = announced_rows_reference(poses, stamp_s, step_s, now_s, size_m, decel, legs)
        got = announced_rows_kernel(poses, stamp_s, step_s, now_s, size_m, decel, legs)
        assert got.shape == expected.shape and got.shape[1] == MOVING_COLUMNS
        assert np.array_equal(got, expected), (poses.tolist(), stamp_s, step_s, now_s, decel)


def test_a_message_s_tuples_give_the_rows_of_their_array() -> None:
    poses = [(0.0, 0.0, 0.0), (0.1, 0.0, 0.0), (0.2, 0.05, 0.1)]
    rows = announced_rows(poses, 1.0, 0.1, 1.05, 0.2, 0.5, 4)
    expected = announced_rows_reference(np.array(poses), 1.0, 0.1, 1.05, 0.2, 0.5, 4)
    assert np.array_equal(rows, expected)
    assert rows[0, 6] == pytest.approx(0.05) and rows[-1, 6] == math.inf  # from now; standing
