"""The standard ROS 2 messages antnav speaks, as CDR bytes: built from and read into plain values.

Serialisation is ``rosbags``' (its bundled Jazzy type store, which also gives each type's
RIHS01 hash).  Readers raise :class:`RosMessageError` naming the type and the field that
is wrong (a payload that is not CDR of the type, a non-finite pose, a map the planners
cannot use), never anything else.  Conventions (REP 103 / 105): metres and radians in
the ``map`` frame; a pose's heading is the yaw of its quaternion; an OccupancyGrid's
first row is the one at its origin (the lowest y), antnav's grid's first row is its
highest, so rows are flipped on the way in.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from common.perception.scan_tracker import Scan

TWIST = "geometry_msgs/msg/Twist"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
ODOMETRY = "nav_msgs/msg/Odometry"
OCCUPANCY_GRID = "nav_msgs/msg/OccupancyGrid"
PATH = "nav_msgs/msg/Path"
LASER_SCAN = "sensor_msgs/msg/LaserScan"
TYPES = (TWIST, TWIST_STAMPED, POSE_STAMPED, ODOMETRY, OCCUPANCY_GRID, PATH, LASER_SCAN)

OCCUPIED_PERCENT = 65
"""A cell at or above this occupancy (0–100) is blocked: map_server's ``occupied_thresh``
0.65.  Unknown cells (−1) are blocked too unless the reader is told otherwise."""


class RosMessageError(ValueError):
    """A ROS message antnav cannot use; the text names the type and the field."""


@functools.cache
def _store() -> Any:
    from rosbags.typesys import Stores, get_typestore  # a second's import: only when used

    return get_typestore(Stores.ROS2_JAZZY)


def typestore() -> Any:
    """The type store the encoders here use (rosbags' bundled ROS 2 Jazzy types): what a
    writer of bags needs to register these types' definitions and hashes."""
    return _store()


def type_hash(typename: str) -> str:
    """The type's RIHS01 hash, as rmw_zenoh puts it in keys and tokens."""
    return str(_store().hash_rihs01(typename))


def _new(typename: str, **fields: Any) -> Any:
    return _store().types[typename](**fields)


def _serialize(message: Any, typename: str) -> bytes:
    return bytes(_store().serialize_cdr(message, typename))


def _deserialize(data: bytes, typename: str) -> Any:
    try:
        return _store().deserialize_cdr(bytes(data), typename)
    except Exception as exc:  # rosbags raises several kinds on a short or foreign payload
        raise RosMessageError(f"{typename}: not its CDR ({type(exc).__name__}: {exc})") from None


def _stamp(stamp_ns: int) -> Any:
    sec, nanosec = divmod(max(0, int(stamp_ns)), 1_000_000_000)
    return _new("builtin_interfaces/msg/Time", sec=sec, nanosec=nanosec)


def _header(stamp_ns: int, frame_id: str) -> Any:
    return _new("std_msgs/msg/Header", stamp=_stamp(stamp_ns), frame_id=frame_id)


def _vector(x: float, y: float, z: float) -> Any:
    return _new("geometry_msgs/msg/Vector3", x=float(x), y=float(y), z=float(z))


def _pose(x: float, y: float, theta: float) -> Any:
    half = 0.5 * float(theta)
    return _new(
        "geometry_msgs/msg/Pose",
        position=_new("geometry_msgs/msg/Point", x=float(x), y=float(y), z=0.0),
        orientation=_new(
            "geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=math.sin(half), w=math.cos(half)
        ),
    )


def yaw_of(q: Any) -> float:
    """The yaw (rad, about z) of a quaternion with x, y, z, w."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _finite(typename: str, **values: float) -> None:
    bad = [name for name, value in values.items() if not math.isfinite(value)]
    if bad:
        raise RosMessageError(f"{typename}: {', '.join(bad)} not finite")


def encode_twist(v_mps: float, w_rps: float) -> bytes:
    """geometry_msgs/Twist: linear.x = v, angular.z = w (REP 103: x forward, z up)."""
    return _serialize(_new(TWIST, linear=_vector(v_mps, 0, 0), angular=_vector(0, 0, w_rps)), TWIST)


def encode_twist_stamped(v_mps: float, w_rps: float, stamp_ns: int, frame_id: str) -> bytes:
    """geometry_msgs/TwistStamped (Nav2's ``enable_stamped_cmd_vel``)."""
    twist = _new(TWIST, linear=_vector(v_mps, 0, 0), angular=_vector(0, 0, w_rps))
    message = _new(TWIST_STAMPED, header=_header(stamp_ns, frame_id), twist=twist)
    return _serialize(message, TWIST_STAMPED)


def encode_path(poses: Sequence[tuple[float, float, float]], stamp_ns: int, frame_id: str) -> bytes:
    """nav_msgs/Path through ``poses`` (x, y, θ), every pose stamped like the path."""
    header = _header(stamp_ns, frame_id)
    stamped = [_new(POSE_STAMPED, header=header, pose=_pose(x, y, t)) for x, y, t in poses]
    return _serialize(_new(PATH, header=header, poses=stamped), PATH)


def encode_pose_stamped(x: float, y: float, theta: float, stamp_ns: int, frame_id: str) -> bytes:
    """geometry_msgs/PoseStamped (what RViz's and Foxglove's goal tools send on /goal_pose)."""
    message = _new(POSE_STAMPED, header=_header(stamp_ns, frame_id), pose=_pose(x, y, theta))
    return _serialize(message, POSE_STAMPED)


@dataclass(frozen=True)
class PoseReading:
    """A pose out of a ROS message: metres and radians in ``frame_id``."""

    x: float
    y: float
    theta: float
    stamp_ns: int
    frame_id: str


@dataclass(frozen=True)
class OdometryReading(PoseReading):
    """nav_msgs/Odometry: the pose, and the body velocity (v forward, w about z)."""

    v: float
    w: float


def decode_pose_stamped(data: bytes) -> PoseReading:
    message = _deserialize(data, POSE_STAMPED)
    position, theta = message.pose.position, yaw_of(message.pose.orientation)
    _finite(POSE_STAMPED, **{"pose.position.x": position.x, "pose.position.y": position.y})
    _finite(POSE_STAMPED, **{"pose.orientation": theta})
    header = message.header
    return PoseReading(position.x, position.y, theta, _stamp_ns(header.stamp), header.frame_id)


def decode_odometry(data: bytes) -> OdometryReading:
    message = _deserialize(data, ODOMETRY)
    pose, twist = message.pose.pose, message.twist.twist
    theta = yaw_of(pose.orientation)
    _finite(
        ODOMETRY, **{
            "pose.pose.position.x": pose.position.x, "pose.pose.position.y": pose.position.y,
            "pose.pose.orientation": theta, "twist.twist.linear.x": twist.linear.x,
            "twist.twist.angular.z": twist.angular.z,
        },
    )  # fmt: skip
    return OdometryReading(
        pose.position.x, pose.position.y, theta, _stamp_ns(message.header.stamp),
        message.header.frame_id, twist.linear.x, twist.angular.z,
    )  # fmt: skip


def encode_odometry(reading: OdometryReading, child_frame_id: str = "base_link") -> bytes:
    """nav_msgs/Odometry of ``reading`` (zero covariances), for stand-in robots and tests."""
    covariance = np.zeros(36)
    message = _new(
        ODOMETRY,
        header=_header(reading.stamp_ns, reading.frame_id),
        child_frame_id=child_frame_id,
        pose=_new(
            "geometry_msgs/msg/PoseWithCovariance",
            pose=_pose(reading.x, reading.y, reading.theta), covariance=covariance,
        ),
        twist=_new(
            "geometry_msgs/msg/TwistWithCovariance",
            twist=_new(TWIST, linear=_vector(reading.v, 0, 0), angular=_vector(0, 0, reading.w)),
            covariance=covariance.copy(),
        ),
    )  # fmt: skip
    return _serialize(message, ODOMETRY)


@dataclass(frozen=True, eq=False)
class GridReading:
    """nav_msgs/OccupancyGrid as antnav's grid: ``blocked`` (rows, cols), row 0 the top."""

    blocked: np.ndarray
    cell_size_m: float
    origin_x_m: float
    origin_y_m: float
    stamp_ns: int
    frame_id: str


def decode_occupancy_grid(data: bytes, unknown_blocked: bool = True) -> GridReading:
    """The grid of a nav_msgs/OccupancyGrid; cells ≥ :data:`OCCUPIED_PERCENT` are blocked."""
    message = _deserialize(data, OCCUPANCY_GRID)
    info = message.info
    rows, cols = int(info.height), int(info.width)
    if rows < 1 or cols < 1:
        raise RosMessageError(f"{OCCUPANCY_GRID}: info.width × info.height is {cols} × {rows}")
    cells = np.asarray(message.data, dtype=np.int8)
    if cells.size != rows * cols:
        raise RosMessageError(
            f"{OCCUPANCY_GRID}: data holds {cells.size} cells, info says {cols} × {rows}"
        )
    resolution = float(info.resolution)
    if not (math.isfinite(resolution) and resolution > 0.0):
        raise RosMessageError(f"{OCCUPANCY_GRID}: info.resolution {resolution} is not > 0")
    origin = info.origin
    _finite(OCCUPANCY_GRID, **{"info.origin.position": origin.position.x + origin.position.y})
    if abs(yaw_of(origin.orientation)) > 1e-6:
        raise RosMessageError(
            f"{OCCUPANCY_GRID}: info.origin is rotated ({yaw_of(origin.orientation):.4f} rad);"
            " antnav's grids are axis-aligned with the map frame"
        )
    grid = cells.reshape(rows, cols)[::-1]
    blocked = (grid >= OCCUPIED_PERCENT) | ((grid < 0) & unknown_blocked)
    return GridReading(
        np.ascontiguousarray(blocked), resolution, float(origin.position.x),
        float(origin.position.y), _stamp_ns(message.header.stamp), message.header.frame_id,
    )  # fmt: skip


def encode_occupancy_grid(grid: GridReading) -> bytes:
    """nav_msgs/OccupancyGrid of ``grid`` (0 free, 100 blocked), for stand-in robots and tests."""
    rows, cols = grid.blocked.shape
    cells = np.where(grid.blocked[::-1], 100, 0).astype(np.int8).ravel()
    info = _new(
        "nav_msgs/msg/MapMetaData",
        map_load_time=_stamp(grid.stamp_ns), resolution=grid.cell_size_m, width=cols,
        height=rows, origin=_pose(grid.origin_x_m, grid.origin_y_m, 0.0),
    )  # fmt: skip
    message = _new(
        OCCUPANCY_GRID, header=_header(grid.stamp_ns, grid.frame_id), info=info, data=cells
    )
    return _serialize(message, OCCUPANCY_GRID)


@dataclass(frozen=True, eq=False)
class ScanReading:
    """sensor_msgs/LaserScan: its beams (angles in the scanner's frame), stamp and frame."""

    scan: Scan
    stamp_ns: int
    frame_id: str


def decode_laser_scan(data: bytes) -> ScanReading:
    message = _deserialize(data, LASER_SCAN)
    values = {
        "angle_min": float(message.angle_min), "angle_increment": float(message.angle_increment),
        "range_min": float(message.range_min), "range_max": float(message.range_max),
    }  # fmt: skip
    _finite(LASER_SCAN, **values)
    if values["range_max"] <= max(values["range_min"], 0.0):
        raise RosMessageError(f"{LASER_SCAN}: range_max {values['range_max']} ≤ range_min")
    ranges = np.asarray(message.ranges, dtype=np.float64)
    if ranges.size > 100_000:
        raise RosMessageError(f"{LASER_SCAN}: {ranges.size} ranges (at most 100000)")
    scan = Scan(
        values["angle_min"],
        values["angle_increment"],
        values["range_min"],
        values["range_max"],
        ranges,
    )
    return ScanReading(scan, _stamp_ns(message.header.stamp), message.header.frame_id)


def encode_laser_scan(reading: ScanReading) -> bytes:
    """sensor_msgs/LaserScan of ``reading`` (no intensities), for stand-in robots and tests."""
    scan = reading.scan
    message = _new(
        LASER_SCAN, header=_header(reading.stamp_ns, reading.frame_id),
        angle_min=scan.angle_min_rad,
        angle_max=scan.angle_min_rad + scan.angle_increment_rad * max(scan.ranges_m.size - 1, 0),
        angle_increment=scan.angle_increment_rad, time_increment=0.0, scan_time=0.0,
        range_min=scan.range_min_m, range_max=scan.range_max_m,
        ranges=np.asarray(scan.ranges_m, dtype=np.float32), intensities=np.empty(0, np.float32),
    )  # fmt: skip
    return _serialize(message, LASER_SCAN)


__all__ = [
    "LASER_SCAN",
    "OCCUPANCY_GRID",
    "ODOMETRY",
    "PATH",
    "POSE_STAMPED",
    "TWIST",
    "TWIST_STAMPED",
    "TYPES",
    "GridReading",
    "OdometryReading",
    "PoseReading",
    "RosMessageError",
    "ScanReading",
    "decode_laser_scan",
    "decode_occupancy_grid",
    "decode_odometry",
    "decode_pose_stamped",
    "encode_laser_scan",
    "encode_occupancy_grid",
    "encode_odometry",
    "encode_path",
    "encode_pose_stamped",
    "encode_twist",
    "encode_twist_stamped",
    "type_hash",
    "typestore",
    "yaw_of",
]
