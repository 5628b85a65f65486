"""Several hosts, a fleet: three robots' local planners on three "machines" of their own.

The star of :mod:`tests.integration.netns` (a router namespace where ``python -m
common.router`` runs, IP forwarding off, one namespace per host around it) with
five hosts:

- host *planning*: map_server, global_planner
- host *world*: simulator (the fleet's one lockstep world), recorder
- hosts *robot-a*, *robot-b*, *robot-c*: the local planner of the robot of that name
  (``local_planner.robot-a``, ...; scenario ``fleet-three-hosts``)

Each service's own arguments and argv are the ones ``antnav up`` builds for the
fleet (:func:`antnav.up_command.service_arguments`, :meth:`Deployment.build`),
with the bus arguments of a client of the router on its host's link.  Every
robot reaches its goal with no collision, each host's only connections lead to
the router, and the recording, made on *world*, holds each robot's cmd_vel,
local_plan and nav_status, published by its local planner — a process in that
robot's host, which the router saw join from that host's address.

Skipped, with the reason, when namespaces cannot be made here; everything it
creates is removed at the end, also when it fails; names carry the pid and a
random token, so parallel runs (``pytest -n 2``) never meet.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from pathlib import Path

import pytest

from antnav.launcher import Deployment, ServiceProcess
from antnav.up_command import add_arguments, service_arguments
from common.bus import unique_namespace
from common.messages import MissionOutcome, ServiceStatus, decode
from common.recording import inspect_recording, iter_recorded
from common.topics import Topics, local_planner_service
from sim.scenario import SCENARIO_DIR, load_scenario
from tests.integration.netns import (
    Host,
    StarNetwork,
    assert_reaches_only_the_router,
    client_args,
    established_remotes,
    joined_addresses,
    log_text,
    star_network_or_skip,
    start_router,
    tails,
    wait_until,
)

SCENARIO = SCENARIO_DIR / "fleet" / "fleet-three-hosts.toml"
ROBOTS = ("robot-a", "robot-b", "robot-c")
"""The scenario's robots; each one's local planner runs on the host of its name."""
HOSTS: dict[str, tuple[str, ...]] = {
    "planning": ("map_server", "global_planner"),
    "world": ("recorder", "simulator"),
    **{robot: (local_planner_service(robot),) for robot in ROBOTS},
}
STARTUP_TIMEOUT_S = 120.0
MISSION_TIMEOUT_S = 600.0
"""Start-up of eight processes on a shared machine (longer with cold numba caches) plus
the mission (281 ticks of the slowest robot, each a round trip through the router)."""
TICK_DEADLINE_S = 30.0
"""The lockstep deadline per tick: generous, so a busy machine does not change the run."""
ROBOT_KEYS = ("cmd_vel", "local_plan", "nav_status")
"""What a robot's local planner publishes on the robot's own keys."""


@pytest.fixture
def network() -> Iterator[StarNetwork]:
    with star_network_or_skip(tuple(HOSTS)) as created:
        yield created


def _argvs(
    scenario: Path, recording: Path, namespace: str, network: StarNetwork, log_dir: Path
) -> dict[str, list[str]]:
    """Each service's argv as ``antnav up`` builds it for this fleet, joining the bus as
    a client of the router on its own host's link."""
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    up_args = parser.parse_args(["--scenario", str(scenario), "--record", str(recording)])
    own_args = service_arguments(up_args, scenario, recording, ROBOTS)
    own_args["simulator"] += ["--deadline-s", str(TICK_DEADLINE_S)]
    assert set(own_args) == {name for names in HOSTS.values() for name in names}
    argvs: dict[str, list[str]] = {}
    for host_name, names in HOSTS.items():
        bus = client_args(network.hosts[host_name], namespace)
        deployment = Deployment.build(bus, {name: own_args[name] for name in names}, log_dir)
        argvs |= {name: service.argv for name, service in deployment.services.items()}
    return argvs


def _last_status(recording: Path, topics: Topics, service: str) -> ServiceStatus:
    statuses = list(iter_recorded(recording, [topics.status(service)]))
    assert statuses, f"no status of {service} recorded"
    return decode(statuses[-1].payload, ServiceStatus)


