"""The recording's log time follows the simulation's clock (services/recorder/sim_clock.py)."""

from __future__ import annotations

from common.messages import ClockTick, Time, encode
from services.recorder.sim_clock import SimulationClock

CLOCK = "antnav/clock"
ODOM = "antnav/robot/odom"
WALL = 1_700_000_000_000_000_000


def tick(k: int, seconds: float) -> bytes:
    return encode(ClockTick(stamp=Time.from_seconds(seconds), tick=k, mode="lockstep"))


def test_a_fast_lockstep_run_is_logged_at_the_robots_speed() -> None:
    clock = SimulationClock(CLOCK)
    assert clock.log_ns(ODOM, b"{}", WALL - 5) == WALL - 5  # before any tick: the wall clock
    logged = []
    for k in range(5):  # 0.1 s of simulated time every 10 ms of wall time
        wall = WALL + k * 10_000_000
        logged.append(clock.log_ns(CLOCK, tick(k, 0.1 * k), wall))
        assert clock.log_ns(ODOM, b"{}", wall + 1) == logged[-1]  # between ticks: the tick's
    assert [t - logged[0] for t in logged] == [
        0,
        100_000_000,
        200_000_000,
        300_000_000,
        400_000_000,
    ]
    assert logged[0] == WALL


def test_a_new_world_goes_on_from_the_last_log_time_and_garbage_is_no_tick() -> None:
    clock = SimulationClock(CLOCK)
    clock.log_ns(CLOCK, tick(0, 0.0), WALL)
    end = clock.log_ns(CLOCK, tick(50, 5.0), WALL + 1_000)
    assert clock.log_ns(CLOCK, b"not json", WALL + 2_000) == end
    again = clock.log_ns(CLOCK, tick(0, 0.0), WALL + 3_000)  # the next mission
    assert again == end
    assert clock.log_ns(CLOCK, tick(1, 0.1), WALL + 4_000) == end + 100_000_000


def test_a_tick_that_is_not_trusted_moves_no_clock() -> None:
    """A stranger's ClockTick (its session holds no simulator token) is recorded, but the
    recording's timeline stays the simulator's."""
    clock = SimulationClock(CLOCK)
    start = clock.log_ns(CLOCK, tick(0, 0.0), WALL)
    forged = clock.log_ns(CLOCK, tick(9, 1e6), WALL + 1, trusted=False)
    assert forged == start
    assert clock.log_ns(CLOCK, tick(1, 0.1), WALL + 2) == start + 100_000_000
