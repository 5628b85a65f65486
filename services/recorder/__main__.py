"""`python -m services.recorder --output FILE.mcap`: record everything under the namespace.

Subscribes to ``{ns}/**``, asks the map queryable once for the latched map
(so a recorder started after the map server still has it), announces the
``recorder`` liveliness token when ready, publishes its ``ServiceStatus``
(counters ``recorded:<key>``, ``viz:<topic>``, ...) twice a second, flushes the
file every 0.25 s (:mod:`common.recording`) and on SIGINT/SIGTERM finishes
the file (summary, indexes) before it exits.

Killed instead (SIGKILL, a crash), it leaves a file without a summary that
``antnav inspect`` reads up to its last flush: every message but at most
those of the last 0.5 s (:data:`common.recording.LOSS_BOUND_S`).  With
``--no-overwrite`` an existing file is kept and the recording goes to the first
free ``FILE.<n>.mcap`` instead: what ``antnav up --restart`` starts a
restarted recorder with, so it never truncates the crashed one's file.

Exit status: 0 after a clean stop, 1 if the bus cannot be joined, 2 for bad
arguments or an output file that cannot be written (one line on stderr).
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import zenoh

from common.bus import (
    BusCounters,
    BusOptions,
    Publisher,
    add_bus_arguments,
    declare_alive,
    describe,
    install_signal_handlers,
    open_session,
    options_from_args,
)
from common.messages import ServiceStatus, Time
from common.recording import McapRecorder, RecordingError
from common.service_main import service_main
from services.recorder.core import RecorderCore, VizOptions

SERVICE = "recorder"
STATUS_PERIOD_S = 0.5
MAP_QUERY_TIMEOUT_S = 2.0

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
    add_bus_arguments(parser)
    return parser


def _schema_of(encoding: zenoh.Encoding) -> str | None:
    """``antnav.Odometry`` from ``application/json;antnav.Odometry``."""
    _, _, schema = str(encoding).partition(";")
    return schema or None


def free_output_path(path: Path) -> Path:
    """``path`` if nothing is there, else the first ``<stem>.<n><suffix>`` that is free."""
    candidate, n = path, 0
    while candidate.exists():
        n += 1
        candidate = path.with_name(f"{path.stem}.{n}{path.suffix}")
    return candidate


def run(args: argparse.Namespace, options: BusOptions) -> int:
    """Record until SIGINT/SIGTERM; the exit status."""
    topics = options.topics
    output = Path(args.output)
    if args.no_overwrite:
        output = free_output_path(output)
        if output != Path(args.output):
            log.info("%s exists: kept; recording to %s", args.output, output)
    shutdown = install_signal_handlers()
    viz = VizOptions(
        robot_radius_m=args.robot_radius_m,
        detection_radius_m=args.detection_radius_m or None,
    )
    metadata = {"namespace": topics.namespace, "robot": topics.robot, "service": SERVICE}
    with McapRecorder(output, metadata=metadata) as recorder:
        core = RecorderCore(recorder, topics, viz=viz, draw=not args.no_viz)

        def on_sample(sample: zenoh.Sample) -> None:
            try:
                if sample.kind != zenoh.SampleKind.PUT:
                    return
                core.on_sample(
                    str(sample.key_expr),
                    sample.payload.to_bytes(),
                    receive_ns=time.time_ns(),
                    schema_hint=_schema_of(sample.encoding),
                )
            except Exception:  # never raise into Zenoh; the file stays usable
                log.exception("could not record a sample on %s", sample.key_expr)

        def on_map_reply(reply: zenoh.Reply) -> None:
            if reply.ok is not None:
                on_sample(reply.ok)

        with open_session(options) as session:
            counters = BusCounters()
            status = Publisher(session, topics.status(SERVICE), ServiceStatus, counters=counters)

            def publish_status(state: str) -> None:
                status.publish(
                    ServiceStatus(
                        stamp=Time.now(),
                        service=SERVICE,
                        state=state,  # type: ignore[arg-type]
                        counters={**core.counters(), **counters.as_status_counters()},
                    )
                )

            publish_status("starting")
            subscriber = session.declare_subscriber(topics.everything, on_sample)
            session.get(topics.map, on_map_reply, timeout=MAP_QUERY_TIMEOUT_S)
            token = declare_alive(session, topics, SERVICE)
            log.info("recording %s to %s (%s)", topics.everything, output, describe(options))
            publish_status("ready")
            while not shutdown.wait(STATUS_PERIOD_S):
                publish_status("ready")
            publish_status("stopping")
            token.undeclare()
            subscriber.undeclare()
            status.undeclare()
    recorded = core.recorded()
    log.info("wrote %s: %d messages on %d keys", output, sum(recorded.values()), len(recorded))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return service_main(
        SERVICE, argv, build_parser(), options_from_args, run, input_errors=(RecordingError,)
    )


if __name__ == "__main__":
    sys.exit(main())
