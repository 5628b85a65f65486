"""`antnav export --ros2 RECORDING.mcap OUT/`: a recording as a ROS 2 bag.

Writes a new rosbag2 folder ``OUT/`` (version 9, MCAP storage, ``ros2msg`` schemas,
``cdr`` messages: what ``ros2 bag record`` writes) holding the recording's topics that
have a standard ROS 2 type: ``/map``, ``/cmd_vel``, ``/odom``, ``/plan``,
``/local_plan`` and ``/goal_pose`` (a fleet's robots each under ``/NAME/``).  The
conversions, times and frames: :mod:`antnav.ros2_export`; which keys go where:
:mod:`antnav.ros2_topics`.  Every other key (sensed obstacles, navigation status, the
simulated clock, ..., the ``/viz/...`` Foxglove channels) is skipped, and the summary
says which and why.  ``/map`` is offered transient local (latched), so ``ros2 bag
play OUT/`` republishes it latched with no QoS override.

Prints the bag's topics with their message counts, what was skipped, and the bag's
path; ``--json``: one JSON object on stdout instead.

Exit status: 0 after writing the bag, also from a recording with a torn tail (a
warning line on stderr); 2 for bad input (one line on stderr, no bag written): a
recording that is missing, not MCAP, or holds no standard-typed topic, an ``OUT``
that exists already (rosbag2 writes only new folders) or cannot be made, bad
arguments; 2 also for a damaged recording, after exporting what could be read.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from typing import TYPE_CHECKING

import msgspec

from antnav.errors import EXIT_BAD_INPUT, EXIT_OK, require_readable_file

if TYPE_CHECKING:
    from antnav.ros2_export import ExportResult


def add_arguments(parser: argparse.ArgumentParser) -> None:
    fmt = parser.add_mutually_exclusive_group(required=True)
    fmt.add_argument(
        "--ros2",
        action="store_true",
        help="a ROS 2 bag: rosbag2 v9, MCAP storage, CDR (the only format so far)",
    )
    parser.add_argument("recording", metavar="RECORDING.mcap", help="a recording made by antnav")
    parser.add_argument("out", metavar="OUT/", help="the bag folder to create (must not exist)")
    parser.add_argument(
        "--stamped-cmd-vel",
        action="store_true",
        help="/cmd_vel as geometry_msgs/TwistStamped (Nav2's enable_stamped_cmd_vel)",
    )
    parser.add_argument("--json", action="store_true", help="one JSON object on stdout")


def run(args: argparse.Namespace) -> int:
    from antnav.ros2_export import export_ros2

    require_readable_file(args.recording, "bad_recording")
    result = export_ros2(args.recording, args.out, stamped_cmd_vel=args.stamped_cmd_vel)
    if args.json:
        sys.stdout.write(msgspec.json.encode(result.as_dict()).decode() + "\n")
    else:
        for line in summary_lines(result):
            print(line)
    if result.unreadable:
        left_out = ", ".join(f"{key} {n}" for key, n in sorted(result.unreadable.items()))
        print(f"antnav: warning: messages that do not decode, left out: {left_out}",
              file=sys.stderr)  # fmt: skip
    if result.problem is not None:
        level = "error" if result.damaged else "warning"
        print(f"antnav: {level}: {result.problem}; exported those", file=sys.stderr)
    return EXIT_BAD_INPUT if result.damaged else EXIT_OK


def summary_lines(result: ExportResult) -> list[str]:
    """The human-readable report of an :class:`antnav.ros2_export.ExportResult`: the bag's
    topics (shared first, then by robot), and the skipped keys grouped by reason and kind."""
    lines = [
        f"exported {result.messages} messages on {len(result.topics)} topics of "
        f"{result.recording} (namespace {result.namespace})",
        f"bag:      {result.bag} (rosbag2 v9, mcap storage, cdr)",
        "",
    ]
    topics = sorted(result.topics, key=lambda t: (t.ros_topic.count("/"), t.ros_topic))
    width = max(len(t.ros_topic) for t in topics)
    type_width = max(len(t.msgtype) for t in topics)
    lines.append(f"{'topic':<{width}}  {'type':<{type_width}}  {'count':>7}  from")
    for topic in topics:
        lines.append(
            f"{topic.ros_topic:<{width}}  {topic.msgtype:<{type_width}}  "
            f"{topic.messages:>7}  {topic.key}"
        )
    # reason → kind → (keys, messages)
    groups: dict[str, dict[str, list[int]]] = defaultdict(dict)
    for skipped in result.skipped:
        tally = groups[skipped.reason].setdefault(skipped.kind, [0, 0])
        tally[0] += 1
        tally[1] += skipped.messages
    if groups:
        lines.append("")
        lines.append("skipped (kind: messages):")
    for reason, kinds in groups.items():
        parts = [
            f"{kind} {messages}" + (f" on {keys} keys" if keys > 1 else "")
            for kind, (keys, messages) in kinds.items()
        ]
        lines.append(f"  {reason}: {', '.join(parts)}")
    return lines
