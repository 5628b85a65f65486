"""Realtime commands leave at their phase of the period, between real processes
(services/local_planner/command_release.py, answers.py)."""

from __future__ import annotations

import statistics
import threading
import time
from collections.abc import Callable
from contextlib import ExitStack
from typing import Any

from common.bus import TypedSubscriber, open_local_hub, unique_namespace, wait_for_services
from common.messages import MissionOutcome, Odometry, ServiceStatus, VelocityCommand
from services.local_planner.command_release import COMMAND_PHASE
from tests.services.helpers import collect, run_service

SCENARIO = "sample-small"
WAIT_S = 240.0
PERIOD_S = 0.1


class Arrivals:
    """When each tick's message came to the test's session."""

    def __init__(self) -> None:
        self.by_tick: dict[int, float] = {}
        self.lock = threading.Lock()

    def add(self, msg: Any) -> None:
        with self.lock:
            self.by_tick.setdefault(msg.tick, time.monotonic())


def test_a_realtime_robots_commands_come_at_their_phase_of_the_period() -> None:
    """The local planner answers a tick in a few ms on an idle machine; its command
    still comes about ``COMMAND_PHASE`` of a period after the tick's odometry (never
    before its due time; the median is robust to a simulator tick published late)."""
    odometry, commands = Arrivals(), Arrivals()
    with ExitStack() as stack:
        hub = stack.enter_context(open_local_hub(namespace=unique_namespace("phase")))
        topics = hub.bus.topics
        on: Callable[..., TypedSubscriber[Any]] = TypedSubscriber
        for key, cls, sink in ((topics.odom, Odometry, odometry), (topics.cmd_vel,
                               VelocityCommand, commands)):  # fmt: skip
            stack.callback(on(hub.session, key, cls, sink.add).undeclare)
        outcomes = stack.enter_context(collect(hub.session, topics.outcome, MissionOutcome))
        statuses = stack.enter_context(
            collect(hub.session, topics.status("local_planner"), ServiceStatus)
        )
        for module, args in (
            ("services.map_server", ["--scenario", SCENARIO]),
            ("services.global_planner", []),
            ("services.local_planner", ["--scenario", SCENARIO]),
            ("services.simulator", ["--scenario", SCENARIO, "--realtime"]),
        ):
            stack.enter_context(run_service(module, args, hub))
        wait_for_services(
            hub.session, topics, ["map_server", "global_planner", "local_planner", "simulator"],
            WAIT_S,
        )  # fmt: skip
        [outcome] = outcomes.wait_for(lambda m: len(m) >= 1, WAIT_S)
        counters = statuses.wait_for(lambda m: m[-1].counters.get("ticks_answered", 0) > 0, WAIT_S)[
            -1
        ].counters
    assert outcome.reached, outcome
    with odometry.lock, commands.lock:
        gaps = [
            at - odometry.by_tick[tick]
            for tick, at in commands.by_tick.items()
            if tick in odometry.by_tick
        ]
    assert len(gaps) > 20, gaps
    assert statistics.median(gaps) >= 0.5 * PERIOD_S, sorted(gaps)[: len(gaps) // 2]
    assert counters["commands_held"] > 0, counters
    assert COMMAND_PHASE == 0.75  # the README's and the help's number
