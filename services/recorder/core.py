"""The recorder's core: bus samples in, MCAP channels out (no network here).

For each sample on ``{ns}/**`` :meth:`RecorderCore.on_sample`:

1. finds the key's message type (:func:`common.topics.type_for_key`, else the
   schema named in the sample's Zenoh encoding, e.g.
   ``application/json;antnav.Odometry``) and, the first time it sees the
   key, registers an MCAP channel with that type's ``SCHEMA`` name and
   self-contained JSON Schema (:func:`common.messages.json_schema`);
2. writes the payload byte for byte, log time = the simulation's clock
   (:class:`~services.recorder.sim_clock.SimulationClock`: the receive time before
   any ClockTick, then the newest tick's simulated time, so a recording plays at the
   robot's speed), publish time = the receive time (wall clock, ns);
3. for the messages Foxglove can show, also writes a Foxglove well-known
   message on a ``/viz/...`` channel (:class:`VizBridge`); a streaming key's message
   within ``1 / max_rate_hz`` of log time after the last one drawn is recorded but not
   drawn (:attr:`VizOptions.max_rate_hz`, counted as ``viz_thinned``).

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

The module, with the pieces beside it: :mod:`~services.recorder.viz_bridge`
(:class:`VizBridge`), :mod:`~services.recorder.sample_queue` (:class:`SampleQueue`)
and :mod:`~services.recorder.pipeline` (:class:`RecorderPipeline`); every name is
still importable from ``services.recorder.core``.
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

import msgspec

from common import foxglove
from common.messages import (
    MessageError,
    decode,
    json_schema,
    schema_of,
    type_for_schema,
)
from common.recording import McapRecorder
from common.topics import Topics, topic_name_for_key, type_for_key
from services.recorder.pipeline import (
    EXIT_WRITE_FAILED,
    MAX_COUNTER_NAME,
    RecorderPipeline,
    schema_of_encoding,
)
from services.recorder.sample_queue import (
    DEFAULT_QUEUE_BYTES,
    DEFAULT_QUEUE_MESSAGES,
    QueuedSample,
    SampleQueue,
    SampleSource,
    SequenceGaps,
    sample_source,
)
from services.recorder.sim_clock import SimulationClock
from services.recorder.viz_bridge import (
    THINNED_TYPES,
    VIZ_GLOBAL_PATH,
    VIZ_LOCAL_PLAN,
    VIZ_MAP,
    VIZ_PREFIX,
    VIZ_PRUNED_PATH,
    VIZ_SCENE,
    VIZ_SENSED,
    VIZ_TF,
    VIZ_TYPES,
    VizBridge,
    VizMessage,
    VizOptions,
)

UNKNOWN_SCHEMA_NAME = "antnav.Unknown"
UNKNOWN_SCHEMA: dict[str, Any] = {"type": "object"}


def _is_json(payload: bytes) -> bool:
    try:
        msgspec.json.decode(payload)
    except (msgspec.DecodeError, RecursionError):
        return False
    return True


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
        self._min_draw_ns = self.bridge.options.min_interval_ns() if self.bridge else 0
        self._drawn_ns: dict[str, int] = {}
        """A streaming key's last drawing, in log time."""
        self._clock = clock
        self._sim_clock = SimulationClock(topics.clock)
        self._lock = threading.Lock()
        self._types: dict[str, type[msgspec.Struct] | None] = {}
        self._viz_channels: set[str] = set()
        self._counts: Counter[str] = Counter()

    def on_sample(
        self,
        key: str,
        payload: bytes,
        *,
        receive_ns: int | None = None,
        schema_hint: str | None = None,
        clock_trusted: bool = True,
    ) -> bool:
        """Record one sample; ``True`` if it was written.

        ``schema_hint`` is the schema named in the sample's encoding, used
        for keys outside the topic layout.  ``clock_trusted`` False: a clock tick from
        a stranger, recorded but not taken as the recording's clock.
        """
        wall_ns = self._clock() if receive_ns is None else receive_ns
        with self._lock:
            log_ns = self._sim_clock.log_ns(key, payload, wall_ns, clock_trusted)
            if key not in self._types and not self._register(key, payload, schema_hint):
                self._counts[f"skipped:{key}"] += 1
                return False
            cls = self._types[key]
            self.recorder.write(key, payload, log_ns, wall_ns)
            self._counts[f"recorded:{key}"] += 1
            if self.bridge is not None and cls is not None and issubclass(cls, VIZ_TYPES):
                if self._due(key, cls, log_ns):
                    self._draw(key, cls, payload, log_ns)
                else:
                    self._counts["viz_thinned"] += 1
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
            self.recorder.add_topic(key, schema_of(cls), json_schema(cls))
        self._types[key] = cls
        return True

    def _due(self, key: str, cls: type[msgspec.Struct], log_ns: int) -> bool:
        """Whether this message of ``key`` is drawn (decided before it is decoded:
        :attr:`VizOptions.max_rate_hz`; log time never decreases, :mod:`.sim_clock`).
        Only a drawing takes the slot: a stranger's garbage on the key does not."""
        if not self._min_draw_ns or not issubclass(cls, THINNED_TYPES):
            return True
        last = self._drawn_ns.get(key)
        return last is None or log_ns - last >= self._min_draw_ns

    def _draw(self, key: str, cls: type[msgspec.Struct], payload: bytes, log_ns: int) -> None:
        assert self.bridge is not None
        try:
            msg = decode(payload, cls)
        except MessageError:
            self._counts[f"viz_failed:{key}"] += 1
            return
        self._drawn_ns[key] = log_ns
        topic_name = topic_name_for_key(self.topics, key) or ""
        for viz_topic, schema_name, message in self.bridge.convert(topic_name, key, msg, log_ns):
            if viz_topic not in self._viz_channels:  # parsing the schema for every message
                # was more than half of the recorder's CPU in a fleet
                self.recorder.add_topic(viz_topic, schema_name, foxglove.load_schema(schema_name))
                self._viz_channels.add(viz_topic)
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
    "DEFAULT_QUEUE_BYTES",
    "DEFAULT_QUEUE_MESSAGES",
    "EXIT_WRITE_FAILED",
    "MAX_COUNTER_NAME",
    "THINNED_TYPES",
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
    "VIZ_TYPES",
    "QueuedSample",
    "RecorderCore",
    "RecorderPipeline",
    "SampleQueue",
    "SampleSource",
    "SequenceGaps",
    "VizBridge",
    "VizMessage",
    "VizOptions",
    "sample_source",
    "schema_of_encoding",
]
