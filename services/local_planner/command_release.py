"""Realtime commands leave at a fixed phase of the control period, not when the step ends.

A realtime base latches the newest command at each period's boundary (:mod:`.latency`),
so when within the period a command comes makes no difference to how the robot drives,
as long as it comes before the boundary.  But a command that leaves as soon as its step
ends leaves 5 ms after its tick's odometry once and 70 ms after it the next time (where
the scheduler put this robot's step among the others' on a busy machine): a base that
acts on arrival (a real robot's controller) then drives periods of 35 and 165 ms, and
the interval between two commands is what a watchdog or a `cmd_vel` rate monitor sees.

So each command of tick ``k`` waits until ``phase`` of the period after tick ``k``'s
odometry was published (:class:`TickClock`: the earliest arrival of recent ticks against
their tick number, which a late callback cannot move), and leaves then
(:class:`CommandRelease`, one thread per process); a step that ends after that moment
publishes at once, as before.  The robot then gets its commands at a steady rate with a
known delay, the one the latency compensation already plans for (the command applies at
the boundary).  ``phase`` 0 sends every command as soon as it is ready.  In lockstep the
simulator waits for each answer, so commands always leave at once.
"""

from __future__ import annotations

import heapq
import itertools
import logging
import statistics
import threading
import time
from collections import deque
from collections.abc import Callable

COMMAND_PHASE = 0.75
"""Default release point, as a fraction of the control period after the tick: late enough
that almost every step of a 32-robot fleet on 2 cores has ended (hosted robots answer
65-68 ms after their tick at p99, session 15), early enough that the command crosses
the hub and the simulator's callback before the boundary (25 ms at 10 Hz)."""
COALESCE_S = 0.002
"""Commands due this soon after the one the thread woke for leave with it: the robots one
process hosts have their own estimates of the same tick's time, so their commands fall
due within a millisecond or two, and one wake-up sends them all."""
MIN_GAPS = 3
"""Arrival gaps needed before the ticks' wall length is measured rather than assumed."""
CLOCK_WINDOW_TICKS = 50
"""Ticks whose arrivals estimate when a tick is published (5 s at 10 Hz): long enough to
hold an on-time arrival, short enough to follow a simulator that restarted its schedule."""

log = logging.getLogger("antnav.local_planner")


class TickClock:
    """When the simulator published tick ``k``, on this process's monotonic clock, and how
    long a tick lasts on it (a simulator run with ``--speed 2`` ticks every half period).

    The tick's wall length is the median of the window's arrival gaps per tick (a late
    callback lengthens one gap and shortens the next; the nominal period until
    :data:`MIN_GAPS` gaps are in); the start is the smallest ``arrival − k · length`` of
    the last :data:`CLOCK_WINDOW_TICKS` ticks: a callback delayed by the GIL makes an
    arrival later, never earlier, so the minimum is the on-time one.  A tick number that
    goes back (a new world) starts the window again.  :meth:`observe` runs on the Zenoh
    callback thread; the estimate is one tuple the robot's thread reads.
    """

    def __init__(self, period_s: float, window_ticks: int = CLOCK_WINDOW_TICKS) -> None:
        self.period_s = period_s
        self._arrivals: deque[tuple[int, float]] = deque(maxlen=window_ticks)
        self._gaps: deque[float] = deque(maxlen=window_ticks - 1)
        """Between two arrivals of the window, per tick."""
        self._estimate: tuple[float, float] | None = None
        """(start, a tick's wall length), seconds."""

    def observe(self, tick: int, arrived_s: float) -> None:
        """Tick ``tick``'s odometry arrived at ``arrived_s``."""
        arrivals = self._arrivals
        if arrivals and tick <= arrivals[-1][0]:
            if tick == arrivals[-1][0]:
                return  # the same tick again (a paused simulator repeats it): the first counts
            arrivals.clear()
            self._gaps.clear()
        if arrivals:
            last_tick, last_s = arrivals[-1]
            self._gaps.append((arrived_s - last_s) / (tick - last_tick))
        arrivals.append((tick, arrived_s))
        gaps = self._gaps
        length_s = statistics.median(gaps) if len(gaps) >= MIN_GAPS else self.period_s
        start_s = min(at - k * length_s for k, at in arrivals)
        self._estimate = (start_s, length_s)

    def due_s(self, tick: int, phase: float) -> float | None:
        """When a command answering ``tick`` is due (None before any arrival)."""
        estimate = self._estimate
        if estimate is None:
            return None
        start_s, length_s = estimate
        return start_s + (tick + phase) * length_s


class CommandRelease:
    """Sends each submitted command at its due time, in due order, on a thread of its own
    (those due within :data:`COALESCE_S` after it with it).

    A command already due is sent by the submitting thread at once (nothing gained by a
    hand-over).  :meth:`close` sends what still waits, so a final stop is never lost.
    A send that raises (the session closed under it) is logged and dropped.
    """

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self._clock = clock
        self._due: list[tuple[float, int, object, Callable[[], object]]] = []
        self._order = itertools.count()
        self._changed = threading.Condition()
        self._closed = False
        self.batches = 0
        """Wake-ups that sent something."""
        self._thread = threading.Thread(target=self._run, name="command-release", daemon=True)
        self._thread.start()

    def submit(
        self, due_s: float | None, send: Callable[[], object], owner: object = None
    ) -> float:
        """Send with ``send()`` at ``due_s`` (now if None or past); when it will be sent.
        ``owner``: whose command it is (see :meth:`send_waiting`)."""
        now = self._clock()
        if due_s is None or due_s <= now or self._closed:
            send()
            return now
        with self._changed:
            heapq.heappush(self._due, (due_s, next(self._order), owner, send))
            self._changed.notify()
        return due_s

    def send_waiting(self, owner: object) -> None:
        """Send ``owner``'s waiting commands now (a hosted robot closing its publisher)."""
        with self._changed:
            mine = sorted(entry for entry in self._due if entry[2] is owner)
            if not mine:
                return
            self._due = [entry for entry in self._due if entry[2] is not owner]
            heapq.heapify(self._due)
        for entry in mine:
            _send(entry[3])

    def _run(self) -> None:
        while True:
            with self._changed:
                while not self._closed:
                    wait_s = self._due[0][0] - self._clock() if self._due else None
                    if wait_s is not None and wait_s <= 0.0:
                        break
                    self._changed.wait(wait_s)
                if self._closed:
                    return
                ready = []
                until_s = self._clock() + COALESCE_S
                while self._due and self._due[0][0] <= until_s:
                    ready.append(heapq.heappop(self._due)[3])
                self.batches += 1
            for send in ready:
                _send(send)

    def close(self) -> None:
        """Send every waiting command now and stop the thread."""
        with self._changed:
            self._closed = True
            waiting = [entry[3] for entry in sorted(self._due)]
            self._due.clear()
            self._changed.notify()
        self._thread.join(timeout=1.0)
        for send in waiting:
            _send(send)


def _send(send: Callable[[], object]) -> None:
    try:
        send()
    except Exception:  # the session closed under it (the process is stopping)
        log.debug("a waiting command was not sent", exc_info=True)


__all__ = ["COMMAND_PHASE", "CommandRelease", "TickClock"]
