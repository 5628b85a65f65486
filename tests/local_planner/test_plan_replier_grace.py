"""A plan answer that overtakes its replier's liveliness token still counts
(services/local_planner/plan_queries.py, ``REPLIER_GRACE_S``).

Here a real session answers ``{ns}/plan`` and declares the global planner's token only
after it has answered; a session that never holds it is still refused; and a query whose
time runs out (Zenoh's own "Timeout" reply, from the hub here) is no answer and no
stranger's either: a CPU-saturated 32-robot fleet logged its timed-out first plans as
"ignored an answer to plan r04:m0:p0 from a session that is not the global planner".
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import pytest
import zenoh

from common.bus import TokenHolders, declare_alive, open_local_hub, unique_namespace
from common.bus.session import open_unwatched_session
from common.messages import PlanRequest, PlanResultMsg, decode, encode
from common.topics import Topics
from services.local_planner import plan_queries
from services.local_planner.plan_queries import query_plan

TOKEN_LATE_S = 0.1
WAIT_S = 30.0
REAL = "r:m0:p0"


def _result(request: PlanRequest, via: tuple[int, int]) -> PlanResultMsg:
    path = [request.start, via, request.goal]
    return PlanResultMsg(
        request_id=request.request_id, algorithm=request.algorithm, path=path, length=2.0,
        pruned_path=path, pruned_length=2.0, turning_points=1, convergence_iteration=None,
        runtime_s=0.0,
    )  # fmt: skip


GENUINE, STRANGERS = (5, 5), (9, 9)
"""The cell each answerer routes through: which answer was taken."""


@pytest.mark.parametrize("case", ["late_token", "stranger_only", "stranger_first"])
def test_an_answer_before_its_token_counts_and_a_strangers_never_does(
    case: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``late_token``: the only answer comes before its session's token: taken.
    ``stranger_only``: a session that never holds the token: refused.
    ``stranger_first``: a stranger answers at once, the global planner 0.2 s later: the
    global planner's answer, without the stranger's answer first waiting out its grace."""
    # A busy machine may take longer than the service's 1 s to carry a token: the test
    # asks whether a late token is waited for at all, not how fast tokens travel.
    monkeypatch.setattr(plan_queries, "REPLIER_GRACE_S", 0.5 if case == "stranger_only" else WAIT_S)
    with open_local_hub(namespace=unique_namespace("replier-grace")) as hub:
        topics = Topics(hub.bus.namespace)
        asker = open_unwatched_session(hub.bus.client_options())
        answerer = open_unwatched_session(hub.bus.client_options())
        stranger = open_unwatched_session(hub.bus.client_options())
        planners = TokenHolders(asker, topics, "global_planner")
        presences = []

        def declare_token() -> None:
            presences.append(declare_alive(answerer, topics, "global_planner"))

        def answer(via: tuple[int, int], delay_s: float) -> Callable[[zenoh.Query], None]:
            def on_query(query: zenoh.Query) -> None:
                with query:
                    assert query.payload is not None
                    request = decode(query.payload.to_bytes(), PlanRequest)
                    if request.request_id == REAL:
                        time.sleep(delay_s)
                    query.reply(topics.plan, encode(_result(request, via)))
                if case == "late_token" and request.request_id == REAL:
                    threading.Timer(TOKEN_LATE_S, declare_token).start()  # after the answer

            return on_query

        if case == "stranger_first":
            declare_token()
            assert planners.wait(WAIT_S)
        genuine = case != "stranger_only"
        queryables = [
            (answerer if genuine else stranger).declare_queryable(
                topics.plan, answer(GENUINE if genuine else STRANGERS, 0.2), complete=True
            )
        ]
        if case == "stranger_first":
            queryables.append(
                stranger.declare_queryable(topics.plan, answer(STRANGERS, 0.0), complete=True)
            )
        try:
            warm_up = PlanRequest(request_id="warm-up", algorithm="astar", start=(0, 0),
                                  goal=(0, 1))  # fmt: skip
            deadline = time.monotonic() + WAIT_S  # until the hub routes queries to them
            while (
                len(_answers(asker, topics, warm_up)) < len(queryables)
                and time.monotonic() < deadline
            ):
                pass
            assert len(_answers(asker, topics, warm_up)) == len(queryables), "never reached"
            request = PlanRequest(request_id=REAL, algorithm="astar", start=(0, 0),
                                  goal=(0, 1))  # fmt: skip
            began = time.monotonic()
            reply = query_plan(asker, topics, request, timeout_s=WAIT_S, planners=planners)
            took_s = time.monotonic() - began
        finally:
            for queryable in queryables:
                queryable.undeclare()
            for presence in presences:
                presence.undeclare()
            planners.undeclare()
            for session in (stranger, answerer, asker):
                session.close()
    if case == "stranger_only":
        assert reply is None
    else:
        assert isinstance(reply, PlanResultMsg) and reply.request_id == REAL
        assert tuple(reply.path[1]) == GENUINE
    if case == "stranger_first":  # the stranger's answer did not wait out its 30 s grace
        assert took_s < WAIT_S / 2, took_s


