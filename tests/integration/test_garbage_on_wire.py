"""Garbage on the wire: a mission runs to its goal while every key and queryable gets garbage.

The five services run as real processes on a hub of their own (as in
:mod:`tests.integration.system`), lockstep, on a short scenario.  Once the
mission has started, a separate session (:class:`tests.integration.garbage.
GarbageSender`) puts invalid payloads — random bytes, truncated messages, JSON
of the wrong type or shape, raw ``NaN`` / ``1e999``, absurd values, deeply
nested JSON, huge arrays — on every key of :mod:`common.topics` (each service's
status and liveliness keys included) and sends garbage queries to ``{ns}/plan``,
``{ns}/map`` and ``{ns}/**``.  Then the services are stopped with SIGTERM and
their final ``ServiceStatus`` counters are read.  Garbage is rejected at the
edge, so the mission is the one :func:`antnav.navigation.navigate` runs in
process, tick for tick.

What garbage does, by where it lands:

- a subscribed key (``TypedSubscriber``): rejected on decode, counted in the
  service's ``rejected:<key>``; it never reaches the service's core;
- the plan queryable: one ``reply_err`` carrying a ``PlanError`` (``bad_request``
  for an undecodable payload, counted in ``rejected:{ns}/plan``; ``bad_cell``,
  ``no_path``, ``bad_parameter``, ``too_large`` for a request that decodes but
  cannot be planned, counted in ``plan_errors:<code>``);
- the map queryable: a map query takes no payload, so a garbage one is ignored:
  the query gets the map and is counted in ``map_query_payloads_ignored``;
- the recorder: records every payload as it arrived (raw bytes, so nothing is
  lost and a recording shows the attack); one that does not decode as its
  key's type is not drawn and is counted in ``viz_failed:<key>``.  Non-JSON
  payloads on a key outside the layout are counted in ``skipped:<key>``.
"""

from __future__ import annotations

import queue
import threading
import time
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

import pytest

from antnav.launcher import Deployment
from antnav.navigate_command import load, resolve_scenario
from antnav.navigation import navigate
from common.bus import TypedSubscriber, open_local_hub, open_session, unique_namespace
from common.messages import MapMsg, MissionOutcome, Odometry, ServiceStatus, decode
from common.recording import inspect_recording, iter_recorded
from common.topics import SERVICE_NAMES, Topics
from services.recorder.core import VIZ_TYPES
from sim.scenario import load_scenario, scenario_grid
from tests.integration.garbage import GarbageReport, GarbageSender, garbage_keys, plan_error_of
from tests.integration.system import StatusWatch, _log_tails, _wait_alive

SCENARIO = "paper-30x30-dynamic"
"""The longest shipped mission (about 1100 lockstep ticks, with moving obstacles)."""
MISSION_TIMEOUT_S = 120.0
STOP_ORDER = ("local_planner", "global_planner", "map_server", "simulator")
SUBSCRIPTIONS: dict[str, tuple[str, ...]] = {
    "global_planner": ("map", "map_updates"),
    "local_planner": ("map", "sensed", "odom"),
    "simulator": ("cmd_vel", "nav_status"),
}
"""The keys each service subscribes to with a TypedSubscriber (the recorder takes all)."""
ANSWER_WITHIN_S = 10.0
"""A garbage query must be answered before the queries' 10 s timeout (an answer, not
silence); no tighter bound: the machine may be busy."""


@dataclass(frozen=True)
class GarbageRun:
    topics: Topics
    outcome: MissionOutcome
    outcome_at: float
    report: GarbageReport
    final: dict[str, ServiceStatus]
    exit_codes: dict[str, int | None]
    logs: dict[str, str]
    recording: Path


