"""The bridge as the robot's base (``--as-base``): a ROS robot in place of antnav's simulator.

With no antnav simulator and map server, the bridge holds their liveliness tokens and
plays their part from what the ROS robot publishes:

* ``/map`` (nav_msgs/OccupancyGrid, latched) becomes the antnav map: published on
  ``{ns}/map`` and served to queries there (latched), a new revision per change;
* each ``/odom`` (nav_msgs/Odometry) at least one control period after the last becomes
  a tick: the reading of the newest ``/scan`` (sensor_msgs/LaserScan) through the
  :class:`~common.perception.scan_tracker.ScanTracker` (new blocked cells, moving
  obstacles; an empty reading without a scan), a realtime ClockTick and the Odometry,
  in the simulator's order (sensed, clock, odometry), stamped with the bridge's own
  clock (seconds since it started: ROS stamps may be zero or another host's).

Decisions (open points): the odometry's pose is taken as the map frame (the odom frame
coinciding with map: no localisation, no drift; map → odom from ``/tf`` is not read),
and the scanner as sitting at the robot's centre, looking along its heading (no TF).
A ROS message that cannot be used is counted and logged (``BridgeCore.refuse``).
"""

from __future__ import annotations

import threading
import time

import msgspec
import zenoh

from common.bus import BusCounters, Publisher
from common.grid import OccupancyGrid
from common.messages import (
    ClockTick,
    MapMsg,
    MovingObstacle,
    Odometry,
    SensedObstaclesMsg,
    Time,
    encode,
    map_to_msg,
)
from common.perception.scan_tracker import ScanTracker
from common.ros2 import types
from common.topics import Topics
from services.ros2_bridge.core import BridgeCore

MAP_ENCODING = zenoh.Encoding.APPLICATION_JSON.with_schema(MapMsg.SCHEMA)


class RobotBase:
    """The map, the ticks and the sensing of a ROS robot, on antnav's bus."""

    def __init__(
        self,
        session: zenoh.Session,
        topics: Topics,
        core: BridgeCore,
        counters: BusCounters,
        period_s: float,
    ) -> None:
        self.core = core
        self.period_s = period_s
        self.ticks = 0
        self.map_revision = 0
        self._started = time.monotonic()
        self._last_tick = -float("inf")
        self._lock = threading.Lock()
        self._grid: OccupancyGrid | None = None
        self._map_payload: bytes | None = None
        self._tracker: ScanTracker | None = None
        self._scan: types.ScanReading | None = None
        self._maps = Publisher(session, topics.map, MapMsg, counters=counters)
        self._sensed = Publisher(session, topics.sensed, SensedObstaclesMsg, counters=counters)
        self._clock = Publisher(session, topics.clock, ClockTick, counters=counters)
        self._odom = Publisher(session, topics.odom, Odometry, counters=counters)
        self._map_key = topics.map
        self._queryable = session.declare_queryable(topics.map, self._on_query, complete=True)

    @property
    def has_map(self) -> bool:
        with self._lock:
            return self._grid is not None

    def on_map(self, data: bytes) -> None:
        """A ``/map``: a new revision of the antnav map unless it is the same map again;
        one antnav cannot hold (too many cells, a bad origin) is refused, the old one kept."""
        try:
            reading = types.decode_occupancy_grid(data)
            origin = (reading.origin_x_m, reading.origin_y_m)
            grid = OccupancyGrid(reading.blocked, reading.cell_size_m, origin)
            msg = map_to_msg(grid, self.map_revision + 1)
        except types.RosMessageError as err:
            self.core.refuse("map", "malformed", str(err))
            return
        except ValueError as err:  # GridError, MapMsg's limits: not a map antnav can hold
            self.core.refuse("map", "unusable", f"{types.OCCUPANCY_GRID}: {err}")
            return
        with self._lock:
            old = self._grid
            if old is not None and _same_map(old, grid):
                return  # the same map again (a latched map comes to each late subscriber)
            self.map_revision += 1
            if msg.revision != self.map_revision:  # another map came in between
                msg = msgspec.structs.replace(msg, revision=self.map_revision)
            self._grid, self._map_payload = grid, encode(msg)
            self._tracker = ScanTracker(grid)
        self._maps.publish(msg)  # the bridge's own map subscriber hands it to the core too

    def on_scan(self, data: bytes) -> None:
        try:
            reading = types.decode_laser_scan(data)
        except types.RosMessageError as err:
            self.core.refuse("scan", "malformed", str(err))
            return
        with self._lock:
            self._scan = reading

    def on_odom(self, data: bytes) -> None:
        """A tick, if a control period has passed since the last one and a map is known."""
        try:
            odom = types.decode_odometry(data)
        except types.RosMessageError as err:
            self.core.refuse("odom", "malformed", str(err))
            return
        now = time.monotonic()
        with self._lock:
            if self._grid is None:
                self.core.refuse("odom", "odom_before_map", "no /map has come yet")
                return
            if now - self._last_tick < self.period_s:
                return
            self._last_tick = now
            tick, self.ticks = self.ticks, self.ticks + 1
            scan, tracker = self._scan, self._tracker
        now_s = now - self._started
        stamp = Time.from_seconds(now_s)
        cells: list[tuple[int, int]] = []
        cleared: list[tuple[int, int]] = []
        moving: list[MovingObstacle] = []
        if scan is not None and tracker is not None:
            sensed = tracker.update(scan.scan, (odom.x, odom.y, odom.theta), now_s)
            cells, cleared = sensed.cells, sensed.cleared
            for o in sensed.moving:
                try:
                    disc = MovingObstacle(
                        id=o.id, x=o.x, y=o.y, vx=o.vx, vy=o.vy, shape="disc", size_m=o.size_m
                    )
                    moving.append(disc)
                except ValueError as err:  # an implausible track (a bad association)
                    self.core.refuse("scan", "implausible_track", str(err))
        try:
            pose = Odometry(
                stamp=stamp, tick=tick, x=odom.x, y=odom.y, theta=odom.theta, v=odom.v, w=odom.w
            )
        except ValueError as err:  # off any map antnav can hold, or an absurd speed
            self.core.refuse("odom", "implausible", str(err))
            return
        reading = SensedObstaclesMsg(
            stamp=stamp, tick=tick, cells=cells, moving=moving, cleared=cleared
        )
        self._sensed.publish(reading)
        self._clock.publish(ClockTick(stamp=stamp, tick=tick, mode="realtime"))
        self._odom.publish(pose)

    def _on_query(self, query: zenoh.Query) -> None:
        with self._lock:
            payload = self._map_payload
        try:
            with query:
                if payload is not None:
                    query.reply(self._map_key, payload, encoding=MAP_ENCODING)
        except Exception:  # never into Zenoh
            self.core.refuse("map", "query_failed", "could not answer a map query")

    def undeclare(self) -> None:
        self._queryable.undeclare()
        for publisher in (self._maps, self._sensed, self._clock, self._odom):
            publisher.undeclare()


def _same_map(a: OccupancyGrid, b: OccupancyGrid) -> bool:
    return (
        a.shape == b.shape and a.cell_size_m == b.cell_size_m
        and tuple(a.origin_xy_m) == tuple(b.origin_xy_m) and bool((a.blocked == b.blocked).all())
    )  # fmt: skip


__all__ = ["RobotBase"]
