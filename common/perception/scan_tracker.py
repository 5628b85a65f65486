"""A laser scan turned into what the local planner senses: new blocked cells and moving obstacles.

A real robot has no "sensed obstacles" topic.  Per scan (:meth:`ScanTracker.update`):

1. each valid beam's end point, in the map frame from the robot's pose (the scanner at
   the robot's centre, facing its heading);
2. a point within ``explained_m`` of a blocked cell of the static map is the map itself;
   the others are *unexplained*;
3. unexplained points of consecutive beams closer than ``cluster_gap_m`` form a
   cluster: the disc it outlines (:func:`disc_fit`: a scan sees an obstacle's near side);
4. clusters are matched to tracks, nearest first, within ``gate_m`` of where the track
   is predicted now (constant velocity); a matched track's position and velocity follow
   an α–β filter, an unmatched cluster starts a track, a track unseen for ``stale_s``
   is dropped;
5. out: a track seen ``confirm_scans`` times that moves (≥ ``moving_mps``) is a moving
   disc with its velocity; one that has stood still that long becomes blocked cells (the
   cells of its latest points: an obstacle that appeared after planning); a young track
   is reported as a disc at rest, so nothing is driven into before it is confirmed;
6. a blocked cell whose middle a beam crosses half a cell or more before the beam's end is
   seen free: it is no longer blocked and is reported in ``cleared`` for as long as it is
   seen free, so an obstacle caught slow does not wall the robot in for good (Nav2's
   obstacle layer clears by ray tracing the same way).

Pure Python over a few hundred beams: no kernel.  Deterministic (no random choice).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from common.grid import OccupancyGrid
from common.obstacles import MovingObstacleEstimate


@dataclass(frozen=True)
class ScanConfig:
    """The tracker's settings (metres, seconds)."""

    explained_m: float = 0.15
    cluster_gap_m: float = 0.3
    gate_m: float = 0.6
    alpha: float = 0.6
    beta: float = 0.3
    stale_s: float = 0.6
    confirm_scans: int = 3
    moving_mps: float = 0.12
    max_mps: float = 3.0
    """A track estimated faster than this was a bad association: it starts over."""


@dataclass(frozen=True)
class Scan:
    """One LaserScan's geometry and ranges, as sensor_msgs/LaserScan has them."""

    angle_min_rad: float
    angle_increment_rad: float
    range_min_m: float
    range_max_m: float
    ranges_m: np.ndarray


@dataclass
class Track:
    """One tracked cluster."""

    id: int
    x: float
    y: float
    radius_m: float
    seen_s: float
    vx: float = 0.0
    vy: float = 0.0
    scans: int = 1
    points: np.ndarray = field(default_factory=lambda: np.empty((0, 2)))


@dataclass(frozen=True)
class Sensed:
    """What one scan adds: blocked cells not on the static map, and moving obstacles."""

    cells: list[tuple[int, int]]
    moving: list[MovingObstacleEstimate]
    cleared: list[tuple[int, int]] = field(default_factory=list)
    """Cells this tracker blocked once that the scan now sees through (step 6)."""


def scan_points(scan: Scan, x: float, y: float, theta: float) -> np.ndarray:
    """The end points (n, 2) of the valid beams, in the map frame (beams at a range outside
    (range_min, range_max), or not finite, hit nothing)."""
    ranges = np.asarray(scan.ranges_m, dtype=np.float64)
    angles = theta + scan.angle_min_rad + scan.angle_increment_rad * np.arange(ranges.size)
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(ranges) & (ranges > scan.range_min_m) & (ranges < scan.range_max_m)
    r, a = ranges[valid], angles[valid]
    return np.column_stack((x + r * np.cos(a), y + r * np.sin(a)))


