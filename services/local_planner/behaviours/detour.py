"""Addition (fleets): round an obstacle at rest on the way - a robot parked at its goal.

The global plan is on cells, and a robot parked in this robot's own cell (or in a
passage one cell wide of room) leaves no cell path round it: every replan leads through
it again, and the DWA, whose sub-goal lies behind it, brakes at its margin beside it.
From there no forward arc toward the sub-goal is free, and rotating in place toward
that sub-goal turns the robot into the parked one and back - for ever.

So a robot without progress beside an obstacle at rest (within ``cooperation.near_m``)
drives a *detour*: a short chain of points its DWA aims at in turn (the DWA still keeps
every obstacle and robot clear), then its path again:

1. if the robot is wedged (the straight line to 2. has no room, usually because it
   stands at its margin of the obstacle and a wall), first a point about a robot's
   length (or half that) away that it reaches without losing room and from which 2.
   is reached with the full margin, the one nearest 2. (of 16 directions) - the
   back-off of Nav2's recovery, but toward the detour;
2. a point beside the obstacle and a little back, across the way to the sub-goal;
3. a point beside it and a little beyond, so the straight line back to the path
   clears it.

Of the two sides, only one whose points 2. and 3. keep more than the robot's margin
from the map and from every obstacle at rest (and the segment between them); of
those, first the one reached straight from here, then the robot's own side (the other
one means crossing in front of the obstacle), then the one with more room.  Each leg
gets the progress monitor's window (``progress.window_s``); a stall on the way plans a
new detour from where the robot then is.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from common.obstacles import MovingObstacleEstimate
from common.robot import Pose
from services.local_planner.config.navigator_sections import CooperationConfig
from services.local_planner.distance_field import ClearanceField
from services.local_planner.free_space import resting_clearance_m, segment_has_room
from services.local_planner.rollout import field_clearance_m

Point = tuple[float, float]


class Detour:
    """The points of the detour being driven (none: not on a detour)."""

    def __init__(self, config: CooperationConfig, leg_s: float) -> None:
        self.config = config
        self.leg_s = leg_s
        self.points: list[Point] = []
        self._from_xy: Point = (0.0, 0.0)
        self.until_s = -math.inf
        self._over = False
        self.detours = 0
        """How often the robot started a detour round an obstacle at rest."""

    def start(
        self,
        pose: Pose,
        time_s: float,
        toward_xy: Point,
        resting: Sequence[MovingObstacleEstimate],
        field: ClearanceField,
        margin_m: float,
    ) -> bool:
        """On no progress beside an obstacle at rest: plan the detour toward ``toward_xy``
        round the nearest one (more than ``margin_m`` wanted from the map's ``field`` and
        from every obstacle of ``resting``).  True if there is one."""
        config = self.config
        here = (pose.x, pose.y)
        near = [o for o in resting if math.dist((o.x, o.y), here) <= config.near_m]
        if config.yield_s <= 0.0 or not near:
            return False
        o = min(near, key=lambda o: math.dist((o.x, o.y), here))

        def clear_m(x: float, y: float) -> float:
            return min(field_clearance_m(field, x, y), resting_clearance_m(resting, x, y))

        def has_room(a: Point, b: Point, need_m: float = margin_m) -> bool:
            return segment_has_room(field, *a, *b, need_m, resting=resting)

        # leaving here: no less room than the robot has now (it may stand in its margin)
        leave_m = min(margin_m, clear_m(*here) - 1e-3)
        way = math.atan2(toward_xy[1] - pose.y, toward_xy[0] - pose.x)
        reach = o.size_m + margin_m + 0.1
        own = math.copysign(1.0, math.sin(math.atan2(pose.y - o.y, pose.x - o.x) - way))
        options = []
        for side in (1.0, -1.0):  # left and right of the way
            bx = o.x + reach * math.cos(way + side * math.pi / 2)
            by = o.y + reach * math.sin(way + side * math.pi / 2)
            back = (bx - 0.8 * reach * math.cos(way), by - 0.8 * reach * math.sin(way))
            beyond = (bx + 0.8 * reach * math.cos(way), by + 0.8 * reach * math.sin(way))
            if not has_room(back, beyond):
                continue
            straight = has_room(here, back, leave_m)
            first = [] if straight else self._escape(here, back, reach, leave_m, has_room)
            if first is None:
                continue
            room = min(clear_m(*back), clear_m(*beyond))
            options.append(((straight, side == own, room), [*first, back, beyond]))
        if not options:
            return False
        self.points = max(options, key=lambda option: option[0])[1]
        self._from_xy, self.until_s, self._over = here, time_s + self.leg_s, False
        self.detours += 1
        return True

    @staticmethod
    def _escape(
        here: Point,
        then: Point,
        length_m: float,
        leave_m: float,
        has_room: Callable[..., bool],
        headings: int = 16,
    ) -> list[Point] | None:
        """A point ``length_m`` or half that away, reached from ``here`` with ``leave_m``
        of room and from which ``then`` is reached with the full margin; of several the
        one nearest ``then`` (the shortest way round).  None: no such point."""
        points = [
            (here[0] + length * math.cos(heading), here[1] + length * math.sin(heading))
            for heading in (2.0 * math.pi * k / headings for k in range(headings))
            for length in (length_m, 0.5 * length_m)
        ]
        fit = [p for p in points if has_room(here, p, leave_m) and has_room(p, then)]
        return [min(fit, key=lambda p: math.dist(p, then))] if fit else None

    def end(self) -> None:
        """Cut short (a new stall decides what next): back to the path, no new plan."""
        self.points, self._over = [], False

    def over(self) -> bool:
        """True once when the detour has just been driven (or its leg's time ran out): the
        plan it left was made before it, so the caller replans from here."""
        over, self._over = self._over, False
        return over

    def target(self, pose: Pose, time_s: float, reached_m: float) -> Point | None:
        """Where to aim now (None: not on a detour, or it is over).  A point is left when
        the robot is within ``reached_m`` of it or has passed it along its leg."""
        if not self.points:
            return None
        here = (pose.x, pose.y)
        while self.points and time_s < self.until_s:
            point = self.points[0]
            lx, ly = point[0] - self._from_xy[0], point[1] - self._from_xy[1]
            passed = (here[0] - point[0]) * lx + (here[1] - point[1]) * ly > 0.0
            if math.dist(point, here) > reached_m and not passed:
                return point
            self.points.pop(0)
            self._from_xy, self.until_s = point, time_s + self.leg_s
        self.points, self._over = [], True
        return None


def stuck_reason(pose: Pose, replans: int, resting: Sequence[MovingObstacleEstimate]) -> str:
    """Why a robot gives up after no progress at one place; naming the obstacle at rest
    within a metre of its edge, if any: the operator then knows what to move."""
    why = f"no progress at ({pose.x:.2f}, {pose.y:.2f}) m after {replans} replans"
    why += " and recovery turns"
    near = min(resting, key=lambda o: math.dist((o.x, o.y), (pose.x, pose.y)), default=None)
    if near is None or math.dist((near.x, near.y), (pose.x, pose.y)) > near.size_m + 1.0:
        return why
    return f"{why}; blocked by an obstacle at rest at ({near.x:.2f}, {near.y:.2f}) m"


__all__ = ["Detour", "stuck_reason"]
