"""One decode for a payload that several subscribers of one process receive.

The robots one local planner process hosts (``--robots``) share its Zenoh session and
hear the same map tiles' announced plans: a sample reaches every hosted robot that
subscribes to its tile, and each decoded it again (JSON floats and the poses' checks:
about a quarter of a hosted robot's work on a peer plan).  A :class:`SharedDecodes`
keeps the newest decoded messages by payload, so the second robot gets the first one's
message: frozen, so sharing it changes nothing.  A payload that does not decode is not
kept (each subscriber refuses it and counts it, as before).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Generic, TypeVar

import msgspec

from common.messages import decode

M = TypeVar("M", bound=msgspec.Struct)

SHARED_DECODES_KEPT = 256
"""Decoded messages kept (a few ticks of a 32-robot fleet's announcements)."""


class SharedDecodes(Generic[M]):
    """The newest ``kept`` payloads decoded as ``cls``; thread-safe."""

    def __init__(self, cls: type[M], kept: int = SHARED_DECODES_KEPT) -> None:
        self.cls = cls
        self.kept = kept
        self.hits = 0
        self.misses = 0
        self._lock = threading.Lock()
        self._messages: OrderedDict[bytes, M] = OrderedDict()

    def decode(self, payload: bytes) -> M:
        """The message ``payload`` holds (:class:`~common.messages.MessageError` if none)."""
        with self._lock:
            msg = self._messages.get(payload)
            if msg is not None:
                self.hits += 1
                return msg
            self.misses += 1
        msg = decode(payload, self.cls)
        with self._lock:
            self._messages[payload] = msg
            while len(self._messages) > self.kept:
                self._messages.popitem(last=False)
        return msg


__all__ = ["SHARED_DECODES_KEPT", "SharedDecodes"]