def unexplained(points: np.ndarray, grid: OccupancyGrid, within_m: float) -> np.ndarray:
    """The points on the map farther than ``within_m`` from every blocked cell of ``grid``
    and from its edge (the edge bounds antnav's world like a wall; a point beyond it is
    outside that world: dropped)."""
    if points.shape[0] == 0:
        return points
    low_x, low_y = grid.origin_xy_m
    high_x, high_y = low_x + grid.cols * grid.cell_size_m, low_y + grid.rows * grid.cell_size_m
    keep = (
        (points[:, 0] >= low_x + within_m) & (points[:, 0] <= high_x - within_m)
        & (points[:, 1] >= low_y + within_m) & (points[:, 1] <= high_y - within_m)
    )  # fmt: skip
    for dx in (-within_m, 0.0, within_m):
        for dy in (-within_m, 0.0, within_m):
            cols = np.floor((points[:, 0] + dx - grid.origin_xy_m[0]) / grid.cell_size_m)
            y_cells = np.floor((points[:, 1] + dy - grid.origin_xy_m[1]) / grid.cell_size_m)
            rows = grid.rows - 1 - y_cells
            inside = (rows >= 0) & (rows < grid.rows) & (cols >= 0) & (cols < grid.cols)
            hit = np.zeros(points.shape[0], dtype=bool)
            hit[inside] = grid.blocked[rows[inside].astype(int), cols[inside].astype(int)]
            keep &= ~hit
    return points[keep]


def clusters(points: np.ndarray, gap_m: float) -> list[np.ndarray]:
    """Runs of consecutive points (in beam order) with neighbours closer than ``gap_m``."""
    if points.shape[0] == 0:
        return []
    steps = np.hypot(*np.diff(points, axis=0).T)
    cuts = np.flatnonzero(steps > gap_m) + 1
    return [part for part in np.split(points, cuts) if part.shape[0] > 0]


