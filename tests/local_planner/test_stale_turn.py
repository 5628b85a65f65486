"""A hosted robot whose tick went stale while it waited for its turn does not step it: the
newer tick waiting in its inbox is answered instead, from the robot's state then
(services/local_planner/service.py, ``handle_odometry``)."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from antnav.navigate_command import load
from common.bus import BusCounters, open_local_hub, open_session, unique_namespace
from common.messages import Odometry, Time
from services.local_planner.core import LocalPlannerSettings
from services.local_planner.service import LocalPlannerService
from services.local_planner.turns import TickTurns

DEADLINE_S = 30.0


def wait_until(condition: Callable[[], bool], what: str) -> None:
    end = time.monotonic() + DEADLINE_S
    while not condition():
        assert time.monotonic() < end, f"timed out waiting for {what}"
        time.sleep(0.005)


def odometry(tick: int) -> Odometry:
    return Odometry(stamp=Time.from_seconds(0.1 * tick), tick=tick, x=0.5, y=0.5, theta=0.0,
                    v=0.0, w=0.0)  # fmt: skip


def test_a_tick_gone_stale_while_waiting_for_the_turn_never_steps_the_core() -> None:
    settings = LocalPlannerSettings.from_scenario(load("paper-20x20-dynamic"), "improved")
    turns = TickTurns()
    holding, release = threading.Event(), threading.Event()

    def other_robot_steps() -> None:
        with turns.turn((0, 1)):
            holding.set()
            release.wait(DEADLINE_S)

    with (
        open_local_hub(namespace=unique_namespace("stale-turn")) as hub,
        open_session(hub.bus.client_options()) as session,
    ):
        service = LocalPlannerService(
            session, hub.bus.topics, settings, plan_timeout_s=5.0,
            shutdown=threading.Event(), counters=BusCounters(), turns=turns,
        )  # fmt: skip
        try:
            service.clock_mode = "realtime"
            other = threading.Thread(target=other_robot_steps, daemon=True)
            other.start()
            assert holding.wait(DEADLINE_S)
            stepping = threading.Thread(
                target=service.handle_odometry, args=(odometry(5),), daemon=True
            )
            stepping.start()
            wait_until(lambda: turns.waiting == 1, "the robot to wait for its turn")
            service.inbox.put("odom", odometry(6))  # the next tick came meanwhile
            release.set()
            for thread in (other, stepping):
                thread.join(DEADLINE_S)
                assert not thread.is_alive()
            assert service.stats["odometry_skipped"] == 1
            assert service.core.latest_odometry is None  # tick 5 never stepped the core
            assert turns.waiting == 0
        finally:
            service.close()
