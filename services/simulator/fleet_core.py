"""The simulator's core for a fleet: one :class:`SimulatorCore` per robot over one world.

Each robot keeps the single-robot core's bookkeeping (its tick, trajectory, figures,
time limit and outcome); the worlds they step are members of one
:class:`sim.fleet.Fleet`, so every robot senses the others and can run into them.
One period for the fleet (:meth:`FleetSimulatorCore.apply`, lockstep or realtime):
every running robot's answer is taken first (a final status ends that robot's
mission), then the whole fleet steps one period, then each robot that stepped counts
its step.  A robot whose mission is over stays in the world, braking to rest: an
obstacle to the others; its tick stands until its next mission
(:meth:`FleetSimulatorCore.begin_mission`, a goal at runtime), so each robot's ticks
follow on for its local planner.  A contact between two robots ends both missions,
``collision with robot NAME``.  The fleet's mission is over when every robot's is.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from common.messages import ClockMode, MissionOutcome, NavigationStatus
from services.simulator.core import Answer, SimulatorCore, TickMessages
from sim.fleet import Fleet
from sim.scenario import Scenario


@dataclass
class FleetSimulatorCore:
    """Every robot of ``scenario`` (one for a single-robot file) in one world."""

    scenario: Scenario
    mode: ClockMode = "lockstep"
    planner: str = ""
    seed: int | None = None
    robots: dict[str, SimulatorCore] = field(init=False)
    """Each robot's core, by name, in the scenario's order."""
    fleet: Fleet = field(init=False)
    _outcomes: dict[str, MissionOutcome] = field(init=False, default_factory=dict)
    _trajectories: dict[str, list[list[float]]] = field(init=False, default_factory=dict)
    _ended_by_robot: dict[str, str] = field(init=False, default_factory=dict)

    def __post_init__(self) -> None:
        self.robots = {
            spec.name: SimulatorCore(
                self.scenario.for_robot(spec.name), self.mode, self.planner, self.seed
            )
            for spec in self.scenario.fleet()
        }
        self._join()

    def _join(self) -> None:
        self.fleet = Fleet({name: core.world for name, core in self.robots.items()})

    def set_initial_headings(self, headings_rad: Mapping[str, float | None]) -> None:
        """Start headings by name (None: the scenario's), before the first step."""
        for name, heading in headings_rad.items():
            self.robots[name].set_initial_heading(heading)
        self._join()

    @property
    def done(self) -> bool:
        return all(core.done for core in self.robots.values())

    @property
    def time_s(self) -> float:
        return self.fleet.time_s

    def tick_messages(self) -> dict[str, TickMessages]:
        """The current tick's messages of every robot whose mission is running."""
        messages = {}
        for name, core in self.robots.items():
            tick = core.tick_messages()
            if tick is not None:
                messages[name] = tick
            else:
                self._settle(name)
        return messages

    def end_before_start(self, name: str, status: NavigationStatus) -> None:
        """Robot ``name``'s first plan failed (its answer to the probe was final)."""
        self.robots[name].end_before_start(status)
        self._settle(name)

    def end_on(self, name: str, status: NavigationStatus) -> None:
        """Robot ``name``'s mission ends on a final status of any tick (canceled between
        ticks)."""
        self.robots[name].end_on(status)
        self._settle(name)

    def begin_mission(self, name: str, goal_id: str) -> None:
        """Robot ``name``'s next mission (a goal) from where it stands, in the same world;
        the others go on."""
        self.robots[name].begin_mission(goal_id)
        for kept in (self._outcomes, self._trajectories, self._ended_by_robot):
            kept.pop(name, None)

    def apply(self, answers: Mapping[str, Answer], *, latest: bool = False) -> bool:
        """One period for the fleet (see the module docstring): each answer is the
        command and status of the robot's tick (lockstep), or with ``latest`` the newest
        of each (realtime, :meth:`SimulatorCore.take_latest`); True once every robot's
        mission is over."""
        stepping = []
        for name, core in self.robots.items():
            if core.done:
                continue
            command, status = answers.get(name, (None, None))
            taken = core.take_latest if latest else core.take_answer
            if taken(command, status):
                self._settle(name)
            else:
                stepping.append(name)
        self.fleet.step({})
        for name, core in self.robots.items():
            if name not in stepping:
                core.stood()  # between missions: its tick stands, its world went on
        for name in stepping:
            core = self.robots[name]
            core.after_step()
            other = self.fleet.collided_with(name)
            if other is not None and core.reason == "collision":
                core.reason = f"collision with robot {other}"
                self._ended_by_robot[name] = other
            if core.done:
                self._settle(name)
        return self.done

    def _settle(self, name: str) -> None:
        """Keep robot ``name``'s outcome as its mission ended (its world goes on)."""
        core = self.robots[name]
        if core.done and name not in self._outcomes:
            self._outcomes[name] = core.outcome()
            self._trajectories[name] = core.trajectory

    def outcome(self, name: str) -> MissionOutcome:
        """Robot ``name``'s outcome: as its mission ended, or so far."""
        return self._outcomes.get(name) or self.robots[name].outcome()

    def trajectory(self, name: str) -> list[list[float]]:
        """Robot ``name``'s ``[t, x, y, theta, v, w]`` per tick, to where its mission ended."""
        return self._trajectories.get(name) or self.robots[name].trajectory

    def robot_collided_with(self, name: str) -> str | None:
        """The robot ``name`` ran into (or that ran into it), ending its mission."""
        return self._ended_by_robot.get(name)


__all__ = ["Answer", "FleetSimulatorCore"]
