"""Several hosts: the five services on three "machines" that share only a Zenoh router.

The model of a real multi-machine deployment, on one Linux box: each host is
a network namespace of its own (:mod:`tests.integration.netns`), joined by a
veth pair to a fourth one where ``python -m common.router`` runs, and the
router namespace forwards no IP packets — so a host can reach the router's
address and nothing else:

- host *planning*: map_server, global_planner
- host *control*: local_planner
- host *world*: simulator, recorder

Every service is started as on a machine of its own, with ``--mode client
--connect tcp/<router address on its link>:7447``; a lockstep mission on the
small scenario then runs to the goal, and the recording, made on *world*,
holds what *planning* and *control* published.  The test also checks that
the only connections the hosts hold lead to the router, and that the
router's log names every client with the address it came from.

Skipped, with the reason, when namespaces cannot be made here (not root, no
``ip``, no CAP_SYS_ADMIN).  Everything it creates — processes, namespaces,
veth pairs — is removed at the end, also when it fails; namespaces a crashed
earlier run left behind are removed at the start.  Names carry the pid and a
random token, so parallel runs (``pytest -n 2``) never meet.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from antnav.launcher import ServiceProcess
from antnav.navigate_command import resolve_scenario
from common.bus import unique_namespace
from common.messages import MissionOutcome, decode
from common.recording import inspect_recording, iter_recorded
from common.topics import SERVICE_NAMES, Topics
from tests.integration.netns import (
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

HOSTS: dict[str, tuple[str, ...]] = {
    "planning": ("map_server", "global_planner"),
    "control": ("local_planner",),
    "world": ("recorder", "simulator"),
}
SCENARIO = "sample-small"
STARTUP_TIMEOUT_S = 60.0
MISSION_TIMEOUT_S = 120.0
"""Start-up of the services (longer with cold numba caches) plus the mission (≈ 5 s warm)."""
TICK_DEADLINE_S = 30.0
"""The lockstep deadline per tick: generous, so a busy machine does not change the run."""


@pytest.fixture
def network() -> Iterator[StarNetwork]:
    with star_network_or_skip(tuple(HOSTS)) as created:
        yield created


def test_a_host_reaches_the_router_and_no_other_host(network: StarNetwork) -> None:
    forwarding = network.router.run("cat", "/proc/sys/net/ipv4/ip_forward")
    assert forwarding.stdout.strip() == "0", forwarding
    for host in network.hosts.values():
        assert host.run("ip", "route", "get", host.router_address).returncode == 0, host
        for other in network.hosts.values():
            if other is not host:
                route = host.run("ip", "route", "get", other.address)
                assert route.returncode != 0, f"{host.name} has a route to {other.name}: {route}"
                assert "unreachable" in route.stderr


def test_five_services_on_three_hosts_complete_a_mission_through_the_router(
    network: StarNetwork, tmp_path: Path
) -> None:
    namespace = unique_namespace("antnav-netns")
    topics = Topics(namespace)
    scenario = str(resolve_scenario(SCENARIO))
    recording = tmp_path / "netns.mcap"
    own_args = {
        "recorder": ["--output", str(recording)],
        "map_server": ["--scenario", scenario],
        "global_planner": [],
        "local_planner": ["--scenario", scenario],
        "simulator": [
            *("--scenario", scenario, "--lockstep", "--until-done"),
            *("--deadline-s", str(TICK_DEADLINE_S)),
        ],
    }
    assert {name for names in HOSTS.values() for name in names} == set(SERVICE_NAMES)
    host_of = {name: network.hosts[host] for host, names in HOSTS.items() for name in names}

    router = start_router(network, tmp_path / "router.log", STARTUP_TIMEOUT_S)
    assert router.pid is not None

    def start(name: str) -> ServiceProcess:
        argv = [sys.executable, "-m", f"services.{name}", *own_args[name]]
        argv += client_args(host_of[name], namespace)
        return network.start(host_of[name], name, argv, tmp_path / f"{name}.log")

    # The recorder first, subscribed before anything it records is published.
    services = {"recorder": start("recorder")}
    wait_until(
        lambda: "recording " in log_text(services["recorder"]),
        "recorder ready",
        [router, services["recorder"]],
        STARTUP_TIMEOUT_S,
    )
    for name in ("map_server", "global_planner", "local_planner", "simulator"):
        services[name] = start(name)
    everyone = [router, *services.values()]

    simulator = services["simulator"]
    wait_until(
        lambda: not simulator.running(),
        "mission outcome",
        [p for p in everyone if p is not simulator],
        MISSION_TIMEOUT_S,
    )
    assert simulator.exit_code() == 0, tails(everyone)

    # Every connection a host holds leads to the router; nothing on a host listens
    # beyond its loopback, so there is nothing another host could connect to.
    for host_name, names in HOSTS.items():
        host = network.hosts[host_name]
        pid = next((services[n].pid for n in names if services[n].running()), None)
        assert pid is not None, f"nothing runs on {host_name} any more:\n{tails(everyone)}"
        assert_reaches_only_the_router(host, pid)
    router_peers = {address for address, _port in established_remotes(router.pid)}
    assert router_peers == {host.address for host in network.hosts.values()}

    # SIGTERM the rest, the recorder last (it finishes the file): each exits 0.
    order = ["local_planner", "global_planner", "map_server", "recorder"]
    codes = {name: services[name].stop() for name in order}
    assert codes == dict.fromkeys(order, 0), f"{codes}\n{tails(everyone)}"
    assert router.stop() == 0, tails([router])

    # The router saw every service join from its own host's address.
    expected = sorted(host_of[name].address for name in SERVICE_NAMES)
    assert joined_addresses(router) == expected, router.log_tail(20)

    outcomes = [
        decode(m.payload, MissionOutcome) for m in iter_recorded(recording, [topics.outcome])
    ]
    assert len(outcomes) == 1, outcomes
    outcome = outcomes[0]
    assert outcome.reached and outcome.reason == "goal reached", outcome
    assert outcome.collisions == 0, outcome
    summary = inspect_recording(recording)
    assert summary.has_summary
    counts = summary.counts()
    # Recorded on "world", published on every host.
    for key in (topics.map, topics.global_path, topics.cmd_vel, topics.odom):
        assert counts.get(key, 0) >= 1, (key, counts)
    for name in SERVICE_NAMES:
        assert counts.get(topics.status(name), 0) >= 1, (name, counts)
