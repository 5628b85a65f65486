"""The bounded hand-over of samples from Zenoh's callback to the recorder's writer thread.

:class:`SampleQueue` never blocks the callback: a sample is queued or, when the queue
is full, dropped and counted.  :class:`SequenceGaps` counts the samples that never
arrived, from jumps in each publisher's sequence numbers (:class:`SampleSource`).
"""

from __future__ import annotations

import threading
from collections import Counter, deque
from typing import Any, NamedTuple

DEFAULT_QUEUE_MESSAGES = 20_000
"""Samples the queue holds before it drops (tens of seconds of a mission's traffic)."""
DEFAULT_QUEUE_BYTES = 64 * 1024 * 1024
"""Payload bytes the queue holds before it drops (a sample arriving at an empty queue is
always taken, however large)."""
WAKE_AT_MESSAGES = 256
"""Queued samples at which :meth:`SampleQueue.offer` wakes the writer before its period
is up.  Below it the writer takes what came once a period (``take``'s timeout): woken
for every sample, its thread switches cost about a quarter of the recorder's CPU on a
32-robot fleet's traffic (146 → 109 µs a message replayed at the fleet's pace)."""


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
    clock_trusted: bool = True
    """False for a clock tick from a session that holds no simulator token: recorded, but
    it does not set the recording's clock (:mod:`services.recorder.sim_clock`)."""


class SampleQueue:
    """The bounded hand-over from Zenoh's callback to the writer thread.

    :meth:`offer` (the callback's side) does constant-time work under a short
    lock and never blocks: it counts the sample as received, checks its
    sequence number (:class:`SequenceGaps`) and queues it, or, when the queue
    holds ``max_messages`` samples or ``max_bytes`` payload bytes, drops it and
    counts it.  :meth:`take` (the writer's side) waits until ``wake_at`` samples (or
    half of ``max_bytes``) are queued, the queue closed, or its timeout, then takes what
    is queued: the writer
    works in batches, not once a message.  After :meth:`close` every
    offer is dropped (and counted).
    """

    def __init__(
        self,
        max_messages: int = DEFAULT_QUEUE_MESSAGES,
        max_bytes: int = DEFAULT_QUEUE_BYTES,
        wake_at: int = WAKE_AT_MESSAGES,
    ) -> None:
        if max_messages < 1 or max_bytes < 1:
            raise ValueError("a sample queue needs room for at least one sample")
        self.max_messages = max_messages
        self.max_bytes = max_bytes
        self.wake_at = max(1, min(wake_at, max_messages))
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
        clock_trusted: bool = True,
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
            self._queue.append(QueuedSample(key, payload, receive_ns, encoding, clock_trusted))
            self._bytes += len(payload)
            if queued + 1 > self.peak:
                self.peak = queued + 1
            # not sooner (WAKE_AT_MESSAGES), but at once while large samples fill the bytes
            if queued + 1 == self.wake_at or 2 * self._bytes > self.max_bytes:
                self._ready.notify()
            return True

    def take(self, timeout_s: float, max_items: int = 512) -> list[QueuedSample]:
        """Up to ``max_items`` samples, oldest first, after waiting up to ``timeout_s``
        (less when ``wake_at`` samples or half of ``max_bytes`` are queued, or the queue
        closes)."""
        with self._ready:
            if (
                len(self._queue) < self.wake_at
                and 2 * self._bytes <= self.max_bytes
                and not self._closed
            ):
                self._ready.wait(timeout_s)
            batch: list[QueuedSample] = []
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
