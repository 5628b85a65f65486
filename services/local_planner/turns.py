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

Only the step itself (the core's DWA and navigator) takes a turn; waiting for a sensor
reading or a plan does not, so a robot that waits never holds the others back.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

TurnKey = tuple[int, int]
"""(tick, the robot's place in the fleet): the smallest waiting key steps next."""


class TickTurns:
    """A lock granted to the waiting thread of the smallest :data:`TurnKey`."""

    def __init__(self) -> None:
        self._changed = threading.Condition()
        self._waiting: list[TurnKey] = []
        self._held = False

    @property
    def waiting(self) -> int:
        """How many threads wait for a turn now."""
        with self._changed:
            return len(self._waiting)

    @contextlib.contextmanager
    def turn(self, key: TurnKey) -> Iterator[None]:
        """Hold the turn for the body; waits while another holds it or a smaller key waits."""
        with self._changed:
            self._waiting.append(key)
            try:
                self._changed.wait_for(lambda: not self._held and min(self._waiting) == key)
            except BaseException:
                self._waiting.remove(key)
                self._changed.notify_all()  # the next smallest key may step now
                raise
            self._waiting.remove(key)
            self._held = True
        try:
            yield
        finally:
            with self._changed:
                self._held = False
                self._changed.notify_all()


__all__ = ["TickTurns", "TurnKey"]
