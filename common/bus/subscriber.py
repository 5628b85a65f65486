"""Typed subscribing: decode, check the sender, count and rate-limit what is refused."""

from __future__ import annotations

import logging
import threading
import time
from collections import Counter, deque
from collections.abc import Callable
from typing import Generic, TypeVar, cast

import msgspec
import zenoh

from common.bus.counters import FOREIGN, MALFORMED, BusCounters, UnusableMessageError
from common.bus.liveliness import TokenHolders, TokenHoldersByKey, sender_of
from common.messages import MessageError, decode

log = logging.getLogger("antnav.bus")

M = TypeVar("M", bound=msgspec.Struct)

WARNING_PERIOD_S = 1.0
"""At most one warning per key per this period about rejected payloads."""
SENDER_GRACE_S = 1.0
"""How long a message from a session whose token is not known yet waits for it."""
PARKED_MAX = 64
"""At most this many such messages wait per subscriber; more are refused at once."""


class _RateLimitedWarnings:
    """At most one warning per key per period; says how many were held back."""

    def __init__(self, logger: logging.Logger, period_s: float) -> None:
        self._logger = logger
        self._period_s = period_s
        self._lock = threading.Lock()
        self._last: dict[str, float] = {}
        self._held: Counter[str] = Counter()

    def warn(self, key: str, text: str, *, exc_info: bool = False) -> None:
        now = time.monotonic()
        with self._lock:
            last = self._last.get(key)
            if last is not None and now - last < self._period_s:
                self._held[key] += 1
                return
            self._last[key] = now
            held = self._held.pop(key, 0)
        suffix = f" ({held} more since the last warning)" if held else ""
        self._logger.warning("%s%s", text, suffix, exc_info=exc_info)


