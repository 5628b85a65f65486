"""A deployment of the five services as real processes, with faults to inject.

:class:`FaultRun` starts every service (``python -m services.<name>``, through
:class:`antnav.launcher.Deployment`) on a hub of its own, watches the bus from
the hub's session (the router every service connects through, so it sees a
liveliness token vanish first) and lets a test SIGKILL, SIGSTOP, SIGCONT and
start again any service in the middle of a mission.

Every message the tests look at is kept with the wall time it arrived
(:class:`Stream`); liveliness changes are kept as :class:`TokenEvent`.  The
simulator's own timestamps (simulated time) are what the braking bounds are
checked on; wall times only measure how long a fault took to be noticed.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Generic, TypeVar

import msgspec
import zenoh

from antnav.launcher import SERVICE_ORDER, Deployment, ServiceProcess
from antnav.navigate_command import resolve_scenario
from common.bus import (
    LocalBus,
    LocalHub,
    ServicesNotReadyError,
    TypedSubscriber,
    free_tcp_port,
    open_local_hub,
    open_session,
    unique_namespace,
    wait_for_services,
)
from common.messages import (
    GroundTruth,
    MissionOutcome,
    NavigationStatus,
    Odometry,
    ServiceStatus,
    VelocityCommand,
)
from common.topics import Topics

M = TypeVar("M", bound=msgspec.Struct)

READY_TIMEOUT_S = 120.0
"""Every token at start-up; generous for cold numba caches on a busy machine."""
RESTART_TIMEOUT_S = 60.0
"""A restarted service's token (warm caches: a few seconds)."""
MISSION_TIMEOUT_S = 150.0
"""Wall time for the rest of a mission, faults included."""
TICK_DEADLINE_S = 30.0
"""Lockstep: the simulator's deadline per tick, long enough for a loaded machine."""
REALTIME_SPEED = 2.0
"""Realtime runs go at twice the wall clock (``--speed``), so missions fit the budget."""


def sim_s(msg: Odometry | VelocityCommand | NavigationStatus | GroundTruth) -> float:
    """The simulated time a message is stamped with."""
    return msg.stamp.sec + msg.stamp.nsec * 1e-9


@dataclass(frozen=True)
class Received(Generic[M]):
    wall_s: float
    """``time.monotonic()`` when the hub's session received it."""
    msg: M


class Stream(Generic[M]):
    """Every message of one type on one key, in arrival order, with a condition to wait on."""

    def __init__(self, changed: threading.Condition) -> None:
        self.items: list[Received[M]] = []
        self._changed = changed

    def add(self, msg: M) -> None:
        with self._changed:
            self.items.append(Received(time.monotonic(), msg))
            self._changed.notify_all()

    def since(self, wall_s: float) -> list[M]:
        with self._changed:
            return [r.msg for r in self.items if r.wall_s >= wall_s]

    def before(self, wall_s: float) -> list[M]:
        with self._changed:
            return [r.msg for r in self.items if r.wall_s < wall_s]

    def between(self, first_wall_s: float, last_wall_s: float) -> list[M]:
        with self._changed:
            return [r.msg for r in self.items if first_wall_s <= r.wall_s < last_wall_s]

    def messages(self) -> list[M]:
        with self._changed:
            return [r.msg for r in self.items]

    def last(self) -> M | None:
        with self._changed:
            return self.items[-1].msg if self.items else None


@dataclass(frozen=True)
class TokenEvent:
    wall_s: float
    service: str
    alive: bool


