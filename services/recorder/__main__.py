"""`python -m services.recorder --output FILE.mcap`: record everything under the namespace.

Subscribes to ``{ns}/**``, asks the map queryable once for the latched map
(so a recorder started after the map server still has it; one copy of it
either way, :mod:`services.recorder.latched_map`), announces the
``recorder`` liveliness token when ready, publishes its ``ServiceStatus``
twice a second, flushes the file every 0.25 s (:mod:`common.recording`) and on
SIGINT/SIGTERM finishes the file (summary, indexes) before it exits.

A best-effort observer (:mod:`services.recorder.core`): Zenoh's callback only
queues each sample (constant time, never blocking), a writer thread writes
them, and what the recorder could not keep is counted instead of waited for:
``received:<key>``, ``dropped:<key>`` (its queue was full), ``missed:<key>``
(gaps in the publishers' sequence numbers), next to ``recorded:<key>``,
``viz:<topic>``, ``skipped:<key>`` ... in its status, and at close in the
file's ``antnav.recorder`` metadata record (``antnav inspect`` shows them).
On a clean stop the subscriber goes first, then the queue is drained, then
the file is finished: nothing that arrived is lost.  ``--nice N`` lowers its
CPU priority at start (default 0: with drop QoS it cannot hold back control
anyway, and a recorder starved at nice 10 beside a CPU hog needed longer than
the launcher's stop timeout to finish its file).

The output file is locked for the recorder's life (``flock``): a second
recorder of the same file exits 2 without touching it.  Killed instead
(SIGKILL, a crash), it leaves a file without a summary that ``antnav inspect``
reads up to its last flush: every message but at most those of the last 0.5 s
(:data:`common.recording.LOSS_BOUND_S`).  With ``--no-overwrite`` an existing
file is kept and the recording goes to the first free ``FILE.<n>.mcap``
instead (created exclusively): what ``antnav up --restart`` starts a restarted
recorder with, so it never truncates the crashed one's file.

When writing fails mid-run (disk full, I/O error) the recorder stops
recording, prints one line (``recorder: error: cannot write FILE: No space
left on device (ENOSPC); kept at least N messages, up to t=T s; the file up to
there is readable``), publishes a last ``stopping`` status with
``write_failed: 1`` and ``kept_messages``, and exits 4
(:data:`~services.recorder.core.EXIT_WRITE_FAILED`).  The file is closed as it
is: ``antnav inspect`` reads it up to the failed write.

Exit status: 0 after a clean stop, 1 if the bus cannot be joined, 2 for bad
arguments or an output file that cannot be opened (missing folder rights, held
by another recorder; one line on stderr), 4 when writing failed mid-run.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import zenoh

from common.arguments import non_negative_float
from common.bus import (
    BusCounters,
    BusOptions,
    Publisher,
    TokenHolders,
    add_bus_arguments,
    declare_alive,
    describe,
    install_signal_handlers,
    open_session,
    options_from_args,
)
from common.heap import freeze_startup_heap
from common.messages import ServiceStatus, Time
from common.process_exit import exit_process
from common.recording import (
    RECORDER_METADATA,
    McapRecorder,
    RecordingBusyError,
    RecordingError,
)
from common.service_main import service_main
from services.recorder.core import (
    EXIT_WRITE_FAILED,
    RecorderCore,
    RecorderPipeline,
    SampleQueue,
    VizOptions,
    sample_source,
)
from services.recorder.latched_map import LatchedMapGate

SERVICE = "recorder"
STATUS_PERIOD_S = 0.5
MAP_QUERY_TIMEOUT_S = 2.0
DEFAULT_NICE = 0
"""How much the recorder lowers its CPU priority at start (``os.nice``)."""
DELIVERY_TIMEOUT_S = 2.0
"""At stop, how long to wait for Zenoh's callback thread to hand over what it still held."""
DRAIN_TIMEOUT_S = 30.0
"""At stop, the longest the writer may take to write what is queued (a full queue)."""

log = logging.getLogger("antnav.recorder")


