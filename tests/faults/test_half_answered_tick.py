"""A local planner that dies between a tick's command and its status must not stall lockstep.

The real fault tests kill the local planner at a random point of its step; this one
puts the kill exactly between the two messages: a scripted local planner answers
ticks 0–4 in full, sends tick 5's command only and drops its liveliness token. The
simulator then steps on without commands (the robot brakes) instead of waiting for a
status that never comes.
"""

from __future__ import annotations

import queue
import time
from contextlib import ExitStack

from antnav.navigate_command import resolve_scenario
from common.bus import Publisher, TypedSubscriber, declare_alive, open_local_hub, unique_namespace
from common.messages import NavigationGoal, NavigationStatus, Odometry, Time, VelocityCommand
from tests.services.helpers import collect, run_service

LAST_FULL_TICK = 4
DEADLINE_S = 30.0
"""The simulator's per-tick deadline: far longer than the test waits, so only the
planner's absence can make it step."""


def _status(tick: int, state: str, goal_id: str = "") -> NavigationStatus:
    return NavigationStatus(
        stamp=Time.from_seconds(0.1 * tick), tick=tick, status=state,  # type: ignore[arg-type]
        reason="", replans=0, distance_to_goal_m=1.0, goal_id=goal_id,
    )  # fmt: skip


def test_a_planner_gone_after_its_command_but_before_its_status_does_not_stall_the_clock() -> None:
    scenario = str(resolve_scenario("sample-small"))
    with open_local_hub(namespace=unique_namespace("antnav-half")) as hub, ExitStack() as stack:
        topics = hub.bus.topics
        odometry: queue.Queue[Odometry] = queue.Queue()
        seen = stack.enter_context(collect(hub.session, topics.odom, Odometry))
        sub = TypedSubscriber(hub.session, topics.odom, Odometry, odometry.put)
        stack.callback(sub.undeclare)
        goals: queue.Queue[NavigationGoal] = queue.Queue()
        goal_sub = TypedSubscriber(hub.session, topics.goal, NavigationGoal, goals.put)
        stack.callback(goal_sub.undeclare)
        # The hub's session plays the local planner: its token and its publishers (whose
        # source info tells the simulator the messages come from the token's holder).
        token = declare_alive(hub.session, topics, "local_planner")
        status_pub = stack.enter_context(
            Publisher(hub.session, topics.nav_status, NavigationStatus)
        )
        command_pub = stack.enter_context(Publisher(hub.session, topics.cmd_vel, VelocityCommand))
        args = ["--scenario", scenario, "--lockstep", "--deadline-s", str(DEADLINE_S)]
        stack.enter_context(run_service("services.simulator", args, hub))

        ready_sent = False
        dropped_at = None
        deadline = time.monotonic() + 60.0
        while dropped_at is None:
            odom = odometry.get(timeout=max(0.1, deadline - time.monotonic()))
            if not ready_sent:  # the probe: "idle", then the scenario's goal comes
                status_pub.publish(_status(odom.tick, "idle"))
                goal_id = goals.get(timeout=60.0).goal_id
                status_pub.publish(_status(odom.tick, "ready", goal_id))
                ready_sent = True
                continue
            command = VelocityCommand(stamp=odom.stamp, tick=odom.tick, v_mps=0.3, w_rps=0.0)
            command_pub.publish(command)
            if odom.tick <= LAST_FULL_TICK:
                status_pub.publish(_status(odom.tick, "following", goal_id))
            else:
                token.undeclare()  # gone between the command and its status
                dropped_at = odom.tick

        # without a planner the simulator steps on at once (the robot brakes); a
        # simulator waiting for the lost status would send nothing for DEADLINE_S
        seen.wait_for(lambda msgs: any(m.tick > dropped_at for m in msgs), timeout_s=10.0)
