"""compose.yaml: one container per service plus a Zenoh router, with consistent endpoints."""

from __future__ import annotations

import importlib
from importlib.metadata import version
from pathlib import Path, PurePosixPath

import pytest
import yaml

from antnav.launcher import SERVICE_ORDER
from common.bus import options_from_args

COMPOSE = Path(__file__).resolve().parents[1] / "compose.yaml"
ROUTER = "zenoh-router"


def load() -> dict:
    return yaml.safe_load(COMPOSE.read_text())


def option(command: list[str], name: str) -> str | None:
    return command[command.index(name) + 1] if name in command else None


def router_port() -> str:
    listen = option(load()["services"][ROUTER]["command"], "--listen")
    assert listen is not None
    return listen.rsplit(":", 1)[1]


def test_every_service_has_a_container_and_a_router_is_there() -> None:
    services = load()["services"]
    assert set(services) == {*SERVICE_ORDER, ROUTER}
    router = services[ROUTER]
    assert router["image"].startswith("eclipse/zenoh:")
    assert "--no-multicast-scouting" in router["command"]
    for name in SERVICE_ORDER:
        assert services[name]["command"][0] == f"services.{name}"
        assert ROUTER in services[name]["depends_on"]


def test_the_router_image_is_pinned_to_the_zenoh_major_version_antnav_uses() -> None:
    tag = load()["services"][ROUTER]["image"].split(":", 1)[1]
    assert tag[0].isdigit(), f"pin a version, not {tag!r}"
    assert tag.split(".")[0] == version("eclipse-zenoh").split(".")[0]


def test_every_service_connects_to_the_router_in_one_namespace() -> None:
    services = load()["services"]
    endpoints = {option(services[name]["command"], "--connect") for name in SERVICE_ORDER}
    namespaces = {option(services[name]["command"], "--namespace") for name in SERVICE_ORDER}
    assert endpoints == {f"tcp/{ROUTER}:{router_port()}"}
    assert len(namespaces) == 1 and None not in namespaces


def test_the_router_listens_on_every_interface_of_the_compose_network() -> None:
    listen = option(load()["services"][ROUTER]["command"], "--listen")
    assert listen == f"tcp/0.0.0.0:{router_port()}"


@pytest.mark.parametrize("name", SERVICE_ORDER)
def test_each_command_parses_as_a_client_of_the_router_only(name: str) -> None:
    """The service's own parser accepts the command, and the bus options it makes are a
    client's that connects to the router and nowhere else (traffic only via the router)."""
    command = load()["services"][name]["command"]
    parser = importlib.import_module(f"services.{name}.__main__").build_parser()
    options = options_from_args(parser.parse_args(command[1:]))
    assert options.mode == "client"
    assert options.connect == (f"tcp/{ROUTER}:{router_port()}",)
    assert options.listen == () and options.config_file is None


def test_the_router_is_published_on_loopback_only() -> None:
    ports = load()["services"][ROUTER].get("ports", [])
    assert ports and all(str(p).startswith("127.0.0.1:") for p in ports)


def test_the_scenario_is_the_same_for_every_service_that_reads_one() -> None:
    services = load()["services"]
    scenarios = {
        option(services[name]["command"], "--scenario")
        for name in SERVICE_ORDER
        if "--scenario" in services[name]["command"]
    }
    assert len(scenarios) == 1


def test_the_recording_is_written_to_a_mounted_volume() -> None:
    recorder = load()["services"]["recorder"]
    output = PurePosixPath(option(recorder["command"], "--output") or "")
    mounts = [PurePosixPath(volume.split(":")[1]) for volume in recorder.get("volumes", [])]
    assert any(output.is_relative_to(mount) for mount in mounts), (output, mounts)


def test_the_simulator_ends_the_run_and_is_not_restarted() -> None:
    simulator = load()["services"]["simulator"]
    assert "--until-done" in simulator["command"]
    assert simulator["restart"] == "no"
