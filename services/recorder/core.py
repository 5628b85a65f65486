"""The recorder's core: bus samples in, MCAP channels out (no network here).

For each sample on ``{ns}/**`` :meth:`RecorderCore.on_sample`:

1. finds the key's message type (:func:`common.topics.type_for_key`, else the
   schema named in the sample's Zenoh encoding, e.g.
   ``application/json;antnav.Odometry``) and, the first time it sees the
   key, registers an MCAP channel with that type's ``SCHEMA`` name and
   self-contained JSON Schema (:func:`common.messages.json_schema`);
2. writes the payload byte for byte, log time = receive time (wall clock,
   ns), publish time = the message's ``stamp`` in ns when it has a readable
   one (simulation messages carry simulated time), else the receive time;
3. for the messages Foxglove can show, also writes a Foxglove well-known
   message on a ``/viz/...`` channel (:class:`VizBridge`).

Unknown keys (outside :mod:`common.topics`' layout, with no schema in their
encoding) are recorded too — nothing that crossed the bus is dropped for
being unexpected — on a channel with schema ``antnav.Unknown``
(``{"type": "object"}``), provided the payload is JSON: a payload that is not
is counted under ``skipped:<key>`` and not written, since the channel's
message encoding promises JSON to every reader.
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import msgspec

from common import foxglove
from common.grid import OccupancyGrid
from common.messages import (
    GlobalPath,
    GroundTruth,
    LocalPlan,
    MapMsg,
    MapUpdate,
    MessageError,
    Odometry,
    SensedObstaclesMsg,
    Time,
    decode,
    json_schema,
    msg_to_grid,
    type_for_schema,
)
from common.recording import McapRecorder
from common.topics import ROBOT_TOPICS, Topics, topic_name_for_key, type_for_key

UNKNOWN_SCHEMA_NAME = "antnav.Unknown"
UNKNOWN_SCHEMA: dict[str, Any] = {"type": "object"}

VIZ_MAP = "/viz/map"
VIZ_GLOBAL_PATH = "/viz/global_path"
VIZ_PRUNED_PATH = "/viz/pruned_path"
VIZ_LOCAL_PLAN = "/viz/local_plan"
VIZ_SCENE = "/viz/scene"
VIZ_SENSED = "/viz/sensed"
VIZ_TF = "/viz/tf"
VIZ_PREFIX = "/viz/"
"""Foxglove channels start with ``/``; bus keys never do, so the two cannot collide."""


class _Stamped(msgspec.Struct):
    """Just the ``stamp`` of any message (other fields ignored)."""

    stamp: Time | None = None


_stamp_decoder = msgspec.json.Decoder(_Stamped)


def stamp_ns(payload: bytes) -> int | None:
    """The ``stamp`` of a JSON message in nanoseconds, or ``None`` if it has none."""
    try:
        stamped = _stamp_decoder.decode(payload)
    except (msgspec.DecodeError, msgspec.ValidationError, RecursionError):
        return None  # RecursionError: nesting too deep to skip (garbage); record it unstamped
    return None if stamped.stamp is None else stamped.stamp.to_nanoseconds()


def _is_json(payload: bytes) -> bool:
    try:
        msgspec.json.decode(payload)
    except (msgspec.DecodeError, RecursionError):
        return False
    return True


@dataclass(frozen=True)
class VizOptions:
    """What the Foxglove scene needs that no message carries."""

    robot_radius_m: float = 0.2
    """Radius the robot is drawn with (a point robot is still drawn)."""
    detection_radius_m: float | None = None
    """Radius of the sensor's detection circle around the true pose; None draws none."""


VizMessage = tuple[str, str, dict[str, Any]]
"""``(foxglove topic, schema name, message)``."""


