"""Cooperation (issue 11 item 4): robots predict each other from their announced trajectories."""

from __future__ import annotations

import math

import numpy as np
import pytest

from common.messages import LocalPlan, Time
from common.obstacles import MovingObstacleEstimate
from services.local_planner.behaviours.cooperation import PeerPlan, PeerPlans, announced_rows
from services.local_planner.config import PlannerConfig
from services.local_planner.config.navigator_sections import CooperationConfig
from services.local_planner.kernels import moving_clearance_m
from services.local_planner.rollout import MOVING_COLUMNS
from services.local_planner.rollout_reference import _moving_clearance_reference

STEP_S = 0.1


def straight_plan(tick: int, x0: float, v: float, n: int = 31, radius: float = 0.2) -> LocalPlan:
    """Poses of a robot driving +x at ``v`` from (x0, 5), stamped at tick ``tick``."""
    stamp = Time(sec=tick // 10, nsec=(tick % 10) * 100_000_000)
    poses = [(x0 + v * STEP_S * k, 5.0, 0.0) for k in range(n)]
    return LocalPlan(stamp=stamp, tick=tick, poses=poses, admissible=1, samples=1,
                     step_s=STEP_S, radius_m=radius)  # fmt: skip


def peer(msg: LocalPlan, priority: int = 0) -> PeerPlan:
    return PeerPlan("a", priority, msg.tick, msg.stamp.sec + msg.stamp.nsec * 1e-9,
                    np.array(msg.poses), msg.step_s, msg.radius_m)  # fmt: skip


def clearance(rows: np.ndarray, x: float, y: float, t: float) -> float:
    return float(moving_clearance_m(x, y, t, np.ascontiguousarray(rows)))


def test_a_leg_holds_only_between_its_times_in_the_kernel_and_its_reference() -> None:
    # A disc of 0.2 m at (0, 0) moving +x at 1 m/s, predicted only for t in [1, 2].
    row = np.array([[0.0, 0.0, 1.0, 0.0, 0.0, 0.2, 2.0, 1.0]])
    assert row.shape[1] == MOVING_COLUMNS
    for t, expected in ((0.5, math.inf), (1.5, 0.0), (2.5, math.inf)):
        assert clearance(row, 1.5, 0.0, t) == expected
        assert _moving_clearance_reference(1.5, 0.0, t, row) == expected
    assert clearance(row, 1.5, 1.0, 1.5) == pytest.approx(0.8)
    assert _moving_clearance_reference(1.5, 1.0, 1.5, row) == pytest.approx(0.8)


def test_the_announced_route_is_where_the_robot_said_it_would_be_when_it_said() -> None:
    plan = peer(straight_plan(tick=10, x0=2.0, v=0.5))  # stamped 1.0 s
    rows = announced_rows(plan, now_s=1.1, size_m=0.2, decel_mps2=0.0)  # no braking rows
    for k in (1, 5, 17, 30):  # pose k is at 1.0 + 0.1 k s, i.e. 0.1 (k - 1) s from now
        x = 2.0 + 0.05 * k
        assert clearance(rows, x, 5.0, 0.1 * (k - 1)) == 0.0
        assert clearance(rows, x, 5.0 + 0.5, 0.1 * (k - 1)) == pytest.approx(0.3)
    # Past the announcement it goes on at its last velocity.
    assert clearance(rows, 2.0 + 0.05 * 30 + 0.5, 5.0, 0.1 * 29 + 1.0) == pytest.approx(0.0)


def test_a_robot_that_may_brake_now_is_also_predicted_standing_where_it_would_stop() -> None:
    plan = peer(straight_plan(tick=0, x0=0.0, v=1.0))
    rows = announced_rows(plan, now_s=0.0, size_m=0.2, decel_mps2=0.5)
    stop_x = 1.0**2 / (2 * 0.5)  # 1 m
    # Long after it would have stopped it is still there (standing), besides its route.
    assert clearance(rows, stop_x, 5.0, 10.0) == 0.0
    assert clearance(rows, stop_x + 0.5, 5.0, 10.0) == pytest.approx(0.3)
    # Half-way through braking (1 s): 0.75 m along, within a leg's chord.
    assert clearance(rows, 0.75, 5.0, 1.0) <= 0.01


def test_only_fresh_announcements_of_earlier_ticks_of_fleet_members_are_used() -> None:
    peers = PeerPlans(CooperationConfig(), "b", ("a", "b"), 0.5, STEP_S)
    peers.on_plan("a", straight_plan(tick=10, x0=0.0, v=0.5))
    peers.on_plan("a", straight_plan(tick=11, x0=0.05, v=0.5))
    peers.on_plan("stranger", straight_plan(tick=10, x0=0.0, v=0.5))
    peers.on_plan("b", straight_plan(tick=10, x0=0.0, v=0.5))  # its own echo
    assert peers.ignored == 2 and peers.received == 2
    plan = peers.latest_before("a", 11)
    assert plan is not None and plan.tick == 10  # the plan of tick 11 is not used at tick 11
    assert peers.predict(1.1, 11, []).peers == ("a",)
    assert peers.predict(5.0, 50, []).peers == ()  # 3.9 s old: stale
    peers.forget()
    assert peers.predict(1.1, 11, []).peers == ()


def test_a_sensed_disc_where_an_announced_robot_is_becomes_that_robot() -> None:
    peers = PeerPlans(CooperationConfig(), "b", ("a", "b"), 0.5, STEP_S)
    peers.on_plan("a", straight_plan(tick=10, x0=2.0, v=0.5))
    there = MovingObstacleEstimate(7, 2.05, 5.0, 0.5, 0.0, "disc", 0.2)
    elsewhere = MovingObstacleEstimate(8, 9.0, 1.0, 0.0, 0.0, "disc", 0.2)
    prediction = peers.predict(1.1, 11, [there, elsewhere])
    assert prediction.moving == [elsewhere]
    assert prediction.rows.shape[1] == MOVING_COLUMNS and prediction.rows.shape[0] > 30


def test_a_robot_keeps_more_distance_from_one_of_higher_priority_only() -> None:
    config = CooperationConfig(priority_margin_m=0.25)
    low = PeerPlans(config, "b", ("a", "b"), 0.5, STEP_S)  # a before b: a has right of way
    high = PeerPlans(config, "a", ("a", "b"), 0.5, STEP_S)
    low.on_plan("a", straight_plan(tick=10, x0=2.0, v=0.0))
    high.on_plan("b", straight_plan(tick=10, x0=2.0, v=0.0))
    seen_by_low = low.predict(1.1, 11, []).rows
    seen_by_high = high.predict(1.1, 11, []).rows
    assert clearance(seen_by_low, 3.0, 5.0, 0.0) == pytest.approx(1.0 - 0.2 - 0.25)
    assert clearance(seen_by_high, 3.0, 5.0, 0.0) == pytest.approx(1.0 - 0.2)


def test_far_peers_and_a_switched_off_cooperation_give_no_rows() -> None:
    peers = PeerPlans(CooperationConfig(), "b", ("a", "b"), 0.5, STEP_S)
    peers.on_plan("a", straight_plan(tick=10, x0=2.0, v=0.5))
    assert peers.predict(1.1, 11, [], near=(50.0, 50.0, 8.0)).peers == ()
    assert peers.predict(1.1, 11, [], near=(2.0, 6.0, 8.0)).peers == ("a",)
    off = PeerPlans(CooperationConfig(enabled=False), "b", ("a", "b"), 0.5, STEP_S)
    off.on_plan("a", straight_plan(tick=10, x0=2.0, v=0.5))
    sensed = [MovingObstacleEstimate(7, 2.05, 5.0, 0.5, 0.0, "disc", 0.2)]
    prediction = off.predict(1.1, 11, sensed)
    assert prediction.moving == sensed and prediction.rows.shape == (0, MOVING_COLUMNS)
    assert not PeerPlans(CooperationConfig(), "a", ("a",), 0.5, STEP_S).enabled
    assert PlannerConfig.improved().without("cooperation").navigator.cooperation.enabled is False


def test_the_lower_robot_gives_way_back_along_its_track_and_the_higher_one_does_not() -> None:
    from common.robot import Pose
    from services.local_planner.behaviours.cooperation import PeerPrediction
    from services.local_planner.behaviours.yielding import Yielding

    config = CooperationConfig(yield_s=4.0, yield_distance_m=1.0)
    empty = np.empty((0, MOVING_COLUMNS))
    higher_ahead = PeerPrediction([], empty, ("a",), ((3.0, 5.0),))
    nobody_higher = PeerPrediction([], empty, ("c",), ())
    lower = Yielding(config)
    for k in range(9):  # driving +x from (0, 5) to (2, 5)
        lower.remember(Pose(0.25 * k, 5.0, 0.0))
    here = Pose(2.0, 5.0, 0.0)
    assert not Yielding(config).start(here, 10.0, higher_ahead)  # no track yet: nowhere to go
    assert not lower.start(here, 10.0, nobody_higher)
    assert lower.start(here, 10.0, higher_ahead) and lower.yields == 1
    target = lower.target(here, 10.5, 0.3)
    assert target is not None and target[0] <= 1.0 + 1e-9  # back, away from the robot at x = 3
    assert lower.target(here, 14.1, 0.3) is None  # the 4 s are over: its path again
    off = Yielding(CooperationConfig(yield_s=0.0))
    off.remember(Pose(0.0, 5.0, 0.0))
    assert not off.start(here, 10.0, higher_ahead)


def test_a_door_crossed_both_ways_by_the_traditional_dwa_is_unlocked_by_giving_way() -> None:
    from antnav.fleet_mission import run_fleet_in_process
    from sim.scenario import SCENARIO_DIR, load_scenario

    scenario = load_scenario(SCENARIO_DIR / "fleet" / "fleet-doorway-both-ways.toml")
    run = run_fleet_in_process(scenario, "traditional", 0, wire=False)
    assert all(r.outcome.reached for r in run.robots), [r.outcome.reason for r in run.robots]
    assert all(r.collided_with is None for r in run.robots)
    yields = {r.name: r.navigator.yielding.yields for r in run.robots if r.navigator}
    assert sum(yields.values()) >= 1 and yields["w1"] == 0  # w1 is first: it never yields


def test_a_robot_parked_in_a_passage_is_passed_on_the_side_with_room() -> None:
    from common.map_formats.text_grid import parse_text_grid
    from common.robot import Pose
    from services.local_planner.behaviours.detour import Detour
    from services.local_planner.distance_field import ClearanceField, build_clearance_field

    def field(gap: str) -> ClearanceField:  # a wall across y in [3, 5] with a gap, 1 m cells
        rows = [".....", ".....", gap, gap, ".....", ".....", "....."]
        return build_clearance_field(parse_text_grid("\n".join(rows), "gap", 1.0), 2.0)

    # Going north (+y) through the gap x in [1, 3]; a robot parked in its west half.
    parked = MovingObstacleEstimate(31, 1.8, 4.0, 0.0, 0.0, "disc", 0.25)
    here = Pose(1.4, 3.4, math.pi / 2)
    detour = Detour(CooperationConfig(), 10.0)
    wide = field("#..##")
    assert detour.start(here, 5.0, (1.5, 6.5), [parked], wide, 0.35) and detour.detours == 1
    assert all(x > 2.0 for x, _ in detour.points[-2:])  # east of it: the west side is the wall
    assert detour.points[-1][1] > parked.y > detour.points[-2][1]  # beside it, back to beyond
    far = MovingObstacleEstimate(32, 40.0, 40.0, 0.0, 0.0, "disc", 0.25)
    assert not Detour(CooperationConfig(), 10.0).start(here, 5.0, (1.5, 6.5), [far], wide, 0.35)
    narrow = field("#.###")  # a one-cell gap: no room on either side of a robot in it
    parked_in_it = MovingObstacleEstimate(31, 1.5, 4.0, 0.0, 0.0, "disc", 0.25)
    assert not Detour(CooperationConfig(), 10.0).start(
        Pose(1.5, 3.2, math.pi / 2), 5.0, (1.5, 6.5), [parked_in_it], narrow, 0.35
    )


def test_a_detour_is_driven_point_by_point_and_then_asks_for_a_plan_from_beyond() -> None:
    from common.map_formats.text_grid import parse_text_grid
    from common.robot import Pose
    from services.local_planner.behaviours.detour import Detour
    from services.local_planner.distance_field import build_clearance_field

    # The room repro: a robot parked at (6.26, 1.45), this one wedged at its margin
    # south-east of it, its sub-goal (4.5, 1.5) straight behind it.
    room = ["." * 14] * 3 + [".....####....."] + ["." * 14] * 3
    field = build_clearance_field(parse_text_grid("\n".join(room), "room", 1.0), 2.0)
    parked = MovingObstacleEstimate(1, 6.26, 1.45, 0.0, 0.0, "disc", 0.25)
    here = Pose(6.79, 1.18, math.radians(-176.0))
    detour = Detour(CooperationConfig(), 10.0)
    assert detour.start(here, 0.0, (4.5, 1.5), [parked], field, 0.35)
    assert all(y < parked.y - 0.5 for _, y in detour.points)  # its own (south) side
    first = detour.target(here, 1.0, 0.3)
    assert first is not None and not detour.over()
    for x, y in list(detour.points):
        assert detour.target(Pose(x, y, 0.0), 2.0, 0.3) != (x, y)  # reached: the next one
    assert detour.target(Pose(4.9, 1.0, 0.0), 3.0, 0.3) is None and detour.over()
    assert not detour.over()  # once
    assert detour.start(here, 10.0, (4.5, 1.5), [parked], field, 0.35)
    assert detour.target(here, 30.0, 0.3) is None and detour.over()  # the leg's time ran out


def test_a_lockstep_planner_waits_for_the_plans_of_the_robots_still_announcing() -> None:
    import threading

    peers = PeerPlans(CooperationConfig(), "c", ("a", "b", "c"), 0.5, STEP_S)
    peers.on_plan("a", straight_plan(tick=4, x0=0.0, v=0.5))
    peers.on_plan("b", straight_plan(tick=3, x0=5.0, v=0.5))  # b stops announcing at 3
    assert not peers.wait_for_tick(4, 0.05)  # b announced 3, not 4: waited for, once
    assert not peers.wait_for_tick(5, 0.05)  # a announced 4, not 5 yet; b no more
    later = threading.Timer(0.05, peers.on_plan, ("a", straight_plan(tick=5, x0=0.1, v=0.5)))
    later.start()
    assert peers.wait_for_tick(5, 30.0)
    later.join()
