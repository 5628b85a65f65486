"""The DWA evaluation terms (Eq 4.3 and 4.7), one function each, and their normalisation π.

Every critic takes arrays over the *admissible* trajectories only (rejected
ones, collided or outside V_b, are removed before scoring, never scored low)
and returns raw scores where higher is better.  The planner combines them as
G = Σ c_i · π(term_i) (Eq 4.7) and picks the maximum.
"""

from __future__ import annotations

import numpy as np


def heading_critic(
    end_x_m: np.ndarray,
    end_y_m: np.ndarray,
    end_theta_rad: np.ndarray,
    target_xy_m: tuple[float, float],
) -> np.ndarray:
    """φ(v, w) = 180° − θ (Eq 4.3), in radians: π − |angle from end heading to the target|.

    θ is the angle between the heading at the trajectory's end and the direction
    from the end point to the target, wrapped to [0, π]; π means pointing at it.
    """
    bearing = np.arctan2(target_xy_m[1] - end_y_m, target_xy_m[0] - end_x_m)
    deviation = np.abs((bearing - end_theta_rad + np.pi) % (2.0 * np.pi) - np.pi)
    return np.pi - deviation


def clearance_critic(min_clearance_m: np.ndarray, clearance_cap_m: float) -> np.ndarray:
    """δ(v, w) of Eq 4.3 (κ in Eq 4.7): the trajectory's minimum clearance, capped.

    Beyond ``clearance_cap_m`` more room stops counting (see
    :data:`services.local_planner.config.CLEARANCE_CAP_M`).
    """
    return np.minimum(min_clearance_m, clearance_cap_m)


def velocity_critic(v_mps: np.ndarray) -> np.ndarray:
    """ϑ(v, w) of Eq 4.3: the linear velocity; faster is better."""
    return np.asarray(v_mps, dtype=np.float64).copy()


def target_distance_critic(
    end_x_m: np.ndarray, end_y_m: np.ndarray, target_xy_m: tuple[float, float]
) -> np.ndarray:
    """δ_t(v, w) of Eq 4.5, as −distance from the trajectory's end to the target.

    Eq 4.7 maximises a sum but δ_t is a distance (smaller is better), so it
    enters negated.
    """
    return -np.hypot(end_x_m - target_xy_m[0], end_y_m - target_xy_m[1])


def global_path_critic(
    end_x_m: np.ndarray, end_y_m: np.ndarray, path_nodes_ahead_xy_m: np.ndarray
) -> np.ndarray:
    """δ_g(v, w) of Eq 4.6, as −distance from the trajectory's end to its nearest next path node.

    The paper's (x_g, y_g) is "the next node closest to the endpoint of the
    predicted trajectory": per trajectory, the closest of the global-path nodes
    ahead of the robot (``path_nodes_ahead_xy_m``, shape (n, 2)).  Negated like
    δ_t.  With no nodes ahead the term is 0 for every trajectory.
    """
    nodes = np.asarray(path_nodes_ahead_xy_m, dtype=np.float64).reshape(-1, 2)
    if nodes.shape[0] == 0:
        return np.zeros(np.shape(end_x_m))
    dx = end_x_m[:, None] - nodes[None, :, 0]
    dy = end_y_m[:, None] - nodes[None, :, 1]
    return -np.sqrt((dx * dx + dy * dy).min(axis=1))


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


def moving_way_critic(
    end_x_m: np.ndarray,
    end_y_m: np.ndarray,
    moving: np.ndarray,
    window_s: float,
    horizon_s: float,
    cap_m: float,
) -> np.ndarray:
    """Distance from each trajectory end to the way a moving obstacle will sweep.

    The way of each packed obstacle (x, y, vx, vy, shape, size) is the segment
    of its line of motion ahead of it that it covers within
    ``window_s + horizon_s``.  The score is the distance to that segment less
    the obstacle's size (squares by their circumscribed disc), capped at
    ``cap_m``: higher is better (off the obstacle's way).  Beyond the paper
    (see ``config.MOVING_WAY_WEIGHT``).

    Decision: only the way *ahead*.  Counting the way behind too (an obstacle
    on a back-and-forth route comes back) kept the traditional DWA waiting at
    the edge of the square's lane on the 20×20 map until it gave up in 5 of 30
    phases, since the lane is never clear both ways; crossing behind an
    obstacle is left to the passive-safety test, which sees a reversal the
    period it happens.
    """
    gap_m = np.full(end_x_m.shape[0], cap_m)
    for x, y, vx, vy, shape, size, *_ in np.asarray(moving).reshape(len(moving), -1):
        radius = size if shape == 0.0 else size * np.sqrt(2.0)
        reach_s = window_s + horizon_s
        ax, ay = x, y
        dx, dy = vx * reach_s, vy * reach_s
        length_sq = dx * dx + dy * dy
        if length_sq <= 0.0:
            continue  # a standing obstacle has no way; the clearance term sees it
        t = np.clip(((end_x_m - ax) * dx + (end_y_m - ay) * dy) / length_sq, 0.0, 1.0)
        gap = np.hypot(end_x_m - (ax + t * dx), end_y_m - (ay + t * dy)) - radius
        np.minimum(gap_m, gap, out=gap_m)
    return gap_m
