"""What the local planner (and whoever sends goals) tells the simulator, for its main thread."""

from __future__ import annotations

import threading

from common.bus import IMPLAUSIBLE, UnusableMessageError
from common.messages import NavigationGoal, NavigationStatus, VelocityCommand
from services.simulator.core import FINAL_STATUSES


class Mailbox:
    """The local planner's commands, statuses and liveliness, for the main thread."""

    def __init__(self, changed: threading.Condition | None = None) -> None:
        self.changed = changed or threading.Condition()
        """Notified on every change (a fleet's robots share one, to wait on them all)."""
        self.active_goal: NavigationGoal | None = None
        """The goal of the mission running (statuses about other goals are not ours)."""
        self.pending_goal: NavigationGoal | None = None
        """A goal received that is not the active one: it ends the mission (preempts)."""
        self._early_ready: NavigationStatus | None = None
        """A ``ready`` for the pending goal that came before it became active."""
        self._ended_goals: list[str] = []
        self.commands: dict[int, VelocityCommand] = {}
        self.statuses: dict[int, NavigationStatus] = {}
        """The latest non-``ready`` status of each tick."""
        self.latest_command: VelocityCommand | None = None
        self.latest_status: NavigationStatus | None = None
        self.final_status: NavigationStatus | None = None
        self.ready: NavigationStatus | None = None
        self.ready_count = 0
        self.planner_alive = False
        self.planner_arrivals = 0
        """How many times the local planner's token appeared."""
        self.idle_count = 0
        """How many ``idle`` statuses (no goal) came while a mission was running: the local
        planner lost the goal (it restarted, or the goal was lost while it reconnected)."""
        self.unrecorded: list[NavigationStatus] = []
        self.acknowledged: set[int] = set()
        """Ticks some status (idle, about any goal) answered since the mission began: the
        local planner has their odometry."""
        self.current_tick = 0
        """The tick published last: nothing can answer a later one."""

    def _require_published(self, tick: int, what: str) -> None:
        if tick > self.current_tick:
            raise UnusableMessageError(
                IMPLAUSIBLE, f"{what} for tick {tick}, but the clock is at {self.current_tick}"
            )

    def activate(self, goal: NavigationGoal) -> None:
        """The mission of ``goal`` begins: forget what answered the previous one."""
        with self.changed:
            self.active_goal = goal
            if self.pending_goal is not None and self.pending_goal.goal_id == goal.goal_id:
                self.pending_goal = None
            self.commands.clear()
            self.statuses.clear()
            self.latest_command = self.latest_status = self.final_status = self.ready = None
            self.unrecorded.clear()
            self.acknowledged.clear()
            early, self._early_ready = self._early_ready, None
            if early is not None and early.goal_id == goal.goal_id:
                self.ready = early
                self.ready_count += 1

    def end_active(self) -> None:
        with self.changed:
            if self.active_goal is not None:
                self._ended_goals.append(self.active_goal.goal_id)
                del self._ended_goals[:-64]
            self.active_goal = None

    def on_goal(self, msg: NavigationGoal) -> None:
        """A goal from the user (or antnav up): the next mission, preempting the current."""
        with self.changed:
            active = self.active_goal
            if (active is not None and msg.goal_id == active.goal_id) or (
                msg.goal_id in self._ended_goals
            ):
                return  # a repeat
            self.pending_goal = msg
            self.changed.notify_all()

    def _ours(self, msg: NavigationStatus) -> bool:
        active = self.active_goal
        if active is not None and msg.goal_id == active.goal_id:
            return True
        pending = self.pending_goal
        if pending is not None and msg.goal_id == pending.goal_id and msg.status == "ready":
            self._early_ready = msg
        return False

    def on_command(self, msg: VelocityCommand) -> None:
        self._require_published(msg.tick, "a command")
        with self.changed:
            self.commands[msg.tick] = msg
            if self.latest_command is None or msg.tick >= self.latest_command.tick:
                self.latest_command = msg
            self.changed.notify_all()

    def on_status(self, msg: NavigationStatus) -> None:
        self._require_published(msg.tick, "a navigation status")
        with self.changed:
            if len(self.acknowledged) < 4096:
                self.acknowledged.add(msg.tick)
            if not self._ours(msg):  # idle, or about another goal
                if msg.status == "idle" and self.active_goal is not None:
                    self.idle_count += 1
                self.changed.notify_all()
                return
            if msg.status == "ready":
                self.ready = msg
                self.ready_count += 1
            else:
                self.statuses[msg.tick] = msg
                self.unrecorded.append(msg)
                if msg.status in FINAL_STATUSES and self.final_status is None:
                    self.final_status = msg
                if self.latest_status is None or msg.tick >= self.latest_status.tick:
                    self.latest_status = msg
            self.changed.notify_all()

    def on_holders(self, holders: frozenset[str]) -> None:
        """The sessions holding the local planner's token changed (one arrived or left)."""
        with self.changed:
            alive = bool(holders)
            if alive and not self.planner_alive:
                self.planner_arrivals += 1
            self.planner_alive = alive
            self.changed.notify_all()

    def take_unrecorded(self) -> list[NavigationStatus]:
        with self.changed:
            taken, self.unrecorded = self.unrecorded, []
            return taken

    def forget_below(self, tick: int) -> None:
        """Drop what answers ticks before ``tick`` (keeps the dictionaries small)."""
        with self.changed:
            for store in (self.commands, self.statuses):
                for old in [t for t in store if t < tick]:
                    del store[old]


__all__ = ["Mailbox"]