class ScanTracker:
    """Clusters and tracks over scans (see the module docstring)."""

    def __init__(self, grid: OccupancyGrid, config: ScanConfig | None = None) -> None:
        self.grid = grid
        self.config = config or ScanConfig()
        self.tracks: list[Track] = []
        self._next_id = 0
        self._blocked: set[tuple[int, int]] = set()
        self._ever_blocked: set[tuple[int, int]] = set()

    def update(self, scan: Scan, pose: tuple[float, float, float], now_s: float) -> Sensed:
        """Take one scan taken at ``pose`` (x, y, θ) at ``now_s``; what it adds."""
        cfg = self.config
        points = unexplained(scan_points(scan, *pose), self.grid, cfg.explained_m)
        found = clusters(points, cfg.cluster_gap_m)
        self._match(found, now_s, pose)
        self.tracks = [t for t in self.tracks if now_s - t.seen_s <= cfg.stale_s]
        seen_free = self._seen_free(scan, pose) if self._ever_blocked else set()
        self._blocked -= seen_free
        moving: list[MovingObstacleEstimate] = []
        for track in self.tracks:
            confirmed = track.scans >= cfg.confirm_scans
            slow = math.hypot(track.vx, track.vy) < cfg.moving_mps
            if confirmed and slow and track.seen_s == now_s:  # seen now: its points are now
                self._block(track.points)
                continue
            vx, vy = (track.vx, track.vy) if confirmed else (0.0, 0.0)
            moving.append(
                MovingObstacleEstimate(track.id, track.x, track.y, vx, vy, "disc", track.radius_m)
            )
        cleared = sorted((seen_free & self._ever_blocked) - self._blocked)
        return Sensed(sorted(self._blocked), moving, cleared)

    def _seen_free(self, scan: Scan, pose: tuple[float, float, float]) -> set[tuple[int, int]]:
        """The cells whose middle a beam crosses at least half a cell before its end (its
        hit, or its range when it hit nothing): nothing stands there now."""
        grid, cell = self.grid, self.grid.cell_size_m
        x, y, theta = pose
        ranges = np.asarray(scan.ranges_m, dtype=np.float64)
        ends = np.where(np.isfinite(ranges) & (ranges < scan.range_max_m), ranges, scan.range_max_m)
        angles = theta + scan.angle_min_rad + scan.angle_increment_rad * np.arange(ranges.size)
        steps = np.arange(1, int(scan.range_max_m / (0.25 * cell)) + 1) * (0.25 * cell)
        before = steps[None, :] <= ends[:, None] - 0.5 * cell
        xs = (x + np.cos(angles)[:, None] * steps[None, :])[before]
        ys = (y + np.sin(angles)[:, None] * steps[None, :])[before]
        fx = (xs - grid.origin_xy_m[0]) / cell
        fy = (ys - grid.origin_xy_m[1]) / cell
        middle = (np.abs(fx - np.floor(fx) - 0.5) <= 0.3) & (np.abs(fy - np.floor(fy) - 0.5) <= 0.3)
        cols = np.floor(fx[middle]).astype(np.int64)
        rows = grid.rows - 1 - np.floor(fy[middle]).astype(np.int64)
        return {(int(r), int(c)) for r, c in zip(rows, cols, strict=True)} & self._ever_blocked

    def _match(
        self, found: Sequence[np.ndarray], now_s: float, pose: tuple[float, float, float]
    ) -> None:
        cfg = self.config
        fits = [disc_fit(c, pose[0], pose[1]) for c in found]
        centres = [(cx, cy) for cx, cy, _ in fits]
        pairs = []
        for t_index, track in enumerate(self.tracks):
            dt = now_s - track.seen_s
            px, py = track.x + track.vx * dt, track.y + track.vy * dt
            for c_index, (cx, cy) in enumerate(centres):
                gap = math.hypot(cx - px, cy - py)
                if gap <= cfg.gate_m + math.hypot(track.vx, track.vy) * dt:
                    pairs.append((gap, t_index, c_index))
        used_tracks: set[int] = set()
        used_clusters: set[int] = set()
        for _, t_index, c_index in sorted(pairs):
            if t_index in used_tracks or c_index in used_clusters:
                continue
            used_tracks.add(t_index)
            used_clusters.add(c_index)
            self._follow(self.tracks[t_index], fits[c_index], found[c_index], now_s)
        for c_index, (cx, cy) in enumerate(centres):
            if c_index not in used_clusters:
                radius = fits[c_index][2]
                self.tracks.append(
                    Track(self._next_id, cx, cy, radius, now_s, points=found[c_index])
                )
                self._next_id += 1

    def _follow(
        self, track: Track, fit: tuple[float, float, float], points: np.ndarray, now_s: float
    ) -> None:
        """The α–β filter's step for a track matched to a cluster outlining ``fit`` (x, y, r)."""
        cfg = self.config
        centre = fit[:2]
        dt = max(now_s - track.seen_s, 1e-3)
        px, py = track.x + track.vx * dt, track.y + track.vy * dt
        rx, ry = centre[0] - px, centre[1] - py
        track.x, track.y = px + cfg.alpha * rx, py + cfg.alpha * ry
        track.vx += cfg.beta * rx / dt
        track.vy += cfg.beta * ry / dt
        if math.hypot(track.vx, track.vy) > cfg.max_mps:
            track.vx = track.vy = 0.0
            track.scans = 0  # counted again from this scan on
        track.radius_m = fit[2]
        track.seen_s = now_s
        track.scans += 1
        track.points = points

    def _block(self, points: np.ndarray) -> None:
        for x, y in points:
            cell = self.grid.xy_to_cell(float(x), float(y))
            if self.grid.contains(cell) and not self.grid.blocked[cell]:
                self._blocked.add(cell)
                self._ever_blocked.add(cell)


def disc_fit(points: np.ndarray, sensor_x: float, sensor_y: float) -> tuple[float, float, float]:
    """The disc (x, y, radius) a cluster of points seen from (sensor_x, sensor_y) outlines.

    A scan sees the near side of an obstacle: an arc of a disc of radius R has its centroid
    about 2R/π nearer the sensor than the centre, and its points about R from that centroid.
    So the radius is the points' spread from their centroid (plus 5 cm: the beams' spacing
    and noise), and the centre the centroid moved 2/π of it away from the sensor."""
    cx, cy = float(points[:, 0].mean()), float(points[:, 1].mean())
    spread = float(np.hypot(points[:, 0] - cx, points[:, 1] - cy).max())
    away = math.hypot(cx - sensor_x, cy - sensor_y)
    if away > 1e-9:
        shift = (2.0 / math.pi) * spread / away
        cx, cy = cx + shift * (cx - sensor_x), cy + shift * (cy - sensor_y)
    return cx, cy, spread + 0.05


__all__ = [
    "Scan",
    "ScanConfig",
    "ScanTracker",
    "Sensed",
    "Track",
    "clusters",
    "scan_points",
    "unexplained",
]
