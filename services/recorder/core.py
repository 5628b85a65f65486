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

The recorder is a best-effort observer: it must never slow a publisher.
Zenoh's callback only hands each sample to a :class:`SampleQueue` (constant
time: key, payload bytes, encoding, source info, receive time) and returns;
:class:`RecorderPipeline`'s writer thread takes them from there through
:meth:`RecorderCore.on_sample` into the file.  What the recorder could not
keep is counted per key, never waited for:

- ``dropped:<key>``: the queue was full (the writer fell behind), so the
  sample was let go on arrival;
- ``missed:<key>``: samples that never reached the recorder (dropped on a
  congested link), from jumps in the publishers' sequence numbers (Zenoh
  source info: one stream per key and publisher, ``(zid, eid)``; a new
  publisher, or one whose numbers start again, is not a gap).  Samples
  without source info (a bare ``session.put``) cannot be checked.

``received:<key>`` counts every sample that arrived.  With the machine idle
nothing is dropped or missed, and on a clean stop the queue is drained before
the file is closed.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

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
from common.recording import McapRecorder, RecordingWriteError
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

DEFAULT_QUEUE_MESSAGES = 20_000
"""Samples the queue holds before it drops (tens of seconds of a mission's traffic)."""
DEFAULT_QUEUE_BYTES = 64 * 1024 * 1024
"""Payload bytes the queue holds before it drops (a sample arriving at an empty queue is
always taken, however large)."""
EXIT_WRITE_FAILED = 4
"""The recorder service's exit status when writing failed mid-run (disk full, I/O error);
its last log line is then ``recorder: error: cannot write FILE: ...``."""
MAX_COUNTER_NAME = 256
"""Longest counter name a ServiceStatus carries (``ShortText``); longer ones (a foreign
key of 250 characters) are left out of the status, not of the file's metadata."""

log = logging.getLogger("antnav.recorder")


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

    Thread-safe; the recorder service calls :meth:`on_sample` from its writer
    thread (:class:`RecorderPipeline`), tests call it directly.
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


# --------------------------------------------------------------------------- the pipeline


def schema_of_encoding(encoding: str | None) -> str | None:
    """``antnav.Odometry`` from the Zenoh encoding ``application/json;antnav.Odometry``."""
    if not encoding:
        return None
    _, _, schema = encoding.partition(";")
    return schema or None


class SampleSource(NamedTuple):
    """Who published a sample, from its Zenoh source info."""

    zid: str
    """The publishing session's Zenoh id (hex)."""
    eid: int
    """The publisher's entity id within that session."""
    sn: int
    """The publisher's sequence number: 0 for its first sample, then one more each."""


def sample_source(info: Any) -> SampleSource | None:
    """A :class:`SampleSource` from a ``zenoh.SourceInfo`` (or anything shaped like one:
    ``source_id.zid``, ``source_id.eid``, ``source_sn``); None when there is none."""
    if info is None:
        return None
    try:
        source_id = info.source_id
        return SampleSource(str(source_id.zid), int(source_id.eid), int(info.source_sn))
    except (AttributeError, TypeError, ValueError):
        return None


class SequenceGaps:
    """Samples that never arrived, from jumps in each publisher's sequence numbers.

    One stream per ``(key, zid, eid)``.  A number one past the last is no gap; a
    jump of ``n`` means ``n - 1`` samples were lost on the way; a number that
    does not grow (a publisher that started again, a duplicate) starts the
    stream afresh.  The first sample of a stream is never a gap: a recorder
    that joins late has not lost what was published before it.  Not
    thread-safe: the caller serialises calls.
    """

    def __init__(self) -> None:
        self._last: dict[tuple[str, str, int], int] = {}

    def observe(self, key: str, source: SampleSource) -> int:
        """The samples missed on ``key`` just before this one (0 if none)."""
        stream = (key, source.zid, source.eid)
        last = self._last.get(stream)
        self._last[stream] = source.sn
        if last is None or source.sn <= last:
            return 0
        return source.sn - last - 1