@dataclass
class FaultRun:
    """One deployment on one scenario; see the module docstring."""

    scenario: str
    root: Path
    mode: str = "lockstep"
    speed: float = REALTIME_SPEED
    record: bool = True
    simulator_args: Sequence[str] = ()
    local_planner_args: Sequence[str] = ()
    external_hub: bool = False
    """Run the hub as its own process (``python -m common.router``), so a test can kill
    and restart it; this test's session is then a client of it like every service."""
    hub: LocalHub = field(init=False)
    router: subprocess.Popen[bytes] | None = field(init=False, default=None)
    deployment: Deployment = field(init=False)
    changed: threading.Condition = field(init=False, default_factory=threading.Condition)
    tokens: list[TokenEvent] = field(init=False, default_factory=list)
    signals: list[tuple[float, str, str]] = field(init=False, default_factory=list)
    """``(wall_s, service, signal name)`` of every signal the test sent."""

    def __post_init__(self) -> None:
        self.odom: Stream[Odometry] = Stream(self.changed)
        self.cmd: Stream[VelocityCommand] = Stream(self.changed)
        self.nav: Stream[NavigationStatus] = Stream(self.changed)
        self.truth: Stream[GroundTruth] = Stream(self.changed)
        self.outcomes: Stream[MissionOutcome] = Stream(self.changed)
        self.statuses: Stream[ServiceStatus] = Stream(self.changed)

    @property
    def recording(self) -> Path:
        return self.root / f"{self.scenario}-{self.mode}.mcap"

    @property
    def topics(self) -> Topics:
        return self.hub.bus.topics

    # --- lifecycle ---------------------------------------------------------------------

    def service_args(self) -> dict[str, list[str]]:
        scenario = str(resolve_scenario(self.scenario))
        clock = (
            ["--realtime", "--speed", str(self.speed)]
            if self.mode == "realtime"
            else ["--lockstep", "--deadline-s", str(TICK_DEADLINE_S)]
        )
        args = {
            "map_server": ["--scenario", scenario],
            "global_planner": [],
            "local_planner": ["--scenario", scenario, *self.local_planner_args],
            "simulator": ["--scenario", scenario, *clock, "--until-done", *self.simulator_args],
        }
        if self.record:
            args["recorder"] = ["--output", str(self.recording)]
        return args

    @contextmanager
    def running(self) -> Iterator[FaultRun]:
        """The hub, the watchers and the processes (not started) for the block."""
        with ExitStack() as stack:
            namespace = unique_namespace("antnav-faults")
            if self.external_hub:
                bus = LocalBus(free_tcp_port(), namespace)
                self._bus = bus
                self.start_hub()
                stack.callback(self.kill_hub)
                client = stack.enter_context(open_session(bus.client_options()))
                self.hub = LocalHub(bus, client)
            else:
                self.hub = stack.enter_context(open_local_hub(namespace=namespace, port=None))
            topics = self.topics
            session = self.hub.session
            for key, cls, stream in (
                (topics.odom, Odometry, self.odom),
                (topics.cmd_vel, VelocityCommand, self.cmd),
                (topics.nav_status, NavigationStatus, self.nav),
                (topics.ground_truth, GroundTruth, self.truth),
                (topics.outcome, MissionOutcome, self.outcomes),
                (topics.all_status, ServiceStatus, self.statuses),
            ):
                subscriber = TypedSubscriber(session, key, cls, stream.add)
                stack.callback(subscriber.undeclare)
            liveliness = session.liveliness().declare_subscriber(
                topics.all_alive, self._on_token, history=True
            )
            stack.callback(liveliness.undeclare)
            self.deployment = Deployment.build(
                self.hub.bus.cli_args(), self.service_args(), self.root / f"logs-{self.mode}"
            )
            stack.callback(self._stop_everything)
            yield self

    def _on_token(self, sample: zenoh.Sample) -> None:
        service = self.topics.service_of(str(sample.key_expr))
        if service is None:
            return
        with self.changed:
            alive = sample.kind == zenoh.SampleKind.PUT
            self.tokens.append(TokenEvent(time.monotonic(), service, alive))
            self.changed.notify_all()

    def start(self, *, without: Sequence[str] = ()) -> None:
        """Start every service but ``without`` (the recorder first, so it records from the
        first message); returns once each one's token is there."""
        names = [n for n in self.deployment.services if n not in without]
        if "recorder" in names:
            self.deployment.services["recorder"].start()
            self.wait_ready(["recorder"], READY_TIMEOUT_S)
        for name in SERVICE_ORDER:
            if name in names and name != "recorder":
                self.deployment.services[name].start()
        self.wait_ready(names, READY_TIMEOUT_S)

    def wait_ready(self, names: list[str], timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while True:
            dead = [s for s in self.deployment.crashed() if s.name in names]
            assert not dead, f"{dead[0].name} exited while starting:\n{self.tails()}"
            try:
                wait_for_services(self.hub.session, self.topics, names, timeout_s=1.0)
                return
            except ServicesNotReadyError as err:
                assert time.monotonic() < deadline, f"{err}\n{self.tails()}"

    def _stop_everything(self) -> None:
        for service in self.deployment.services.values():
            if service.running():
                with_signal(service, signal.SIGCONT)  # a stopped process cannot handle SIGTERM
        self.exit_codes = self.deployment.stop_all()

    def state(self) -> str:
        """What a failure message needs: the last odometry and command, tokens, log tails."""
        odom, cmd = self.odom.last(), self.cmd.last()
        tokens = [(round(e.wall_s, 3), e.service, e.alive) for e in self.tokens[-8:]]
        signals = [(round(t, 3), name, sig) for t, name, sig in self.signals]
        return (
            f"last odometry {odom}\nlast command {cmd}\nnow {time.monotonic():.3f}, "
            f"signals {signals}, tokens {tokens}\n{self.tails()}"
        )

    def tails(self, lines: int = 12) -> str:
        return "\n".join(
            f"  {s.name} (exit {s.exit_code()}): {s.log_tail(lines)}"
            for s in self.deployment.services.values()
        )

    # --- faults ------------------------------------------------------------------------

    def start_hub(self) -> None:
        """Start the external hub (again) on its port, and wait until it listens."""
        bus = self._bus
        log = (self.root / "router.log").open("ab")
        self.router = subprocess.Popen(
            [sys.executable, "-m", "common.router", "--listen", bus.endpoint],
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
        deadline = time.monotonic() + READY_TIMEOUT_S
        while True:
            assert self.router.poll() is None, (self.root / "router.log").read_text()
            with socket.socket() as probe:
                if probe.connect_ex(("127.0.0.1", bus.port)) == 0:
                    return
            assert time.monotonic() < deadline, "the hub did not start listening"
            time.sleep(0.05)

    def kill_hub(self) -> float:
        """SIGKILL the external hub; the wall time it was killed."""
        killed = time.monotonic()
        if self.router is not None and self.router.poll() is None:
            self.router.kill()
            self.router.wait(timeout=10.0)
        self.signals.append((killed, "hub", "SIGKILL"))
        return killed

    def service(self, name: str) -> ServiceProcess:
        return self.deployment.services[name]

    def send(self, name: str, sig: signal.Signals) -> float:
        """Send ``sig`` to the service; the wall time it was sent (reaps a killed one)."""
        service = self.service(name)
        sent = time.monotonic()
        with_signal(service, sig)
        self.signals.append((sent, name, sig.name))
        if sig == signal.SIGKILL and service.process is not None:
            service.process.wait(timeout=10.0)
        return sent

    def restart(self, name: str) -> float:
        """Start the service again; the wall time its token came back."""
        began = time.monotonic()
        self.deployment.restart(name)
        self.wait_ready([name], RESTART_TIMEOUT_S)
        return self.token_change(name, True, since=began, timeout_s=RESTART_TIMEOUT_S)

    def token_change(self, name: str, alive: bool, *, since: float, timeout_s: float) -> float:
        """The wall time the service's token appeared (``alive``) or vanished after ``since``."""
        found: list[TokenEvent] = []

        def seen() -> bool:
            found[:] = [
                e
                for e in self.tokens
                if e.service == name and e.alive == alive and e.wall_s >= since
            ]
            return bool(found)

        with self.changed:
            ok = self.changed.wait_for(seen, timeout=timeout_s)
        assert ok, f"{name}'s token never {'appeared' if alive else 'vanished'}\n{self.tails()}"
        return found[0].wall_s

    def wait_until(
        self, predicate: Callable[[], bool], timeout_s: float, what: str, *, fail_fast: bool = True
    ) -> None:
        """Until ``predicate`` (called under the lock) holds; fails early if a service died
        (other than the simulator after its mission, or one the test killed)."""
        deadline = time.monotonic() + timeout_s
        with self.changed:
            while not predicate():
                remaining = deadline - time.monotonic()
                assert remaining > 0, f"timed out waiting for {what}\n{self.state()}"
                self.changed.wait(timeout=min(0.2, remaining))
                if fail_fast:
                    self._check_crashes()

    def _check_crashes(self) -> None:
        killed = {name for _, name, sig in self.signals if sig == "SIGKILL"}
        for service in self.deployment.crashed():
            if service.name in killed or service.exit_code() == 0:
                continue
            raise AssertionError(f"{service.name} died by itself:\n{self.tails()}")

    def wait_tick(self, tick: int, timeout_s: float = MISSION_TIMEOUT_S) -> Odometry:
        """The first odometry of ``tick`` or later (of the running mission)."""

        def reached() -> bool:
            last = self.odom.items[-1].msg if self.odom.items else None
            return last is not None and last.tick >= tick

        self.wait_until(reached, timeout_s, f"tick {tick}")
        last = self.odom.last()
        assert last is not None
        return last

    def wait_cruising(self, min_tick: int = 0, min_speed_mps: float = 0.8) -> Odometry:
        """The first odometry of ``min_tick`` or later with the robot faster than
        ``min_speed_mps`` (a fault that should make it brake needs it moving)."""

        def cruising() -> bool:
            last = self.odom.items[-1].msg if self.odom.items else None
            return last is not None and last.tick >= min_tick and last.v > min_speed_mps

        self.wait_until(cruising, MISSION_TIMEOUT_S, f"the robot at speed from tick {min_tick}")
        last = self.odom.last()
        assert last is not None
        return last

    def wait_outcome(self, timeout_s: float = MISSION_TIMEOUT_S) -> MissionOutcome:
        self.wait_until(lambda: bool(self.outcomes.items), timeout_s, "the mission outcome")
        outcome = self.outcomes.last()
        assert outcome is not None
        return outcome

    def finish(self, timeout_s: float = MISSION_TIMEOUT_S) -> MissionOutcome:
        """The outcome, then every service stopped with SIGTERM; asserts each exits 0."""
        outcome = self.wait_outcome(timeout_s)
        self.deployment.wait_exit("simulator", 30.0)
        codes = self.deployment.stop_all()
        assert all(code == 0 for code in codes.values()), f"{codes}\n{self.tails()}"
        return outcome

    def collided(self) -> bool:
        """Whether any ground truth (of any mission, a killed simulator's too) had a contact."""
        return any(m.collided for m in self.truth.messages())

    def counters(self, service: str) -> dict[str, int]:
        """The latest ServiceStatus counters of ``service``."""
        for status in reversed(self.statuses.messages()):
            if status.service == service:
                return dict(status.counters)
        return {}


@dataclass(frozen=True)
class Braking:
    """How the robot stopped once its local planner was gone (simulated time, from odometry)."""

    last_command_s: float
    """Stamp of the last command the lost local planner sent (the tick it answered)."""
    speed_then_mps: float
    """The robot's speed at that tick."""
    rest_s: float
    """Stamp of the first odometry after it with the robot at rest (v = w = 0)."""
    rest_tick: int

    @property
    def stop_after_s(self) -> float:
        return self.rest_s - self.last_command_s


def braking(run: FaultRun, lost_wall_s: float) -> Braking:
    """The robot's stop after its local planner stopped sending at ``lost_wall_s``
    (wall time of the signal; commands received up to then are the lost planner's)."""

    def at_rest_after(last: VelocityCommand) -> Odometry | None:
        later = run.odom.since(lost_wall_s)
        return next((o for o in later if o.tick > last.tick and o.v == o.w == 0.0), None)

    commands = run.cmd.before(lost_wall_s + 0.05)  # what was in flight at the signal
    assert commands, "no command before the fault"
    last = max(commands, key=lambda c: c.tick)
    run.wait_until(lambda: at_rest_after(last) is not None, 60.0, "the robot at rest")
    rest = at_rest_after(last)
    assert rest is not None
    then = next((o for o in reversed(run.odom.before(lost_wall_s)) if o.tick == last.tick), None)
    return Braking(
        last_command_s=sim_s(last),
        speed_then_mps=then.v if then is not None else float("nan"),
        rest_s=sim_s(rest),
        rest_tick=rest.tick,
    )


def with_signal(service: ServiceProcess, sig: signal.Signals) -> None:
    if service.process is not None and service.process.poll() is None:
        os.kill(service.process.pid, sig)


__all__ = [
    "MISSION_TIMEOUT_S",
    "REALTIME_SPEED",
    "Braking",
    "FaultRun",
    "Received",
    "Stream",
    "TokenEvent",
    "braking",
    "sim_s",
    "with_signal",
]
