"""A plan answer that overtakes its replier's liveliness token still counts
(services/local_planner/plan_queries.py, ``REPLIER_GRACE_S``).

In a CPU-saturated 32-robot realtime fleet a local planner logged "ignored an answer to
plan r04:m0:p0 from a session that is not the global planner" and lost its first plan
(10 s) to that race.  Here a real session answers ``{ns}/plan`` and declares the global
planner's token only after it has answered; a session that never holds it is still
refused.
"""

from __future__ import annotations

import threading
import time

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


@pytest.mark.parametrize("holds_token", [True, False])
def test_an_answer_before_its_token_counts_and_a_strangers_does_not(
    holds_token: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A busy machine may take longer than the service's 1 s to carry a token: the test
    # asks whether a late token is waited for at all, not how fast tokens travel.
    monkeypatch.setattr(plan_queries, "REPLIER_GRACE_S", WAIT_S if holds_token else 0.5)
    with open_local_hub(namespace=unique_namespace("replier-grace")) as hub:
        topics = Topics(hub.bus.namespace)
        asker = open_unwatched_session(hub.bus.client_options())
        answerer = open_unwatched_session(hub.bus.client_options())
        planners = TokenHolders(asker, topics, "global_planner")
        presences = []

        def declare_token() -> None:
            presences.append(declare_alive(answerer, topics, "global_planner"))

        def on_query(query: zenoh.Query) -> None:
            with query:
                assert query.payload is not None
                request = decode(query.payload.to_bytes(), PlanRequest)
                result = PlanResultMsg(
                    request_id=request.request_id, algorithm=request.algorithm,
                    path=[request.start, request.goal], length=1.0,
                    pruned_path=[request.start, request.goal], pruned_length=1.0,
                    turning_points=0, convergence_iteration=None, runtime_s=0.0,
                )  # fmt: skip
                query.reply(topics.plan, encode(result))
            if holds_token and request.request_id == REAL:  # the token goes after the answer
                threading.Timer(TOKEN_LATE_S, declare_token).start()

        queryable = answerer.declare_queryable(topics.plan, on_query, complete=True)
        try:
            warm_up = PlanRequest(request_id="warm-up", algorithm="astar", start=(0, 0),
                                  goal=(0, 1))  # fmt: skip
            deadline = time.monotonic() + WAIT_S  # until the hub routes queries to it
            while query_plan(asker, topics, warm_up, timeout_s=1.0) is None:
                assert time.monotonic() < deadline, "the answering session was never reached"
            request = PlanRequest(request_id=REAL, algorithm="astar", start=(0, 0),
                                  goal=(0, 1))  # fmt: skip
            reply = query_plan(asker, topics, request, timeout_s=WAIT_S, planners=planners)
        finally:
            queryable.undeclare()
            for presence in presences:
                presence.undeclare()
            planners.undeclare()
            answerer.close()
            asker.close()
    if holds_token:
        assert isinstance(reply, PlanResultMsg) and reply.request_id == REAL
    else:
        assert reply is None
