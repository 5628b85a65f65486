"""An antnav recording as a ROS 2 bag: rosbag2 (version 9), MCAP storage, CDR messages.

The bag is what ``ros2 bag record`` would write (MCAP profile ``ros2``, ``ros2msg``
schemas of ROS 2 Jazzy's types, ``cdr`` messages, a ``metadata.yaml`` beside it), so
``ros2 bag info/play``, RViz, Foxglove and rosbags read it.  Which keys become which
topics: :mod:`antnav.ros2_topics` (map, cmd_vel, odom, the global and local plans and
the goal; a fleet's robots each under ``/NAME/``).

Conversions (REP 103/105: metres and radians, the ``map`` frame):

- ``/map`` (OccupancyGrid): 0 free, 100 blocked, rows flipped so the first is at the
  origin; offered *transient local* (latched, depth 1, as nav2_map_server does), so
  ``ros2 bag play`` republishes it latched and a late RViz still gets it (no QoS
  override needed).
- ``/plan`` (Path): the centres of the global path's cells, by the map in effect (the
  latest one before the path, else the recording's first: a path recorded before its
  map still gets its place); each pose heads for the next one, the last keeps the
  heading before it.  A recording with paths but no map cannot place them: they are
  skipped (and said so).
- ``/local_plan`` (Path): the DWA trajectory's poses as they are.
- ``/cmd_vel``: Twist (linear.x = v, angular.z = w); TwistStamped in the robot's
  ``base_link`` with ``stamped_cmd_vel``.
- ``/odom`` (Odometry): antnav's odometry is the robot's pose in the map frame, so
  ``header.frame_id`` is ``map`` and ``child_frame_id`` the robot's ``base_link``
  (``NAME/base_link`` in a fleet); covariances zero.
- ``/goal_pose`` (PoseStamped): the goal's position, heading ``theta_rad`` (0 when the
  goal has none).

Times: each message is written at its MCAP log time (the recording's time line: the
recorder's receive time, or, from recorders that follow the simulation's clock, the
simulated time anchored at the wall time the recording began), and its header is
stamped with that same time, so headers and the bag's clock (``ros2 bag play
--clock``) agree.  The messages' own ``stamp`` (simulated seconds since the run began)
is not kept.

Not exported (no standard ROS 2 type, or nothing a ROS 2 tool would read): sensed
obstacles, navigation status, goal cancels, ground truth, mission outcomes, service
statuses, the simulated clock (``ros2 bag play --clock`` publishes the bag's own),
map updates (the map server publishes the whole map after each, and that is exported),
keys outside antnav's topic layout and the ``/viz/...`` Foxglove channels (drawings of
the bus topics above).  Each skipped key is listed in :attr:`ExportResult.skipped`;
a message that does not decode as its type is left out and counted in
:attr:`ExportResult.unreadable`.
"""

from __future__ import annotations

import math
import shutil
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from antnav.errors import CliError
from antnav.ros2_topics import (
    VIZ_PREFIX,
    TopicPlan,
    frame_prefix,
    plan_topics,
    skip_reason,
    topic_kind,
)
from common.grid import OccupancyGrid
from common.messages import (
    GlobalPath,
    LocalPlan,
    MapMsg,
    MessageError,
    NavigationGoal,
    Odometry,
    VelocityCommand,
    decode,
)
from common.messages.conversions import msg_to_grid
from common.ros2 import types

if TYPE_CHECKING:
    from common.recording import RecordedMessage

BAG_VERSION: Literal[9] = 9
MAP_FRAME = "map"
NO_MAP_REASON = "no map in the recording to place its cells"


@dataclass
class ExportedTopic:
    """One topic of the bag, the recorded key it came from, and how many messages it got."""

    ros_topic: str
    msgtype: str
    key: str
    messages: int = 0


@dataclass(frozen=True)
class SkippedKey:
    """A recorded key that was not exported, with its message count and why."""

    key: str
    kind: str
    """Its antnav topic name, ``viz`` or ``unknown`` (:func:`~antnav.ros2_topics.topic_kind`)."""
    messages: int
    reason: str


