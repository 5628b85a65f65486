"""The control loop's timing while strangers disturb the bus, against no disturbance.

Run with ``python -m benchmarks.control_under_load`` (``--phase-s``, ``--cases``).
Each case starts a fresh deployment (``antnav up``'s five processes, recorder
included, on a hub of its own) whose simulator runs mission after mission of
``--scenario``, and watches it from the hub's session in three phases of
``--phase-s`` seconds each: *before* (undisturbed), *during* the disturbance,
*after* it stopped.  It reports per phase

- lockstep: clock ticks per second (arrivals of ``{ns}/clock`` at the hub);
- realtime: the interval between successive ``cmd_vel`` arrivals, p50 / p99 / max;
- liveliness tokens lost and mission outcomes published.

Disturbances (:mod:`benchmarks.disturbers`):

- ``observer``: a client subscribed to ``{ns}/**`` that takes 20 ms per sample;
- ``throttled-recorder``: the recorder stopped 0.6 s, resumed 0.05 s, in a loop;
- ``flood``: 20,000 puts/s of 64 B on ``{ns}/robot/zzz`` (``flood-block``: the same
  with congestion control BLOCK);
- ``none``: nothing (the noise floor of the same run).

The numbers are for the README's table; the tests in ``tests/load`` check the
same disturbances by events (missions end, tokens stay), never by speed.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import platform
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import zenoh

from antnav.launcher import SERVICE_ORDER, Deployment
from antnav.navigate_command import resolve_scenario
from antnav.up_command import add_arguments as add_up_arguments
from antnav.up_command import service_arguments
from benchmarks.disturbers import Throttle
from common.bus import LocalHub, open_local_hub, unique_namespace, wait_for_services
from common.topics import Topics

REPO = Path(__file__).resolve().parents[1]
CASES = ("none", "observer", "throttled-recorder", "flood", "flood-block")
PHASES = ("before", "during", "after")
READY_TIMEOUT_S = 180.0


@dataclass
class Watch:
    """Arrival times (monotonic s) at the hub of what the table is made of."""

    ticks: list[float] = field(default_factory=list)
    commands: list[float] = field(default_factory=list)
    tokens_lost: list[float] = field(default_factory=list)
    outcomes: list[float] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def note(self, store: list[float]) -> object:
        def on_sample(sample: zenoh.Sample) -> None:
            if sample.kind == zenoh.SampleKind.DELETE and store is not self.tokens_lost:
                return
            if store is self.tokens_lost and sample.kind != zenoh.SampleKind.DELETE:
                return
            with self.lock:
                store.append(time.monotonic())

        return on_sample


@contextlib.contextmanager
def deployment(
    hub: LocalHub, scenario: str, realtime: bool, log_dir: Path, missions: int = 10_000
) -> Iterator[Deployment]:
    """``antnav up``'s processes on ``hub``, the simulator running ``missions`` missions."""
    parser = argparse.ArgumentParser()
    add_up_arguments(parser)
    args = parser.parse_args(
        ["--scenario", scenario, "--missions", str(missions), *(["--realtime"] * realtime)]
    )
    own = service_arguments(args, resolve_scenario(scenario), log_dir / "run.mcap")
    deployed = Deployment.build(hub.bus.cli_args(), own, log_dir)
    deployed.start_all()
    try:
        names = [n for n in SERVICE_ORDER if n in deployed.services]
        wait_for_services(hub.session, hub.bus.topics, names, timeout_s=READY_TIMEOUT_S)
        yield deployed
    finally:
        deployed.stop_all()


