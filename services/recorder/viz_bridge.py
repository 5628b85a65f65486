"""Foxglove's view of a recording: antnav messages drawn as Foxglove well-known messages.

:class:`VizBridge` turns the messages Foxglove can show (:data:`VIZ_TYPES`) into
messages on ``/viz/...`` channels, written beside the bus messages they come from.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from common import foxglove
from common.grid import OccupancyGrid
from common.messages import (
    GlobalPath,
    GroundTruth,
    LocalPlan,
    MapMsg,
    MapUpdate,
    Odometry,
    SensedObstaclesMsg,
    msg_to_grid,
)
from common.topics import ROBOT_TOPICS, Topics

VIZ_MAP = "/viz/map"
VIZ_GLOBAL_PATH = "/viz/global_path"
VIZ_PRUNED_PATH = "/viz/pruned_path"
VIZ_LOCAL_PLAN = "/viz/local_plan"
VIZ_SCENE = "/viz/scene"
VIZ_SENSED = "/viz/sensed"
VIZ_TF = "/viz/tf"
VIZ_PREFIX = "/viz/"
"""Foxglove channels start with ``/``; bus keys never do, so the two cannot collide."""


@dataclass(frozen=True)
class VizOptions:
    """What the Foxglove scene needs that no message carries."""

    robot_radius_m: float = 0.2
    """Radius the robot is drawn with (a point robot is still drawn)."""
    detection_radius_m: float | None = None
    """Radius of the sensor's detection circle around the true pose; None draws none."""
    max_rate_hz: float = 20.0
    """Most drawings a second of one key's streaming messages (:data:`THINNED_TYPES`), in
    the recording's time; 0 draws every message.  A viewer shows a robot at display
    rate: drawing a 10 Hz control loop stays whole, a flood of 50 k/s on one key costs
    20 drawings a second instead of the recorder's CPU.  Every bus message is recorded
    either way."""

    def min_interval_ns(self) -> int:
        """The least log-time gap between two drawings of one key (0: no thinning)."""
        return 0 if self.max_rate_hz <= 0 else round(1e9 / self.max_rate_hz)


VizMessage = tuple[str, str, dict[str, Any]]
"""``(foxglove topic, schema name, message)``."""


class VizBridge:
    """Turns antnav messages into Foxglove messages; keeps the latest map for cell → metre.

    Entities carry the robot's name (``robot/global_path`` ...) so several
    robots share the ``/viz`` channels; the transform's child frame is
    ``base_link`` for ``topics.robot`` and ``{robot}/base_link`` for others.
    ``topics.robot`` is drawn in the classic colours, every other robot (a fleet's)
    in its own (:func:`common.foxglove.fleet_robot_colors`, in the order the robots
    first appear): body, global path, pruned path and local plan.
    Viz messages are stamped with the receive time, the clock Foxglove plays
    the recording by.  Not thread-safe: the caller serialises calls.
    """

    def __init__(self, topics: Topics, options: VizOptions | None = None) -> None:
        self.topics = topics
        self.options = options or VizOptions()
        self.grid: OccupancyGrid | None = None
        self.revision: int | None = None
        self._colors: dict[str, foxglove.RobotColors] = {topics.robot: foxglove.RobotColors()}

    def colors_of(self, robot: str) -> foxglove.RobotColors:
        """The colours ``robot`` is drawn in (a new robot gets the next fleet colours)."""
        if robot not in self._colors:
            self._colors[robot] = foxglove.fleet_robot_colors(len(self._colors) - 1)
        return self._colors[robot]

    def convert(self, topic_name: str, key: str, msg: Any, stamp: int) -> list[VizMessage]:
        """The Foxglove messages for one decoded antnav message (empty if none apply)."""
        robot = self._robot_of(key) if topic_name in ROBOT_TOPICS else ""
        if isinstance(msg, MapMsg):
            self.grid, self.revision = msg_to_grid(msg), msg.revision
            return [(VIZ_MAP, foxglove.GRID, foxglove.occupancy_grid(self.grid, stamp))]
        if isinstance(msg, MapUpdate):
            if self.grid is None or self.revision is None or msg.revision != self.revision + 1:
                return []  # missed an update: wait for the next whole map
            blocked = self.grid.blocked.copy()
            for row, col in msg.removed:
                if 0 <= row < self.grid.rows and 0 <= col < self.grid.cols:
                    blocked[row, col] = False
            cleared = OccupancyGrid(
                blocked, self.grid.cell_size_m, self.grid.origin_xy_m, self.grid.source
            )
            self.grid, self.revision = cleared.with_blocked(list(msg.added)), msg.revision
            return [(VIZ_MAP, foxglove.GRID, foxglove.occupancy_grid(self.grid, stamp))]
        if isinstance(msg, GlobalPath):
            if self.grid is None:
                return []
            full, pruned = foxglove.global_path_scenes(
                msg, self.grid, stamp, robot, self.colors_of(robot)
            )
            return [
                (VIZ_GLOBAL_PATH, foxglove.SCENE_UPDATE, full),
                (VIZ_PRUNED_PATH, foxglove.SCENE_UPDATE, pruned),
            ]
        if isinstance(msg, LocalPlan):
            scene = foxglove.local_plan_scene(msg, stamp, robot, self.colors_of(robot))
            return [(VIZ_LOCAL_PLAN, foxglove.SCENE_UPDATE, scene)]
        if isinstance(msg, GroundTruth):
            scene = foxglove.ground_truth_scene(
                msg,
                self.grid,
                stamp,
                robot=robot,
                robot_radius_m=self.options.robot_radius_m,
                detection_radius_m=self.options.detection_radius_m,
                colors=self.colors_of(robot),
            )
            return [(VIZ_SCENE, foxglove.SCENE_UPDATE, scene)]
        if isinstance(msg, SensedObstaclesMsg):
            scene = foxglove.sensed_scene(msg, self.grid, stamp, robot)
            return [(VIZ_SENSED, foxglove.SCENE_UPDATE, scene)]
        if isinstance(msg, Odometry):
            child = foxglove.ROBOT_FRAME
            if robot != self.topics.robot:
                child = f"{robot}/{foxglove.ROBOT_FRAME}"
            transform = foxglove.odometry_transform(msg, stamp, child)
            return [(VIZ_TF, foxglove.FRAME_TRANSFORM, transform)]
        return []

    def _robot_of(self, key: str) -> str:
        return key[len(self.topics.namespace) + 1 :].split("/", 1)[0]


VIZ_TYPES = (MapMsg, MapUpdate, GlobalPath, LocalPlan, GroundTruth, SensedObstaclesMsg, Odometry)
"""The message types :class:`VizBridge` draws."""
THINNED_TYPES = (LocalPlan, GroundTruth, SensedObstaclesMsg, Odometry)
"""The streaming ones, drawn at most :attr:`VizOptions.max_rate_hz` a second per key; the
map, its updates and global paths are always drawn."""