@dataclass
class ExportResult:
    """What :func:`export_ros2` wrote."""

    recording: Path
    bag: Path
    namespace: str
    topics: list[ExportedTopic]
    skipped: list[SkippedKey]
    unreadable: Counter[str] = field(default_factory=Counter)
    """Recorded key → messages that did not decode as its type (left out)."""
    problem: str | None = None
    """The recording's damage or torn tail, in one line (None for a sound file)."""
    damaged: bool = False

    @property
    def messages(self) -> int:
        return sum(topic.messages for topic in self.topics)

    def as_dict(self) -> dict[str, Any]:
        """The result as plain JSON-able values (``antnav export --json``)."""
        return {
            "recording": str(self.recording),
            "bag": str(self.bag),
            "format": "rosbag2",
            "version": BAG_VERSION,
            "storage": "mcap",
            "namespace": self.namespace,
            "messages": self.messages,
            "topics": [
                {"topic": t.ros_topic, "type": t.msgtype, "key": t.key, "messages": t.messages}
                for t in self.topics
            ],
            "skipped": [
                {"key": s.key, "kind": s.kind, "messages": s.messages, "reason": s.reason}
                for s in self.skipped
            ],
            "unreadable": dict(sorted(self.unreadable.items())),
            "problem": self.problem,
        }


def path_poses(centres: Sequence[tuple[float, float]]) -> list[tuple[float, float, float]]:
    """``centres`` as poses, each heading for the next; the last keeps the one before it."""
    poses: list[tuple[float, float, float]] = []
    for n, (x, y) in enumerate(centres):
        if n + 1 < len(centres):
            next_x, next_y = centres[n + 1]
            theta = math.atan2(next_y - y, next_x - x)
        else:
            theta = poses[-1][2] if poses else 0.0
        poses.append((x, y, theta))
    return poses


class Converter:
    """antnav payloads → CDR of their ROS 2 type, keeping the latest map's geometry."""

    def __init__(self, first_map: MapMsg | None, stamped_cmd_vel: bool = False) -> None:
        self.grid: OccupancyGrid | None = None if first_map is None else msg_to_grid(first_map)
        self.stamped_cmd_vel = stamped_cmd_vel

    def convert(self, plan: TopicPlan, payload: bytes, log_ns: int) -> bytes:
        """The CDR of one recorded message; :class:`ValueError` (a :class:`MessageError`
        among them) when it is not a valid message of its type."""
        kind = plan.kind
        if kind == "map":
            grid = self.grid = msg_to_grid(decode(payload, MapMsg))
            reading = types.GridReading(
                grid.blocked, grid.cell_size_m, grid.origin_xy_m[0], grid.origin_xy_m[1],
                log_ns, MAP_FRAME,
            )  # fmt: skip
            return types.encode_occupancy_grid(reading)
        base_link = f"{frame_prefix(plan)}base_link"
        if kind == "cmd_vel":
            command = decode(payload, VelocityCommand)
            if self.stamped_cmd_vel:
                return types.encode_twist_stamped(command.v_mps, command.w_rps, log_ns, base_link)
            return types.encode_twist(command.v_mps, command.w_rps)
        if kind == "odom":
            odom = decode(payload, Odometry)
            reading_odom = types.OdometryReading(
                odom.x, odom.y, odom.theta, log_ns, MAP_FRAME, odom.v, odom.w
            )
            return types.encode_odometry(reading_odom, child_frame_id=base_link)
        if kind == "global_path":
            path = decode(payload, GlobalPath)
            if self.grid is None:
                raise MessageError(NO_MAP_REASON)
            centres = [self.grid.cell_center_xy((row, col)) for row, col in path.path]
            return types.encode_path(path_poses(centres), log_ns, MAP_FRAME)
        if kind == "local_plan":
            local = decode(payload, LocalPlan)
            return types.encode_path(local.poses, log_ns, MAP_FRAME)
        if kind == "goal":
            goal = decode(payload, NavigationGoal)
            theta = 0.0 if goal.theta_rad is None else goal.theta_rad
            return types.encode_pose_stamped(goal.x, goal.y, theta, log_ns, MAP_FRAME)
        raise AssertionError(f"no conversion for {kind}")


def _first_map(recording: Path, map_key: str) -> MapMsg | None:
    """The recording's first map that decodes, None if it has none."""
    from common.recording import RecordingDamage, iter_recorded

    for record in iter_recorded(recording, topics=[map_key], damage=RecordingDamage()):
        try:
            return decode(record.payload, MapMsg)
        except MessageError:
            continue
    return None


