"""`antnav inspect FILE.mcap`: channels, schemas, message counts and time span of a recording."""

from __future__ import annotations

import argparse
import sys
from typing import Any

import msgspec

from antnav.errors import EXIT_OK, CliError, require_readable_file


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
    if args.json:
        sys.stdout.write(msgspec.json.encode(_as_json(summary)).decode() + "\n")
        return EXIT_OK
    for line in format_summary(summary):
        print(line)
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
        reason = "writer did not finish" if not summary.has_footer else "writer wrote none"
        lines.append(
            f"recovered {summary.recovered_messages} messages (file has no summary: {reason})"
        )
        if summary.truncated:
            lines.append("the file ends inside a record: that torn tail was skipped")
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


def _seconds(stamp_ns: int | None) -> str:
    return "-" if stamp_ns is None else f"{stamp_ns / 1e9:.3f}"


def _as_json(summary: Any) -> dict[str, Any]:
    return {
        "file": str(summary.path),
        "has_summary": summary.has_summary,
        "has_footer": summary.has_footer,
        "truncated": summary.truncated,
        "recovered_messages": summary.recovered_messages,
        "message_count": summary.message_count,
        "start_time_ns": summary.start_time_ns,
        "end_time_ns": summary.end_time_ns,
        "duration_s": summary.duration_s,
        "library": summary.library,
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