@pytest.fixture(scope="module")
def garbage_run(tmp_path_factory: pytest.TempPathFactory) -> GarbageRun:
    root = tmp_path_factory.mktemp("garbage")
    scenario_path = resolve_scenario(SCENARIO)
    scenario = load_scenario(scenario_path)
    recording = root / "garbage.mcap"
    service_args = {
        # every message drawn: each garbage payload on a drawn key is tried (viz_failed)
        "recorder": ["--output", str(recording), "--viz-rate", "0"],
        "map_server": ["--scenario", str(scenario_path)],
        "global_planner": [],
        "local_planner": ["--scenario", str(scenario_path)],
        # no --until-done: the simulator stays up until stopped, so its final counters
        # hold every payload sent, however the garbage and the mission interleave
        "simulator": ["--scenario", str(scenario_path), "--lockstep", "--deadline-s", "30"],
    }
    with open_local_hub(namespace=unique_namespace("antnav-garbage")) as hub, ExitStack() as stack:
        topics = hub.bus.topics
        deployment = Deployment.build(hub.bus.cli_args(), service_args, root / "logs")
        stack.callback(deployment.stop_all)
        outcomes: queue.Queue[tuple[float, MissionOutcome]] = queue.Queue()
        statuses = StatusWatch(topics)
        started = threading.Event()
        for key, cls, handler in (
            (topics.outcome, MissionOutcome, lambda m: outcomes.put((time.monotonic(), m))),
            (topics.all_status, ServiceStatus, statuses.add),
            (topics.odom, Odometry, lambda m: m.tick >= 1 and started.set()),
        ):
            subscriber = TypedSubscriber(hub.session, key, cls, handler)  # type: ignore[arg-type]
            stack.callback(subscriber.undeclare)
        # The recorder first, so it does not also record the map as its own query's reply.
        deployment.services["recorder"].start()
        _wait_alive(hub, deployment, ["recorder"])
        for name in SERVICE_NAMES:
            if name != "recorder":
                deployment.services[name].start()
        _wait_alive(hub, deployment, list(SERVICE_NAMES))

        session = stack.enter_context(open_session(hub.bus.client_options()))
        goal = (int(scenario.goal.cell[0]), int(scenario.goal.cell[1]))
        sender = GarbageSender(session, topics, scenario_grid(scenario), goal)
        stack.callback(sender.close)
        assert started.wait(MISSION_TIMEOUT_S), f"no mission:\n{_log_tails(deployment)}"
        report = sender.send_all()
        outcome_at, outcome = _wait_outcome(deployment, outcomes)

        exit_codes = {name: deployment.services[name].stop() for name in STOP_ORDER}
        statuses.wait(lambda: set(STOP_ORDER) <= statuses.stopping, 10.0)
        statuses.wait(lambda: statuses.recorder_caught_up(STOP_ORDER), 10.0)
        exit_codes["recorder"] = deployment.services["recorder"].stop()
        statuses.wait(lambda: "recorder" in statuses.stopping, 5.0)
        logs = {
            name: service.log_path.read_text(errors="replace")
            for name, service in deployment.services.items()
        }
    return GarbageRun(
        topics=topics,
        outcome=outcome,
        outcome_at=outcome_at,
        report=report,
        final=dict(statuses.latest),
        exit_codes=exit_codes,
        logs=logs,
        recording=recording,
    )


def _wait_outcome(
    deployment: Deployment, outcomes: queue.Queue[tuple[float, MissionOutcome]]
) -> tuple[float, MissionOutcome]:
    """The mission's outcome and when it came; fails as soon as a service dies."""
    deadline = time.monotonic() + MISSION_TIMEOUT_S
    while True:
        crashed = deployment.crashed()
        assert not crashed, f"{crashed[0].name} died:\n{_log_tails(deployment)}"
        try:
            return outcomes.get(timeout=0.2)
        except queue.Empty:
            assert time.monotonic() < deadline, f"no outcome:\n{_log_tails(deployment)}"


# --- the services stay up and the mission completes ------------------------------------------


def test_garbage_was_sent_on_every_key_while_the_mission_ran(garbage_run: GarbageRun) -> None:
    report = garbage_run.report
    during = sum(t < garbage_run.outcome_at for t in report.step_done_at) / len(report.step_done_at)
    answers = [a for _, a in report.plan_answers] + report.map_answers + report.wildcard_answers
    slowest = max(answers, key=lambda a: a.wall_s)
    print(
        f"{sum(report.sent.values())} payloads on {len(report.sent)} keys and "
        f"{len(answers)} queries (slowest: {slowest.key} {slowest.kind!r}, {slowest.wall_s:.3f} s) "
        f"in {report.wall_s:.2f} s, {during:.0%} of it before the outcome"
    )
    assert during >= 0.5, "the mission ended before most of the garbage was sent"
    assert set(report.sent) == set(garbage_keys(garbage_run.topics))
    assert all(n >= 15 for n in report.sent.values()), report.sent  # GoalCancel: 19 kinds


