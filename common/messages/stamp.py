"""Time on the wire: :class:`Time`, whole seconds and nanoseconds (Foxglove's ``time``)."""

from __future__ import annotations

import math
import time
from typing import Annotated

import msgspec


class Time(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """A point in time as whole seconds and nanoseconds (Foxglove's ``time``).

    Simulation messages carry the simulator's clock (seconds since the run
    began); :meth:`now` is the wall clock (seconds since the Unix epoch).
    """

    sec: Annotated[int, msgspec.Meta(ge=0, le=2**32 - 1)]
    nsec: Annotated[int, msgspec.Meta(ge=0, le=999_999_999)]

    @classmethod
    def from_seconds(cls, seconds: float) -> Time:
        """The time ``seconds`` after zero, rounded to the nearest nanosecond."""
        if not math.isfinite(seconds) or seconds < 0:
            raise ValueError(f"a time must be a finite, non-negative number of seconds: {seconds}")
        sec = math.floor(seconds)
        nsec = round((seconds - sec) * 1e9)
        if nsec >= 1_000_000_000:
            sec, nsec = sec + 1, nsec - 1_000_000_000
        return cls(sec=sec, nsec=nsec)

    @classmethod
    def from_nanoseconds(cls, nanoseconds: int) -> Time:
        """The time ``nanoseconds`` after zero."""
        if nanoseconds < 0:
            raise ValueError(f"a time must be non-negative: {nanoseconds} ns")
        sec, nsec = divmod(int(nanoseconds), 1_000_000_000)
        return cls(sec=sec, nsec=nsec)

    @classmethod
    def now(cls) -> Time:
        """The wall clock (Unix epoch)."""
        return cls.from_nanoseconds(time.time_ns())

    def to_seconds(self) -> float:
        return self.sec + self.nsec * 1e-9

    def to_nanoseconds(self) -> int:
        """Exact integer nanoseconds (e.g. an MCAP ``log_time``)."""
        return self.sec * 1_000_000_000 + self.nsec