class VizBridge:
    """Turns antnav messages into Foxglove messages; keeps the latest map for cell → metre.

    Entities carry the robot's name (``robot/global_path`` ...) so several
    robots share the ``/viz`` channels; the transform's child frame is
    ``base_link`` for ``topics.robot`` and ``{robot}/base_link`` for others.
    Viz messages are stamped with the receive time, the clock Foxglove plays
    the recording by.  Not thread-safe: the caller serialises calls.
    """

    def __init__(self, topics: Topics, options: VizOptions | None = None) -> None:
        self.topics = topics
        self.options = options or VizOptions()
        self.grid: OccupancyGrid | None = None
        self.revision: int | None = None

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
            full, pruned = foxglove.global_path_scenes(msg, self.grid, stamp, robot)
            return [
                (VIZ_GLOBAL_PATH, foxglove.SCENE_UPDATE, full),
                (VIZ_PRUNED_PATH, foxglove.SCENE_UPDATE, pruned),
            ]
        if isinstance(msg, LocalPlan):
            scene = foxglove.local_plan_scene(msg, stamp, robot)
            return [(VIZ_LOCAL_PLAN, foxglove.SCENE_UPDATE, scene)]
        if isinstance(msg, GroundTruth):
            scene = foxglove.ground_truth_scene(
                msg,
                self.grid,
                stamp,
                robot=robot,
                robot_radius_m=self.options.robot_radius_m,
                detection_radius_m=self.options.detection_radius_m,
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


class RecorderCore:
    """Record bus samples into an :class:`~common.recording.McapRecorder`.

    Thread-safe (Zenoh calls :meth:`on_sample` from its own threads).
    :meth:`counters` gives ``recorded:<key>`` (bus messages written),
    ``viz:<foxglove topic>`` (Foxglove messages written), ``skipped:<key>``
    (non-JSON payloads on unknown keys) and ``viz_failed:<key>`` (messages
    that did not decode as their type, so were recorded but not drawn).
    """

    def __init__(
        self,
        recorder: McapRecorder,
        topics: Topics,
        *,
        viz: VizOptions | None = None,
        draw: bool = True,
        clock: Callable[[], int] = time.time_ns,
    ) -> None:
        self.recorder = recorder
        self.topics = topics
        self.bridge = VizBridge(topics, viz) if draw else None
        self._clock = clock
        self._lock = threading.Lock()
        self._types: dict[str, type[msgspec.Struct] | None] = {}
        self._counts: Counter[str] = Counter()

    def on_sample(
        self,
        key: str,
        payload: bytes,
        *,
        receive_ns: int | None = None,
        schema_hint: str | None = None,
    ) -> bool:
        """Record one sample; ``True`` if it was written.

        ``schema_hint`` is the schema named in the sample's encoding, used
        for keys outside the topic layout.
        """
        log_ns = self._clock() if receive_ns is None else receive_ns
        with self._lock:
            if key not in self._types and not self._register(key, payload, schema_hint):
                self._counts[f"skipped:{key}"] += 1
                return False
            cls = self._types[key]
            published = stamp_ns(payload)
            self.recorder.write(key, payload, log_ns, log_ns if published is None else published)
            self._counts[f"recorded:{key}"] += 1
            if self.bridge is not None and cls is not None and issubclass(cls, VIZ_TYPES):
                self._draw(key, cls, payload, log_ns)
        return True

    def _register(self, key: str, payload: bytes, schema_hint: str | None) -> bool:
        cls = type_for_key(self.topics, key)
        if cls is None and schema_hint:
            cls = type_for_schema(schema_hint)
        if cls is None:
            if not _is_json(payload):
                return False
            self.recorder.add_topic(key, UNKNOWN_SCHEMA_NAME, UNKNOWN_SCHEMA)
        else:
            self.recorder.add_topic(key, cls.SCHEMA, json_schema(cls))  # type: ignore[attr-defined]
        self._types[key] = cls
        return True

    def _draw(self, key: str, cls: type[msgspec.Struct], payload: bytes, log_ns: int) -> None:
        assert self.bridge is not None
        try:
            msg = decode(payload, cls)
        except MessageError:
            self._counts[f"viz_failed:{key}"] += 1
            return
        topic_name = topic_name_for_key(self.topics, key) or ""
        for viz_topic, schema_name, message in self.bridge.convert(topic_name, key, msg, log_ns):
            self.recorder.add_topic(viz_topic, schema_name, foxglove.load_schema(schema_name))
            self.recorder.write(viz_topic, msgspec.json.encode(message), log_ns, log_ns)
            self._counts[f"viz:{viz_topic}"] += 1

    def counters(self) -> dict[str, int]:
        """The counts so far (see the class docstring), sorted by name."""
        with self._lock:
            return dict(sorted(self._counts.items()))

    def recorded(self) -> dict[str, int]:
        """Bus messages written so far, per key."""
        with self._lock:
            return {
                name.removeprefix("recorded:"): n
                for name, n in sorted(self._counts.items())
                if name.startswith("recorded:")
            }


__all__ = [
    "UNKNOWN_SCHEMA",
    "UNKNOWN_SCHEMA_NAME",
    "VIZ_GLOBAL_PATH",
    "VIZ_LOCAL_PLAN",
    "VIZ_MAP",
    "VIZ_PREFIX",
    "VIZ_PRUNED_PATH",
    "VIZ_SCENE",
    "VIZ_SENSED",
    "VIZ_TF",
    "RecorderCore",
    "VizBridge",
    "VizOptions",
    "stamp_ns",
]
