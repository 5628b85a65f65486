"""`antnav replay FILE.mcap`: republish a recording's bus messages onto Zenoh.

The payloads go out exactly as they were recorded, each on its recorded key
(with the namespace prefix swapped when ``--namespace`` names another one),
with the recorded timing: the log-time gap between two messages divided by
``--speed`` (``--fast``: no waiting).  The Foxglove ``/viz/...`` channels are
not bus keys and are never replayed; the services' ``{ns}/status/*`` messages
are left out unless named with ``--topics`` (a live launcher watches those).
While it runs, the replay answers queries for the map (latched state) with
the last map it replayed, as the map server would.

The recording's namespace is the one the recorder wrote in the file's
metadata; for a file without it, the namespace under which the recorded keys
fit :mod:`common.topics`' layout best.

A damaged or truncated file is replayed as far as it can be read
(:func:`common.recording.iter_recorded` skips damaged chunks and stops at a
torn tail): one line on stderr names the file, what is wrong and how much was
skipped, before the replay starts — a warning for a torn tail (what a killed
recorder leaves), an error for damage.

``--check --scenario NAME``: no bus at all — feed the recording to a fresh local
planner core (:func:`antnav.replay_check.replay_commands`, the scenario giving the robot
and ``--planner`` the DWA variant) and compare its velocity commands with the recorded
ones: exit 0 when every command is the same, 3 at the first difference (printed).

Exit status: 0 after replaying, also a file with a torn tail; 2 for a bad
file (missing, not MCAP, or damaged: after replaying what could be read) or
bad arguments; 1 when the bus cannot be joined or a ``--wait-for`` service
never appears (one line on stderr through :func:`antnav.errors.report`).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from antnav.errors import EXIT_BAD_INPUT, EXIT_OK, CliError, require_readable_file
from common.arguments import positive_float

if TYPE_CHECKING:
    from common.recording import RecordedMessage, RecordingSummary

VIZ_PREFIX = "/viz/"
UNKNOWN_SCHEMA_NAME = "antnav.Unknown"
EXIT_BUS = 1
"""Exit status when the bus cannot be joined or awaited services never appear."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from common.bus import add_bus_arguments

    parser.add_argument("file", metavar="FILE.mcap", help="a recording made by the recorder")
    pace = parser.add_mutually_exclusive_group()
    pace.add_argument(
        "--speed",
        type=positive_float,
        default=1.0,
        help="replay rate: 2 = twice as fast as recorded (default %(default)s)",
    )
    pace.add_argument("--fast", action="store_true", help="publish as fast as possible")
    parser.add_argument(
        "--check",
        action="store_true",
        help="no bus: replay into a local planner core and compare its commands with the "
        "recorded ones (needs --scenario)",
    )
    parser.add_argument("--scenario", help="--check: the scenario file or shipped name run")
    parser.add_argument(
        "--planner",
        choices=("traditional", "improved"),
        default="improved",
        help="--check: the DWA variant run (default %(default)s)",
    )
    parser.add_argument(
        "--topics",
        nargs="+",
        metavar="KEY",
        help="replay only these keys (as recorded, or as remapped with --namespace)",
    )
    parser.add_argument(
        "--wait-for",
        action="append",
        default=[],
        metavar="SERVICE",
        help="wait for this service's liveliness token before replaying, repeatable",
    )
    parser.add_argument(
        "--wait-timeout",
        type=positive_float,
        default=10.0,
        metavar="SECONDS",
        help="how long --wait-for waits (default %(default)s)",
    )
    add_bus_arguments(parser)
    # --namespace comes from the bus arguments; for replay its default is "as recorded".
    parser.set_defaults(namespace=None)


