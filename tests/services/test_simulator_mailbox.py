"""The simulator's mailbox: what counts as the local planner having lost the goal."""

from __future__ import annotations

from common.messages import NavigationGoal, NavigationStatus, Time
from services.simulator.mailbox import Mailbox


def _status(tick: int, status: str, goal_id: str = "") -> NavigationStatus:
    return NavigationStatus(
        stamp=Time.from_seconds(0.1 * tick), tick=tick, status=status, reason="", replans=0,
        distance_to_goal_m=0.0, goal_id=goal_id,
    )  # fmt: skip


def test_an_idle_status_during_a_mission_counts_as_a_lost_goal_and_not_before() -> None:
    mailbox = Mailbox()
    mailbox.current_tick = 5
    mailbox.on_status(_status(0, "idle"))  # no mission yet: idle is expected
    assert mailbox.idle_count == 0
    mailbox.activate(NavigationGoal(stamp=Time.from_seconds(0.0), goal_id="g", x=1.0, y=1.0))
    mailbox.on_status(_status(1, "following", "g"))
    assert mailbox.idle_count == 0 and mailbox.latest_status is not None
    mailbox.on_status(_status(2, "idle"))  # the planner answers without the goal
    mailbox.on_status(_status(3, "idle"))
    assert mailbox.idle_count == 2
    assert mailbox.latest_status.tick == 1  # an idle status is not about the mission
    mailbox.end_active()
    mailbox.on_status(_status(4, "idle"))
    assert mailbox.idle_count == 2
