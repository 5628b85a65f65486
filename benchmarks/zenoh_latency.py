"""Latency of the bus and of a lockstep mission over it, against the in-process loop.

Run with ``python -m benchmarks.zenoh_latency``.  Everything runs on this
machine through a loopback hub opened with :func:`common.bus.open_local_hub`,
the topology ``antnav up`` uses.

1. **Bare Zenoh ping-pong.**  A subprocess echo peer (``benchmarks.zenoh_echo``,
   a client of the hub) sends every payload on ``{ns}/bench/ping`` straight back
   on ``{ns}/bench/pong`` from its Zenoh callback.  The benchmark sends one
   ``--payload-bytes`` payload (default 200 B, an Odometry's size), waits for
   it to come back (a blocking ``Subscriber.recv``), and repeats
   ``--round-trips`` times after a warm-up: once from the hub's own session
   (one TCP hop each way) and once from a client session of the hub in this
   process (client → hub → echo and back, the path between two services).
2. **Lockstep step latency.**  The five services of ``antnav up`` run as
   processes (:class:`antnav.launcher.Deployment`, ``antnav up``'s own
   service arguments, recorder included unless ``--no-record``) on
   ``--scenario`` (default paper-20x20-dynamic).  The hub's session subscribes
   to ``{ns}/{robot}/odom`` and ``{ns}/{robot}/cmd_vel`` and notes when each
   sample reached the hub (the timestamp the hub's router stamps on what it
   routes, so no Python callback delay of this process is in it); the step
   latency of tick k is the arrival of the VelocityCommand of tick k minus the
   arrival of the Odometry of tick k it answers.  It holds the hub → local
   planner → hub hops, the sensed-obstacle hand-off, the DWA step and any
   synchronous replan.  Two more rows split the whole tick: odom k → the
   NavigationStatus of tick k (published after the command and the LocalPlan;
   the simulator waits for both command and status), and that status → the
   Odometry of tick k + 1 (the simulator's own turn: stepping the world,
   sensing, encoding and publishing tick k + 1).
3. **Mission wall time.**  From the arrival (at the hub) of tick 0's Odometry
   to the arrival of the MissionOutcome, against :func:`antnav.navigation.navigate` in this
   process on the same scenario and planner (warmed up first; its time also
   holds its first global plan, which the distributed run makes before tick 0).
   Medians of ``--repeats`` missions per planner; both must end the same way
   (the table shows steps and outcome).
"""

from __future__ import annotations

import argparse
import platform
import statistics
import struct
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import msgspec
import numpy as np
import zenoh

from antnav.launcher import SERVICE_ORDER, Deployment
from antnav.navigate_command import resolve_scenario
from antnav.navigation import navigate
from antnav.up_command import add_arguments as add_up_arguments
from antnav.up_command import service_arguments
from benchmarks.zenoh_echo import SERVICE as ECHO_SERVICE
from benchmarks.zenoh_echo import ping_key, pong_key
from common.bus import (
    open_local_hub,
    open_session,
    unique_namespace,
    wait_for_services,
)
from common.messages import MissionOutcome, NavigationStatus, Odometry, VelocityCommand
from sim.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]
PLANNERS = ("improved", "traditional")
READY_TIMEOUT_S = 120.0
WARM_UP_ROUND_TRIPS = 200
RECV_TIMEOUT_S = 5.0


# --- statistics ------------------------------------------------------------------


def percentile_ms(samples_ns: list[int], q: float) -> float:
    return float(np.percentile(np.asarray(samples_ns, dtype=np.float64), q)) / 1e6


# --- 1. ping-pong -------------------------------------------------------------------