@contextlib.contextmanager
def disturbance(
    case: str, hub: LocalHub, deployed: Deployment, report: dict[str, object]
) -> Iterator[None]:
    """Apply ``case`` for the duration of the ``with`` block; what the disturber did
    (e.g. the flood's achieved rate) goes into ``report``."""
    topics = hub.bus.topics
    if case == "none":
        yield
        return
    if case == "throttled-recorder":
        pid = deployed.services["recorder"].pid
        assert pid is not None
        with Throttle(pid) as throttle:
            yield
        report["throttle_cycles"] = throttle.cycles
        return
    if case == "observer":
        command = ["observer", "--key", topics.everything, "--delay-ms", "20"]
    elif case in ("flood", "flood-block"):
        key = f"{topics.namespace}/{topics.robot}/zzz"
        command = ["flood", "--key", key, "--rate", "20000", *(["--block"] * (case != "flood"))]
    else:
        raise ValueError(f"unknown disturbance {case!r}")
    process = subprocess.Popen(
        [sys.executable, "-m", "benchmarks.disturbers", *command, "--connect", hub.bus.endpoint],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        assert process.stdout is not None
        process.stdout.readline()  # {"ready": true}
        yield
    finally:
        process.terminate()
        try:
            out, _ = process.communicate(timeout=10.0)
            report.update(json.loads(out.strip().splitlines()[-1]))
        except (subprocess.TimeoutExpired, ValueError, IndexError):
            process.kill()
            process.wait()


def _within(times: list[float], start: float, end: float) -> list[float]:
    return [t for t in times if start <= t < end]


def phase_row(watch: Watch, realtime: bool, start: float, end: float) -> dict[str, object]:
    """The table's numbers for one phase."""
    with watch.lock:
        ticks = _within(watch.ticks, start, end)
        commands = _within(watch.commands, start, end)
        lost = len(_within(watch.tokens_lost, start, end))
        outcomes = len(_within(watch.outcomes, start, end))
    row: dict[str, object] = {"tokens_lost": lost, "outcomes": outcomes}
    if realtime:
        gaps = np.diff(np.asarray(commands)) if len(commands) > 1 else np.asarray([end - start])
        row["cmd_vel_p50_s"] = round(float(np.percentile(gaps, 50)), 4)
        row["cmd_vel_p99_s"] = round(float(np.percentile(gaps, 99)), 4)
        row["cmd_vel_max_s"] = round(float(gaps.max()), 4)
    else:
        row["ticks_per_s"] = round(len(ticks) / (end - start), 1)
        edges = np.asarray([start, *ticks, end])
        row["longest_stall_s"] = round(float(np.diff(edges).max()), 3)
    return row


def run_case(case: str, scenario: str, realtime: bool, phase_s: float) -> dict[str, object]:
    """One deployment: ``phase_s`` undisturbed, ``phase_s`` disturbed, ``phase_s`` after."""
    watch = Watch()
    report: dict[str, object] = {}
    with (
        tempfile.TemporaryDirectory(prefix="antnav-load-") as folder,
        open_local_hub(namespace=unique_namespace("bench-load")) as hub,
    ):
        topics: Topics = hub.bus.topics
        session = hub.session
        keep = [
            session.declare_subscriber(topics.clock, watch.note(watch.ticks)),
            session.declare_subscriber(topics.cmd_vel, watch.note(watch.commands)),
            session.declare_subscriber(topics.outcome, watch.note(watch.outcomes)),
            session.liveliness().declare_subscriber(
                topics.all_alive, watch.note(watch.tokens_lost)
            ),
        ]
        with deployment(hub, scenario, realtime, Path(folder)) as deployed:
            marks = [time.monotonic()]
            time.sleep(phase_s)
            marks.append(time.monotonic())
            with disturbance(case, hub, deployed, report):
                time.sleep(phase_s)
            marks.append(time.monotonic())
            time.sleep(phase_s)
            marks.append(time.monotonic())
        for each in keep:
            each.undeclare()
    return {
        "case": case,
        "mode": "realtime" if realtime else "lockstep",
        "disturber": report,
        **{
            phase: phase_row(watch, realtime, marks[i], marks[i + 1])
            for i, phase in enumerate(PHASES)
        },
    }


def print_table(rows: list[dict[str, object]]) -> None:
    print(f"machine: {platform.machine()}, {platform.python_version()}, {platform.node()}")
    print()
    print("| mode | disturbance | before | during | after | tokens lost (during) |")
    print("|---|---|---|---|---|---|")
    for row in rows:
        cells = []
        for phase in PHASES:
            data = row[phase]
            assert isinstance(data, dict)
            if row["mode"] == "lockstep":
                cells.append(f"{data['ticks_per_s']} ticks/s, stall {data['longest_stall_s']} s")
            else:
                cells.append(
                    f"{data['cmd_vel_p50_s']:.3f} / {data['cmd_vel_p99_s']:.3f} / "
                    f"{data['cmd_vel_max_s']:.3f} s"
                )
        during = row["during"]
        assert isinstance(during, dict)
        print(f"| {row['mode']} | {row['case']} | {' | '.join(cells)} | {during['tokens_lost']} |")
    print()
    print("lockstep: clock ticks per second at the hub; realtime: cmd_vel interval p50 / p99 / max")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.control_under_load")
    parser.add_argument("--scenario", default="paper-20x20-dynamic")
    parser.add_argument("--phase-s", type=float, default=10.0)
    parser.add_argument("--cases", default=",".join(CASES), help="comma-separated")
    parser.add_argument("--modes", default="lockstep,realtime", help="comma-separated")
    parser.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    args = parser.parse_args(argv)
    rows = []
    for mode in args.modes.split(","):
        for case in args.cases.split(","):
            row = run_case(case, args.scenario, mode == "realtime", args.phase_s)
            print(json.dumps(row), file=sys.stderr, flush=True)
            rows.append(row)
    print_table(rows)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
