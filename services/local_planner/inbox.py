"""What the local planner's Zenoh callbacks hand to its main thread, in arrival order."""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from common.messages import SensedObstaclesMsg

SENSED_KEPT = 64
"""Sensor readings kept for odometry not yet handled (older ones are dropped)."""


@dataclass(frozen=True)
class Event:
    """One thing for the main loop: a message (``map``/``odom``) or a liveliness change."""

    kind: str
    item: Any


class Inbox:
    """What the Zenoh callbacks hand to the main thread, in arrival order."""

    def __init__(self) -> None:
        self._events: deque[Event] = deque()
        self._changed = threading.Condition()
        self._sensed: dict[int, SensedObstaclesMsg] = {}

    def put(self, kind: str, item: Any) -> None:
        with self._changed:
            self._events.append(Event(kind, item))
            self._changed.notify_all()

    def put_sensed(self, msg: SensedObstaclesMsg) -> None:
        with self._changed:
            self._sensed[msg.tick] = msg
            if len(self._sensed) > SENSED_KEPT:
                del self._sensed[min(self._sensed)]
            self._changed.notify_all()

    def get(self, timeout_s: float) -> Event | None:
        with self._changed:
            if not self._changed.wait_for(lambda: bool(self._events), timeout=timeout_s):
                return None
            return self._events.popleft()

    def newer_odometry_queued(self, accept: Callable[[Any], bool] = lambda _: True) -> bool:
        """Whether an odometry that ``accept`` takes is queued."""
        with self._changed:
            return any(event.kind == "odom" and accept(event.item) for event in self._events)

    def goal_queued(self) -> bool:
        """Whether a goal or a cancel waits (it may end the mission being planned)."""
        with self._changed:
            return any(event.kind in ("goal", "cancel") for event in self._events)

    def wait_for_odometry(self, timeout_s: float) -> bool:
        """Whether an odometry is (or within ``timeout_s`` gets) queued."""
        with self._changed:
            return self._changed.wait_for(
                lambda: any(event.kind == "odom" for event in self._events), timeout=timeout_s
            )

    def take_sensed(self, tick: int, timeout_s: float) -> SensedObstaclesMsg | None:
        """The reading of ``tick``, waiting up to ``timeout_s`` for it; older ones are dropped."""
        with self._changed:
            self._changed.wait_for(lambda: tick in self._sensed, timeout=timeout_s)
            msg = self._sensed.pop(tick, None)
            for old in [t for t in self._sensed if t < tick]:
                del self._sensed[old]
            return msg

    def clear_sensed(self) -> None:
        with self._changed:
            self._sensed.clear()


__all__ = ["Event", "Inbox"]