def ping_pong(session: zenoh.Session, namespace: str, payload_bytes: int, count: int) -> list[int]:
    """Round-trip times (ns) of ``count`` payloads sent one at a time through the echo peer."""
    publisher = session.declare_publisher(
        ping_key(namespace), congestion_control=zenoh.CongestionControl.BLOCK
    )
    subscriber = session.declare_subscriber(pong_key(namespace))
    filler = b"x" * max(0, payload_bytes - 8)
    times: list[int] = []
    try:
        # The echo's subscription reaches this session's routing a moment after the
        # echo announced itself: ping until the first pong comes back.
        deadline = time.monotonic() + RECV_TIMEOUT_S
        while subscriber.try_recv() is None:
            if time.monotonic() > deadline:
                raise RuntimeError("the echo peer does not answer")
            publisher.put(struct.pack("<q", -1) + filler)
            time.sleep(0.01)
        while subscriber.try_recv() is not None:
            pass
        for seq in range(-WARM_UP_ROUND_TRIPS, count):
            sent = time.perf_counter_ns()
            publisher.put(struct.pack("<q", seq) + filler)
            while True:
                sample = subscriber.recv()
                if struct.unpack_from("<q", sample.payload.to_bytes())[0] == seq:
                    break
            if seq >= 0:
                times.append(time.perf_counter_ns() - sent)
    finally:
        subscriber.undeclare()
        publisher.undeclare()
    return times


