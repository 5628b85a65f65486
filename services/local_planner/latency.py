"""Latency compensation (realtime): plan from where the robot will be when the command applies.

A realtime base latches the newest command at each period's boundary.  A planner that
answers after the boundary (a CPU-saturated machine) has its command latched a period
late: the robot drove the period on the command before, and every later command comes
into force a period after the odometry it was computed from.  A DWA that plans from the
odometry then plans from a state already gone: asked to brake it asks for the same step
down twice (the odometry still shows the speed before the last step down), so the robot
brakes at half the deceleration and stops twice as far away — the contacts of the
CPU-saturated 32-robot runs (session 10).

:class:`LatencyCompensation` tells from the odometry itself: the velocity of tick ``k`` is
the base's limits (:func:`sim.kinematics.apply_limits`, what every base enforces) applied
to the velocity of tick ``k − 1`` and the command it latched, so it shows whether that was
the answer to tick ``k − 1`` (on time) or the one before (late).  When both explain it (the
same command twice) the verdict of the tick before holds; when neither does (a base that
measures with noise, a real robot) the clock decides: the answer to the tick before went
out after this odometry arrived.  A late command comes into force at the next boundary and
holds a period: the robot's pose and velocity are carried forward through that period
(the limits, then the unicycle arc, Eq 4.1 integrated), the sensed moving obstacles by the
same time at their velocity, and the planner plans from there.  In lockstep (the simulator
waits for every answer) nothing ever changes.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Callable
from typing import TypeVar

import msgspec
import numpy as np

from common.messages import Odometry, SensedObstaclesMsg, Time
from common.robot import RobotLimits
from sim.kinematics import apply_limits, arc_poses, wrap_angle_rad

KEPT = 16
"""Odometry arrivals and commands remembered, by tick."""
MATCH_TOL = 1e-9
"""How close (m/s, rad/s) the odometry's velocity must be to what a command gives."""
Kept = TypeVar("Kept")


class LatencyCompensation:
    """The odometries and the commands of the last ticks, and when each came or went; the
    odometry carried forward through a command the base has not latched yet."""

    def __init__(
        self,
        limits: RobotLimits,
        control_period_s: float,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.limits = limits
        self.control_period_s = control_period_s
        self._clock = clock
        self._arrived: OrderedDict[int, tuple[Odometry, float]] = OrderedDict()
        self._sent: OrderedDict[int, tuple[float, float, float]] = OrderedDict()
        self._late = False
        self.lagging_ticks = 0
        """Ticks planned from a state carried forward (for the service's status)."""

    def arrived(self, odom: Odometry, at_s: float | None = None) -> None:
        """``odom`` arrived (now, or at ``at_s`` on the same clock)."""
        _keep(self._arrived, odom.tick, (odom, self._clock() if at_s is None else at_s))

    def sent(self, tick: int, v_mps: float, w_rps: float, at_s: float | None = None) -> None:
        """The command answering ``tick`` went out (now, or at ``at_s``)."""
        _keep(self._sent, tick, (v_mps, w_rps, self._clock() if at_s is None else at_s))

    def in_flight(self, odom: Odometry) -> tuple[float, float] | None:
        """The command answering an earlier tick that the base had not latched at ``odom``
        (None when the newest one was latched, or nothing tells)."""
        earlier = sorted(tick for tick in self._sent if tick < odom.tick)
        if not earlier:
            return None
        newest = self._sent[earlier[-1]]
        arrival = self._arrived.get(odom.tick)
        late = arrival is not None and newest[2] > arrival[1]
        before = self._arrived.get(odom.tick - 1)
        if before is not None and len(earlier) >= 2:
            on_time = self._explains(before[0], newest, odom)
            one_late = self._explains(before[0], self._sent[earlier[-2]], odom)
            if on_time != one_late:
                late = one_late
            elif on_time:  # the same command twice: as the tick before
                late = self._late
        self._late = late
        return (newest[0], newest[1]) if late else None

    def _explains(
        self, before: Odometry, command: tuple[float, float, float], odom: Odometry
    ) -> bool:
        """Whether the base, latching ``command`` at ``before``, reaches ``odom``'s velocity."""
        v, w = apply_limits(self.limits, before.v, before.w, command[0], command[1],
                            self.control_period_s)  # fmt: skip
        return abs(v - odom.v) <= MATCH_TOL and abs(w - odom.w) <= MATCH_TOL

    def carried_forward(self, odom: Odometry) -> tuple[Odometry, float]:
        """``odom`` as it will be when this tick's command comes into force, and how far
        ahead that is (s); ``odom`` itself and 0 when nothing is in flight."""
        command = self.in_flight(odom)
        if command is None:
            return odom, 0.0
        self.lagging_ticks += 1
        period_s = self.control_period_s
        v, w = apply_limits(self.limits, odom.v, odom.w, *command, period_s)
        xs, ys, thetas = arc_poses(odom.x, odom.y, odom.theta, v, w, np.array([period_s]))
        stamp = Time.from_seconds(odom.stamp.sec + odom.stamp.nsec * 1e-9 + period_s)
        ahead = msgspec.structs.replace(
            odom, stamp=stamp, x=float(xs[0]), y=float(ys[0]),
            theta=wrap_angle_rad(float(thetas[0])), v=v, w=w,
        )  # fmt: skip
        return ahead, period_s


def _keep(kept: OrderedDict[int, Kept], tick: int, value: Kept) -> None:
    kept[tick] = value
    kept.move_to_end(tick)
    while len(kept) > KEPT:
        kept.popitem(last=False)


def sensed_ahead(msg: SensedObstaclesMsg, lead_s: float) -> SensedObstaclesMsg:
    """The moving obstacles of ``msg`` where their velocity takes them in ``lead_s``."""
    if lead_s <= 0.0 or not msg.moving:
        return msg
    moving = [
        msgspec.structs.replace(o, x=o.x + o.vx * lead_s, y=o.y + o.vy * lead_s) for o in msg.moving
    ]
    return msgspec.structs.replace(msg, moving=moving)


def reading_carried(
    msg: SensedObstaclesMsg | None, tick: int, newer: Odometry, period_s: float
) -> SensedObstaclesMsg | None:
    """The reading ``msg`` of ``tick`` as a reading of ``newer``'s tick (its moving
    obstacles carried there at their velocity): for a tick stepped in place of a stale
    one whose own reading has not come."""
    if msg is None:
        return None
    ahead_s = (newer.tick - tick) * period_s
    return sensed_ahead(msgspec.structs.replace(msg, tick=newer.tick, stamp=newer.stamp), ahead_s)


__all__ = ["LatencyCompensation", "reading_carried", "sensed_ahead"]
