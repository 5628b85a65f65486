"""The robots one process hosts step their ticks one at a time, oldest tick first.

With one thread per hosted robot (``--robots``) and nothing to order them, the threads
that an odometry burst wakes share the GIL in slices (``sys.getswitchinterval()``, 5 ms):
every robot's DWA step progresses a little at a time, so they all end near the end of the
burst, and which robot ends first changes from tick to tick.  A command that leaves
5 ms after its tick once and 60 ms after it the next time makes a 155 ms interval
between two commands.  Stepped one at a time in a fixed order — the oldest tick first,
then the fleet's order (the order the simulator publishes) — each robot's step ends at
about the same moment of every tick: the first robot's soon after the tick, the last
one's after the others' steps, each of them regular.

The step (the core's DWA and navigator) and its answer (command, trajectory, status) take
the turn, so a robot's answer is out (in realtime its command handed to the release that
sends it at its phase of the period, :mod:`.command_release`) before the next robot
steps; waiting for a sensor
reading, or for a plan from the global planner, does not, so a robot that waits never
holds the others back.  A 32-robot realtime fleet in two processes, recorder on (session
15, alternating runs): worst robot's p99 150 and 150 ms against 215 and 170 ms for turns
that woke every waiter and published after the turn.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

TurnKey = tuple[int, int]
"""(tick, the robot's place in the fleet): the smallest waiting key steps next."""


class TickTurns:
    """A lock granted to the waiting thread of the smallest :data:`TurnKey`.

    A release hands the turn straight to that thread and wakes it alone: waking every
    waiter to let each see whose turn it is would have them all ask for the GIL while
    the next robot steps.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._waiting: dict[TurnKey, threading.Event] = {}
        self._held = False

    @property
    def waiting(self) -> int:
        """How many threads wait for a turn now."""
        with self._lock:
            return len(self._waiting)

    @contextlib.contextmanager
    def turn(self, key: TurnKey) -> Iterator[None]:
        """Hold the turn for the body; waits while another holds it or a smaller key waits."""
        granted: threading.Event | None = None
        with self._lock:
            if self._held:
                granted = self._waiting[key] = threading.Event()
            else:
                self._held = True
        if granted is not None:
            try:
                granted.wait()
            except BaseException:
                with self._lock:
                    handed = self._waiting.pop(key, None) is None  # granted meanwhile
                if handed:
                    self._release()
                raise
        try:
            yield
        finally:
            self._release()

    def _release(self) -> None:
        with self._lock:
            if self._waiting:
                self._waiting.pop(min(self._waiting)).set()  # still held: now by that thread
            else:
                self._held = False


__all__ = ["TickTurns", "TurnKey"]
