"""One robot's side of the in-process mission loop: its local planner core and messages.

:class:`RobotLoop` is what :func:`antnav.mission.run_in_process` (one robot) and
:func:`antnav.fleet_mission.run_fleet_in_process` (several) compose per robot: it
feeds the simulator's tick to the local planner core as the service does (sensed
reading first, then odometry; the first plan asked until adopted), answers plan
requests with the in-process global planner, and appends every message to the run's
list in publication order, under the robot's keys.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, TypeVar, overload

import msgspec

from common.messages import (
    NavigationGoal,
    NavigationStatus,
    Odometry,
    PlanResultMsg,
    VelocityCommand,
    decode,
    encode,
)
from common.topics import Topics
from services.local_planner.core import LocalPlannerCore, TickOutputs

if TYPE_CHECKING:
    from antnav.mission import InProcessGlobalPlanner
    from services.simulator.core import TickMessages

S = TypeVar("S", bound=msgspec.Struct)


@overload
def through(msg: S, wire: bool) -> S: ...
@overload
def through(msg: None, wire: bool) -> None: ...
def through(msg: S | None, wire: bool) -> S | None:
    """``msg`` as a receiver decodes it (``msg`` itself without ``wire``)."""
    if msg is None or not wire:
        return msg
    return decode(encode(msg), type(msg))


@dataclass
class RobotLoop:
    """A robot's local planner in the loop; ``on_status`` is the simulator's bookkeeping."""

    core: LocalPlannerCore
    topics: Topics
    planner: InProcessGlobalPlanner
    messages: list[tuple[str, msgspec.Struct]]
    on_status: Callable[[NavigationStatus], None]
    wire: bool = True
    commands: list[VelocityCommand] = field(default_factory=list)
    plans: list[list[tuple[int, int]]] = field(default_factory=list)
    """Every global path adopted, the first plan first."""

    def publish(self, outputs: TickOutputs) -> TickOutputs:
        """The local planner's outputs of a tick, as the simulator receives them."""
        wire = self.wire
        outputs = TickOutputs(
            through(outputs.command, wire),
            through(outputs.local_plan, wire),
            through(outputs.status, wire),
        )
        for key, msg in (
            (self.topics.cmd_vel, outputs.command),
            (self.topics.local_plan, outputs.local_plan),
            (self.topics.nav_status, outputs.status),
        ):
            if msg is not None:
                self.messages.append((key, msg))
        if outputs.command is not None:
            self.commands.append(outputs.command)
        if outputs.status is not None:
            self.on_status(outputs.status)
        return outputs

    def answer_odometry(self, odometry: Odometry) -> TickOutputs:
        core, wire = self.core, self.wire
        request = core.on_odometry(through(odometry, wire)).plan_request
        while request is not None:  # as the service: the first plan is asked until adopted
            reply, path = self.planner.answer(through(request, wire))
            if path is not None:
                self.messages.append((self.topics.global_path, path))
            if core.on_plan(through(reply, wire)):
                assert isinstance(reply, PlanResultMsg)
                self.plans.append([(int(r), int(c)) for r, c in reply.path])
                break
            if core.phase != "planning":
                break
            self.publish(core.outputs())  # "first plan failed"
            request = core.retry_first_plan()
        return self.publish(core.outputs())

    def publish_tick(self, tick: TickMessages) -> TickOutputs:
        """The simulator's messages of one tick in, the local planner's answer out."""
        topics = self.topics
        self.messages.extend(
            [
                (topics.sensed, tick.sensed),
                (topics.ground_truth, tick.ground_truth),
                (topics.clock, tick.clock),
                (topics.odom, tick.odometry),
            ]
        )
        self.core.on_sensed(through(tick.sensed, self.wire))
        return self.answer_odometry(tick.odometry)

    def announce(self, goal: NavigationGoal) -> NavigationStatus | None:
        """The simulator announces ``goal``; the local planner's answer from the odometry
        it has: ``ready`` (its first plan) or a final status (no plan)."""
        self.messages.append((self.topics.goal, goal))
        for ended in self.core.on_goal(through(goal, self.wire)):
            self.publish(TickOutputs(status=ended))
        assert self.core.latest_odometry is not None
        return self.answer_odometry(self.core.latest_odometry).status