class QueuedSample(NamedTuple):
    """One sample as the Zenoh callback hands it over."""

    key: str
    payload: bytes
    receive_ns: int
    encoding: str | None


class SampleQueue:
    """The bounded hand-over from Zenoh's callback to the writer thread.

    :meth:`offer` (the callback's side) does constant-time work under a short
    lock and never blocks: it counts the sample as received, checks its
    sequence number (:class:`SequenceGaps`) and queues it, or, when the queue
    holds ``max_messages`` samples or ``max_bytes`` payload bytes, drops it and
    counts it.  :meth:`take` (the writer's side) waits for samples.  After
    :meth:`close` every offer is dropped (and counted).
    """

    def __init__(
        self,
        max_messages: int = DEFAULT_QUEUE_MESSAGES,
        max_bytes: int = DEFAULT_QUEUE_BYTES,
    ) -> None:
        if max_messages < 1 or max_bytes < 1:
            raise ValueError("a sample queue needs room for at least one sample")
        self.max_messages = max_messages
        self.max_bytes = max_bytes
        self._ready = threading.Condition(threading.Lock())
        self._queue: deque[QueuedSample] = deque()
        self._bytes = 0
        self._closed = False
        self._gaps = SequenceGaps()
        self.received: Counter[str] = Counter()
        self.dropped: Counter[str] = Counter()
        self.missed: Counter[str] = Counter()
        self.peak = 0
        """The most samples the queue has held at once."""

    def offer(
        self,
        key: str,
        payload: bytes,
        receive_ns: int,
        encoding: str | None = None,
        source: SampleSource | None = None,
    ) -> bool:
        """Queue one sample; False if it was dropped (queue full or closed)."""
        with self._ready:
            self.received[key] += 1
            if source is not None:
                gap = self._gaps.observe(key, source)
                if gap:
                    self.missed[key] += gap
            queued = len(self._queue)
            if self._closed or (
                queued
                and (queued >= self.max_messages or self._bytes + len(payload) > self.max_bytes)
            ):
                self.dropped[key] += 1
                return False
            self._queue.append(QueuedSample(key, payload, receive_ns, encoding))
            self._bytes += len(payload)
            if queued + 1 > self.peak:
                self.peak = queued + 1
            self._ready.notify()
            return True

    def take(self, timeout_s: float, max_items: int = 512) -> list[QueuedSample]:
        """Up to ``max_items`` samples, oldest first; waits up to ``timeout_s`` for one."""
        with self._ready:
            if not self._queue:
                self._ready.wait(timeout_s)
            batch = []
            while self._queue and len(batch) < max_items:
                sample = self._queue.popleft()
                self._bytes -= len(sample.payload)
                batch.append(sample)
            return batch

    def __len__(self) -> int:
        with self._ready:
            return len(self._queue)

    def count_dropped(self, samples: list[QueuedSample]) -> None:
        """Count samples taken from the queue but never written as dropped."""
        with self._ready:
            for sample in samples:
                self.dropped[sample.key] += 1

    def discard(self) -> int:
        """Drop every queued sample, counting each as dropped; how many there were."""
        with self._ready:
            count = len(self._queue)
            for sample in self._queue:
                self.dropped[sample.key] += 1
            self._queue.clear()
            self._bytes = 0
            return count

    def close(self) -> None:
        """Take no more samples (those queued can still be taken)."""
        with self._ready:
            self._closed = True
            self._ready.notify_all()

    def counters(self) -> dict[str, int]:
        """``received:<key>``, ``dropped:<key>``, ``missed:<key>`` and ``queue_peak``."""
        with self._ready:
            return {
                **{f"received:{key}": n for key, n in self.received.items()},
                **{f"dropped:{key}": n for key, n in self.dropped.items()},
                **{f"missed:{key}": n for key, n in self.missed.items()},
                "queue_peak": self.peak,
            }


