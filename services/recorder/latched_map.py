"""One copy of the latched map in a recording, however it reached the recorder.

The recorder subscribes to ``{ns}/**`` *and* asks the map queryable once, so a
recorder started after the map server still records the map.  Started beside
it, both can answer: the map server declares its queryable, then publishes the
map, and the recorder may get that first map live and again as the query's
reply — the same message twice (``antnav inspect`` counted two maps on
``antnav/map`` in one fresh-clone run).  :class:`LatchedMapGate` decides, under
one lock so the queue's order is the decision's order:

- the reply is recorded only while no live map has arrived (a live map is as
  new as the reply or newer, and a replay must never step the map back);
- the first live map is skipped when it is byte for byte the reply already
  recorded (same revision, same stamp: the same message); every later live
  map is recorded, identical or not (the map server publishes only changes).
"""

from __future__ import annotations

import threading
from collections.abc import Callable


class LatchedMapGate:
    """Whether a map sample goes on to the recorder's queue (see the module docstring)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._live_seen = False
        self._reply: bytes | None = None
        self.skipped_replies = 0
        self.skipped_live = 0

    def live(self, payload: bytes, offer: Callable[[], object]) -> None:
        """A map published on the bus: ``offer()`` it unless it repeats the reply."""
        with self._lock:
            first, self._live_seen = not self._live_seen, True
            if first and payload == self._reply:
                self.skipped_live += 1
                return
            offer()

    def reply(self, payload: bytes, offer: Callable[[], object]) -> None:
        """The map queryable's answer: ``offer()`` it unless a live map came first."""
        with self._lock:
            if self._live_seen:
                self.skipped_replies += 1
                return
            self._reply = payload
            offer()

    def counters(self) -> dict[str, int]:
        """``map_duplicates_skipped``: copies of a map already recorded, not written again."""
        with self._lock:
            return {"map_duplicates_skipped": self.skipped_replies + self.skipped_live}
