"""What :func:`~common.recording.inspect_recording` reports: the channels, their counts and
times, and the recorder's own closing counts (:func:`recorder_counts`)."""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from pathlib import Path

from mcap.records import Channel, Schema

from common.recording.damage import RecordingDamage
from common.recording.mcap_format import RECORDER_METADATA


@dataclass
class ChannelSummary:
    """One channel of a recording."""

    channel_id: int
    topic: str
    schema_name: str
    schema_encoding: str
    message_encoding: str
    message_count: int = 0
    first_log_time_ns: int | None = None
    last_log_time_ns: int | None = None


@dataclass
class RecordingSummary:
    """What :func:`inspect_recording` reports about one MCAP file.

    ``has_summary`` is ``False`` for a file whose writer did not finish (killed
    mid-write): its messages were then counted by a linear scan, and
    ``recovered_messages`` says how many were readable; ``truncated`` tells
    whether the scan stopped at a torn record rather than at a clean end.
    ``damage`` says what had to be skipped (damaged chunks, bytes that are no
    MCAP record); counts and times are those of the readable messages.
    ``metadata`` holds the file's metadata records by name (the recorder
    service writes ``"antnav"``: ``{"namespace": ...}``, and at close
    :data:`RECORDER_METADATA`, read by :func:`recorder_counts`).
    ``being_written`` is true while a writer holds the file's lock.
    """

    path: Path
    has_footer: bool
    has_summary: bool
    channels: list[ChannelSummary] = field(default_factory=list)
    message_count: int = 0
    start_time_ns: int | None = None
    end_time_ns: int | None = None
    library: str = ""
    profile: str = ""
    truncated: bool = False
    recovered_messages: int | None = None
    chunk_count: int = 0
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    damage: RecordingDamage = field(default_factory=RecordingDamage)
    being_written: bool = False

    @property
    def duration_s(self) -> float:
        """Log-time span from the first to the last message, in seconds."""
        if self.start_time_ns is None or self.end_time_ns is None:
            return 0.0
        return (self.end_time_ns - self.start_time_ns) / 1e9

    @property
    def damaged(self) -> bool:
        """Whether something other than a torn tail had to be skipped."""
        return self.damage.damaged

    def problem(self) -> str | None:
        """The one line describing what was skipped, or None for a sound file."""
        return self.damage.describe(self.path, self.message_count)

    def channel(self, topic: str) -> ChannelSummary:
        """The channel recorded on ``topic`` (``KeyError`` if none)."""
        for channel in self.channels:
            if channel.topic == topic:
                return channel
        raise KeyError(topic)

    def counts(self) -> dict[str, int]:
        """Message count per topic."""
        return {channel.topic: channel.message_count for channel in self.channels}


def recorder_counts(summary: RecordingSummary) -> dict[str, dict[str, int]] | None:
    """The recorder's per-key counts (``received``, ``dropped``, ``missed``, ``recorded``)
    from its :data:`RECORDER_METADATA` record; None when the file has none (a recorder
    that did not finish, or another writer)."""
    entries = summary.metadata.get(RECORDER_METADATA)
    if entries is None:
        return None
    counts: dict[str, dict[str, int]] = {}
    for name, value in entries.items():
        kind, sep, key = name.partition(":")
        if not sep or kind not in ("received", "dropped", "missed", "recorded"):
            continue
        with contextlib.suppress(ValueError):
            counts.setdefault(key, {})[kind] = int(value)
    return counts


def channel_summary(channel: Channel, schema: Schema | None) -> ChannelSummary:
    return ChannelSummary(
        channel_id=channel.id,
        topic=channel.topic,
        schema_name=schema.name if schema is not None else "",
        schema_encoding=schema.encoding if schema is not None else "",
        message_encoding=channel.message_encoding,
    )


def extend_times(summary: ChannelSummary, first_ns: int, last_ns: int) -> None:
    if summary.first_log_time_ns is None or first_ns < summary.first_log_time_ns:
        summary.first_log_time_ns = first_ns
    if summary.last_log_time_ns is None or last_ns > summary.last_log_time_ns:
        summary.last_log_time_ns = last_ns


def summary_from_channels(
    path: Path, channels: dict[int, ChannelSummary], *, has_footer: bool, has_summary: bool
) -> RecordingSummary:
    ordered = [channels[channel_id] for channel_id in sorted(channels)]
    firsts = [c.first_log_time_ns for c in ordered if c.first_log_time_ns is not None]
    lasts = [c.last_log_time_ns for c in ordered if c.last_log_time_ns is not None]
    return RecordingSummary(
        path=path,
        has_footer=has_footer,
        has_summary=has_summary,
        channels=ordered,
        message_count=sum(c.message_count for c in ordered),
        start_time_ns=min(firsts) if firsts else None,
        end_time_ns=max(lasts) if lasts else None,
    )