def build_parser() -> argparse.ArgumentParser:
    from sim.world import DEFAULT_DETECTION_RADIUS_M

    parser = argparse.ArgumentParser(
        prog="python -m services.recorder",
        description="Record every message under the namespace to an MCAP file.",
        allow_abbrev=False,
    )
    parser.add_argument("--output", required=True, metavar="FILE.mcap", help="file to write")
    parser.add_argument(
        "--no-overwrite",
        action="store_true",
        help="if FILE exists, keep it and record to the first free FILE.<n>.mcap",
    )
    parser.add_argument(
        "--no-viz",
        action="store_true",
        help="do not add the Foxglove /viz/... channels",
    )
    parser.add_argument(
        "--viz-rate",
        type=non_negative_float,
        default=VizOptions.max_rate_hz,
        metavar="HZ",
        help="draw each robot's streaming messages at most HZ times a second of the "
        "recording's time, 0 for every one (default %(default)s; all are recorded)",
    )
    parser.add_argument(
        "--robot-radius-m",
        type=float,
        default=0.2,
        help="radius the robot is drawn with in /viz/scene (default %(default)s)",
    )
    parser.add_argument(
        "--detection-radius-m",
        type=float,
        default=DEFAULT_DETECTION_RADIUS_M,
        help="radius of the detection circle drawn around the robot, 0 for none "
        "(default %(default)s, the simulator's)",
    )
    parser.add_argument(
        "--nice",
        type=int,
        default=DEFAULT_NICE,
        metavar="N",
        help="lower the recorder's CPU priority by N at start, 0 to keep it "
        "(default %(default)s: telemetry yields to control on a busy machine)",
    )
    add_bus_arguments(parser)
    return parser


def free_output_path(path: Path) -> Path:
    """``path`` if nothing is there, else the first ``<stem>.<n><suffix>`` that is free."""
    candidate, n = path, 0
    while candidate.exists():
        n += 1
        candidate = path.with_name(f"{path.stem}.{n}{path.suffix}")
    return candidate


def open_output(path: Path, *, no_overwrite: bool, metadata: dict[str, str]) -> McapRecorder:
    """The locked recorder of ``path``; with ``no_overwrite`` of the first free
    ``<stem>.<n><suffix>``, created exclusively (so two restarts never share one)."""
    if not no_overwrite:
        return McapRecorder(path, metadata=metadata)
    for _ in range(1000):
        candidate = free_output_path(path)
        try:
            recorder = McapRecorder(candidate, metadata=metadata, create_new=True)
        except RecordingBusyError:  # another process took that name first
            continue
        if candidate != path:
            log.info("%s exists: kept; recording to %s", path, candidate)
        return recorder
    raise RecordingError(f"cannot record next to {path}: no free FILE.<n>.mcap name")


def lower_priority(increment: int) -> None:
    """``os.nice(increment)``, errors ignored: telemetry yields the CPU to control."""
    if increment > 0:
        with contextlib.suppress(OSError):
            os.nice(increment)


def run(args: argparse.Namespace, options: BusOptions) -> int:
    """Record until SIGINT/SIGTERM (or a write error); the exit status."""
    lower_priority(args.nice)
    topics = options.topics
    shutdown = install_signal_handlers()
    viz = VizOptions(
        robot_radius_m=args.robot_radius_m,
        detection_radius_m=args.detection_radius_m or None,
        max_rate_hz=args.viz_rate,
    )
    metadata = {"namespace": topics.namespace, "robot": topics.robot, "service": SERVICE}
    recorder = open_output(Path(args.output), no_overwrite=args.no_overwrite, metadata=metadata)
    core = RecorderCore(recorder, topics, viz=viz, draw=not args.no_viz)
    failed = threading.Event()
    pipeline = RecorderPipeline(core, SampleQueue(), on_failure=lambda _err: failed.set())
    pipeline.start()
    try:
        with open_session(options) as session:
            _record(session, options, recorder, pipeline, shutdown, failed)
    finally:
        pipeline.stop(DRAIN_TIMEOUT_S)
        _finish(recorder, pipeline)
    if recorder.failure is not None:
        print(f"{SERVICE}: error: {recorder.failure}", file=sys.stderr, flush=True)
        return EXIT_WRITE_FAILED
    recorded = core.recorded()
    log.info(
        "wrote %s: %d messages on %d keys", recorder.path, sum(recorded.values()), len(recorded)
    )
    return 0


