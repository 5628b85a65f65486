"""What the ROS 2 bridge translates, without a bus: antnav messages ↔ standard ROS 2 CDR.

Out to ROS: a robot's :class:`~common.messages.VelocityCommand` becomes ``/cmd_vel``
(geometry_msgs/Twist, or TwistStamped), its :class:`~common.messages.GlobalPath` ``/plan``
and its :class:`~common.messages.LocalPlan` ``/local_plan`` (nav_msgs/Path in the map
frame; a global path's cells become their centres, by the latest map).  In from ROS: a
``/goal_pose`` (geometry_msgs/PoseStamped, what RViz's and Foxglove's goal tools send)
becomes a :class:`~common.messages.NavigationGoal` with a new goal id.

Nothing a ROS peer sends can raise out of here: a message that is not the type's CDR, or
that antnav cannot use (a goal in another frame, a non-finite pose), is counted under a
reason in :attr:`BridgeCore.refused` and logged at most once a second per topic.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import Counter

from common.grid import OccupancyGrid
from common.messages import GlobalPath, LocalPlan, MapMsg, NavigationGoal, Time, VelocityCommand
from common.messages.conversions import msg_to_grid
from common.ros2 import types

log = logging.getLogger("antnav.ros2_bridge")

WARNING_PERIOD_S = 1.0


class BridgeCore:
    """The translations of one robot's topics; thread-safe (Zenoh threads call it)."""

    def __init__(self, frame_id: str = "map", stamped_cmd_vel: bool = False) -> None:
        self.frame_id = frame_id
        self.stamped_cmd_vel = stamped_cmd_vel
        self.refused: Counter[str] = Counter()
        self.goals_sent = 0
        self._grid: OccupancyGrid | None = None
        self._waiting_path: GlobalPath | None = None
        self._lock = threading.Lock()
        self._warned: dict[str, float] = {}

    @property
    def has_map(self) -> bool:
        with self._lock:
            return self._grid is not None

    def on_map(self, msg: MapMsg) -> bytes | None:
        """Keep the map's geometry (a global path's cells are converted by it); the
        ``/plan`` of a global path that came before any map, to publish now."""
        grid = msg_to_grid(msg)
        with self._lock:
            self._grid = grid
            waiting, self._waiting_path = self._waiting_path, None
        return None if waiting is None else self.plan(waiting)

    def cmd_vel(self, msg: VelocityCommand) -> bytes:
        """``/cmd_vel``: Twist, or TwistStamped in the robot's base frame."""
        if self.stamped_cmd_vel:
            stamp_ns = msg.stamp.sec * 1_000_000_000 + msg.stamp.nsec
            return types.encode_twist_stamped(msg.v_mps, msg.w_rps, stamp_ns, "base_link")
        return types.encode_twist(msg.v_mps, msg.w_rps)

    def plan(self, msg: GlobalPath) -> bytes | None:
        """``/plan`` through the centres of the path's cells; None before any map came (the
        path is kept and converted when the map comes: :meth:`on_map`)."""
        with self._lock:
            grid = self._grid
            if grid is None:
                self._waiting_path = msg
                return None
        centres = [grid.cell_center_xy((row, col)) for row, col in msg.path]
        poses = [(x, y, 0.0) for x, y in centres]
        return types.encode_path(poses, _ns(msg.stamp), self.frame_id)

    def local_plan(self, msg: LocalPlan) -> bytes:
        """``/local_plan``: the poses of the chosen trajectory."""
        return types.encode_path(msg.poses, _ns(msg.stamp), self.frame_id)

    def goal(self, data: bytes) -> NavigationGoal | None:
        """The antnav goal of a ``/goal_pose``; None (counted) when it cannot be one."""
        try:
            pose = types.decode_pose_stamped(data)
        except types.RosMessageError as err:
            self.refuse("goal_pose", "malformed", str(err))
            return None
        if pose.frame_id not in ("", self.frame_id):
            self.refuse(
                "goal_pose", "frame",
                f"/goal_pose in frame {pose.frame_id!r}; antnav plans in {self.frame_id!r}",
            )  # fmt: skip
            return None
        with self._lock:
            self.goals_sent += 1
            number = self.goals_sent
        return NavigationGoal(
            stamp=Time.now(), goal_id=f"ros2-{number}-{pose.stamp_ns}",
            x=pose.x, y=pose.y, theta_rad=pose.theta,
        )  # fmt: skip

    def refuse(self, topic: str, reason: str, text: str) -> None:
        """Count ``reason`` and log ``text`` at most once a second per topic."""
        now = time.monotonic()
        with self._lock:
            self.refused[reason] += 1
            last = self._warned.get(topic)
            if last is not None and now - last < WARNING_PERIOD_S:
                return
            self._warned[topic] = now
        log.warning("ignored a %s message: %s", topic, text)


def _ns(stamp: Time) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nsec


__all__ = ["BridgeCore"]
