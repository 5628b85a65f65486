"""The distributed system end to end: every service a real process, each paper scenario.

The missions themselves run once per session (``conftest.system_runs``); these
tests check what they produced: the outcome against in-process
:func:`antnav.navigation.navigate`, the MCAP file read with the ``mcap``
package's own reader (channels, encodings, schemas, every message against its
schema) and the recorded counts against the publishers' own counts.
``antnav up`` is run once more as a subprocess to check its exit status and
that it leaves no process behind.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections import Counter
from functools import cache
from pathlib import Path
from typing import Any

import pytest
from jsonschema import Draft202012Validator
from mcap.reader import make_reader

from antnav.navigate_command import load
from antnav.navigation import navigate
from common.bus import unique_namespace
from common.messages import json_schema
from common.recording import MESSAGE_ENCODING, SCHEMA_ENCODING
from common.topics import ROBOT_TOPICS, SERVICE_NAMES, SHARED_TOPICS, TOPIC_TYPES, Topics
from services.recorder.core import (
    VIZ_GLOBAL_PATH,
    VIZ_LOCAL_PLAN,
    VIZ_MAP,
    VIZ_PREFIX,
    VIZ_PRUNED_PATH,
    VIZ_SCENE,
    VIZ_SENSED,
    VIZ_TF,
)
from tests.integration.system import PAPER_SCENARIOS, PUBLISHERS, SystemRun

REPO = Path(__file__).resolve().parents[2]
TOLERANCE = 1e-9
PUBLISHED_TOPICS = (
    "odom", "sensed", "cmd_vel", "local_plan", "nav_status", "ground_truth", "clock",
    "global_path", "map", "outcome",
)  # fmt: skip
"""Every topic a mission publishes (``map_updates`` only when the map file changes; ``plan``
is a queryable, never published)."""
VIZ_TOPICS = (
    VIZ_MAP,
    VIZ_GLOBAL_PATH,
    VIZ_PRUNED_PATH,
    VIZ_LOCAL_PLAN,
    VIZ_SCENE,
    VIZ_SENSED,
    VIZ_TF,
)

scenarios = pytest.mark.parametrize("scenario", PAPER_SCENARIOS)


def _key(topics: Topics, name: str) -> str:
    assert name in SHARED_TOPICS or name in ROBOT_TOPICS
    return str(getattr(topics, name))


@cache
def _read(path: str) -> tuple[Any, list[tuple[str, int, bytes]]]:
    """The summary and every message ``(topic, log_time, data)`` in log-time order, read
    with ``mcap.reader`` itself (not :mod:`common.recording`)."""
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        messages = [
            (channel.topic, message.log_time, message.data)
            for _, channel, message in reader.iter_messages(log_time_order=True)
        ]
    return summary, messages


# --- the missions ---------------------------------------------------------------------


@scenarios
def test_each_mission_reaches_the_goal_without_collision_as_navigate_does(
    system_runs: dict[str, SystemRun], scenario: str
) -> None:
    run = system_runs[scenario]
    outcome = run.outcome
    assert run.exit_codes == dict.fromkeys(SERVICE_NAMES, 0), run
    assert outcome["reached"] is True, outcome
    assert outcome["collisions"] == 0, outcome
    _, messages = _read(run.recording)
    simulator_key = run.topics.status("simulator")
    last = [json.loads(d) for t, _, d in messages if t == simulator_key][-1]
    assert last["state"] == "stopping" and last["counters"]["missed_ticks"] == 0, last
    expected = navigate(load(scenario), "improved")
    assert outcome["reached"] == expected.reached
    assert outcome["steps"] == expected.steps
    assert outcome["trajectory_length_m"] == pytest.approx(
        expected.trajectory_length_m, abs=TOLERANCE
    )
    assert outcome["replans"] == expected.replans
    assert outcome["reason"] == expected.reason
    assert outcome["time_to_goal_s"] == pytest.approx(expected.time_to_goal_s, abs=TOLERANCE)
    print(f"{scenario}: {expected.steps} steps, deployment {run.wall_s:.1f} s wall")


# --- the recording ----------------------------------------------------------------------


@scenarios
def test_recording_has_a_json_channel_with_its_json_schema_for_every_topic(
    system_runs: dict[str, SystemRun], scenario: str
) -> None:
    run = system_runs[scenario]
    topics = run.topics
    summary, messages = _read(run.recording)
    assert summary is not None, "the recording has no summary: the recorder did not finish it"
    channels = {channel.topic: channel for channel in summary.channels.values()}
    expected = {_key(topics, name): TOPIC_TYPES[name] for name in PUBLISHED_TOPICS}
    expected |= {topics.status(service): TOPIC_TYPES["status"] for service in SERVICE_NAMES}
    assert not set(expected) - set(channels), f"missing channels: {set(expected) - set(channels)}"
    for key, cls in expected.items():
        schema = summary.schemas[channels[key].schema_id]
        assert schema.name == cls.SCHEMA, key  # type: ignore[attr-defined]
        assert json.loads(schema.data) == json_schema(cls), key
    for topic, channel in channels.items():
        assert channel.message_encoding == MESSAGE_ENCODING == "json", topic
        assert channel.schema_id != 0, f"{topic} has no schema"
        assert summary.schemas[channel.schema_id].encoding == SCHEMA_ENCODING == "jsonschema"
    for topic in VIZ_TOPICS:
        assert topic in channels, f"no Foxglove channel {topic}"
        assert summary.schemas[channels[topic].schema_id].name.startswith("foxglove."), topic
    assert {t for t in channels if t.startswith(VIZ_PREFIX)} == set(VIZ_TOPICS)
    # the indexes agree with the messages themselves
    counts = Counter(topic for topic, _, _ in messages)
    by_id = {channel.id: channel.topic for channel in summary.channels.values()}
    statistics = summary.statistics
    assert statistics.message_count == len(messages)
    assert {by_id[i]: n for i, n in statistics.channel_message_counts.items()} == counts
    assert all(counts[topic] > 0 for topic in channels)


@scenarios
def test_every_recorded_message_is_valid_against_its_channels_schema(
    system_runs: dict[str, SystemRun], scenario: str
) -> None:
    run = system_runs[scenario]
    summary, messages = _read(run.recording)
    validators: dict[str, Draft202012Validator] = {}
    for channel in summary.channels.values():
        schema = json.loads(summary.schemas[channel.schema_id].data)
        Draft202012Validator.check_schema(schema)
        validators[channel.topic] = Draft202012Validator(schema)
    invalid: list[str] = []
    for topic, log_time, data in messages:  # all of them, not a sample
        for error in validators[topic].iter_errors(json.loads(data)):
            invalid.append(f"{topic} @ {log_time}: {error.message[:200]}")
            break
    assert not invalid, f"{len(invalid)} of {len(messages)} messages invalid: {invalid[:5]}"


@scenarios
def test_recorded_counts_equal_what_each_publisher_says_it_published(
    system_runs: dict[str, SystemRun], scenario: str
) -> None:
    """What is compared, key by key:

    * *published*: the ``published:<key>`` counters of the last ``ServiceStatus`` with
      state ``stopping`` each service put on ``{ns}/status/<service>`` -- read from the
      recording itself; a service publishes it once, right before closing its session,
      after its last message of any other kind.  The map server, global planner, local
      planner and simulator must each have one in the file; the recorder's own is
      optional (it publishes only its status key).  Summed over services (no two
      publish the same key).
    * *recorded*: the number of messages on the key's channel in the MCAP file.
    * Keys compared: every bus key that was published or recorded, except the status
      keys ``{ns}/status/*``: a status counter cannot count the message that carries it,
      and the recorder's own final status races its stop.  The ``/viz/...`` channels are
      the recorder's own drawings, not bus keys, and are not compared either.
    * Also: no service rejected a payload (``rejected:<key>`` all zero); the
      recorder's ``recorded:<key>`` counters, when its final status is in the file,
      agree with the file; and the four publishers' status keys hold exactly their
      ``published:`` count plus the final status itself (the fixture started the
      recorder before them and stopped it only after it had recorded their final
      statuses, so none is lost at either end; the recorder's own status key stays
      out: its first status precedes its subscriber).
    """
    run = system_runs[scenario]
    topics = run.topics
    _, messages = _read(run.recording)
    status_prefix = f"{topics.namespace}/status/"
    recorded = Counter(topic for topic, _, _ in messages)
    final: dict[str, dict[str, int]] = {}
    for topic, _, data in messages:  # log-time order: the last one wins
        if topic.startswith(status_prefix):
            status = json.loads(data)
            if status["state"] == "stopping":
                final[status["service"]] = status["counters"]
    missing = set(PUBLISHERS) - set(final)
    assert not missing, f"no final 'stopping' status recorded for {missing}: {run}"

    published: Counter[str] = Counter()
    for counters in final.values():
        for name, n in counters.items():
            kind, _, key = name.partition(":")
            if kind == "published" and not key.startswith(status_prefix):
                published[key] += n
            if kind == "rejected":
                assert n == 0, f"{name} = {n}"
    bus_recorded = {
        key: n
        for key, n in recorded.items()
        if not key.startswith(VIZ_PREFIX) and not key.startswith(status_prefix)
    }
    assert set(published) >= {_key(topics, name) for name in PUBLISHED_TOPICS}
    differences = {
        key: (bus_recorded.get(key, 0), published.get(key, 0))
        for key in set(bus_recorded) | set(published)
        if bus_recorded.get(key, 0) != published.get(key, 0)
    }
    assert not differences, f"key: (recorded, published) differ: {differences}"
    for service in PUBLISHERS:
        key = topics.status(service)
        assert recorded[key] == final[service][f"published:{key}"] + 1, (key, run)
    if "recorder" in final:
        own = {
            name.removeprefix("recorded:"): n
            for name, n in final["recorder"].items()
            if name.startswith("recorded:") and not name.startswith(f"recorded:{status_prefix}")
        }
        assert own == bus_recorded


# --- antnav up ------------------------------------------------------------------------------


def _service_processes(namespace: str) -> list[tuple[int, list[str]]]:
    """Every running ``services.<name>`` process with ``namespace`` on its command line."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            argv = (entry / "cmdline").read_bytes().decode(errors="replace").split("\0")
        except OSError:  # gone meanwhile, or not ours to read
            continue
        if namespace in argv and any(a.startswith("services.") for a in argv):
            found.append((int(entry.name), argv))
    return found


@pytest.mark.skipif(not Path("/proc/self/cmdline").exists(), reason="needs Linux /proc")
def test_antnav_up_exits_0_and_leaves_no_service_process_behind(tmp_path: Path) -> None:
    namespace = unique_namespace("antnav-up")
    log_dir = tmp_path / "logs"
    command = [
        sys.executable, "-m", "antnav.cli", "up", "--json", "--no-record", "--quiet",
        "--scenario", "u-trap", "--lockstep",
        "--namespace", namespace, "--log-dir", str(log_dir),
    ]  # fmt: skip
    result = subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["reached"] is True and report["recording"] is None
    services = set(SERVICE_NAMES) - {"recorder"}
    assert report["exit_codes"] == dict.fromkeys(services, 0)
    assert {p.stem for p in log_dir.glob("*.log")} == services  # they did run
    deadline = time.monotonic() + 5.0
    while (left := _service_processes(namespace)) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not left, f"orphans: {left}"
