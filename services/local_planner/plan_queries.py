"""The local planner's two queries: a plan from ``{ns}/plan``, the latched map from ``{ns}/map``."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterable, Iterator

import msgspec
import zenoh

from common.bus import TokenHolders
from common.messages import (
    MapMsg,
    MessageError,
    PlanError,
    PlanRequest,
    PlanResultMsg,
    decode,
    encode,
)
from common.qos import QUERY_QOS
from common.topics import Topics
from services.local_planner.plan_requests import PERMANENT_PLAN_ERRORS, PlanReply

log = logging.getLogger("antnav.local_planner")

ZENOH_TIMEOUT = b"Timeout"
"""The payload of the error reply Zenoh gives a query whose time ran out."""
REPLIER_GRACE_S = 1.0
"""How long after it came an answer from a session whose token is not known yet may
still count, once it is (a token and a reply travel apart).  Added for the first plans
a CPU-saturated 32-robot fleet lost with "not the global planner"; those were Zenoh's own
timeouts (see :func:`trusted_replies`), but a reply can overtake its replier's token."""


def trusted_replies(
    replies: Iterable[zenoh.Reply],
    holders: TokenHolders | None,
    refused: Callable[[], None] = lambda: None,
) -> Iterator[zenoh.Reply]:
    """The replies from holders of the token (all with ``holders`` None), as they come.

    A reply whose replier's token is not known yet is set aside, not waited for (a
    stranger's answer must not hold back the real one), and given once the replies
    ended if its token came within :data:`REPLIER_GRACE_S` of its arrival; else
    ``refused()``.  Zenoh's own end of a query whose time ran out — an error reply
    ``Timeout`` from the asking session (no replier) or from the router on the way (the
    hub's id) — is nobody's answer: skipped, not refused (so is a stranger's error reply
    ``Timeout``: no answer either, only not counted).  (It was taken for a
    stranger's: a 32-robot fleet's burst of first plans outlasted the 10 s timeout and
    the log blamed "a session that is not the global planner".)
    """
    waiting: list[tuple[float, zenoh.Reply]] = []
    for reply in replies:
        if _timed_out(reply):
            continue
        if holders is None or holders.replied(reply):
            yield reply
        else:
            waiting.append((time.monotonic() + REPLIER_GRACE_S, reply))
    for deadline, reply in waiting:
        assert holders is not None
        if holders.replied(reply, max(0.0, deadline - time.monotonic())):
            yield reply
        else:
            refused()


def _timed_out(reply: zenoh.Reply) -> bool:
    """Whether ``reply`` is Zenoh's "Timeout" error (a global planner's errors are
    PlanError JSON, never this)."""
    return reply.err is not None and reply.err.payload.to_bytes() == ZENOH_TIMEOUT


def query_plan(
    session: zenoh.Session,
    topics: Topics,
    request: PlanRequest,
    timeout_s: float,
    planners: TokenHolders | None = None,
) -> PlanReply:
    """Ask ``{ns}/plan``; the PlanResultMsg or PlanError answering ``request``, else None.

    With ``planners``, only a reply from a holder of the global planner's token counts (any
    of them: several replicas may hold it).  Every replica is asked (``ALL``; each answers
    only its share, :mod:`services.global_planner.replicas`) and replies come as they arrive
    (no consolidation), so the first one is taken without waiting for the other replicas.
    The request says ``timeout_s`` (unless it already does): a global planner whose
    workers reach it only after that drops it unplanned.
    """
    if request.timeout_s == 0.0:  # say how long this query is listened to
        request = msgspec.structs.replace(request, timeout_s=timeout_s)
    replies = session.get(
        topics.plan,
        payload=encode(request),
        target=zenoh.QueryTarget.ALL,
        consolidation=zenoh.ConsolidationMode.NONE,
        timeout=timeout_s,
        congestion_control=QUERY_QOS.congestion_control,
        priority=QUERY_QOS.priority,
        express=QUERY_QOS.express,
    )

    def refused() -> None:
        log.warning("ignored an answer to plan %s from a session that is not the "
                    "global planner", request.request_id)  # fmt: skip

    for reply in trusted_replies(replies, planners, refused):
        try:
            if reply.ok is not None:
                result = decode(reply.ok.payload.to_bytes(), PlanResultMsg)
                if result.request_id == request.request_id:
                    return result
            elif reply.err is not None:
                error = decode(reply.err.payload.to_bytes(), PlanError)
                if error.request_id in (request.request_id, ""):
                    return error
        except MessageError as err:
            log.warning("unreadable answer to plan request %s: %s", request.request_id, err)
    return None


def fetch_map(
    session: zenoh.Session,
    topics: Topics,
    timeout_s: float,
    servers: TokenHolders | None = None,
) -> MapMsg | None:
    """The latched map from ``{ns}/map``'s queryable, or None when nobody answered.

    With ``servers``, only a reply from a holder of the map server's token counts.
    """
    for reply in trusted_replies(session.get(topics.map, timeout=timeout_s), servers):
        if reply.ok is None:
            continue
        try:
            return decode(reply.ok.payload.to_bytes(), MapMsg)
        except MessageError as err:
            log.warning("unreadable map reply: %s", err)
    return None


def is_permanent(reply: PlanReply) -> bool:
    """Whether ``reply`` is an error that asking the same again cannot escape."""
    return isinstance(reply, PlanError) and reply.code in PERMANENT_PLAN_ERRORS


__all__ = ["REPLIER_GRACE_S", "fetch_map", "is_permanent", "query_plan", "trusted_replies"]