def test_every_service_stays_up_and_stops_cleanly(garbage_run: GarbageRun) -> None:
    assert garbage_run.exit_codes == dict.fromkeys(SERVICE_NAMES, 0), garbage_run.exit_codes
    for service in SERVICE_NAMES:
        assert garbage_run.final[service].state == "stopping", service


def test_the_mission_reaches_the_goal_exactly_as_navigate_does(garbage_run: GarbageRun) -> None:
    outcome = garbage_run.outcome
    assert outcome.reached and outcome.reason == "goal reached", outcome
    assert outcome.collisions == 0, outcome
    assert garbage_run.final["simulator"].counters["missed_ticks"] == 0
    expected = navigate(load(SCENARIO), "improved")
    assert outcome.steps == expected.steps
    assert outcome.replans == expected.replans
    assert outcome.trajectory_length_m == pytest.approx(expected.trajectory_length_m, abs=1e-9)


def test_no_service_logs_a_traceback(garbage_run: GarbageRun) -> None:
    for service, text in garbage_run.logs.items():
        if service == "recorder":
            continue  # see test_the_recorder_loses_no_payload_not_even_deeply_nested_json
        assert "Traceback" not in text, f"{service}:\n{text[-3000:]}"


# --- every rejected payload is counted --------------------------------------------------------


def test_each_subscriber_counts_every_garbage_payload_as_rejected(garbage_run: GarbageRun) -> None:
    """Undecodable: ``rejected:<key>``; well-formed but from a session that does not hold
    the sender's token (the garbage session holds none): ``foreign:<key>``.

    Garbage is published as a stranger would (no source info), and every key's congestion
    control is drop (common/qos.py): a payload the receiver's link could not take in a
    burst of multi-megabyte garbage is dropped on the way, so what arrives is at most what
    was sent.  That nothing of it got through is the mission test's business."""
    topics, report = garbage_run.topics, garbage_run.report
    for service, names in SUBSCRIPTIONS.items():
        counters = garbage_run.final[service].counters
        for name in names:
            key = getattr(topics, name)
            sent = report.sent[key] + (report.off_map_odometry_sent if key == topics.odom else 0)
            refused = counters.get(f"rejected:{key}", 0) + counters.get(f"foreign:{key}", 0)
            assert 1 <= refused <= sent, (service, key, refused, sent)
            assert sent - refused <= sent // 2, (service, key, f"{sent - refused} lost on the way")


def test_no_garbage_reaches_the_local_planners_core(garbage_run: GarbageRun) -> None:
    counters = garbage_run.final["local_planner"].counters
    assert counters["errors"] == 0
    assert garbage_run.report.off_map_odometry_sent == 3
    # valid odometry from a stranger never reaches the core, on the map or off it
    assert counters["odometry_off_the_map"] == 0
    assert counters.get(f"implausible:{garbage_run.topics.odom}", 0) == 0


def test_each_plan_query_gets_one_plan_error_with_its_code(garbage_run: GarbageRun) -> None:
    answers = garbage_run.report.plan_answers
    for query, answer in answers:
        assert not answer.oks and len(answer.errors) == 1, (query.kind, answer)
        error = plan_error_of(answer.errors[0])
        assert error.code == query.code, (query.kind, error)
        assert error.message and "\n" not in error.message, (query.kind, error)
        assert answer.wall_s < ANSWER_WITHIN_S, (query.kind, answer.wall_s)
    counters = garbage_run.final["global_planner"].counters
    rejected = sum(not query.decodes for query, _ in answers) + 1  # + the ** query
    assert counters[f"rejected:{garbage_run.topics.plan}"] == rejected
    for code in {query.code for query, _ in answers}:
        ours = sum(query.code == code for query, _ in answers) + (code == "bad_request")
        assert counters.get(f"plan_errors:{code}", 0) >= ours, code


def test_each_map_query_with_a_garbage_payload_gets_the_map(garbage_run: GarbageRun) -> None:
    answers = garbage_run.report.map_answers
    for answer in answers:
        assert len(answer.oks) == 1 and not answer.errors, (answer.kind, answer)
        assert decode(answer.oks[0], MapMsg).rows == 30, answer.kind
        assert answer.wall_s < ANSWER_WITHIN_S, (answer.kind, answer.wall_s)
    counters = garbage_run.final["map_server"].counters
    assert counters["map_query_payloads_ignored"] == len(answers) + 1  # + the ** query


