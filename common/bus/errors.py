"""The bus's errors: a configuration or session that cannot be made, services not alive."""

from __future__ import annotations

import re


class BusError(RuntimeError):
    """A Zenoh configuration or session that cannot be made (one-line reason)."""


class ServicesNotReadyError(BusError):
    """Some services announced no liveliness token before the timeout."""

    def __init__(self, missing: list[str], alive: list[str], timeout_s: float) -> None:
        self.missing = missing
        self.alive = alive
        super().__init__(
            f"services not alive after {timeout_s:g} s: {', '.join(missing)} "
            f"(alive: {', '.join(alive) or 'none'})"
        )


def zenoh_reason(err: BaseException) -> str:
    """A Zenoh error without its Rust source locations, on one line."""
    text = re.sub(r"\s+at\s+\S+\.rs:\d+\.?", "", str(err))
    return " ".join(text.split())
