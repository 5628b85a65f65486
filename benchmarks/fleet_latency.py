"""How late each robot's commands come in a recorded fleet run, and why its intervals vary.

Run with ``python -m benchmarks.fleet_latency RECORDING.mcap [--robots N]``, on a
recording of ``antnav up --scenario FLEET.toml --realtime --record RECORDING.mcap``.
Everything is on the recorder's clock (each message's log time): per robot, its
command latency (a tick's ``cmd_vel`` minus that tick's ``odom``, ticks after the
fifth) at p5/p50/p95/p99, the p99 of the interval between two consecutive ticks'
commands, and how many of its commands came after its next tick's odometry (so the
simulator stepped that tick on the command before: late); then, over the fleet, the
late share and the p50/p99 of the interval between two ticks' first odometry (the
simulator's own pace) and of a tick's odometry spread (first to last robot).  The
simulator's ``cmd_interval_*`` counters time the same commands on its own clock, so they
read a few ms apart.
"""

from __future__ import annotations

import argparse
import collections
import itertools
from pathlib import Path

from common.messages import Odometry, VelocityCommand
from common.messages.codec import decode
from common.recording.reading import iter_recorded


def percentile(values: list[float], fraction: float) -> float:
    """The value at ``fraction`` of the sorted ``values`` (nearest rank below)."""
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(fraction * len(ordered)))]


def read(path: Path) -> tuple[dict[tuple[str, int], int], dict[tuple[str, int], int]]:
    """(robot, tick) → the recorder's receive time (ns; the publish time: the log time is
    the simulation's) of the first ``odom`` and of the first ``cmd_vel``."""
    odom: dict[tuple[str, int], int] = {}
    cmd: dict[tuple[str, int], int] = {}
    for message in iter_recorded(path):
        key = message.key
        if key.endswith("/odom"):
            tick = decode(message.payload, Odometry).tick
            odom.setdefault((key.split("/")[-2], tick), message.publish_time_ns)
        elif key.endswith("/cmd_vel"):
            tick = decode(message.payload, VelocityCommand).tick
            cmd.setdefault((key.split("/")[-2], tick), message.publish_time_ns)
    return odom, cmd


def late_commands(
    odom: dict[tuple[str, int], int], cmd: dict[tuple[str, int], int], robot: str
) -> tuple[int, int]:
    """(late, counted): ``robot``'s commands of ticks whose next odometry was recorded,
    and how many of them came after it."""
    late = counted = 0
    for (name, tick), sent_ns in cmd.items():
        after = odom.get((name, tick + 1)) if name == robot else None
        if after is not None:
            counted += 1
            late += sent_ns > after
    return late, counted


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("recording", type=Path)
    parser.add_argument("--robots", type=int, default=0, help="rows to print (0: all)")
    args = parser.parse_args()
    odom, cmd = read(args.recording)
    latency: dict[str, list[float]] = collections.defaultdict(list)
    for (robot, tick), sent_ns in cmd.items():
        if tick > 5 and (robot, tick) in odom:
            latency[robot].append((sent_ns - odom[(robot, tick)]) / 1e6)
    print(f"{args.recording}: cmd_vel latency after the robot's odometry, recorder clock (ms)")
    print()
    print("| robot | ticks | p5 | p50 | p95 | p99 | cmd_vel interval p99 | late |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    robots = sorted(latency)[: args.robots or None]
    late_of: dict[str, tuple[int, int]] = {}
    for robot in robots:
        values = latency[robot]
        ticks = sorted(t for r, t in cmd if r == robot)
        intervals = [(cmd[(robot, b)] - cmd[(robot, a)]) / 1e6
                     for a, b in itertools.pairwise(ticks) if b == a + 1]  # fmt: skip
        p = [percentile(values, f) for f in (0.05, 0.5, 0.95, 0.99)]
        worst = f"{percentile(intervals, 0.99):.0f}" if intervals else "-"
        late = late_commands(odom, cmd, robot)
        late_of[robot] = late
        print(f"| {robot} | {len(values)} | " + " | ".join(f"{x:.0f}" for x in p)
              + f" | {worst} | {late[0]}/{late[1]} |")  # fmt: skip
    if len(robots) == len(latency):
        late, total = (sum(counts) for counts in zip(*late_of.values(), strict=True))
        print()
        print(
            f"late commands (after the robot's next odometry): {late} of {total} "
            f"({100.0 * late / max(total, 1):.1f}%)"
        )
    by_tick: dict[int, list[int]] = collections.defaultdict(list)
    for (_, tick), ns in odom.items():
        by_tick[tick].append(ns)
    full = sorted(t for t, stamps in by_tick.items() if len(stamps) >= len(latency) // 2)
    gaps = [(min(by_tick[b]) - min(by_tick[a])) / 1e6
            for a, b in itertools.pairwise(full) if b == a + 1]  # fmt: skip
    spread = [(max(by_tick[t]) - min(by_tick[t])) / 1e6 for t in full]
    if gaps:
        print()
        print(f"odometry tick interval p50 {percentile(gaps, 0.5):.0f} ms, "
              f"p99 {percentile(gaps, 0.99):.0f} ms; a tick's odometry spread "
              f"p50 {percentile(spread, 0.5):.0f} ms, "
              f"p99 {percentile(spread, 0.99):.0f} ms")  # fmt: skip


if __name__ == "__main__":
    main()