class RecorderPipeline:
    """The writer thread: samples from a :class:`SampleQueue` into a :class:`RecorderCore`.

    :meth:`stop` drains the queue before it returns (everything that was
    queued is written), so a clean stop loses nothing.  A write error
    (:class:`~common.recording.RecordingWriteError`: disk full, ...) ends the
    writing: the queue is closed (later samples count as dropped),
    :attr:`failure` holds the error and ``on_failure`` is called once, on the
    writer thread.  Any other error on one sample is counted (``errors``) and
    logged at most once a second, and the next sample is written.
    """

    def __init__(
        self,
        core: RecorderCore,
        queue: SampleQueue,
        *,
        on_failure: Callable[[RecordingWriteError], None] | None = None,
    ) -> None:
        self.core = core
        self.queue = queue
        self.failure: RecordingWriteError | None = None
        self._on_failure = on_failure
        self._stopping = threading.Event()
        self._errors = 0
        self._last_error_log = 0.0
        self._thread = threading.Thread(target=self._run, name="recorder-writer", daemon=True)

    def start(self) -> None:
        self._thread.start()

    @property
    def write_failure(self) -> RecordingWriteError | None:
        """The error that ended the writing: the writer thread's, or the file's own
        (a failed flush or close)."""
        return self.failure or self.core.recorder.failure

    def stop(self, timeout_s: float | None = None) -> bool:
        """Write what is queued, then end the thread; True if it ended within ``timeout_s``."""
        self._stopping.set()
        self.queue.close()
        if self._thread.is_alive():
            self._thread.join(timeout_s)
        return not self._thread.is_alive()

    def _run(self) -> None:
        while True:
            batch = self.queue.take(0.1)
            if not batch:
                if self._stopping.is_set():
                    return
                continue
            for position, sample in enumerate(batch):
                try:
                    self.core.on_sample(
                        sample.key,
                        sample.payload,
                        receive_ns=sample.receive_ns,
                        schema_hint=schema_of_encoding(sample.encoding),
                    )
                except RecordingWriteError as err:
                    self._fail(err, batch[position:])
                    return
                except Exception as err:  # one bad sample never stops the recording
                    self._error(sample.key, err)

    def _fail(self, err: RecordingWriteError, unwritten: list[QueuedSample]) -> None:
        self.failure = err
        self.queue.close()
        # What was taken or queued but not written counts as dropped.
        self.queue.count_dropped(unwritten)
        self.queue.discard()
        if self._on_failure is not None:
            self._on_failure(err)

    def _error(self, key: str, err: Exception) -> None:
        self._errors += 1
        now = time.monotonic()
        if now - self._last_error_log >= 1.0:
            self._last_error_log = now
            log.warning("could not record a sample on %s: %s: %s", key, type(err).__name__, err)

    def counters(self) -> dict[str, int]:
        """The core's and the queue's counters, ``errors``, and ``write_failed`` (0 or 1)
        with ``kept_messages`` once writing failed; names a ServiceStatus can carry."""
        counters = {**self.core.counters(), **self.queue.counters(), "errors": self._errors}
        failure = self.write_failure
        if failure is not None:
            counters["write_failed"] = 1
            counters["kept_messages"] = failure.kept_messages
        return {name: n for name, n in sorted(counters.items()) if len(name) <= MAX_COUNTER_NAME}

    def metadata(self) -> dict[str, str]:
        """The per-key counts for the file's :data:`~common.recording.RECORDER_METADATA`
        record: ``received:``, ``dropped:``, ``missed:``, ``recorded:<key>``, and ``state``."""
        queue_counts = self.queue.counters()
        recorded = {f"recorded:{key}": n for key, n in self.core.recorded().items()}
        entries = {name: str(n) for name, n in sorted({**queue_counts, **recorded}.items())}
        entries["state"] = "failed" if self.write_failure is not None else "complete"
        entries["errors"] = str(self._errors)
        return entries


__all__ = [
    "DEFAULT_QUEUE_BYTES",
    "DEFAULT_QUEUE_MESSAGES",
    "EXIT_WRITE_FAILED",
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
    "QueuedSample",
    "RecorderCore",
    "RecorderPipeline",
    "SampleQueue",
    "SampleSource",
    "SequenceGaps",
    "VizBridge",
    "VizOptions",
    "sample_source",
    "schema_of_encoding",
    "stamp_ns",
]
