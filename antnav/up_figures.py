"""What a realtime fleet costs, as `antnav up` measures it: each robot's command pacing (as
the simulator saw its commands arrive) and each local planner process's CPU.

* Pacing: the simulator's status carries ``cmd_interval_p50_ms:NAME`` and
  ``cmd_interval_p99_ms:NAME`` (:mod:`services.simulator.pacing`); :class:`PacingWatch`
  keeps the newest status, taken only from the simulator's session, and its last one
  (``stopping``, sent as it exits) holds the whole run.
* CPU: :class:`CpuWindow` reads each service process's user + system time from
  ``/proc/PID/stat`` when every service is ready and again when the scenario's missions
  have ended (with goals at runtime, just before the services are stopped), so the share
  of one core a process used while the fleet drove (start-up and kernel compilation left
  out).  A process that has exited by then and every process on a system without
  ``/proc`` are left out.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Mapping
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import zenoh

    from common.messages import ServiceStatus
    from common.topics import Topics


def process_cpu_s(pid: int) -> float | None:
    """User + system CPU seconds of process ``pid`` so far (None: gone, or no ``/proc``)."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as stat:
            fields = stat.read().rsplit(b")", 1)[1].split()
    except (OSError, IndexError):
        return None
    # after "pid (comm)": state is field 3, utime 14 and stime 15 (man 5 proc)
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class CpuWindow:
    """Each service process's CPU between :meth:`start` and :meth:`stop`."""

    def __init__(self) -> None:
        self._began: dict[str, tuple[float, float]] = {}
        self.percent: dict[str, float] = {}
        """Service → % of one core between start and stop."""

    def start(self, pids: Mapping[str, int | None]) -> None:
        now = time.monotonic()
        for name, pid in pids.items():
            cpu = None if pid is None else process_cpu_s(pid)
            if cpu is not None:
                self._began[name] = (now, cpu)

    def stop(self, pids: Mapping[str, int | None]) -> None:
        """The window's end for every process not ended before (a second call adds only
        those the first could not read)."""
        now = time.monotonic()
        for name, (began, cpu_began) in self._began.items():
            if name in self.percent:
                continue
            pid = pids.get(name)
            cpu = None if pid is None else process_cpu_s(pid)
            if cpu is not None and now > began:
                self.percent[name] = 100.0 * (cpu - cpu_began) / (now - began)


class PacingWatch:
    """The simulator's newest status (its ``cmd_interval_*`` counters), its last one too:
    that may come just after its token went (:class:`TokenHolders`' departed grace)."""

    def __init__(self, session: zenoh.Session, topics: Topics) -> None:
        from common.bus import SENDER_GRACE_S, TokenHolders, TypedSubscriber
        from common.messages import ServiceStatus

        self._lock = threading.Lock()
        self._counters: dict[str, int] = {}
        self._simulators = TokenHolders(
            session, topics, "simulator", departed_grace_s=SENDER_GRACE_S
        )
        self._subscriber = TypedSubscriber(
            session, topics.status("simulator"), ServiceStatus, self._on_status,
            senders=self._simulators,
        )  # fmt: skip

    def _on_status(self, status: ServiceStatus) -> None:
        with self._lock:
            self._counters = dict(status.counters)

    def intervals_ms(self, robot: str) -> tuple[int, int] | None:
        """(p50, p99) of ``robot``'s command intervals, once two commands came."""
        with self._lock:
            p50 = self._counters.get(f"cmd_interval_p50_ms:{robot}")
            p99 = self._counters.get(f"cmd_interval_p99_ms:{robot}")
        return None if p50 is None or p99 is None else (p50, p99)

    def close(self) -> None:
        self._subscriber.undeclare()
        self._simulators.undeclare()


__all__ = ["CpuWindow", "PacingWatch", "process_cpu_s"]
