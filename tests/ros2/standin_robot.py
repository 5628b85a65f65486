"""A stand-in ROS 2 robot on a plain Zenoh session: what a robot on rmw_zenoh publishes.

It speaks from hand-written keys and rosbags' CDR (not antnav's helpers): ``/map``
latched as rmw_zenoh does it (Zenoh's advanced publisher with a cache of one, publisher
detection on), ``/odom`` at 25 Hz, a 360-beam ``/scan`` at 10 Hz cast against the true
world (the map plus the obstacles the map does not have), and it drives a unicycle by
the newest ``/cmd_vel`` (stopping when none came for 0.5 s).  It keeps its closest
approach to anything in the true world.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import zenoh
from rosbags.typesys import Stores, get_typestore
from zenoh.ext import CacheConfig, declare_advanced_publisher

STORE = get_typestore(Stores.ROS2_JAZZY)
HASHES = {
    "geometry_msgs/msg/Twist": "9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
    "nav_msgs/msg/OccupancyGrid": (
        "8d348150c12913a31ee0ec170fbf25089e4745d17035792a1ba94d6f0bc0cfc7"
    ),
    "nav_msgs/msg/Odometry": "3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
    "sensor_msgs/msg/LaserScan": "64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828",
}
STEP_S = 0.02
BEAMS = 360
RANGE_M = 4.0


def key(topic: str, typename: str) -> str:
    package, _, name = typename.split("/")
    return f"0/{topic}/{package}::msg::dds_::{name}_/RIHS01_{HASHES[typename]}"


def _t(name: str) -> type:
    return STORE.types[name]  # type: ignore[no-any-return]


def _header(stamp_s: float, frame: str) -> object:
    sec = int(stamp_s)
    stamp = _t("builtin_interfaces/msg/Time")(sec=sec, nanosec=int((stamp_s - sec) * 1e9))
    return _t("std_msgs/msg/Header")(stamp=stamp, frame_id=frame)


def _pose(x: float, y: float, theta: float) -> object:
    point = _t("geometry_msgs/msg/Point")(x=x, y=y, z=0.0)
    quaternion = _t("geometry_msgs/msg/Quaternion")(
        x=0.0, y=0.0, z=math.sin(theta / 2), w=math.cos(theta / 2)
    )
    return _t("geometry_msgs/msg/Pose")(position=point, orientation=quaternion)


class StandInRobot:
    """The robot; ``world`` (rows, cols) is the true world, ``known`` what ``/map`` shows
    (row 0 the top, as antnav's grids), both of ``cell_m`` cells from the origin (0, 0)."""

    def __init__(
        self,
        session: zenoh.Session,
        known: np.ndarray,
        world: np.ndarray,
        cell_m: float,
        start: tuple[float, float, float],
    ) -> None:
        self.session, self.known, self.world, self.cell_m = session, known, world, cell_m
        self.x, self.y, self.theta = start
        self.v = self.w = 0.0
        self.closest_m = math.inf
        self.commands = 0
        self._cmd = (0.0, 0.0, -math.inf)
        self._stop = threading.Event()
        self._map = declare_advanced_publisher(
            session, key("map", "nav_msgs/msg/OccupancyGrid"),
            cache=CacheConfig(max_samples=1), publisher_detection=True,
        )  # fmt: skip
        self._odom = session.declare_publisher(key("odom", "nav_msgs/msg/Odometry"))
        self._scan = session.declare_publisher(key("scan", "sensor_msgs/msg/LaserScan"))
        self._cmd_sub = session.declare_subscriber(
            key("cmd_vel", "geometry_msgs/msg/Twist"), self._on_cmd
        )
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def _on_cmd(self, sample: zenoh.Sample) -> None:
        twist = STORE.deserialize_cdr(sample.payload.to_bytes(), "geometry_msgs/msg/Twist")
        self._cmd = (float(twist.linear.x), float(twist.angular.z), time.monotonic())
        self.commands += 1

    def publish_map(self) -> None:
        rows, cols = self.known.shape
        info = _t("nav_msgs/msg/MapMetaData")(
            map_load_time=_t("builtin_interfaces/msg/Time")(sec=0, nanosec=0),
            resolution=self.cell_m, width=cols, height=rows, origin=_pose(0.0, 0.0, 0.0),
        )  # fmt: skip
        data = np.where(self.known[::-1], 100, 0).astype(np.int8).ravel()
        message = _t("nav_msgs/msg/OccupancyGrid")(header=_header(0, "map"), info=info, data=data)
        self._map.put(bytes(STORE.serialize_cdr(message, "nav_msgs/msg/OccupancyGrid")))

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        for entity in (self._cmd_sub, self._odom, self._scan):
            entity.undeclare()
        self._map.undeclare()  # type: ignore[no-untyped-call]

    def _blocked(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        rows, cols = self.world.shape
        col = np.floor(x / self.cell_m).astype(int)
        row = rows - 1 - np.floor(y / self.cell_m).astype(int)
        off = (row < 0) | (row >= rows) | (col < 0) | (col >= cols)
        hit = np.ones(np.shape(x), dtype=bool)
        hit[~off] = self.world[row[~off], col[~off]]
        return hit

    def clearance_m(self) -> float:
        """Distance from the robot's centre to the nearest blocked cell of the true world."""
        rows = self.world.shape[0]
        ys, xs = np.nonzero(self.world)
        if xs.size == 0:
            return math.inf
        cx0, cy0 = xs * self.cell_m, (rows - 1 - ys) * self.cell_m
        dx = np.maximum(np.maximum(cx0 - self.x, 0.0), self.x - (cx0 + self.cell_m))
        dy = np.maximum(np.maximum(cy0 - self.y, 0.0), self.y - (cy0 + self.cell_m))
        return float(np.hypot(dx, dy).min())

    def _ranges(self) -> np.ndarray:
        angles = self.theta - math.pi + (2 * math.pi / BEAMS) * np.arange(BEAMS)
        steps = np.arange(1, int(RANGE_M / 0.05) + 1) * 0.05
        xs = self.x + np.cos(angles)[:, None] * steps[None, :]
        ys = self.y + np.sin(angles)[:, None] * steps[None, :]
        hit = self._blocked(xs, ys)
        first = np.where(hit.any(axis=1), hit.argmax(axis=1), -1)
        return np.where(first >= 0, steps[np.maximum(first, 0)], np.inf).astype(np.float32)

    def _loop(self) -> None:
        step = 0
        while not self._stop.is_set():
            v, w, came = self._cmd
            if time.monotonic() - came > 0.5:
                v = w = 0.0
            self.v, self.w = v, w
            self.theta += w * STEP_S
            self.x += v * math.cos(self.theta) * STEP_S
            self.y += v * math.sin(self.theta) * STEP_S
            self.closest_m = min(self.closest_m, self.clearance_m())
            now = time.time()
            if step % 2 == 0:
                self._publish_odom(now)
            if step % 5 == 0:
                self._publish_scan(now)
            step += 1
            time.sleep(STEP_S)

    def _publish_odom(self, now: float) -> None:
        t = _t
        covariance = np.zeros(36)
        twist = t("geometry_msgs/msg/Twist")(
            linear=t("geometry_msgs/msg/Vector3")(x=self.v, y=0.0, z=0.0),
            angular=t("geometry_msgs/msg/Vector3")(x=0.0, y=0.0, z=self.w),
        )
        message = t("nav_msgs/msg/Odometry")(
            header=_header(now, "odom"), child_frame_id="base_link",
            pose=t("geometry_msgs/msg/PoseWithCovariance")(
                pose=_pose(self.x, self.y, self.theta), covariance=covariance
            ),
            twist=t("geometry_msgs/msg/TwistWithCovariance")(twist=twist, covariance=covariance),
        )  # fmt: skip
        self._odom.put(bytes(STORE.serialize_cdr(message, "nav_msgs/msg/Odometry")))

    def _publish_scan(self, now: float) -> None:
        message = _t("sensor_msgs/msg/LaserScan")(
            header=_header(now, "base_scan"), angle_min=-math.pi,
            angle_max=math.pi - 2 * math.pi / BEAMS, angle_increment=2 * math.pi / BEAMS,
            time_increment=0.0, scan_time=0.1, range_min=0.05, range_max=RANGE_M,
            ranges=self._ranges(), intensities=np.empty(0, np.float32),
        )  # fmt: skip
        self._scan.put(bytes(STORE.serialize_cdr(message, "sensor_msgs/msg/LaserScan")))
