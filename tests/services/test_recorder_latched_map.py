"""One copy of the latched map in a recording, whether it came live, as the start-up
query's reply, or both (services/recorder/latched_map.py).

The race it closes: started beside the map server, the recorder got the first map
live *and* as its query's answer, so ``antnav inspect`` counted two maps (a fresh-clone
``make test`` failed on it in tests/integration/test_security.py).  Here both orders
are forced with a real recorder process: the test plays the map server.
"""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest
import zenoh

from common.bus import open_local_hub, unique_namespace, wait_for_services
from common.grid import OccupancyGrid
from common.messages import encode, map_to_msg
from common.recording import inspect_recording, iter_recorded
from services.recorder.latched_map import LatchedMapGate
from tests.services.test_recorder import STARTUP_TIMEOUT_S, _start_recorder, _Statuses, _stop

WAIT_S = 60.0


def _gate_run(events: list[tuple[str, bytes]]) -> list[bytes]:
    gate, offered = LatchedMapGate(), list[bytes]()
    for source, payload in events:
        getattr(gate, source)(payload, lambda p=payload: offered.append(p))
    return offered


@pytest.mark.parametrize(
    ("events", "kept"),
    [
        ([("reply", b"A"), ("live", b"A")], [b"A"]),
        ([("live", b"A"), ("reply", b"A")], [b"A"]),
        ([("live", b"B"), ("reply", b"A")], [b"B"]),  # never step back to an older reply
        ([("reply", b"A"), ("live", b"B")], [b"A", b"B"]),
        ([("reply", b"A"), ("live", b"A"), ("live", b"A")], [b"A", b"A"]),  # only one repeat
        ([("live", b"A"), ("live", b"A")], [b"A", b"A"]),  # no reply: every live map
        ([("reply", b"A")], [b"A"]),
    ],
)
def test_the_gate_keeps_one_copy_of_the_replied_map_and_every_later_one(
    events: list[tuple[str, bytes]], kept: list[bytes]
) -> None:
    assert _gate_run(events) == kept


def _maps(revisions: int) -> list[bytes]:
    grid = OccupancyGrid(np.eye(5, dtype=bool), cell_size_m=0.5)
    return [encode(map_to_msg(grid, revision=r)) for r in range(revisions)]


@pytest.mark.parametrize("order", ["live-then-reply", "reply-then-live"])
def test_a_map_that_arrives_live_and_as_the_reply_is_recorded_once(
    tmp_path: Path, order: str
) -> None:
    output = tmp_path / "run.mcap"
    first, second = _maps(2)
    with open_local_hub(namespace=unique_namespace("recorder-latched")) as hub:
        topics, session = hub.bus.topics, hub.session
        published_first = threading.Event()

        def on_query(query: zenoh.Query) -> None:
            with query:
                if order == "live-then-reply":  # the live map overtakes the answer
                    session.put(topics.map, first)
                    published_first.set()
                query.reply(topics.map, first)

        queryable = session.declare_queryable(topics.map, on_query, complete=True)
        statuses = _Statuses(session, topics)
        recorder = _start_recorder(output, hub.bus.cli_args())
        try:
            wait_for_services(session, topics, ["recorder"], STARTUP_TIMEOUT_S)
            if order == "reply-then-live":
                assert statuses.wait_for(
                    lambda s: s.counters.get(f"recorded:{topics.map}", 0) >= 1, WAIT_S
                ), statuses.seen[-1:]
                session.put(topics.map, first)  # the same message, now live
            else:
                assert published_first.wait(WAIT_S)
            session.put(topics.map, second)  # a change: always recorded
            settled = statuses.wait_for(
                lambda s: (
                    s.counters.get("map_duplicates_skipped", 0) == 1
                    and s.counters.get(f"recorded:{topics.map}", 0) == 2
                ),
                WAIT_S,
            )
        finally:
            stderr = _stop(recorder)
            queryable.undeclare()
        final = statuses.last.counters
        statuses.close()
    assert settled, final
    assert recorder.returncode == 0, stderr
    assert inspect_recording(output).counts()[topics.map] == 2
    recorded = [m.payload for m in iter_recorded(output, [topics.map])]
    assert recorded == [first, second]
