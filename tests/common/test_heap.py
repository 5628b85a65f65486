"""A service's heap: frozen after start-up, so full collections walk only what came since."""

from __future__ import annotations

import subprocess
import sys
import textwrap


def run_child(code: str) -> str:
    """Run ``code`` in a fresh interpreter (freezing is for the whole process) and return
    its stdout."""
    done = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    return done.stdout.strip()


def test_a_frozen_heap_leaves_the_collector_only_what_came_after() -> None:
    out = run_child(
        """
        import gc
        import numpy, zenoh  # what a service holds: many tracked objects
        from common.heap import freeze_startup_heap
        held = [[i] for i in range(50_000)]  # lists are always tracked
        before = len(gc.get_objects())
        frozen = freeze_startup_heap()
        print(before, frozen, len(gc.get_objects()))
        """
    )
    before, frozen, after = map(int, out.split())
    assert frozen >= 50_000 and before >= 50_000
    assert after < before / 20  # the full collection no longer walks start-up's objects


def test_full_collections_after_the_freeze_are_counted_and_timed() -> None:
    out = run_child(
        """
        import gc
        from common.heap import collection_counters, freeze_startup_heap
        print(collection_counters()["gc_full_collections"])
        freeze_startup_heap()  # its own collection is start-up's: not counted
        print(collection_counters()["gc_full_collections"])
        gc.collect(0)  # a young collection: not a full one
        gc.collect()
        gc.collect()
        counters = collection_counters()
        print(counters["gc_full_collections"], counters["gc_longest_full_ms"] >= 0)
        """
    )
    assert out.splitlines() == ["0", "0", "2 True"]
