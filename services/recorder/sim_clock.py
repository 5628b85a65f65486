"""The recording's log time: the simulation's clock, so a recording plays at the robot's speed.

A lockstep run simulates faster than the wall clock (56.8 s of driving in 7.5 s of wall
time, unevenly): logged at receive time, Foxglove and ``antnav replay`` played it about
8× too fast.  :class:`SimulationClock` maps each sample to ``offset + t_sim``, where
``t_sim`` is the newest :class:`~common.messages.ClockTick` stamp received so far, and
``offset`` is fixed by the first tick so that the log time starts at the wall time the
recording met the simulation.  Before any tick (or with no simulator at all: a ROS robot,
a bare service) the log time is the receive time.  When the simulated time goes back (a
new world: the next mission starts at 0) the offset moves so that log time goes on from
where it was.  Log time never decreases; the wall time of each sample is kept as its
publish time.
"""

from __future__ import annotations

import msgspec

from common.messages import ClockTick

_tick_decoder = msgspec.json.Decoder(ClockTick)


class SimulationClock:
    """Log times for the samples of one recording (see the module docstring)."""

    def __init__(self, clock_key: str) -> None:
        self.clock_key = clock_key
        self._offset_ns: int | None = None
        self._sim_ns = 0
        self._last_log_ns = 0

    def log_ns(self, key: str, payload: bytes, wall_ns: int, trusted: bool = True) -> int:
        """The log time of a sample on ``key`` received at ``wall_ns``; a tick that is not
        ``trusted`` (not the simulator's) gets a log time but moves no clock."""
        if key == self.clock_key and trusted:
            self._on_tick(payload, wall_ns)
        log_ns = wall_ns if self._offset_ns is None else self._offset_ns + self._sim_ns
        self._last_log_ns = max(self._last_log_ns, log_ns)
        return self._last_log_ns

    def _on_tick(self, payload: bytes, wall_ns: int) -> None:
        try:
            sim_ns = _tick_decoder.decode(payload).stamp.to_nanoseconds()
        except (msgspec.DecodeError, msgspec.ValidationError):
            return  # not a tick (a stranger's garbage): no clock from it
        if self._offset_ns is None:
            self._offset_ns = max(wall_ns, self._last_log_ns) - sim_ns
        elif sim_ns < self._sim_ns:  # a new world: go on from the last log time
            self._offset_ns = self._last_log_ns - sim_ns
        self._sim_ns = sim_ns


__all__ = ["SimulationClock"]
