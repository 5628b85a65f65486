"""`antnav inspect FILE.mcap`: channels, schemas, message counts and time span of a recording.

Also what the recorder could not keep (its ``antnav.recorder`` counts: samples
dropped from its queue, missed on the way) and what a damaged file lost.  A
file whose writer did not finish (a torn tail) is read up to its last whole
record: a warning line on stderr, exit 0.  A damaged file (a chunk that does
not decompress, bytes that are no MCAP record: e.g. two writers in one file)
gets the report of what could be read and one error line on stderr naming the
file and what was skipped, exit 2; so does a file that is missing or not MCAP.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import msgspec

from antnav.errors import EXIT_BAD_INPUT, EXIT_OK, CliError, require_readable_file


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE.mcap", help="an MCAP recording")
    parser.add_argument("--json", action="store_true", help="one JSON object on stdout")


def run(args: argparse.Namespace) -> int:
    from common.recording import RecordingError, inspect_recording

    require_readable_file(args.file, "bad_recording")
    try:
        summary = inspect_recording(args.file)
    except RecordingError as err:
        raise CliError("bad_recording", str(err)) from None
    problem = summary.problem()
    # Torn with nothing before the tear (e.g. a writer that died before its first flush):
    # there is no recording to report on, only the damage.
    unreadable = problem is not None and summary.message_count == 0 and not summary.channels
    if args.json:
        report = _as_json(summary)
        if summary.damaged or unreadable:
            report["error"] = {"code": "damaged_recording", "message": problem}
        sys.stdout.write(msgspec.json.encode(report).decode() + "\n")
    else:
        for line in format_summary(summary):
            print(line)
    if summary.damaged or unreadable:
        print(f"antnav: error: {problem}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if problem is not None and not summary.being_written:
        print(f"antnav: warning: {problem}", file=sys.stderr)
    return EXIT_OK


def format_summary(summary: Any) -> list[str]:
    """The human-readable report of a :class:`common.recording.RecordingSummary`."""
    lines = [f"file:      {summary.path}"]
    if summary.library:
        lines.append(f"writer:    {summary.library}")
    lines.append(
        f"messages:  {summary.message_count} on {len(summary.channels)} channels, "
        f"{summary.duration_s:.3f} s"
        + (
            f" ({_seconds(summary.start_time_ns)} .. {_seconds(summary.end_time_ns)})"
            if summary.start_time_ns is not None
            else ""
        )
    )
    if not summary.has_summary:
        if summary.being_written:
            reason = "a recorder is still writing it"
        else:
            reason = "writer did not finish" if not summary.has_footer else "writer wrote none"
        lines.append(
            f"recovered {summary.recovered_messages} messages (file has no summary: {reason})"
        )
        if summary.truncated:
            lines.append("the file ends inside a record: that torn tail was skipped")
    if summary.damaged:
        lines.append(f"damaged:   {summary.damage.explain()}")
        lines.extend(f"  {problem}" for problem in summary.damage.problems[1:6])
        if len(summary.damage.problems) > 6:
            lines.append(f"  ... and {len(summary.damage.problems) - 6} more")
    lines.extend(_gap_lines(summary))
    if summary.channels:
        width = max(len(channel.topic) for channel in summary.channels)
        schema_width = max(len(channel.schema_name) for channel in summary.channels)
        lines.append("")
        lines.append(f"{'topic':<{width}}  {'schema':<{schema_width}}  {'count':>7}  span_s")
        for channel in summary.channels:
            span = 0.0
            if channel.first_log_time_ns is not None and channel.last_log_time_ns is not None:
                span = (channel.last_log_time_ns - channel.first_log_time_ns) / 1e9
            lines.append(
                f"{channel.topic:<{width}}  {channel.schema_name:<{schema_width}}  "
                f"{channel.message_count:>7}  {span:.3f}"
            )
        encodings = sorted(
            {f"{c.message_encoding}/{c.schema_encoding or 'none'}" for c in summary.channels}
        )
        lines.append("")
        lines.append(f"encodings: {', '.join(encodings)} (message/schema)")
    return lines


def _gap_lines(summary: Any) -> list[str]:
    """The ``gaps:`` line (and one line per key with a gap) from the recorder's counts."""
    from common.recording import recorder_counts

    counts = recorder_counts(summary)
    if counts is None:
        if summary.metadata.get("antnav", {}).get("service") == "recorder":
            return [
                "gaps:      not counted (no antnav.recorder counts in the file: its recorder "
                "was killed before it finished, or is older)"
            ]
        return []
    totals = _gap_totals(counts)
    with_gaps = {
        key: c for key, c in sorted(counts.items()) if c.get("dropped", 0) or c.get("missed", 0)
    }
    if not with_gaps:
        return [f"gaps:      none ({totals['received']} received, 0 dropped, 0 missed)"]
    lines = [
        f"gaps:      {totals['dropped']} dropped, {totals['missed']} missed of "
        f"{totals['received']} received, on {len(with_gaps)} keys "
        "(dropped: the recorder's queue was full; missed: never arrived)"
    ]
    width = max(len(key) for key in with_gaps)
    for key, c in with_gaps.items():
        lines.append(
            f"  {key:<{width}}  received {c.get('received', 0):>7}  "
            f"dropped {c.get('dropped', 0):>6}  missed {c.get('missed', 0):>6}"
        )
    return lines


def _gap_totals(counts: dict[str, dict[str, int]]) -> dict[str, int]:
    return {
        kind: sum(c.get(kind, 0) for c in counts.values())
        for kind in ("received", "dropped", "missed")
    }


def _seconds(stamp_ns: int | None) -> str:
    return "-" if stamp_ns is None else f"{stamp_ns / 1e9:.3f}"


def _as_json(summary: Any) -> dict[str, Any]:
    from common.recording import recorder_counts

    counts = recorder_counts(summary)
    gaps = None
    if counts is not None:
        gaps = {
            **_gap_totals(counts),
            "keys": {
                key: {kind: c.get(kind, 0) for kind in ("received", "dropped", "missed")}
                for key, c in sorted(counts.items())
            },
        }
    return {
        "file": str(summary.path),
        "has_summary": summary.has_summary,
        "has_footer": summary.has_footer,
        "truncated": summary.truncated,
        "being_written": summary.being_written,
        "recovered_messages": summary.recovered_messages,
        "message_count": summary.message_count,
        "start_time_ns": summary.start_time_ns,
        "end_time_ns": summary.end_time_ns,
        "duration_s": summary.duration_s,
        "library": summary.library,
        "damage": summary.damage.as_dict(),
        "gaps": gaps,
        "channels": [
            {
                "topic": c.topic,
                "schema": c.schema_name,
                "schema_encoding": c.schema_encoding,
                "message_encoding": c.message_encoding,
                "message_count": c.message_count,
                "first_log_time_ns": c.first_log_time_ns,
                "last_log_time_ns": c.last_log_time_ns,
            }
            for c in summary.channels
        ],
    }