def export_ros2(
    recording: str | Path, out: str | Path, *, stamped_cmd_vel: bool = False
) -> ExportResult:
    """Write the standard-typed topics of ``recording`` into a new rosbag2 folder ``out``.

    Raises :class:`CliError` (exit 2) for a recording that is missing, not MCAP or has
    no standard-typed topic, and for an ``out`` that exists already or cannot be made.
    A damaged recording is exported as far as it can be read (:attr:`ExportResult.problem`).
    """
    from antnav.replay_command import recording_namespace
    from common.recording import RecordingDamage, RecordingError, inspect_recording, iter_recorded

    recording, out = Path(recording), Path(out)
    try:
        summary = inspect_recording(recording)
    except RecordingError as err:
        raise CliError("bad_recording", str(err)) from None
    counts = {c.topic: c.message_count for c in summary.channels if c.message_count > 0}
    if all(key.startswith(VIZ_PREFIX) for key in counts):
        raise CliError(
            "bad_recording", f"{recording}: no topic with a standard ROS 2 type (no bus messages)"
        )
    namespace = recording_namespace(summary)
    map_key = f"{namespace}/map"
    skipped = [
        SkippedKey(key, topic_kind(namespace, key), n, reason)
        for key, n in counts.items()
        if (reason := skip_reason(namespace, key)) is not None
    ]
    wanted = [key for key in counts if skip_reason(namespace, key) is None]
    chosen = plan_topics(namespace, wanted, stamped_cmd_vel=stamped_cmd_vel)
    try:
        first_map = _first_map(recording, map_key) if map_key in counts else None
        if first_map is None:
            skipped += [
                SkippedKey(p.key, p.kind, counts[p.key], NO_MAP_REASON)
                for p in chosen
                if p.kind == "global_path"
            ]
            chosen = [p for p in chosen if p.kind != "global_path"]
        plans = {plan.key: plan for plan in chosen}
        if not plans:
            no_map = len(chosen) < len(wanted)
            unplaced = " (its global paths have no map to place them)" if no_map else ""
            raise CliError(
                "bad_recording",
                f"{recording}: no topic with a standard ROS 2 type (map, cmd_vel, odom, "
                f"global_path, local_plan, goal) to export{unplaced}",
            )
        _refuse_existing(out)
        result = ExportResult(
            recording, out, namespace, [], skipped, problem=summary.problem(),
            damaged=summary.damaged,
        )  # fmt: skip
        converter = Converter(first_map, stamped_cmd_vel)
        records = iter_recorded(recording, topics=list(plans), damage=RecordingDamage())
        _write_bag(out, plans, records, converter, result)
    except RecordingError as err:  # the file went away or changed while being read
        raise CliError("bad_recording", str(err)) from None
    return result


def _refuse_existing(out: Path) -> None:
    if out.exists() or out.is_symlink():
        raise CliError(
            "bad_output",
            f"{out} exists already: a rosbag2 bag is written into a new folder "
            "(remove it or name another)",
        )


def _write_bag(
    out: Path,
    plans: dict[str, TopicPlan],
    records: Iterable[RecordedMessage],
    converter: Converter,
    result: ExportResult,
) -> None:
    """Write ``records`` (of :func:`~common.recording.iter_recorded`) into a new bag at
    ``out``; the folder is removed again if the export fails or writes nothing."""
    from rosbags.interfaces import Connection
    from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

    writer = Writer(out, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
    writer.set_custom_data("antnav.recording", str(result.recording))
    try:
        writer.open()
    except WriterError:  # made by someone else since _refuse_existing: not ours to remove
        _refuse_existing(out)
        raise
    except OSError as err:  # the folder cannot be made, or the bag file in it
        if out.is_dir():  # it did not exist before: this open made it
            shutil.rmtree(out, ignore_errors=True)
        raise CliError("bad_output", f"cannot create bag {out}: {_reason(err)}") from None
    connections: dict[str, tuple[Connection, ExportedTopic]] = {}
    try:
        for record in records:
            plan = plans[record.key]
            try:
                data = converter.convert(plan, record.payload, record.log_time_ns)
            except ValueError:
                result.unreadable[record.key] += 1
                continue
            entry = connections.get(record.key)
            if entry is None:
                connection = writer.add_connection(
                    plan.ros_topic, plan.msgtype, typestore=types.typestore(),
                    serialization_format="cdr", offered_qos_profiles=[plan.qos],
                )  # fmt: skip
                entry = connections[record.key] = (
                    connection,
                    ExportedTopic(plan.ros_topic, plan.msgtype, plan.key),
                )
                result.topics.append(entry[1])
            writer.write(entry[0], record.log_time_ns, data)
            entry[1].messages += 1
        if not connections:
            raise CliError(
                "bad_recording",
                f"{result.recording}: none of its {sum(result.unreadable.values())} messages "
                "with a standard ROS 2 type decodes; nothing to export",
            )
        writer.close()
    except BaseException as err:
        writer.abort()
        shutil.rmtree(out, ignore_errors=True)
        if isinstance(err, OSError):  # disk full, I/O error
            raise CliError("bad_output", f"cannot write bag {out}: {_reason(err)}") from None
        raise


def _reason(err: Exception) -> str:
    return err.strerror if isinstance(err, OSError) and err.strerror else str(err)


__all__ = [
    "BAG_VERSION",
    "MAP_FRAME",
    "Converter",
    "ExportResult",
    "ExportedTopic",
    "SkippedKey",
    "export_ros2",
    "path_poses",
]
