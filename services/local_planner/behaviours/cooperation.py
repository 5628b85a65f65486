"""Addition (fleets, issue 11): predict the other robots from the trajectories they announce.

Every robot publishes its chosen local trajectory (a :class:`~common.messages.LocalPlan`:
the poses of the DWA's winning sample, ``step_s`` apart, from the pose of its tick).
:class:`PeerPlans` keeps each fleet member's latest one; :meth:`PeerPlans.predict` turns
the fresh ones into packed moving-obstacle rows (see
:data:`~services.local_planner.kernels.MOVING_COLUMNS`) for the DWA:

* the announced route, leg by leg from now (a leg holds from its first pose's time to
  the next one's), then on at the last leg's velocity;
* the announced route braked now: the robot may stop at any moment (its own passive
  safety, a fallback, an obstacle it sees and we do not), so it is also predicted
  slowing along its route at the fleet's deceleration (our own, the fleet is assumed
  alike) and standing where it stops.  This is what keeps a robot from running into
  the back of one that brakes ahead of it, which constant-velocity prediction cannot;
* right of way: a robot of higher priority (earlier in the fleet's file) is grown by
  ``priority_margin_m``, so where two robots would keep the same distance from each
  other the lower one keeps more, and gives way.

A sensed disc at an announced robot's predicted position is that robot (its
constant-velocity row is replaced by the prediction); a fresh announcement of a robot
beyond the sensor's range is predicted all the same.  Only plans of earlier ticks are
used, so a lockstep run is the same whichever robot answered a tick first.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from common.messages import LocalPlan
from common.obstacles import MovingObstacleEstimate
from services.local_planner import peer_rows
from services.local_planner.config.navigator_sections import CooperationConfig
from services.local_planner.kernels import MOVING_COLUMNS


class PeerPlan(NamedTuple):
    """One peer's announcement as received: poses (x, y, θ), ``step_s`` apart from ``stamp_s``.

    The poses stay the message's tuples (an array (n, 3) does too): most announcements
    are of robots too far away to predict, so they are never made an array."""

    name: str
    priority: int
    tick: int
    stamp_s: float
    poses: Sequence[tuple[float, float, float]] | np.ndarray
    step_s: float
    radius_m: float


@dataclass(frozen=True)
class PeerPrediction:
    """What :meth:`PeerPlans.predict` gives the DWA for one step."""

    moving: list[MovingObstacleEstimate]
    """The sensed moving obstacles that are not an announced peer."""
    rows: np.ndarray
    """Packed rows (n, MOVING_COLUMNS) predicting the announced peers."""
    peers: tuple[str, ...]
    """The peers predicted from their announcement."""
    higher_xy: tuple[tuple[float, float], ...] = ()
    """Where the announced peers of higher priority than this robot are now."""


def announced_rows(
    plan: PeerPlan, now_s: float, size_m: float, decel_mps2: float, brake_legs: int = 4
) -> np.ndarray:
    """The rows predicting ``plan``'s robot from ``now_s``: its route, and its route braked
    now (``brake_legs`` legs, then standing); compiled, :mod:`..peer_rows`."""
    return peer_rows.announced_rows(
        plan.poses, plan.stamp_s, plan.step_s, now_s, size_m, decel_mps2, brake_legs
    )


def _stays_away(plan: PeerPlan, near: tuple[float, float, float]) -> bool:
    """Whether every announced pose is farther than reach + the peer's radius from (x, y)."""
    x0, y0, bound = near[0], near[1], near[2] + plan.radius_m
    return all(math.hypot(x - x0, y - y0) > bound for x, y, _ in plan.poses)


def _tick_of(plan: PeerPlan) -> int:
    return plan.tick


def _newest_before(plans: list[PeerPlan], tick: int) -> PeerPlan | None:
    """The newest of ``plans`` (sorted by tick) announced before ``tick``."""
    earlier = [p for p in plans if p.tick < tick]
    return earlier[-1] if earlier else None