def _check(args: argparse.Namespace) -> int:
    """``--check``: the recorded commands against a fresh core's."""
    from antnav.errors import EXIT_NO_RESULT
    from antnav.replay_check import recorded_commands, replay_commands
    from common.recording import RecordingError
    from services.local_planner.core import LocalPlannerSettings
    from sim.scenario import ScenarioError
    from sim.shipped import load_named_scenario

    if not args.scenario:
        raise CliError("bad_argument", "antnav replay: --check needs --scenario NAME|FILE")
    try:
        scenario = load_named_scenario(args.scenario)
    except ScenarioError as err:
        raise CliError("bad_scenario", str(err)) from None
    settings = LocalPlannerSettings.from_scenario(scenario, args.planner)
    try:
        recorded = recorded_commands(args.file)
        replayed = replay_commands(args.file, settings)
    except RecordingError as err:
        raise CliError("bad_recording", str(err)) from None
    for n, (was, now) in enumerate(zip(recorded, replayed, strict=False)):
        if was != now:
            print(f"{args.file}: command {n} (tick {was.tick}) differs: recorded "
                  f"v={was.v_mps} w={was.w_rps}, replayed tick {now.tick} v={now.v_mps} "
                  f"w={now.w_rps}")  # fmt: skip
            return EXIT_NO_RESULT
    if len(recorded) != len(replayed):
        print(f"{args.file}: {len(recorded)} commands recorded, {len(replayed)} replayed")
        return EXIT_NO_RESULT
    print(f"{args.file}: {len(recorded)} commands recorded, the same {len(replayed)} replayed")
    return EXIT_OK


@dataclass
class ReplayStats:
    """What a replay published."""

    messages: int = 0
    per_key: Counter[str] = field(default_factory=Counter)
    wall_s: float = 0.0


def recording_namespace(summary: RecordingSummary) -> str:
    """The namespace the recording's bus keys live under."""
    from common.topics import TopicError, Topics, topic_name_for_key

    recorded = summary.metadata.get("antnav", {}).get("namespace")
    if recorded:
        return recorded
    keys = [c.topic for c in summary.channels if not c.topic.startswith(VIZ_PREFIX)]
    if not keys:
        raise CliError("bad_recording", f"{summary.path} holds no bus messages")
    votes: Counter[str] = Counter()
    for key in keys:
        segments = key.split("/")
        for n in range(1, len(segments)):
            candidate = "/".join(segments[:n])
            try:
                if topic_name_for_key(Topics(candidate), key) is not None:
                    votes[candidate] += 1
            except TopicError:
                continue
    if votes:
        return votes.most_common(1)[0][0]
    return keys[0].split("/", 1)[0]


def remap_key(key: str, source_namespace: str, target_namespace: str) -> str:
    """``key`` with its ``source_namespace`` prefix replaced by ``target_namespace``."""
    if source_namespace == target_namespace or not key.startswith(source_namespace + "/"):
        return key
    return target_namespace + key[len(source_namespace) :]


def select_keys(
    summary: RecordingSummary,
    source_namespace: str,
    target_namespace: str,
    wanted: Sequence[str] | None,
) -> dict[str, str]:
    """Recorded key → key to publish on, for the keys to replay.

    Raises :class:`CliError` for a ``wanted`` key the recording does not have.
    """
    bus_keys = [
        c.topic
        for c in summary.channels
        if not c.topic.startswith(VIZ_PREFIX) and c.message_count > 0
    ]
    mapping = {key: remap_key(key, source_namespace, target_namespace) for key in bus_keys}
    if wanted is None:
        status_prefix = f"{source_namespace}/status/"
        return {k: v for k, v in mapping.items() if not k.startswith(status_prefix)}
    by_either = {**{v: k for k, v in mapping.items()}, **{k: k for k in mapping}}
    missing = [key for key in wanted if key not in by_either]
    if missing:
        raise CliError(
            "bad_topic",
            f"not in {summary.path}: {', '.join(missing)} (recorded: {', '.join(sorted(mapping))})",
        )
    chosen = {by_either[key] for key in wanted}
    return {k: v for k, v in mapping.items() if k in chosen}


