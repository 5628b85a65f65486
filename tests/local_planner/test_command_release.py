"""Realtime commands at a fixed phase of the period (services/local_planner/command_release.py)."""

from __future__ import annotations

import threading
import time

import pytest

from services.local_planner.command_release import COALESCE_S, CommandRelease, TickClock

PERIOD_S = 0.1


def test_the_tick_clock_takes_the_earliest_arrival_so_a_late_callback_does_not_move_it() -> None:
    clock = TickClock(PERIOD_S, window_ticks=5)
    assert clock.due_s(0, 0.75) is None  # nothing arrived yet
    clock.observe(10, 101.0 + 0.002)  # published at 100 + k·0.1, arrived 2 ms later
    clock.observe(11, 101.1 + 0.040)  # a callback 40 ms late (the GIL)
    clock.observe(12, 101.2 + 0.003)
    assert clock.due_s(13, 0.75) == pytest.approx(100.002 + 13.75 * PERIOD_S)


def test_the_tick_clock_follows_a_simulator_that_restarted_its_schedule() -> None:
    clock = TickClock(PERIOD_S, window_ticks=3)
    for tick in range(3):
        clock.observe(tick, 10.0 + tick * PERIOD_S)
    for tick in range(3, 6):  # the simulator fell half a second behind and restarted
        clock.observe(tick, 10.5 + tick * PERIOD_S)
    assert clock.due_s(6, 0.5) == pytest.approx(10.5 + 6.5 * PERIOD_S)


def test_the_tick_clock_measures_a_tick_on_the_wall_clock_and_starts_again_in_a_new_world() -> None:
    clock = TickClock(PERIOD_S, window_ticks=20)
    for tick in range(10):  # a simulator run with --speed 2: a tick every 0.05 s of wall time
        clock.observe(tick, 50.0 + tick * 0.05 + (0.03 if tick == 4 else 0.0))  # one late
    clock.observe(9, 99.0)  # tick 9 again (a paused simulator repeats its tick): ignored
    assert clock.due_s(10, 0.75) == pytest.approx(50.0 + 10.75 * 0.05)  # before tick 11 comes
    for tick in range(3):  # restarted at --speed 1: tick 0 again, ten seconds later
        clock.observe(tick, 60.0 + tick * PERIOD_S)
    assert clock.due_s(3, 0.5) == pytest.approx(60.0 + 3.5 * PERIOD_S)  # too few gaps: nominal


def test_commands_leave_at_their_due_time_in_due_order_and_a_late_one_at_once() -> None:
    release = CommandRelease()
    sent: list[tuple[str, float]] = []
    done = threading.Event()

    def send(name: str) -> None:
        sent.append((name, time.monotonic()))
        if len(sent) == 3:
            done.set()

    try:
        now = time.monotonic()
        assert release.submit(now + 0.30, lambda: send("late")) == now + 0.30
        assert release.submit(now + 0.15, lambda: send("early")) == now + 0.15
        at_once = release.submit(now - 0.01, lambda: send("overdue"))
        assert sent[0][0] == "overdue" and at_once >= now  # by the submitting thread
        assert done.wait(10.0)
    finally:
        release.close()
    assert [name for name, _ in sent] == ["overdue", "early", "late"]
    assert sent[1][1] >= now + 0.15 and sent[2][1] >= now + 0.30  # never before due


def test_commands_due_within_the_coalescing_time_leave_in_one_wake_up() -> None:
    release = CommandRelease()
    sent: list[tuple[int, float]] = []
    done = threading.Event()

    def send(k: int) -> None:
        sent.append((k, time.monotonic()))
        if len(sent) == 4:
            done.set()

    try:
        due = time.monotonic() + 0.1
        for k in range(4):  # four hosted robots' estimates of one tick, 0.4 ms apart
            release.submit(due + k * 0.0004, lambda k=k: send(k))
        assert done.wait(10.0)
    finally:
        release.close()
    assert [k for k, _ in sent] == [0, 1, 2, 3] and sent[0][1] >= due
    assert release.batches == 1  # one wake-up for the four, not one each
    assert COALESCE_S > 3 * 0.0004


def test_close_sends_what_waits_and_a_failing_send_does_not_stop_the_others() -> None:
    release = CommandRelease()
    sent: list[str] = []

    def broken() -> None:
        raise RuntimeError("publisher undeclared")

    far = time.monotonic() + 3600.0
    release.submit(far, broken)
    release.submit(far + 1.0, lambda: sent.append("stop"))
    release.close()
    assert sent == ["stop"]  # the final stop of a mission is never lost
    release.submit(far, lambda: sent.append("after close"))
    assert sent == ["stop", "after close"]  # once closed: at once


def test_a_hosted_robot_closing_sends_its_waiting_commands_and_leaves_the_others() -> None:
    """The process's release outlives each hosted robot's publishers: a robot that closes
    sends its own waiting command first (a final stop is not lost), the others' wait."""
    release = CommandRelease()
    sent: list[str] = []
    a, b = object(), object()
    try:
        far = time.monotonic() + 3600.0
        release.submit(far, lambda: sent.append("a stop"), owner=a)
        release.submit(far - 1.0, lambda: sent.append("b"), owner=b)
        release.send_waiting(a)
        assert sent == ["a stop"]
        release.send_waiting(a)  # nothing left of a's
        assert sent == ["a stop"]
    finally:
        release.close()
    assert sent == ["a stop", "b"]


def test_a_failing_send_on_the_thread_leaves_it_running() -> None:
    release = CommandRelease()
    came = threading.Event()

    def broken() -> None:
        raise RuntimeError("publisher undeclared")

    try:
        now = time.monotonic()
        release.submit(now + 0.05, broken)
        release.submit(now + 0.10, came.set)
        assert came.wait(10.0)
    finally:
        release.close()