class PeerPlans:
    """The fleet's latest announced trajectories, as this robot has received them."""

    def __init__(
        self,
        config: CooperationConfig,
        robot: str,
        fleet: Sequence[str],
        decel_mps2: float,
        control_period_s: float,
    ) -> None:
        self.config = config
        self.robot = robot
        self._priority = {name: i for i, name in enumerate(fleet)}
        self._own_priority = self._priority.get(robot, len(self._priority))
        self._decel_mps2 = decel_mps2
        self._period_s = control_period_s
        self._plans: dict[str, list[PeerPlan]] = {}
        self._heard: dict[str, int] = {}
        """The newest tick each fleet robot announced (an empty announcement too)."""
        self._lock = threading.Condition()  # the service hands plans in on Zenoh threads
        self.received = 0
        self.ignored = 0
        """Announcements of robots not in the fleet, of this robot itself, or empty."""

    @property
    def enabled(self) -> bool:
        return self.config.enabled and len(self._priority) > 1

    def on_plan(self, name: str, msg: LocalPlan) -> None:
        """Keep ``name``'s announcement (and the one before it: see :meth:`predict`)."""
        priority = self._priority.get(name)
        plan = None
        if priority is not None and name != self.robot and msg.poses:
            plan = PeerPlan(
                name=name,
                priority=priority,
                tick=msg.tick,
                stamp_s=msg.stamp.sec + msg.stamp.nsec * 1e-9,
                poses=msg.poses,
                step_s=msg.step_s if msg.step_s > 0.0 else self._period_s,
                radius_m=msg.radius_m,
            )
        with self._lock:
            if priority is None or name == self.robot:
                self.ignored += 1
                return
            self._heard[name] = max(self._heard.get(name, -1), msg.tick)
            self._lock.notify_all()
            if plan is None:  # an empty announcement: heard, nothing to predict from
                self.ignored += 1
                return
            self.received += 1
            kept = [p for p in self._plans.get(name, ()) if p.tick != msg.tick]
            kept.append(plan)
            self._plans[name] = sorted(kept, key=_tick_of)[-2:] if len(kept) > 1 else kept

    def forget(self) -> None:
        """Drop every announcement (a new world began)."""
        with self._lock:
            self._plans.clear()
            self._heard.clear()

    def wait_for_tick(self, tick: int, timeout_s: float) -> bool:
        """Until every robot that announced tick ``tick - 1`` has announced ``tick`` too
        (True), or ``timeout_s`` passed (False).  What a lockstep local planner does before
        it steps tick ``tick + 1``, so that it predicts from the same plans as one process
        does, whichever way the messages travelled.  A robot that stopped announcing (its
        mission over, its planner gone) is waited for once, then no more."""
        with self._lock:
            return self._lock.wait_for(
                lambda: all(t != tick - 1 for t in self._heard.values()), timeout=timeout_s
            )

    def latest_before(self, name: str, tick: int) -> PeerPlan | None:
        """``name``'s newest announcement of a tick before ``tick``."""
        with self._lock:
            plans = self._plans.get(name, [])
        return _newest_before(plans, tick)

    def predict(
        self,
        now_s: float,
        tick: int,
        sensed: Sequence[MovingObstacleEstimate],
        near: tuple[float, float, float] | None = None,
    ) -> PeerPrediction:
        """The prediction of every peer with a fresh announcement; see the module docstring.

        ``near`` (x, y, reach): only peers whose announced route comes within ``reach`` of
        (x, y) (the others cannot meet this robot's trajectories: not worth their rows).
        """
        moving = list(sensed)
        if not self.enabled:
            return PeerPrediction(moving, np.empty((0, MOVING_COLUMNS)), ())
        blocks: list[np.ndarray] = []
        names: list[str] = []
        higher: list[tuple[float, float]] = []
        with self._lock:  # the lists are replaced on update, never changed: safe to read
            announced = sorted(self._plans.items(), key=lambda item: self._priority[item[0]])
        for _, plans in announced:
            plan = _newest_before(plans, tick)
            if plan is None or now_s - plan.stamp_s > self.config.fresh_s:
                continue
            name = plan.name
            if near is not None and _stays_away(plan, near):
                continue
            size = plan.radius_m
            if plan.priority < self._own_priority:
                size += self.config.priority_margin_m
            rows = announced_rows(plan, now_s, size, self._decel_mps2, self.config.brake_legs)
            here_x, here_y = rows[0, 0], rows[0, 1]  # the first row holds from now
            reach = plan.radius_m + self.config.match_slack_m
            moving = [
                o for o in moving
                if not (o.shape == "disc" and math.hypot(o.x - here_x, o.y - here_y) <= reach)
            ]  # fmt: skip
            blocks.append(rows)
            names.append(name)
            if plan.priority < self._own_priority:
                higher.append((float(here_x), float(here_y)))
        rows = np.vstack(blocks) if blocks else np.empty((0, MOVING_COLUMNS))
        return PeerPrediction(moving, np.ascontiguousarray(rows), tuple(names), tuple(higher))


__all__ = ["PeerPlan", "PeerPlans", "PeerPrediction", "announced_rows"]
