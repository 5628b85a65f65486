"""Soak: N missions back to back in one ``antnav up``; memory, open files, lost messages.

    python -m benchmarks.soak                       # 20 missions of paper-20x20-dynamic
    python -m benchmarks.soak --missions 5 --scenario sample-small

Starts ``antnav up --missions N --json`` (lockstep, recorder on) as a child
process and, every ``--sample-s`` of wall time, reads each service process's
resident memory (``VmRSS`` in ``/proc/<pid>/status``) and its open file
descriptors (``/proc/<pid>/fd``).  Afterwards it puts the samples against the
missions' ends, read from the recording (each ``MissionOutcome``'s log time),
and compares, key by key, what the recording holds with what the publishers
say they published (their final ``stopping`` ServiceStatus counters, as
``tests/integration/test_system.py`` does).  Prints two tables:

* per service: RSS and open files after the first, the middle and the last
  mission, and the growth from the first to the last;
* the message check: keys compared, messages recorded, messages lost.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path

from common.recording import iter_recorded
from common.topics import SERVICE_NAMES, Topics

NAMESPACE = "antnav-soak"


@dataclass
class Sample:
    wall_s: float
    rss_kib: int
    fds: int


@dataclass
class ProcessWatch:
    """Samples of every service process below one root process."""

    root_pid: int
    period_s: float
    samples: dict[str, list[Sample]] = field(default_factory=lambda: defaultdict(list))
    _stop: threading.Event = field(default_factory=threading.Event)

    def run(self) -> None:
        while not self._stop.wait(self.period_s):
            now = time.time()
            for pid, name in _services_below(self.root_pid).items():
                sample = _sample(pid, now)
                if sample is not None:
                    self.samples[name].append(sample)

    def stop(self) -> None:
        self._stop.set()


def _children(pid: int) -> list[int]:
    kids = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            kids += [int(p) for p in (task / "children").read_text().split()]
        except OSError:
            continue
    return kids


def _services_below(root: int) -> dict[int, str]:
    """pid → service name, for every ``python -m services.<name>`` below ``root``."""
    found: dict[int, str] = {}
    todo = [root]
    while todo:
        pid = todo.pop()
        for kid in _children(pid):
            todo.append(kid)
            try:
                argv = Path(f"/proc/{kid}/cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            for i, arg in enumerate(argv[:-1]):
                module = argv[i + 1].decode(errors="replace")
                if arg == b"-m" and module.startswith("services."):
                    found[kid] = module.removeprefix("services.")
    return found


def _sample(pid: int, now: float) -> Sample | None:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
        fds = len(os.listdir(f"/proc/{pid}/fd"))
    except OSError:
        return None
    rss = next(
        (int(line.split()[1]) for line in status.splitlines() if line.startswith("VmRSS")), 0
    )
    return Sample(now, rss, fds)


def _at(samples: list[Sample], wall_s: float) -> Sample:
    """The last sample at or before ``wall_s`` (the first one if none is)."""
    before = [s for s in samples if s.wall_s <= wall_s]
    return before[-1] if before else samples[0]


def _lost_messages(recording: Path, topics: Topics) -> tuple[int, int, dict[str, tuple[int, int]]]:
    """(keys compared, messages recorded on them, {key: (recorded, published)} that differ)."""
    status_prefix = f"{topics.namespace}/status/"
    recorded: Counter[str] = Counter()
    final: dict[str, dict[str, int]] = {}
    for message in iter_recorded(recording):
        recorded[message.key] += 1
        if message.key.startswith(status_prefix):
            status = json.loads(message.payload)
            if status["state"] == "stopping":
                final[status["service"]] = status["counters"]
    published: Counter[str] = Counter()
    for counters in final.values():
        for name, n in counters.items():
            kind, _, key = name.partition(":")
            if kind == "published" and not key.startswith(status_prefix):
                published[key] += n
    keys = set(published)
    differ = {
        key: (recorded.get(key, 0), published[key])
        for key in keys
        if recorded.get(key, 0) != published[key]
    }
    return len(keys), sum(recorded[k] for k in keys), differ


def _mission_ends(recording: Path, topics: Topics) -> list[float]:
    return [m.publish_time_ns * 1e-9 for m in iter_recorded(recording, [topics.outcome])]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.soak", description=__doc__)
    parser.add_argument("--missions", type=int, default=20)
    parser.add_argument("--scenario", default="paper-20x20-dynamic")
    parser.add_argument("--planner", default="improved", choices=("improved", "traditional"))
    parser.add_argument("--sample-s", type=float, default=0.5)
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory(prefix="antnav-soak-") as folder:
        recording = Path(folder) / "soak.mcap"
        command = [
            sys.executable, "-m", "antnav.cli", "up", "--scenario", args.scenario,
            "--planner", args.planner, "--missions", str(args.missions), "--lockstep",
            "--record", str(recording), "--namespace", NAMESPACE, "--json", "--quiet",
            "--log-dir", str(Path(folder) / "logs"),
        ]  # fmt: skip
        began = time.monotonic()
        child = subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
        watch = ProcessWatch(child.pid, args.sample_s)
        watcher = threading.Thread(target=watch.run, daemon=True)
        watcher.start()
        out, _ = child.communicate()
        watch.stop()
        watcher.join()
        wall_s = time.monotonic() - began
        if child.returncode not in (0, 3):
            print(f"antnav up failed with exit code {child.returncode}", file=sys.stderr)
            return 1
        result = json.loads(out)
        topics = Topics(NAMESPACE)
        ends = _mission_ends(recording, topics)
        keys, messages, differ = _lost_messages(recording, topics)

    missions = result.get("missions", [result])
    reached = sum(1 for m in missions if m["reached"])
    collisions = sum(m["collisions"] for m in missions)
    print(
        f"{args.missions} missions of {args.scenario} ({args.planner} DWA, lockstep, recorder on) "
        f"in one antnav up: {reached}/{len(missions)} reached, {collisions} collisions, "
        f"{wall_s:.0f} s wall\n"
    )
    picks = [0, len(ends) // 2, len(ends) - 1] if ends else []
    head = " | ".join(f"after mission {i + 1}" for i in picks)
    print(f"| service | RSS MiB {head} | RSS growth 1st→last | open files {head} |")
    print("|---|" + "---|" * (2 * len(picks) + 1))
    for name in SERVICE_NAMES:
        samples = watch.samples.get(name)
        if not samples or not ends:
            print(f"| {name} | (no samples) |")
            continue
        at = [_at(samples, ends[i]) for i in picks]
        rss = " | ".join(f"{s.rss_kib / 1024:.1f}" for s in at)
        growth = (at[-1].rss_kib - at[0].rss_kib) / 1024
        fds = " | ".join(str(s.fds) for s in at)
        print(f"| {name} | {rss} | {growth:+.1f} MiB | {fds} |")
    lost = sum(max(0, p - r) for r, p in differ.values())
    print(
        f"\nmessages: {keys} keys compared, {messages} recorded, {lost} lost"
        + (f" (differences {differ})" if differ else "")
    )
    return 0 if reached == len(missions) and not differ else 1


if __name__ == "__main__":
    sys.exit(main())
