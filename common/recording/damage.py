"""What a reader had to skip in one file (:class:`RecordingDamage`), said in one line."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any


@dataclass
class RecordingDamage:
    """What a reader had to skip in one file; empty for a sound file.

    ``problems`` are short phrases, the first damage first (``"chunk at byte
    4096 does not decompress (ZstdError: ...)"``).  ``skipped_messages`` counts
    the messages known to be lost (from the message indexes of damaged chunks,
    and messages whose channel definition was lost); ``unknown_loss`` is set
    when some skipped region's message count could not be known.  A torn tail
    (``torn_tail_bytes``: the end of a file whose writer did not finish) is
    not damage: it is what a killed writer leaves.
    """

    problems: list[str] = field(default_factory=list)
    skipped_chunks: int = 0
    skipped_bytes: int = 0
    skipped_messages: int = 0
    unknown_loss: bool = False
    torn_tail_at: int | None = None
    torn_tail_bytes: int = 0

    @property
    def damaged(self) -> bool:
        """Whether anything but a torn tail was skipped."""
        return bool(self.problems)

    @property
    def truncated(self) -> bool:
        """Whether the file ends inside a record (a writer that did not finish)."""
        return self.torn_tail_at is not None

    def add(self, problem: str, *, skipped_bytes: int, messages: int | None, chunk: bool) -> None:
        self.problems.append(problem)
        self.skipped_bytes += skipped_bytes
        self.skipped_chunks += int(chunk)
        if messages is None:
            self.unknown_loss = True
        else:
            self.skipped_messages += messages

    def torn_tail(self, offset: int, size: int) -> None:
        self.torn_tail_at, self.torn_tail_bytes = offset, size

    def explain(self) -> str | None:
        """What is wrong and what was skipped, in one phrase; None if nothing is."""
        if self.damaged:
            more = len(self.problems) - 1
            what = f"damaged MCAP file: {self.problems[0]}"
            if more:
                what += f" (and {more} more damaged {'region' if more == 1 else 'regions'})"
            parts = []
            if self.skipped_chunks:
                plural = "s" if self.skipped_chunks > 1 else ""
                parts.append(f"{self.skipped_chunks} chunk{plural}")
            if self.skipped_bytes:
                parts.append(f"{self.skipped_bytes} bytes")
            if self.unknown_loss:
                known = (
                    f"{self.skipped_messages}+" if self.skipped_messages else "an unknown number of"
                )
                parts.append(f"{known} messages")
            elif self.skipped_messages:
                parts.append(f"{self.skipped_messages} messages")
            text = f"{what}; skipped {', '.join(parts) or 'nothing readable'}"
            if self.truncated:
                text += f", and a torn tail of {self.torn_tail_bytes} bytes"
            return text
        if self.truncated:
            return (
                f"ends inside a record at byte {self.torn_tail_at} (its writer did not finish); "
                f"skipped the last {self.torn_tail_bytes} bytes"
            )
        return None

    def describe(self, path: str | os.PathLike[str], recovered: int) -> str | None:
        """One line naming the file, what is wrong and what was kept; None if nothing is."""
        text = self.explain()
        return None if text is None else f"{path}: {text}; recovered {recovered} messages"

    def as_dict(self) -> dict[str, Any]:
        """The fields as plain JSON-able values (``antnav inspect --json``)."""
        return {
            "damaged": self.damaged,
            "problems": list(self.problems),
            "skipped_chunks": self.skipped_chunks,
            "skipped_bytes": self.skipped_bytes,
            "skipped_messages": self.skipped_messages,
            "unknown_loss": self.unknown_loss,
            "torn_tail_at": self.torn_tail_at,
            "torn_tail_bytes": self.torn_tail_bytes,
        }
