"""One robot's side of the simulator on the bus: its keys, publishers, subscriptions, mailbox.

The single-robot service (:mod:`services.simulator.service`) has one; the fleet's
(:mod:`services.simulator.fleet_service`) one per robot, sharing one condition to
wait on.  Commands and statuses are taken only from the session holding the robot's
local planner token (``local_planner`` or ``local_planner.{robot}``); goals from
anyone (``antnav goal``).
"""

from __future__ import annotations

import threading

import zenoh

from common.bus import BusCounters, Publisher, TokenHolders, TypedSubscriber
from common.messages import (
    ClockTick,
    GroundTruth,
    MissionOutcome,
    NavigationGoal,
    NavigationStatus,
    Odometry,
    SensedObstaclesMsg,
    VelocityCommand,
)
from common.topics import Topics, local_planner_service
from services.simulator.core import FINAL_STATUSES, Answer, TickMessages
from services.simulator.mailbox import Mailbox
from services.simulator.pacing import CommandPacing


class RobotLink:
    """One robot's keys, publishers, subscriptions and mailbox."""

    def __init__(
        self,
        session: zenoh.Session,
        topics: Topics,
        counters: BusCounters,
        changed: threading.Condition | None = None,
    ) -> None:
        self.topics = topics
        self.name = topics.robot
        self.mailbox = Mailbox(changed)
        self.planner_service = local_planner_service(topics.robot)
        self.sensed_pub = Publisher(session, topics.sensed, SensedObstaclesMsg, counters=counters)
        self.truth_pub = Publisher(session, topics.ground_truth, GroundTruth, counters=counters)
        self.odom_pub = Publisher(session, topics.odom, Odometry, counters=counters)
        self.outcome_pub = Publisher(session, topics.outcome, MissionOutcome, counters=counters)
        self.goal_pub = Publisher(session, topics.goal, NavigationGoal, counters=counters)
        self.pacing = CommandPacing()
        """When its commands arrive (the status's ``cmd_interval_*_ms``)."""
        self.planners = TokenHolders(session, topics, self.planner_service, self.mailbox.on_holders)
        self.subscribers: list[
            TypedSubscriber[VelocityCommand]
            | TypedSubscriber[NavigationStatus]
            | TypedSubscriber[NavigationGoal]
        ] = [
            TypedSubscriber(session, topics.cmd_vel, VelocityCommand, self._on_command,
                            counters=counters, senders=self.planners),
            TypedSubscriber(session, topics.nav_status, NavigationStatus, self.mailbox.on_status,
                            counters=counters, senders=self.planners),
            TypedSubscriber(session, topics.goal, NavigationGoal, self.mailbox.on_goal,
                            counters=counters),
        ]  # fmt: skip

    def _on_command(self, msg: VelocityCommand) -> None:
        self.mailbox.on_command(msg)  # raises for an implausible one: not counted
        self.pacing.on_command()

    def pacing_counters(self, suffix: str = "") -> dict[str, int]:
        """``cmd_interval_p50_ms`` and ``..._p99_ms`` (+ ``suffix``), once two commands
        of a mission came."""
        counters = {}
        for name, fraction in (("p50", 0.5), ("p99", 0.99)):
            value = self.pacing.percentile_ms(fraction)
            if value is not None:
                counters[f"cmd_interval_{name}_ms{suffix}"] = value
        return counters

    def publish_tick(self, msgs: TickMessages, clock: Publisher[ClockTick] | None) -> None:
        """Sensed, ground truth, clock (when given), odometry: the protocol's order."""
        with self.mailbox.changed:
            self.mailbox.current_tick = msgs.odometry.tick
        self.sensed_pub.publish(msgs.sensed)
        self.truth_pub.publish(msgs.ground_truth)
        if clock is not None:
            clock.publish(msgs.clock)
        self.odom_pub.publish(msgs.odometry)

    def publish_control(self, msgs: TickMessages) -> None:
        """A fleet's tick, control first: sensed, then odometry (the ground truth after
        every robot's, :meth:`publish_truth`)."""
        with self.mailbox.changed:
            self.mailbox.current_tick = msgs.odometry.tick
        self.sensed_pub.publish(msgs.sensed)
        self.odom_pub.publish(msgs.odometry)

    def publish_truth(self, msgs: TickMessages) -> None:
        self.truth_pub.publish(msgs.ground_truth)

    def answer(self, tick: int) -> Answer:
        with self.mailbox.changed:
            return self.mailbox.commands.get(tick), self.mailbox.statuses.get(tick)

    def answered(self, tick: int) -> bool:
        """A final status (for any tick), or this tick's command and status."""
        mailbox = self.mailbox
        status = mailbox.statuses.get(tick)
        if mailbox.final_status is not None or (
            status is not None and status.status in FINAL_STATUSES
        ):
            return True
        return tick in mailbox.commands and status is not None

    def close(self) -> None:
        self.planners.undeclare()
        for subscriber in self.subscribers:
            subscriber.undeclare()
        for publisher in (
            self.sensed_pub, self.truth_pub, self.odom_pub, self.outcome_pub, self.goal_pub,
        ):  # fmt: skip
            publisher.undeclare()


__all__ = ["RobotLink"]
