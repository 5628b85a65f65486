"""The simulator's command pacing: intervals between a robot's commands in 5 ms bins."""

from __future__ import annotations

import pytest

from services.simulator import pacing
from services.simulator.pacing import BIN_MS, CommandPacing


def test_percentiles_come_from_the_intervals_and_a_pause_is_no_interval(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    clock = iter([0.0, 0.1, 0.2, 0.3, 0.5, 10.0, 10.1])
    monkeypatch.setattr(pacing.time, "perf_counter", lambda: next(clock))
    paced = CommandPacing()
    assert paced.percentile_ms(0.5) is None
    for _ in range(5):
        paced.on_command()  # intervals 0.1, 0.1, 0.1, 0.2 s
    paced.pause()  # the mission ended: the next command starts again
    paced.on_command()
    paced.on_command()  # 0.1 s
    assert paced.percentile_ms(0.5) == 100 + BIN_MS
    assert paced.percentile_ms(0.99) == 200 + BIN_MS