def _record(
    session: zenoh.Session,
    options: BusOptions,
    recorder: McapRecorder,
    pipeline: RecorderPipeline,
    shutdown: threading.Event,
    failed: threading.Event,
) -> None:
    """Subscribe, announce, report; at the end drain, finish the file, say goodbye."""
    topics = options.topics
    queue = pipeline.queue
    counters = BusCounters()
    latched_map = LatchedMapGate()
    simulators = TokenHolders(session, topics, "simulator")  # whose ticks are the clock
    status = Publisher(session, topics.status(SERVICE), ServiceStatus, counters=counters)

    def publish_status(state: str) -> None:
        status.publish(
            ServiceStatus(
                stamp=Time.now(),
                service=SERVICE,
                state=state,  # type: ignore[arg-type]
                counters={
                    **pipeline.counters(),
                    **latched_map.counters(),
                    **counters.as_status_counters(),
                },
            )
        )

    def offer(sample: zenoh.Sample, key: str, payload: bytes) -> None:
        trusted = key != topics.clock or simulators.sent(sample)  # a stranger's tick: no clock
        queue.offer(
            key, payload, time.time_ns(), str(sample.encoding), sample_source(sample.source_info),
            clock_trusted=trusted,
        )  # fmt: skip

    def on_sample(sample: zenoh.Sample) -> None:
        # Constant time, never blocking: the writer thread does the rest.
        if sample.kind == zenoh.SampleKind.PUT:
            key, payload = str(sample.key_expr), sample.payload.to_bytes()
            if key == topics.map:
                latched_map.live(payload, lambda: offer(sample, key, payload))
            else:
                offer(sample, key, payload)

    def on_map_reply(reply: zenoh.Reply) -> None:
        sample = reply.ok
        if sample is not None and sample.kind == zenoh.SampleKind.PUT:
            payload = sample.payload.to_bytes()
            latched_map.reply(payload, lambda: offer(sample, topics.map, payload))

    publish_status("starting")
    delivered = threading.Event()  # Zenoh's callback thread has handed over its last sample
    subscriber = session.declare_subscriber(
        topics.everything, zenoh.handlers.Callback(on_sample, delivered.set)
    )
    session.get(topics.map, on_map_reply, timeout=MAP_QUERY_TIMEOUT_S)
    token = declare_alive(session, topics, SERVICE)
    log.info("recording %s to %s (%s)", topics.everything, recorder.path, describe(options))
    freeze_startup_heap()
    publish_status("ready")
    _until_stopped(
        lambda: shutdown.is_set() or pipeline.write_failure is not None,
        failed,
        lambda: publish_status("ready"),
    )
    token.undeclare()
    subscriber.undeclare()
    simulators.undeclare()
    if pipeline.write_failure is None and not delivered.wait(DELIVERY_TIMEOUT_S):
        log.warning("Zenoh still held samples %g s after the subscriber went", DELIVERY_TIMEOUT_S)
    if not pipeline.stop(DRAIN_TIMEOUT_S):
        log.warning("%d samples still queued after %g s: not written", len(queue), DRAIN_TIMEOUT_S)
    _finish(recorder, pipeline)
    publish_status("stopping")  # the last word: every count final, write_failed if it did
    status.undeclare()


def _until_stopped(
    stopped: Callable[[], bool], failed: threading.Event, report: Callable[[], None]
) -> None:
    """Until ``stopped()`` (SIGINT/SIGTERM, a write failure), calling ``report`` every
    status period; ``failed`` cuts the wait short."""
    next_report = time.monotonic() + STATUS_PERIOD_S
    while not stopped():
        failed.wait(min(0.1, max(0.0, next_report - time.monotonic())))
        if time.monotonic() >= next_report:
            report()
            next_report += STATUS_PERIOD_S


def _finish(recorder: McapRecorder, pipeline: RecorderPipeline) -> None:
    """The counts into the metadata, then summary, indexes, footer (idempotent).  After a
    write failure the file is closed as it is; ``recorder.failure`` says why."""
    if recorder.closed:
        return
    with contextlib.suppress(RecordingError):
        if recorder.failure is None:
            recorder.add_metadata(RECORDER_METADATA, pipeline.metadata())
    with contextlib.suppress(RecordingError):
        recorder.close()


def main(argv: Sequence[str] | None = None) -> int:
    return service_main(
        SERVICE, argv, build_parser(), options_from_args, run, input_errors=(RecordingError,)
    )


if __name__ == "__main__":
    exit_process(main())
