"""The lifecycle every service shares: starting, ready, then one last stopping status."""

from __future__ import annotations

from common.bus import BusCounters, open_local_hub, unique_namespace
from common.messages import ServiceStatus
from common.service_status import StatusReporter
from tests.services.helpers import collect


def test_the_reporter_says_starting_ready_and_stopping_last_with_every_counter() -> None:
    with open_local_hub(namespace=unique_namespace("status")) as hub:
        topics = hub.bus.topics
        counters = BusCounters()
        with collect(hub.session, topics.status("tester"), ServiceStatus) as statuses:
            calls = {"n": 0}

            def extra() -> dict[str, int]:
                calls["n"] += 1
                if calls["n"] == 3:
                    raise RuntimeError("a counter that fails once")  # logged, not fatal
                return {"widgets": 7}

            with StatusReporter(hub.session, topics, "tester", counters, extra, period_s=0.05) as r:
                statuses.wait_for(lambda m: len(m) >= 1, 30.0)
                r.set_state("ready")
                statuses.wait_for(lambda m: sum(s.state == "ready" for s in m) >= 4, 30.0)
            seen = statuses.wait_for(lambda m: m[-1].state == "stopping", 30.0)
    assert seen[0].state == "starting"
    assert [s.state for s in seen].count("stopping") == 1 and seen[-1].state == "stopping"
    assert all(s.counters["widgets"] == 7 for s in seen)
    assert any(key.startswith("published:") for key in seen[-1].counters)
    assert {"gc_full_collections", "gc_longest_full_ms"} <= set(seen[-1].counters)
