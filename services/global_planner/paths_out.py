"""Each GlobalPath on the key of the robot that asked for it: ``{ns}/{robot}/global_path``.

A request id is ``{robot}:m{mission}:p{n}`` (the local planner's); the robot is its part
before the first ``:``.  A path whose id has no such prefix, or names no usable robot,
goes to the planner's own ``--robot`` key, as before fleets.  One publisher per robot,
made on first use, at most :data:`MAX_ROBOTS` (then the default key).
"""

from __future__ import annotations

import threading

import zenoh

from common.bus import BusCounters, Publisher
from common.messages import GlobalPath
from common.topics import TopicError, Topics

MAX_ROBOTS = 1024
"""Publishers kept at most (a stranger's made-up robot names cannot grow this forever)."""


class RobotPaths:
    """``publish(path)`` on the asking robot's key."""

    def __init__(self, session: zenoh.Session, topics: Topics, counters: BusCounters) -> None:
        self._session, self._topics, self._counters = session, topics, counters
        self._lock = threading.Lock()
        self._publishers: dict[str, Publisher[GlobalPath]] = {}

    def _publisher(self, robot: str) -> Publisher[GlobalPath]:
        with self._lock:
            if robot not in self._publishers:
                topics = self._topics
                try:
                    if len(self._publishers) < MAX_ROBOTS:
                        topics = Topics(topics.namespace, robot)
                except TopicError:
                    pass
                robot = topics.robot
            if robot not in self._publishers:
                self._publishers[robot] = Publisher(
                    self._session, topics.global_path, GlobalPath, counters=self._counters
                )
            return self._publishers[robot]

    def publish(self, path: GlobalPath) -> None:
        robot, colon, _ = path.request_id.partition(":")
        self._publisher(robot if colon and robot else self._topics.robot).publish(path)

    def undeclare(self) -> None:
        with self._lock:
            for publisher in self._publishers.values():
                publisher.undeclare()
            self._publishers.clear()
