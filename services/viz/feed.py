"""What the live view shows: bus samples in, Foxglove channel messages out (no network here).

The ``/viz/...`` channels are the recorder's (:class:`~services.recorder.viz_bridge.VizBridge`:
the same JSON, the same schemas), so a live run and its recording look alike; with
``raw`` every bus message also goes out as-is on a channel named after its key (JSON,
the message type's JSON Schema).  A sample that does not decode as its key's type is
counted under ``undecodable`` and drawn nowhere.  Not thread-safe: one worker calls it.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Any

import msgspec

from common import foxglove
from common.messages import MessageError, decode, json_schema, schema_of
from common.topics import Topics, topic_name_for_key, type_for_key
from services.recorder.viz_bridge import VIZ_TYPES, VizBridge, VizOptions


@dataclass(frozen=True)
class Frame:
    """One message for one Foxglove channel: its topic, schema (name, JSON Schema) and JSON."""

    topic: str
    schema_name: str
    schema: dict[str, Any]
    payload: bytes


class VizFeed:
    """Turns bus samples into :class:`Frame` s (see the module docstring)."""

    def __init__(
        self, topics: Topics, raw: bool = False, options: VizOptions | None = None
    ) -> None:
        self.topics = topics
        self.raw = raw
        self.bridge = VizBridge(topics, options)
        self.counts: Counter[str] = Counter()
        self._types: dict[str, type[msgspec.Struct] | None] = {}
        self._schemas: dict[str, dict[str, Any]] = {}

    def frames(self, key: str, payload: bytes, now_ns: int) -> list[Frame]:
        """The frames of one sample on ``key`` received at ``now_ns``."""
        if key not in self._types:
            self._types[key] = type_for_key(self.topics, key)
        cls = self._types[key]
        if cls is None:
            self.counts["unknown_key"] += 1
            return []
        out: list[Frame] = []
        if self.raw:
            out.append(Frame(key, schema_of(cls), self._schema(schema_of(cls), cls), payload))
        if not issubclass(cls, VIZ_TYPES):
            return out
        try:
            msg = decode(payload, cls)
        except MessageError:
            self.counts["undecodable"] += 1
            return out
        topic_name = topic_name_for_key(self.topics, key) or ""
        for topic, schema_name, message in self.bridge.convert(topic_name, key, msg, now_ns):
            schema = self._schema(schema_name, None)
            out.append(Frame(topic, schema_name, schema, msgspec.json.encode(message)))
            self.counts[f"viz:{topic}"] += 1
        return out

    def _schema(self, name: str, cls: type[msgspec.Struct] | None) -> dict[str, Any]:
        if name not in self._schemas:
            self._schemas[name] = (
                json_schema(cls) if cls is not None else foxglove.load_schema(name)
            )
        return self._schemas[name]


__all__ = ["Frame", "VizFeed"]
