"""Processes that disturb a running deployment from outside, as a stranger would.

``python -m benchmarks.disturbers observer --connect EP --key 'ns/**' --delay-ms 20``
    a read-only subscriber that takes ``--delay-ms`` per sample in its Zenoh
    callback (a slow viewer or a debugger-paused logger);
``python -m benchmarks.disturbers flood --connect EP --key ns/robot/zzz --rate 20000``
    puts small payloads on a key no service uses, ``--rate`` per second for
    ``--duration-s`` (``--block`` asks for congestion control BLOCK, as a careless
    publisher might).

Both are plain Zenoh clients with antnav's loopback settings (multicast
scouting off); both stop by themselves after ``--duration-s`` (or SIGTERM) and
print one JSON line of what they did.  :class:`Throttle` pauses and resumes a
process in a loop (SIGSTOP/SIGCONT), the "slowed recorder".  Used by
``benchmarks.control_under_load`` and the tests in ``tests/load/``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import sys
import threading
import time
from collections.abc import Sequence

import zenoh

from common.bus import BusOptions, install_signal_handlers, open_session


def _session_options(connect: str) -> BusOptions:
    return BusOptions(connect=(connect,), mode="client")


def observe(connect: str, key: str, delay_s: float, duration_s: float) -> dict[str, object]:
    """Subscribe to ``key`` and sleep ``delay_s`` in the callback of every sample."""
    shutdown = install_signal_handlers()
    seen = [0]

    def on_sample(_sample: zenoh.Sample) -> None:
        seen[0] += 1
        time.sleep(delay_s)

    with open_session(_session_options(connect)) as session:
        subscriber = session.declare_subscriber(key, on_sample)
        print(json.dumps({"ready": True}), flush=True)
        shutdown.wait(duration_s)
        subscriber.undeclare()
    return {"observer_samples": seen[0]}


def flood(
    connect: str, key: str, rate_hz: float, duration_s: float, block: bool
) -> dict[str, object]:
    """Put a 64-byte payload on ``key`` ``rate_hz`` times a second, in bursts of 1 ms."""
    shutdown = install_signal_handlers()
    congestion = zenoh.CongestionControl.BLOCK if block else zenoh.CongestionControl.DROP
    payload = b'{"flood": "' + b"x" * 50 + b'"}'
    sent = 0
    with open_session(_session_options(connect)) as session:
        publisher = session.declare_publisher(key, congestion_control=congestion)
        print(json.dumps({"ready": True}), flush=True)
        began = time.perf_counter()
        while not shutdown.is_set():
            elapsed = time.perf_counter() - began
            if elapsed >= duration_s:
                break
            due = int(elapsed * rate_hz) - sent
            for _ in range(max(0, min(due, 1000))):
                publisher.put(payload)
                sent += 1
            time.sleep(0.001)
        publisher.undeclare()
        wall_s = time.perf_counter() - began
    return {"flood_sent": sent, "flood_rate_hz": round(sent / max(wall_s, 1e-9), 1)}


class Throttle:
    """Pause ``pid`` for ``stop_s``, let it run ``run_s``, and again, until :meth:`stop`.

    The process stays alive and, with ``run_s`` a fraction of the 1 s lease,
    keeps its Zenoh liveliness: a slow reader, not a dead one.
    """

    def __init__(self, pid: int, stop_s: float = 0.6, run_s: float = 0.05) -> None:
        self.pid = pid
        self.stop_s = stop_s
        self.run_s = run_s
        self.cycles = 0
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="throttle", daemon=True)

    def _loop(self) -> None:
        try:
            while not self._done.is_set():
                os.kill(self.pid, signal.SIGSTOP)
                self._done.wait(self.stop_s)
                os.kill(self.pid, signal.SIGCONT)
                self.cycles += 1
                self._done.wait(self.run_s)
        except ProcessLookupError:
            return
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, signal.SIGCONT)

    def start(self) -> Throttle:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._done.set()
        self._thread.join(timeout=5.0)

    def __enter__(self) -> Throttle:
        return self.start()

    def __exit__(self, *_exc: object) -> None:
        self.stop()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.disturbers")
    sub = parser.add_subparsers(dest="what", required=True)
    observer = sub.add_parser("observer", help="a slow read-only subscriber")
    observer.add_argument("--delay-ms", type=float, default=20.0)
    flooder = sub.add_parser("flood", help="many puts on a key nobody uses")
    flooder.add_argument("--rate", type=float, default=20000.0, help="puts per second")
    flooder.add_argument("--block", action="store_true", help="congestion control BLOCK")
    for each in (observer, flooder):
        each.add_argument("--connect", required=True, metavar="ENDPOINT")
        each.add_argument("--key", required=True)
        each.add_argument("--duration-s", type=float, default=3600.0)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.what == "observer":
        result = observe(args.connect, args.key, args.delay_ms / 1000.0, args.duration_s)
    else:
        result = flood(args.connect, args.key, args.rate, args.duration_s, args.block)
    print(json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
