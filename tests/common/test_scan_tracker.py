"""The laser-scan tracker: beams to points, the map's own points dropped, clusters, tracks."""

from __future__ import annotations

import math

import numpy as np

from common.grid import OccupancyGrid
from common.perception.scan_tracker import Scan, ScanTracker, clusters, scan_points, unexplained

BEAMS = 720


def cast(
    world_discs: list[tuple[float, float, float]],
    walls: OccupancyGrid,
    pose: tuple[float, float, float],
) -> Scan:
    """A scan of discs (x, y, r) and a grid's blocked cells, by marching each beam."""
    x, y, theta = pose
    angles = theta - math.pi + (2 * math.pi / BEAMS) * np.arange(BEAMS)
    steps = np.arange(1, 161) * 0.025
    xs = x + np.cos(angles)[:, None] * steps
    ys = y + np.sin(angles)[:, None] * steps
    hit = np.zeros(xs.shape, dtype=bool)
    for cx, cy, r in world_discs:
        hit |= np.hypot(xs - cx, ys - cy) <= r
    cols = np.floor((xs - walls.origin_xy_m[0]) / walls.cell_size_m).astype(int)
    rows = walls.rows - 1 - np.floor((ys - walls.origin_xy_m[1]) / walls.cell_size_m).astype(int)
    inside = (rows >= 0) & (rows < walls.rows) & (cols >= 0) & (cols < walls.cols)
    hit[inside] |= walls.blocked[rows[inside], cols[inside]]
    first = np.where(hit.any(axis=1), hit.argmax(axis=1), -1)
    ranges = np.where(first >= 0, steps[np.maximum(first, 0)], np.inf)
    return Scan(-math.pi, 2 * math.pi / BEAMS, 0.05, 4.0, ranges)


def walled(rows: int = 16, cols: int = 16) -> OccupancyGrid:
    blocked = np.zeros((rows, cols), dtype=bool)
    blocked[0, :] = blocked[-1, :] = blocked[:, 0] = blocked[:, -1] = True
    return OccupancyGrid(blocked, 0.5)


def test_points_follow_the_pose_and_skip_invalid_beams() -> None:
    scan = Scan(0.0, math.pi / 2, 0.1, 5.0, np.array([1.0, np.inf, 0.05, 2.0]))
    points = scan_points(scan, 1.0, 1.0, math.pi / 2)
    assert np.allclose(points, [[1.0, 2.0], [3.0, 1.0]])  # beams 0 (ahead: +y) and 3 (+x) only


def test_the_maps_walls_are_explained_and_a_box_is_not() -> None:
    grid = walled()
    scan = cast([(4.0, 4.0, 0.3)], grid, (2.0, 4.0, 0.0))
    points = unexplained(scan_points(scan, 2.0, 4.0, 0.0), grid, 0.15)
    assert points.shape[0] > 5
    assert np.all(np.hypot(points[:, 0] - 4.0, points[:, 1] - 4.0) < 0.35)
    assert len(clusters(points, 0.3)) == 1


def test_a_standing_obstacle_becomes_blocked_cells_after_it_is_confirmed() -> None:
    grid = walled()
    tracker = ScanTracker(grid)
    for k in range(2):
        sensed = tracker.update(
            cast([(4.0, 4.0, 0.3)], grid, (2.0, 4.0, 0.0)), (2.0, 4.0, 0.0), 0.1 * k
        )
        assert sensed.cells == [] and len(sensed.moving) == 1  # young: a disc at rest
        assert (sensed.moving[0].vx, sensed.moving[0].vy) == (0.0, 0.0)
    sensed = tracker.update(cast([(4.0, 4.0, 0.3)], grid, (2.0, 4.0, 0.0)), (2.0, 4.0, 0.0), 0.2)
    assert sensed.moving == []
    assert grid.xy_to_cell(3.75, 4.0) in sensed.cells


def test_a_moving_disc_is_tracked_with_its_velocity() -> None:
    grid = walled()
    tracker = ScanTracker(grid)
    pose = (2.0, 2.0, 0.0)
    for k in range(12):
        t = 0.1 * k
        sensed = tracker.update(cast([(5.0, 2.0 + 0.5 * t, 0.3)], grid, pose), pose, t)
    assert sensed.cells == []
    (disc,) = sensed.moving
    assert abs(disc.vx) < 0.15 and abs(disc.vy - 0.5) < 0.15
    assert math.hypot(disc.x - 5.0, disc.y - 2.55) < 0.4


def test_a_track_unseen_for_a_while_is_dropped() -> None:
    grid = walled()
    tracker = ScanTracker(grid)
    pose = (2.0, 4.0, 0.0)
    tracker.update(cast([(4.0, 4.0, 0.3)], grid, pose), pose, 0.0)
    assert tracker.tracks
    tracker.update(cast([], grid, pose), pose, 1.0)
    assert tracker.tracks == []


def test_cells_a_later_scan_sees_through_are_cleared() -> None:
    grid = walled()
    tracker = ScanTracker(grid)
    pose = (2.0, 4.0, 0.0)
    for k in range(4):  # a box stands long enough to become cells
        sensed = tracker.update(cast([(4.0, 4.0, 0.3)], grid, pose), pose, 0.1 * k)
    blocked = set(sensed.cells)
    assert blocked and sensed.cleared == []
    for k in range(4, 6):  # it is gone: the beams pass where it stood
        sensed = tracker.update(cast([], grid, pose), pose, 0.1 * k)
    assert sensed.cells == []
    assert set(sensed.cleared) == blocked  # said again while it is seen free


def test_the_navigator_frees_cleared_cells() -> None:
    from common.obstacles import SensedObstacles
    from services.local_planner.navigator import Navigator

    assert hasattr(Navigator, "observe")
    grid = walled()
    navigator = Navigator.__new__(Navigator)  # only the sensed-cell bookkeeping is used
    navigator.static_grid = grid
    navigator.sensed_cells = set()
    navigator.known_grid = grid
    navigator._tracker = None
    navigator.observe(SensedObstacles(time_s=0.0, cells=[(5, 5)], moving=[]))
    assert navigator.known_grid.blocked[5, 5]
    navigator.observe(SensedObstacles(time_s=0.1, cells=[], moving=[], cleared=[(5, 5)]))
    assert not navigator.known_grid.blocked[5, 5] and navigator.sensed_cells == set()