class TypedSubscriber(Generic[M]):
    """Subscribes to ``key`` and calls ``handler`` with each decoded ``cls`` message.

    A payload that does not decode is counted in :attr:`rejected` (and in
    ``counters`` as ``rejected:<key>``); with ``senders``, a message from a
    session that does not hold the sender's liveliness token is counted as
    ``foreign:<key>`` and dropped; a handler that raises :class:`UnusableMessageError` is
    counted under its reason; one that raises anything else in :attr:`failed`.
    Each is logged at most once per second per key.  Nothing raises out of the
    Zenoh callback.  DELETE samples are ignored.  The handler runs on a Zenoh
    thread: hand work to the main loop through a queue if it is long or not
    thread-safe.

    With ``polled=N`` the samples wait in a ring of the newest ``N`` (Zenoh's
    ``RingChannel``: a full ring drops its oldest, it never holds the session's
    receiving) until :meth:`poll` takes them and runs the same checks and the handler
    on the caller's thread.  For a key that arrives often and is read once per control
    step (the fleet's announced plans): no Zenoh thread takes the interpreter lock for
    each sample, which on a loaded machine costs a thread switch each.  A poll takes at
    most ``N`` samples, so a flood cannot keep the caller in it; the ring is shared by
    every sender, so a stranger's flood can crowd out the trusted sender's samples (they
    are refused when taken, as ever): a secure deployment keeps strangers off the key.

    With ``keyed`` the handler is called as ``handler(key, msg)`` (a wildcard key whose
    samples name their sender, with a :class:`TokenHoldersByKey` as ``senders``).  A
    sample whose key ``ignored_key`` holds true of is dropped unread and uncounted (a
    robot's own announcement on a wildcard key that other robots of its session use too).
    """

    def __init__(
        self,
        session: zenoh.Session,
        key: str,
        cls: type[M],
        handler: Callable[[M], object] | Callable[[str, M], object],
        *,
        counters: BusCounters | None = None,
        logger: logging.Logger = log,
        senders: TokenHolders | TokenHoldersByKey | None = None,
        polled: int | None = None,
        keyed: bool = False,
        ignored_key: Callable[[str], bool] | None = None,
    ) -> None:
        self.key = key
        self.cls = cls
        self.received = 0
        self.rejected = 0
        self.refused = 0
        self.failed = 0
        self._handler = handler
        self._keyed = keyed
        self._counters = counters
        self._senders = senders
        self._ignored_key = ignored_key
        self._lock = threading.Lock()
        self._parked: deque[tuple[float, str, str, M]] = deque()
        """(deadline, sender, key, message) of messages whose sender's token is not known yet."""
        self._expiry: threading.Timer | None = None
        self._warnings = _RateLimitedWarnings(logger, WARNING_PERIOD_S)
        if senders is not None:
            senders.add_listener(self._on_holders)
        self._ring: zenoh.Handler[zenoh.Sample] | None = None
        self._ring_size = polled or 0
        if polled is None:
            self._subscriber = session.declare_subscriber(key, self._on_sample)
        else:
            ring = session.declare_subscriber(key, zenoh.handlers.RingChannel(polled))
            self._ring = ring.handler
            self._subscriber = ring  # type: ignore[assignment]  # only undeclared

    def poll(self) -> int:
        """``polled``: check and hand over the samples waiting (at most the ring's size);
        how many were taken."""
        taken = 0
        while self._ring is not None and taken < self._ring_size:
            sample = self._ring.try_recv()
            if sample is None:
                break
            self._on_sample(sample)
            taken += 1
        return taken

    def _refuse(self, key: str, reason: str, text: str) -> None:
        with self._lock:
            if reason == MALFORMED:
                self.rejected += 1
            else:
                self.refused += 1
        if self._counters is not None:
            self._counters.add_rejected(key, reason)
        self._warnings.warn(f"{reason}:{key}", text)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        key = self.key
        try:
            if sample.kind != zenoh.SampleKind.PUT:
                return
            key = str(sample.key_expr)
            if self._ignored_key is not None and self._ignored_key(key):
                return
            try:
                payload = sample.payload.to_bytes()
                msg = decode(payload, self.cls)
            except MessageError as err:
                self._refuse(key, MALFORMED, f"rejected a payload on {key}: {err}")
                return
            if self._senders is not None and not self._senders.sent(sample):
                sender = sender_of(sample)
                if sender is None or not self._park(sender, key, msg):
                    self._refuse_foreign(key, sender)
                return
            self._deliver(key, msg)
        except UnusableMessageError as err:
            self._refuse(key, err.reason, f"ignored a message on {key}: {err}")
        except Exception as err:
            with self._lock:
                self.failed += 1
            self._warnings.warn(
                key, f"handler for {key} raised {type(err).__name__}: {err}", exc_info=True
            )

    def _deliver(self, key: str, msg: M) -> None:
        with self._lock:
            self.received += 1
        if self._keyed:
            cast(Callable[[str, M], object], self._handler)(key, msg)
        else:
            cast(Callable[[M], object], self._handler)(msg)

    def _refuse_foreign(self, key: str, sender: str | None) -> None:
        assert self._senders is not None
        self._refuse(
            key,
            FOREIGN,
            f"ignored a message on {key} from {sender or 'an unnamed source'}: "
            f"only the {self._senders.service} may send it",
        )

    def _park(self, sender: str, key: str, msg: M) -> bool:
        """Hold a message whose sender's token may still be on its way (a token and the
        first message after it can overtake each other): delivered if the token comes
        within :data:`SENDER_GRACE_S`, else refused as foreign.  False when full."""
        now = time.monotonic()
        self._expire(now)
        with self._lock:
            if len(self._parked) >= PARKED_MAX:
                return False
            self._parked.append((now + SENDER_GRACE_S, sender, key, msg))
            if self._expiry is None or not self._expiry.is_alive():
                self._expiry = threading.Timer(SENDER_GRACE_S + 0.01, self._expire_later)
                self._expiry.daemon = True
                self._expiry.start()
        return True

    def _expire_later(self) -> None:
        """The timer's end: refuse what waited too long, and wait again for the rest."""
        self._expire(time.monotonic())
        with self._lock:
            self._expiry = None
            pending = bool(self._parked)
        if pending:
            with self._lock:
                self._expiry = threading.Timer(SENDER_GRACE_S / 2, self._expire_later)
                self._expiry.daemon = True
                self._expiry.start()

    def _expire(self, now: float) -> None:
        expired = []
        with self._lock:
            while self._parked and self._parked[0][0] <= now:
                expired.append(self._parked.popleft())
        for _, sender, key, _msg in expired:
            self._refuse_foreign(key, sender)

    def _on_holders(self, holders: frozenset[str]) -> None:
        """A token came or went: deliver what its holder sent before it was known."""
        self._expire(time.monotonic())
        with self._lock:
            ready = [item for item in self._parked if item[1] in holders]
            self._parked = deque(item for item in self._parked if item[1] not in holders)
        for _, _sender, key, msg in ready:
            try:
                self._deliver(key, msg)
            except UnusableMessageError as err:
                self._refuse(key, err.reason, f"ignored a message on {key}: {err}")
            except Exception as err:
                with self._lock:
                    self.failed += 1
                self._warnings.warn(key, f"handler for {key} raised {type(err).__name__}: {err}")

    def undeclare(self) -> None:
        if self._senders is not None:
            self._senders.remove_listener(self._on_holders)
        self._subscriber.undeclare()
        with self._lock:
            expiry, self._expiry = self._expiry, None
        if expiry is not None:
            expiry.cancel()

    def __enter__(self) -> TypedSubscriber[M]:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.undeclare()
