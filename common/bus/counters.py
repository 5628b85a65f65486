"""What a process published and refused, per key, and why (the ``ServiceStatus`` counters)."""

from __future__ import annotations

import threading
from collections import Counter

MALFORMED = "rejected"
"""Counter prefix of payloads that do not decode as the key's type (``rejected:<key>``)."""
FOREIGN = "foreign"
"""Counter prefix of messages from a session that may not send them (``foreign:<key>``)."""
IMPLAUSIBLE = "implausible"
"""Counter prefix of well-formed messages whose tick or stamp is out of any sane window."""


class UnusableMessageError(Exception):
    """Raised by a :class:`TypedSubscriber` handler for a message it will not use.

    Counted as ``<reason>:<key>`` (e.g. ``implausible:antnav/robot/odom``) and
    logged at most once a second per key; never fatal.
    """

    def __init__(self, reason: str, text: str) -> None:
        super().__init__(text)
        self.reason = reason


class BusCounters:
    """Thread-safe counts per key of what a process published and rejected.

    A service shares one instance between its publishers and subscribers and
    reports :meth:`as_status_counters` in its ``ServiceStatus``: ``published:<key>``,
    and one ``<reason>:<key>`` per rejection reason (:data:`MALFORMED`,
    :data:`FOREIGN`, :data:`IMPLAUSIBLE`, or a :class:`UnusableMessageError` reason).
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.published: Counter[str] = Counter()
        self.rejected: Counter[str] = Counter()
        """Malformed payloads per key."""
        self.refused: Counter[tuple[str, str]] = Counter()
        """Well-formed messages not used, per (reason, key)."""

    def add_published(self, key: str) -> None:
        with self._lock:
            self.published[key] += 1

    def add_rejected(self, key: str, reason: str = MALFORMED) -> None:
        with self._lock:
            if reason == MALFORMED:
                self.rejected[key] += 1
            else:
                self.refused[(reason, key)] += 1

    def refusals(self, reason: str) -> int:
        """How many messages were refused for ``reason``, over every key."""
        with self._lock:
            return sum(n for (why, _), n in self.refused.items() if why == reason)

    def as_status_counters(self) -> dict[str, int]:
        """``{"published:<key>": n, "rejected:<key>": n, "<reason>:<key>": n}``."""
        with self._lock:
            return {
                **{f"published:{key}": n for key, n in sorted(self.published.items())},
                **{f"{MALFORMED}:{key}": n for key, n in sorted(self.rejected.items())},
                **{f"{why}:{key}": n for (why, key), n in sorted(self.refused.items())},
            }
