"""`antnav goal --cancel` reads the planner's statuses right (antnav/goal_command.py)."""

from __future__ import annotations

import argparse

from antnav.goal_command import _send_and_follow, _Statuses
from common.messages import NavigationStatus, Time


def _status(goal_id: str, status: str, reason: str = "") -> NavigationStatus:
    return NavigationStatus(
        stamp=Time.now(), tick=7, status=status, reason=reason, replans=0,
        distance_to_goal_m=3.0, goal_id=goal_id,
    )  # fmt: skip


def test_a_cancel_reports_canceled_though_the_next_ticks_idle_came_before_it_woke(
    capsys: object,
) -> None:
    """The realtime planner answers the cancel with ``canceled`` and its next tick with
    ``idle``; on a busy machine both can come before the waiting thread wakes (a fresh
    clone's suite saw "idle" reported for a goal it had just canceled)."""
    statuses = _Statuses(None)

    def send() -> None:  # the planner's answers arrive before the command looks
        statuses.on_status(_status("long", "canceled", "canceled by antnav goal"))
        statuses.on_status(_status("", "idle", "waiting for a goal"))

    args = argparse.Namespace(cancel=True, wait=False, json=False, timeout_s=5.0)
    assert _send_and_follow(args, send, statuses, "cancel-id", lambda: True) == 0
    assert "goal long: canceled" in capsys.readouterr().out  # type: ignore[attr-defined]


def test_a_cancel_with_nothing_running_says_so() -> None:
    statuses = _Statuses(None)
    args = argparse.Namespace(cancel=True, wait=False, json=False, timeout_s=5.0)

    def send() -> None:
        statuses.on_status(_status("", "idle", "waiting for a goal"))

    assert _send_and_follow(args, send, statuses, "cancel-id", lambda: True) == 0