def test_three_robots_on_three_hosts_reach_their_goals_through_the_router(
    network: StarNetwork, tmp_path: Path
) -> None:
    namespace = unique_namespace("antnav-netns-fleet")
    scenario = SCENARIO
    assert [robot.name for robot in load_scenario(scenario).fleet()] == list(ROBOTS)
    recording = tmp_path / "netns-fleet.mcap"
    argvs = _argvs(scenario, recording, namespace, network, tmp_path)
    host_of: dict[str, Host] = {
        name: network.hosts[host] for host, names in HOSTS.items() for name in names
    }

    router = start_router(network, tmp_path / "router.log", STARTUP_TIMEOUT_S)
    assert router.pid is not None

    def start(name: str) -> ServiceProcess:
        return network.start(host_of[name], name, argvs[name], tmp_path / f"{name}.log")

    # The recorder first, subscribed before anything it records is published.
    services = {"recorder": start("recorder")}
    wait_until(
        lambda: "recording " in log_text(services["recorder"]),
        "recorder ready",
        [router, services["recorder"]],
        STARTUP_TIMEOUT_S,
    )
    for name in ("map_server", "global_planner", *map(local_planner_service, ROBOTS)):
        services[name] = start(name)
    services["simulator"] = start("simulator")
    everyone = [router, *services.values()]

    simulator = services["simulator"]
    wait_until(
        lambda: not simulator.running(),
        "every robot's mission outcome",
        [p for p in everyone if p is not simulator],
        MISSION_TIMEOUT_S,
    )
    assert simulator.exit_code() == 0, tails(everyone)

    # Each robot's local planner runs on its own host (and on no other); every host's
    # connections lead to the router only, and the router holds one from each host.
    for robot in ROBOTS:
        planner = services[local_planner_service(robot)]
        assert planner.pid is not None
        assert [h.name for h in network.hosts.values() if h.holds(planner.pid)] == [robot]
    for host_name, names in HOSTS.items():
        host = network.hosts[host_name]
        pid = next((services[n].pid for n in names if services[n].running()), None)
        assert pid is not None, f"nothing runs on {host_name} any more:\n{tails(everyone)}"
        assert_reaches_only_the_router(host, pid)
    router_peers = {address for address, _port in established_remotes(router.pid)}
    assert router_peers == {host.address for host in network.hosts.values()}

    # SIGTERM the rest, the recorder last (it finishes the file): each exits 0.
    order = [*map(local_planner_service, ROBOTS), "global_planner", "map_server", "recorder"]
    codes = {name: services[name].stop() for name in order}
    assert codes == dict.fromkeys(order, 0), f"{codes}\n{tails(everyone)}"
    assert router.stop() == 0, tails([router])

    # The router saw every service join from its own host's address.
    assert joined_addresses(router) == sorted(h.address for h in host_of.values())

    summary = inspect_recording(recording)
    assert summary.has_summary
    counts = summary.counts()
    for robot in ROBOTS:
        topics = Topics(namespace, robot)
        outcomes = [
            decode(m.payload, MissionOutcome) for m in iter_recorded(recording, [topics.outcome])
        ]
        assert len(outcomes) == 1, (robot, outcomes)
        (outcome,) = outcomes
        assert outcome.reached and outcome.reason == "goal reached", (robot, outcome)
        assert outcome.collisions == 0, (robot, outcome)  # neither a robot nor an obstacle
        # Recorded on "world", published by the robot's local planner on its own host.
        published = _last_status(recording, topics, local_planner_service(robot)).counters
        for key in (getattr(topics, name) for name in ROBOT_KEYS):
            assert counts.get(key, 0) >= 1, (key, counts)
            assert published.get(f"published:{key}", 0) >= 1, (key, published)
    simulator_counters = _last_status(recording, Topics(namespace), "simulator").counters
    foreign = {k: n for k, n in simulator_counters.items() if k.startswith("foreign:")}
    assert not foreign, f"the simulator took messages from outside: {foreign}"