def _answers(session: zenoh.Session, topics: Topics, request: PlanRequest) -> list[zenoh.Reply]:
    """Every answer to ``request`` within 1 s, from whoever answers."""
    replies = session.get(
        topics.plan,
        payload=encode(request),
        timeout=1.0,
        target=zenoh.QueryTarget.ALL,
        consolidation=zenoh.ConsolidationMode.NONE,
    )
    return [reply for reply in replies if reply.ok is not None]


def test_a_query_whose_time_runs_out_is_no_answer_and_no_strangers(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """The global planner holds the query past the timeout (a fleet's burst of first
    plans): None, at the timeout, and nothing refused as a stranger's."""
    timeout_s = 0.5
    with open_local_hub(namespace=unique_namespace("replier-timeout")) as hub:
        topics = Topics(hub.bus.namespace)
        asker = open_unwatched_session(hub.bus.client_options())
        planner = open_unwatched_session(hub.bus.client_options())
        planners = TokenHolders(asker, topics, "global_planner")
        presence = declare_alive(planner, topics, "global_planner")
        asked = threading.Event()
        stamped = threading.Event()
        """A query saying how long its asker listens reached the planner."""
        held: list[zenoh.Query] = []  # kept open, never answered, until the end

        def on_query(query: zenoh.Query) -> None:
            held.append(query)
            if query.payload is not None:
                said_s = decode(query.payload.to_bytes(), PlanRequest).timeout_s
                if said_s == timeout_s:
                    stamped.set()
            asked.set()

        queryable = planner.declare_queryable(topics.plan, on_query, complete=False)
        try:
            assert planners.wait(WAIT_S)
            request = PlanRequest(request_id=REAL, algorithm="astar", start=(0, 0),
                                  goal=(0, 1))  # fmt: skip
            deadline = time.monotonic() + WAIT_S
            while not asked.is_set() and time.monotonic() < deadline:  # until routed
                list(asker.get(topics.plan, payload=encode(request), timeout=timeout_s))
            assert asked.is_set(), "the query never reached the planner"
            refused: list[str] = []
            replies = asker.get(topics.plan, payload=encode(request), timeout=timeout_s)
            taken = list(
                plan_queries.trusted_replies(replies, planners, lambda: refused.append("x"))
            )
            assert not stamped.is_set()  # the routing loop's asks say nothing
            with caplog.at_level("WARNING", logger="antnav.local_planner"):
                reply = query_plan(asker, topics, request, timeout_s=timeout_s,
                                   planners=planners)  # fmt: skip
            assert stamped.wait(WAIT_S), "the planner was not told how long the asker listens"
        finally:
            queryable.undeclare()
            for query in held:
                query.drop()
            presence.undeclare()
            planners.undeclare()
            for session in (planner, asker):
                session.close()
    assert reply is None
    assert taken == [] and refused == []
    assert not [r for r in caplog.records if "not the global planner" in r.getMessage()]