def replay(
    records: Iterable[RecordedMessage],
    keys: dict[str, str],
    publish: Callable[[str, bytes, str], None],
    speed: float | None,
    *,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> ReplayStats:
    """Publish each record on ``keys[record.key]`` at its recorded offset / ``speed``.

    ``speed`` None publishes without waiting.  ``publish(key, payload,
    schema_name)`` does the sending.  A record whose log time goes back (a
    file without index, read in receive order) is sent at once.
    """
    stats = ReplayStats()
    start_wall = clock()
    first_log_ns: int | None = None
    for record in records:
        target = keys.get(record.key)
        if target is None:
            continue
        if first_log_ns is None:
            first_log_ns = record.log_time_ns
        if speed is not None:
            due = start_wall + (record.log_time_ns - first_log_ns) / 1e9 / speed
            delay = due - clock()
            if delay > 0:
                sleep(delay)
        publish(target, record.payload, record.schema_name)
        stats.messages += 1
        stats.per_key[target] += 1
    stats.wall_s = clock() - start_wall
    return stats


def run(args: argparse.Namespace) -> int:
    import zenoh

    from common.bus import BusError, BusOptions, mesh_from_args, open_session, wait_for_services
    from common.recording import (
        RecordingDamage,
        RecordingError,
        inspect_recording,
        iter_recorded,
    )
    from common.topics import TopicError

    require_readable_file(args.file, "bad_recording")
    if args.check:
        return _check(args)
    try:
        summary = inspect_recording(args.file)
        source_namespace = recording_namespace(summary)
        target_namespace = args.namespace or source_namespace
        keys = select_keys(summary, source_namespace, target_namespace, args.topics)
        options = BusOptions(
            namespace=target_namespace,
            robot=args.robot,
            connect=tuple(args.connect),
            listen=tuple(args.listen),
            config_file=args.config,
            mode=args.mode,
            connect_timeout_s=args.connect_timeout,
            mesh=mesh_from_args(args),
        )
    except RecordingError as err:
        raise CliError("bad_recording", str(err)) from None
    except (BusError, TopicError) as err:
        raise CliError("bad_argument", str(err)) from None
    if not keys:
        raise CliError("bad_recording", f"{args.file}: nothing to replay")
    problem = summary.problem()
    if problem is not None:  # said before a replay that may take long
        level = "error" if summary.damaged else "warning"
        print(f"antnav: {level}: {problem}; replaying those", file=sys.stderr, flush=True)

    speed = None if args.fast else args.speed
    try:
        with open_session(options) as session:
            if args.wait_for:
                wait_for_services(session, options.topics, args.wait_for, args.wait_timeout)
            publishers: dict[str, zenoh.Publisher] = {}
            map_key = options.topics.map
            latest_map: list[tuple[bytes, zenoh.Encoding]] = []

            def publish(key: str, payload: bytes, schema_name: str) -> None:
                publisher = publishers.get(key)
                if publisher is None:
                    encoding = zenoh.Encoding.APPLICATION_JSON
                    if schema_name and schema_name != UNKNOWN_SCHEMA_NAME:
                        encoding = encoding.with_schema(schema_name)
                    publisher = publishers[key] = session.declare_publisher(
                        key, encoding=encoding, congestion_control=zenoh.CongestionControl.BLOCK
                    )
                if key == map_key:
                    latest_map[:] = [(payload, publisher.encoding)]
                publisher.put(payload)

            def serve_map(query: zenoh.Query) -> None:
                if latest_map:
                    payload, encoding = latest_map[0]
                    query.reply(map_key, payload, encoding=encoding)

            # The map is latched state: like the map server, answer late joiners' queries.
            queryable = session.declare_queryable(map_key, serve_map)
            records = iter_recorded(args.file, topics=list(keys), damage=RecordingDamage())
            stats = replay(records, keys, publish, speed)
            queryable.undeclare()
            for publisher in publishers.values():
                publisher.undeclare()
    except RecordingError as err:
        raise CliError("bad_recording", str(err)) from None
    except BusError as err:  # the bus, not the input: exit 1
        raise CliError("bus_error", str(err), EXIT_BUS) from None
    remapped = f" into namespace {target_namespace}" if target_namespace != source_namespace else ""
    print(
        f"replayed {stats.messages} messages on {len(stats.per_key)} keys"
        f"{remapped} in {stats.wall_s:.3f} s",
        file=sys.stdout,
    )
    return EXIT_BAD_INPUT if summary.damaged else EXIT_OK
