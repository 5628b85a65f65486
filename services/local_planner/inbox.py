"""What the local planner's Zenoh callbacks hand to its main thread, in arrival order.

Sensor readings wait apart from the events: the main thread asks for a tick's reading
only while it handles that tick's odometry (:meth:`Inbox.take_sensed`), so a reading that
comes wakes only such a wait, not the main loop waiting for its next event (a reading
comes right before each odometry: in a 32-robot realtime fleet on 2 cores every needless
wake-up is a thread switch on a saturated machine)."""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from common.messages import SensedObstaclesMsg

SENSED_KEPT = 64
"""Sensor readings kept for odometry not yet handled (older ones are dropped)."""


@dataclass
class Event:
    """One thing for the main loop: a message (``map``/``odom``) or a liveliness change."""

    kind: str
    item: Any


class Inbox:
    """What the Zenoh callbacks hand to the main thread, in arrival order."""

    def __init__(self) -> None:
        self._events: deque[Event] = deque()
        lock = threading.RLock()  # what threading.Condition() takes by default
        self._changed = threading.Condition(lock)
        """Notified when an event is queued."""
        self._sensed_came = threading.Condition(lock)
        """Notified when a sensor reading is kept."""
        self._sensed: dict[int, SensedObstaclesMsg] = {}
        self._goal_slot: Event | None = None
        self.goals_replaced = 0
        """Goals and cancels replaced by a newer one before they were handled."""

    def put(self, kind: str, item: Any) -> None:
        with self._changed:
            self._events.append(Event(kind, item))
            if kind == "cancel":
                self._goal_slot = None  # a later goal comes after the cancel
            self._changed.notify_all()

    def put_goal(self, item: Any) -> None:
        """A goal (from anyone): only the newest waits.  One event holds the place of the
        first not yet handled; later ones replace its item, so a flood of goals neither
        grows the queue nor delays the odometry behind it.  A cancel ends the run: goals
        after it queue behind it, so the order goal, cancel, goal is kept."""
        with self._changed:
            if self._goal_slot is not None:
                self._goal_slot.item = item
                self.goals_replaced += 1
            else:
                self._goal_slot = Event("goal", item)
                self._events.append(self._goal_slot)
            self._changed.notify_all()

    def put_sensed(self, msg: SensedObstaclesMsg) -> None:
        with self._changed:
            self._sensed[msg.tick] = msg
            if len(self._sensed) > SENSED_KEPT:
                del self._sensed[min(self._sensed)]
            self._sensed_came.notify_all()

    def get(self, timeout_s: float) -> Event | None:
        with self._changed:
            if not self._changed.wait_for(lambda: bool(self._events), timeout=timeout_s):
                return None
            event = self._events.popleft()
            if event is self._goal_slot:
                self._goal_slot = None
            return event

    def newer_odometry_queued(self, accept: Callable[[Any], bool] = lambda _: True) -> bool:
        """Whether an odometry that ``accept`` takes is queued."""
        with self._changed:
            return any(event.kind == "odom" and accept(event.item) for event in self._events)

    def take_newest_odometry(self, accept: Callable[[Any], bool]) -> tuple[Any | None, int]:
        """The newest of the odometries ``accept`` takes that head the queue, taken with
        the ones before it, and how many were taken; ``(None, 0)`` when the queue does not
        start with one.  Only a run at the head: whatever else is queued (a goal, a cancel,
        a map) keeps its place before any odometry behind it."""
        with self._changed:
            newest, count = None, 0
            for event in self._events:
                if event.kind != "odom" or not accept(event.item):
                    break
                newest, count = event.item, count + 1
            for _ in range(count):
                self._events.popleft()
            return newest, count

    def goal_queued(self) -> bool:
        """Whether a goal or a cancel waits (it may end the mission being planned)."""
        with self._changed:
            return self._goal_slot is not None or any(e.kind == "cancel" for e in self._events)

    def wait_for_odometry(self, timeout_s: float) -> bool:
        """Whether an odometry is (or within ``timeout_s`` gets) queued."""
        with self._changed:
            return self._changed.wait_for(
                lambda: any(event.kind == "odom" for event in self._events), timeout=timeout_s
            )

    def take_sensed(self, tick: int, timeout_s: float) -> SensedObstaclesMsg | None:
        """The reading of ``tick``, waiting up to ``timeout_s`` for it; older ones are dropped."""
        with self._sensed_came:
            self._sensed_came.wait_for(lambda: tick in self._sensed, timeout=timeout_s)
            msg = self._sensed.pop(tick, None)
            for old in [t for t in self._sensed if t < tick]:
                del self._sensed[old]
            return msg

    def clear_sensed(self) -> None:
        with self._changed:
            self._sensed.clear()


__all__ = ["Event", "Inbox"]