def measure_ping_pong(payload_bytes: int, count: int) -> dict[str, list[int]]:
    namespace = unique_namespace("bench-ping")
    with open_local_hub(namespace=namespace) as hub, tempfile.TemporaryFile() as log:
        echo = subprocess.Popen(
            [sys.executable, "-m", "benchmarks.zenoh_echo", *hub.bus.cli_args()],
            cwd=REPO,
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
        try:
            wait_for_services(hub.session, hub.bus.topics, [ECHO_SERVICE], timeout_s=30.0)
            results = {"hub": ping_pong(hub.session, namespace, payload_bytes, count)}
            with open_session(hub.bus.client_options()) as client:
                results["client"] = ping_pong(client, namespace, payload_bytes, count)
        finally:
            echo.terminate()
            code = echo.wait(timeout=10.0)
        if code != 0:
            log.seek(0)
            raise RuntimeError(f"echo peer exited with {code}: {log.read().decode()[-500:]}")
    return results


# --- 2./3. missions over Zenoh ----------------------------------------------------------


def arrival_ns(sample: zenoh.Sample) -> int:
    """When the hub received ``sample``: the timestamp its router stamps on every sample it
    routes (Zenoh's HLC, taken in Rust, so no Python callback delay is in it); for a sample
    that carries none, this process's receive time on the same (wall) clock."""
    stamp = sample.timestamp
    if stamp is None:
        return time.time_ns()
    return int(stamp.get_time_as_ntp64().as_nanos())


@dataclass
class MissionTrace:
    """Arrival times (ns, :func:`arrival_ns`) at the hub during one mission."""

    odom: dict[int, list[int]] = field(default_factory=dict)
    cmd: dict[int, int] = field(default_factory=dict)
    status: dict[int, int] = field(default_factory=dict)
    outcome: MissionOutcome | None = None
    outcome_ns: int | None = None
    done: threading.Event = field(default_factory=threading.Event)
    lock: threading.Lock = field(default_factory=threading.Lock)
    errors: list[str] = field(default_factory=list)

    def callback(self, handler: Callable[[zenoh.Sample], None]) -> Callable[[zenoh.Sample], None]:
        """``handler`` with its exceptions kept in :attr:`errors` (Zenoh would only log them)."""

        def guarded(sample: zenoh.Sample) -> None:
            try:
                handler(sample)
            except Exception as err:
                self.errors.append(f"{type(err).__name__}: {err}")

        return guarded

    def on_odom(self, sample: zenoh.Sample) -> None:
        tick = msgspec.json.decode(sample.payload.to_bytes(), type=Odometry).tick
        with self.lock:
            self.odom.setdefault(tick, []).append(arrival_ns(sample))

    def on_cmd(self, sample: zenoh.Sample) -> None:
        tick = msgspec.json.decode(sample.payload.to_bytes(), type=VelocityCommand).tick
        with self.lock:
            self.cmd.setdefault(tick, arrival_ns(sample))

    def on_status(self, sample: zenoh.Sample) -> None:
        status = msgspec.json.decode(sample.payload.to_bytes(), type=NavigationStatus)
        if status.status != "ready":
            with self.lock:
                self.status.setdefault(status.tick, arrival_ns(sample))

    def on_outcome(self, sample: zenoh.Sample) -> None:
        self.outcome = msgspec.json.decode(sample.payload.to_bytes(), type=MissionOutcome)
        self.outcome_ns = arrival_ns(sample)
        self.done.set()

    def answered_odom_ns(self, tick: int) -> int | None:
        """Arrival of the last Odometry of ``tick`` before its command (tick 0 comes twice:
        the probe, then the tick the local planner answers)."""
        answered = self.cmd.get(tick)
        if answered is None:
            return None
        before = [t for t in self.odom.get(tick, []) if t <= answered]
        return max(before) if before else None

    def step_latencies_ns(self, answers: dict[int, int]) -> list[int]:
        """Per tick: the arrival of ``answers[k]`` minus that of the Odometry it answers."""
        latencies = []
        for tick, answered in sorted(answers.items()):
            odom = self.answered_odom_ns(tick)
            if odom is not None:
                latencies.append(answered - odom)
        return latencies

    def turnaround_ns(self) -> list[int]:
        """Per tick: NavigationStatus of tick k (the answer the simulator waits for last)
        to the first Odometry of tick k + 1."""
        return [
            min(self.odom[tick + 1]) - answered
            for tick, answered in sorted(self.status.items())
            if self.odom.get(tick + 1)
        ]


@dataclass
class ZenohMission:
    planner: str
    outcome: MissionOutcome
    mission_s: float
    """Tick 0's Odometry → MissionOutcome."""
    total_s: float
    """Processes started → MissionOutcome."""
    step_ns: list[int]
    """Per tick: Odometry k → VelocityCommand k."""
    answer_ns: list[int]
    """Per tick: Odometry k → NavigationStatus k."""
    turnaround_ns: list[int]
    """Per tick: NavigationStatus k → Odometry k + 1 (the simulator's side)."""


def run_zenoh_mission(
    scenario_path: Path, planner: str, record: bool, timeout_s: float
) -> ZenohMission:
    namespace = unique_namespace("bench-up")
    trace = MissionTrace()
    with (
        tempfile.TemporaryDirectory(prefix="antnav-bench-") as tmp,
        open_local_hub(namespace=namespace) as hub,
    ):
        topics = hub.bus.topics
        up_parser = argparse.ArgumentParser(prog="antnav up")
        add_up_arguments(up_parser)
        args = up_parser.parse_args(["--planner", planner])
        recording = Path(tmp) / "run.mcap" if record else None
        deployment = Deployment.build(
            hub.bus.cli_args(),
            service_arguments(args, scenario_path, recording),
            Path(tmp) / "logs",
        )
        subscribers = [
            hub.session.declare_subscriber(topics.odom, trace.callback(trace.on_odom)),
            hub.session.declare_subscriber(topics.cmd_vel, trace.callback(trace.on_cmd)),
            hub.session.declare_subscriber(topics.nav_status, trace.callback(trace.on_status)),
            hub.session.declare_subscriber(topics.outcome, trace.callback(trace.on_outcome)),
        ]
        began = time.time_ns()
        try:
            deployment.start_all()
            names = [n for n in SERVICE_ORDER if n in deployment.services]
            wait_for_services(hub.session, topics, names, timeout_s=READY_TIMEOUT_S)
            deadline = time.monotonic() + timeout_s
            while not trace.done.wait(timeout=0.5):
                if trace.errors or deployment.crashed() or time.monotonic() > deadline:
                    if trace.done.wait(timeout=2.0):
                        break
                    raise RuntimeError(
                        f"no mission outcome ({'; '.join(trace.errors) or 'no error here'}); "
                        f"logs: {_tails(deployment)}"
                    )
        finally:
            deployment.wait_exit("simulator", 5.0)
            codes = deployment.stop_all()
            for subscriber in subscribers:
                subscriber.undeclare()
        if any(code != 0 for code in codes.values()):
            raise RuntimeError(f"services exited with {codes}; logs: {_tails(deployment)}")
    assert trace.outcome is not None and trace.outcome_ns is not None
    start_ns = trace.answered_odom_ns(0)
    if start_ns is None:
        raise RuntimeError("tick 0 was never answered")
    return ZenohMission(
        planner=planner,
        outcome=trace.outcome,
        mission_s=(trace.outcome_ns - start_ns) / 1e9,
        total_s=(trace.outcome_ns - began) / 1e9,
        step_ns=trace.step_latencies_ns(trace.cmd),
        answer_ns=trace.step_latencies_ns(trace.status),
        turnaround_ns=trace.turnaround_ns(),
    )


def _tails(deployment: Deployment) -> str:
    return "; ".join(f"{s.name}: {s.log_tail(2)}" for s in deployment.services.values())


# --- main -------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="paper-20x20-dynamic")
    parser.add_argument("--round-trips", type=int, default=5000)
    parser.add_argument("--payload-bytes", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=3, help="missions per planner")
    parser.add_argument("--no-record", action="store_true", help="run without the recorder")
    args = parser.parse_args(argv)
    scenario_path = resolve_scenario(args.scenario)
    scenario = load_scenario(scenario_path)

    timeout_s = max(120.0, 4.0 * scenario.time_limit_s)
    pings = measure_ping_pong(args.payload_bytes, args.round_trips)

    missions: dict[str, list[ZenohMission]] = {p: [] for p in PLANNERS}
    in_process: dict[str, list[float]] = {p: [] for p in PLANNERS}
    in_process_outcome = {}
    for planner in PLANNERS:
        in_process_outcome[planner] = navigate(scenario, planner)  # warm-up (JIT caches)
        for _ in range(args.repeats):
            began = time.perf_counter()
            in_process_outcome[planner] = navigate(scenario, planner)
            in_process[planner].append(time.perf_counter() - began)
            missions[planner].append(
                run_zenoh_mission(scenario_path, planner, not args.no_record, timeout_s)
            )

    recorder = "without the recorder" if args.no_record else "recorder included"
    print(
        f"Zenoh latency on this machine (python {platform.python_version()}, "
        f"{platform.machine()}), loopback hub; scenario {scenario.name}, "
        f"{args.repeats} missions per planner, {recorder}\n"
    )
    base = pings["client"]
    base50, base99 = percentile_ms(base, 50), percentile_ms(base, 99)
    print(
        "| path | samples | p50 (ms) | p99 (ms) | p50 ÷ bare client RTT p50 "
        "| p99 ÷ bare client RTT p99 |"
    )
    print("|---|---:|---:|---:|---:|---:|")
    rows = [
        (f"bare ping-pong {args.payload_bytes} B, hub session ↔ echo client", pings["hub"]),
        (f"bare ping-pong {args.payload_bytes} B, client ↔ hub ↔ echo client", base),
    ]
    for planner in PLANNERS:
        runs = missions[planner]
        rows += [
            (f"{planner} DWA: step, odom k → cmd_vel k", [ns for m in runs for ns in m.step_ns]),
            (
                f"{planner} DWA: answer, odom k → nav_status k",
                [ns for m in runs for ns in m.answer_ns],
            ),
            (
                f"{planner} DWA: simulator, nav_status k → odom k+1",
                [ns for m in runs for ns in m.turnaround_ns],
            ),
        ]
    for name, samples in rows:
        p50, p99 = percentile_ms(samples, 50), percentile_ms(samples, 99)
        print(
            f"| {name} | {len(samples)} | {p50:.3f} | {p99:.3f} "
            f"| {p50 / base50:.1f}× | {p99 / base99:.1f}× |"
        )

    print(
        "\n| planner | outcome (both) | steps (in-process / Zenoh) "
        "| in-process navigate() (s) | Zenoh, tick 0 → outcome (s) | Zenoh ÷ in-process "
        "| in-process ms/step | Zenoh ms/tick | Zenoh, processes started → outcome (s) |"
    )
    print("|---|---|---|---:|---:|---:|---:|---:|---:|")
    for planner in PLANNERS:
        local = in_process_outcome[planner]
        runs = missions[planner]
        zenoh_steps = sorted({m.outcome.steps for m in runs})
        reasons = {m.outcome.reason for m in runs} | {local.reason}
        local_s = statistics.median(in_process[planner])
        mission_s = statistics.median(m.mission_s for m in runs)
        total_s = statistics.median(m.total_s for m in runs)
        print(
            f"| {planner} DWA | {' / '.join(sorted(reasons))} "
            f"| {local.steps} / {', '.join(map(str, zenoh_steps))} | {local_s:.2f} "
            f"| {mission_s:.2f} | {mission_s / local_s:.2f}× "
            f"| {1000 * local_s / max(1, local.steps):.2f} "
            f"| {1000 * mission_s / max(1, runs[0].outcome.steps):.2f} | {total_s:.2f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
