"""The hosted robots' DWA steps take turns: one at a time, the oldest tick first, then the
fleet's order (services/local_planner/turns.py); a tick gone stale while its robot waited
for the turn is not stepped (services/local_planner/service.py, ``handle_odometry``)."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import pytest

from antnav.navigate_command import load
from common.bus import BusCounters, open_local_hub, open_session, unique_namespace
from common.messages import GoalCancel, Odometry, Time
from services.local_planner.core import LocalPlannerSettings
from services.local_planner.service import LocalPlannerService
from services.local_planner.turns import TickTurns, TurnKey

DEADLINE_S = 30.0


def wait_until(condition: Callable[[], bool], what: str) -> None:
    end = time.monotonic() + DEADLINE_S
    while not condition():
        assert time.monotonic() < end, f"timed out waiting for {what}"
        time.sleep(0.005)


def start_waiters(
    turns: TickTurns, keys: list[TurnKey], order: list[TurnKey]
) -> list[threading.Thread]:
    def step(key: TurnKey) -> None:
        with turns.turn(key):
            order.append(key)
            time.sleep(0.01)  # a step takes a while: the others must still wait their turn

    threads = []
    for key in keys:
        thread = threading.Thread(target=step, args=(key,), daemon=True)
        thread.start()
        threads.append(thread)
        # one at a time, so the arrival order is the one given (which is not the key order)
        wait_until(lambda count=len(threads): turns.waiting == count, "the waiters")  # noqa: B008
    return threads


@contextmanager
def turn_held_by_another(turns: TickTurns, key: TurnKey) -> Iterator[threading.Thread]:
    """Another thread holds the turn (as ``key``) for the block, then lets it go."""
    holding, release = threading.Event(), threading.Event()

    def hold() -> None:
        with turns.turn(key):
            holding.set()
            release.wait(DEADLINE_S)

    holder = threading.Thread(target=hold, daemon=True)
    holder.start()
    assert holding.wait(DEADLINE_S)
    try:
        yield holder
    finally:
        release.set()


def test_waiting_steps_go_oldest_tick_first_then_in_fleet_order() -> None:
    turns = TickTurns()
    order: list[TurnKey] = []
    with turn_held_by_another(turns, (5, 3)) as holder:
        arrival = [(7, 1), (6, 2), (7, 0), (6, 0)]
        threads = start_waiters(turns, arrival, order)
        assert order == []  # nobody steps while one holds the turn
    for thread in [holder, *threads]:
        thread.join(DEADLINE_S)
    assert order == [(6, 0), (6, 2), (7, 0), (7, 1)]
    assert turns.waiting == 0


def test_a_free_turn_is_taken_at_once_and_steps_never_overlap() -> None:
    turns = TickTurns()
    inside = 0
    most_inside = 0
    guard = threading.Lock()

    def step(place: int) -> None:
        nonlocal inside, most_inside
        for tick in range(20):
            with turns.turn((tick, place)):
                with guard:
                    inside += 1
                    most_inside = max(most_inside, inside)
                time.sleep(0.001)
                with guard:
                    inside -= 1

    threads = [threading.Thread(target=step, args=(place,), daemon=True) for place in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(DEADLINE_S)
    assert not any(thread.is_alive() for thread in threads)
    assert most_inside == 1
    with turns.turn((0, 0)):  # free again
        pass


def test_an_error_in_a_step_frees_the_turn() -> None:
    turns = TickTurns()
    with pytest.raises(RuntimeError), turns.turn((1, 0)):
        raise RuntimeError("the step failed")
    done = threading.Event()

    def next_step() -> None:
        with turns.turn((2, 0)):
            done.set()

    threading.Thread(target=next_step, daemon=True).start()
    assert done.wait(DEADLINE_S)


def odometry(tick: int) -> Odometry:
    return Odometry(stamp=Time.from_seconds(0.1 * tick), tick=tick, x=0.5, y=0.5, theta=0.0,
                    v=0.0, w=0.0)  # fmt: skip


def step_after_another_robots_turn(
    service: LocalPlannerService, turns: TickTurns, odom: Odometry, queued: list[tuple[str, Any]]
) -> None:
    """``service`` steps ``odom`` while another robot holds the turn; ``queued`` comes into
    its inbox meanwhile; then the other robot's turn ends."""
    with turn_held_by_another(turns, (0, 1)) as other:
        stepping = threading.Thread(target=service.handle_odometry, args=(odom,), daemon=True)
        stepping.start()
        wait_until(lambda: turns.waiting == 1, "the robot to wait for its turn")
        for kind, item in queued:
            service.inbox.put(kind, item)
    for thread in (other, stepping):
        thread.join(DEADLINE_S)
        assert not thread.is_alive()


@contextmanager
def hosted_service(turns: TickTurns) -> Iterator[LocalPlannerService]:
    """A realtime local planner service of a fleet process's (it shares ``turns``)."""
    settings = LocalPlannerSettings.from_scenario(load("paper-20x20-dynamic"), "improved")
    with (
        open_local_hub(namespace=unique_namespace("stale-turn")) as hub,
        open_session(hub.bus.client_options()) as session,
    ):
        service = LocalPlannerService(
            session, hub.bus.topics, settings, plan_timeout_s=5.0,
            shutdown=threading.Event(), counters=BusCounters(), turns=turns,
        )  # fmt: skip
        service.clock_mode = "realtime"
        try:
            yield service
        finally:
            service.close()


def test_a_tick_gone_stale_while_waiting_for_the_turn_is_replaced_by_the_newest() -> None:
    """Ticks 6 and 7 came while tick 5 waited: the turn steps tick 7, and nothing else."""
    turns = TickTurns()
    with hosted_service(turns) as service:
        step_after_another_robots_turn(
            service, turns, odometry(5), [("odom", odometry(6)), ("odom", odometry(7))]
        )
        assert service.stats["odometry_skipped"] == 2  # 5 and 6 were not stepped
        latest = service.core.latest_odometry
        assert latest is not None and latest.tick == 7  # the newest, not the stale tick 5
        assert not service.inbox.newer_odometry_queued()  # 6 went with it
        assert turns.waiting == 0


def test_a_stale_tick_with_a_cancel_queued_before_the_newer_one_is_only_skipped() -> None:
    """The inbox keeps its order: a cancel queued before the newer odometry is handled
    first, by the main loop, so the stale tick is dropped and nothing is stepped."""
    turns = TickTurns()
    cancel = GoalCancel(stamp=Time.from_seconds(0.5), goal_id="g1")
    with hosted_service(turns) as service:
        step_after_another_robots_turn(
            service, turns, odometry(5), [("cancel", cancel), ("odom", odometry(6))]
        )
        assert service.stats["odometry_skipped"] == 1
        assert service.core.latest_odometry is None  # tick 5 never stepped the core
        assert service.inbox.newer_odometry_queued()  # tick 6 waits behind the cancel