def test_a_garbage_query_on_every_key_is_answered_by_each_queryable(
    garbage_run: GarbageRun,
) -> None:
    (answer,) = garbage_run.report.wildcard_answers
    assert len(answer.oks) == 1 and len(answer.errors) == 1, answer
    assert decode(answer.oks[0], MapMsg).rows == 30
    assert plan_error_of(answer.errors[0]).code == "bad_request"
    assert answer.wall_s < ANSWER_WITHIN_S


# --- the recorder keeps everything --------------------------------------------------------------


def _published(garbage_run: GarbageRun, key: str) -> int:
    """What the services published on ``key``, as their final counters say (minus one on the
    recorder's own status key: its last status before those counters may not be back yet)."""
    published = sum(s.counters.get(f"published:{key}", 0) for s in garbage_run.final.values())
    return max(0, published - 1) if key == garbage_run.topics.status("recorder") else published


def _recorded(garbage_run: GarbageRun, key: str) -> int:
    """Payloads the recorder took on ``key``: written, or skipped (non-JSON, unknown key)."""
    counters = garbage_run.final["recorder"].counters
    return counters.get(f"recorded:{key}", 0) + counters.get(f"skipped:{key}", 0)


def test_the_recorder_records_every_garbage_payload_raw(garbage_run: GarbageRun) -> None:
    """What arrived is recorded raw (or skipped when not JSON outside the layout); what a
    congested link dropped on the way (common/qos.py) is at most what was sent."""
    report, counters = garbage_run.report, garbage_run.final["recorder"].counters
    topics = garbage_run.topics
    for key, cls in garbage_keys(topics).items():
        arrived = report.sent[key] - report.deep_sent[key]
        published = 0 if cls is None else _published(garbage_run, key)
        recorded = _recorded(garbage_run, key)
        sent = report.sent[key] + (report.off_map_odometry_sent if key == topics.odom else 0)
        last_words = key.startswith(f"{garbage_run.topics.namespace}/status/")  # the final status
        assert recorded <= sent + published + last_words, key
        assert recorded >= published - _lost_by_recorder(garbage_run, key), key
        assert recorded >= published + arrived // 2, (key, recorded, published, arrived)
        if cls is None:
            continue
        assert counters.get(f"skipped:{key}", 0) == 0, key
        if issubclass(cls, VIZ_TYPES):
            assert counters.get(f"viz_failed:{key}", 0) >= 1, key


def test_the_recording_with_the_garbage_reads_back(garbage_run: GarbageRun) -> None:
    summary = inspect_recording(garbage_run.recording)
    assert summary.has_summary
    counts = summary.counts()
    assert sum(1 for _ in iter_recorded(garbage_run.recording)) == summary.message_count
    counters = garbage_run.final["recorder"].counters
    for key in garbage_keys(garbage_run.topics):
        recorded = counters.get(f"recorded:{key}", 0)
        if key == garbage_run.topics.status("recorder"):  # its last words follow its counts
            assert counts.get(key, 0) >= recorded, key
        else:
            assert counts.get(key, 0) == recorded, key


def _lost_by_recorder(garbage_run: GarbageRun, key: str) -> int:
    """What the recorder knows it lost on ``key``: its queue was full, or the publishers'
    sequence numbers jumped (only the services' own messages carry them)."""
    counters = garbage_run.final["recorder"].counters
    return counters.get(f"dropped:{key}", 0) + counters.get(f"missed:{key}", 0)


def test_the_recorder_loses_no_payload_of_the_services_without_counting_it(
    garbage_run: GarbageRun,
) -> None:
    """Every message the services published is recorded or counted as lost (``dropped:``,
    ``missed:``); deeply nested garbage JSON is recorded like the rest."""
    for key, cls in garbage_keys(garbage_run.topics).items():
        if cls is None:
            continue
        published = _published(garbage_run, key)
        assert _recorded(garbage_run, key) + _lost_by_recorder(garbage_run, key) >= published, key
    assert sum(garbage_run.report.deep_sent.values()) > 0
    assert "Traceback" not in garbage_run.logs["recorder"]
