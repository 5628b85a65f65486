"""The secure profile's files and ACL (no services; tests/integration/test_security.py runs
them against real ones)."""

from __future__ import annotations

import json
import shutil
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
import zenoh

from common.bus import (
    BusError,
    BusOptions,
    free_tcp_port,
    open_local_hub,
    open_session,
    unique_namespace,
)
from common.security import (
    OBSERVER,
    USERS,
    access_control,
    client_config,
    router_config,
    service_rights,
    write_secure_profile,
)
from common.topics import SERVICE_NAMES, Topics

REPO = Path(__file__).resolve().parents[2]
TOPICS = Topics("antnav-acl", "robot")
WAIT_S = 5.0


def _allowed(messages: str, flow: str, key: str) -> set[str]:
    """The users an ``allow`` rule lets send/receive ``messages`` on exactly ``key``."""
    acl = access_control(TOPICS)
    rules = {rule["id"]: rule for rule in acl["rules"]}  # type: ignore[index]
    users = set()
    for policy in acl["policies"]:  # type: ignore[union-attr]
        for rule_id in policy["rules"]:
            rule = rules[rule_id]
            if messages in rule["messages"] and flow in rule["flows"] and key in rule["key_exprs"]:
                users.update(policy["subjects"])
    return users


def test_the_acl_denies_by_default_and_each_user_is_one_subject_with_one_policy() -> None:
    acl = access_control(TOPICS)
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    assert acl["subjects"] == [{"id": user, "usernames": [user]} for user in USERS]
    assert [p["subjects"] for p in acl["policies"]] == [[user] for user in USERS]  # type: ignore[union-attr]
    ids = [rule["id"] for rule in acl["rules"]]  # type: ignore[union-attr]
    assert len(ids) == len(set(ids))
    assert all(rule["permission"] == "allow" for rule in acl["rules"])  # type: ignore[union-attr]
    assert not any("delete" in rule["messages"] for rule in acl["rules"])  # type: ignore[union-attr]


def test_only_the_local_planner_may_command_and_only_the_map_server_may_set_the_map() -> None:
    assert _allowed("put", "ingress", TOPICS.cmd_vel) == {"local_planner"}
    for key in (TOPICS.map, TOPICS.map_updates):
        assert _allowed("put", "ingress", key) == {"map_server"}
    for messages in ("declare_queryable", "reply"):
        assert _allowed(messages, "ingress", TOPICS.map) == {"map_server"}
        assert _allowed(messages, "ingress", TOPICS.plan) == {"global_planner"}
    assert _allowed("query", "egress", TOPICS.map) == {"map_server"}
    assert _allowed("put", "ingress", TOPICS.nav_status) == {"local_planner"}
    assert _allowed("put", "ingress", TOPICS.odom) == {"simulator"}


def test_each_service_declares_its_own_token_and_puts_its_own_status_only() -> None:
    for service in SERVICE_NAMES:
        assert _allowed("liveliness_token", "ingress", TOPICS.alive(service)) == {service}
        assert _allowed("put", "ingress", TOPICS.status(service)) == {service}
    assert service_rights(TOPICS)[OBSERVER].put == ()
    assert service_rights(TOPICS)[OBSERVER].token == ()


def test_the_profile_is_private_random_and_read_by_zenoh(tmp_path: Path) -> None:
    profile = write_secure_profile(tmp_path / "profile", namespace=TOPICS.namespace)
    again = write_secure_profile(tmp_path / "other", namespace=TOPICS.namespace)
    assert stat.S_IMODE(profile.directory.stat().st_mode) == 0o700
    files = [profile.router_config, profile.dictionary, *map(profile.client_config, USERS)]
    assert sorted(p.name for p in profile.directory.iterdir()) == sorted(p.name for p in files)
    assert all(stat.S_IMODE(p.stat().st_mode) == 0o600 for p in files)
    lines = profile.dictionary.read_text().splitlines()
    assert [line.split(":")[0] for line in lines] == list(USERS)
    passwords = {line.split(":", 1)[1] for line in lines}
    assert len(passwords) == len(USERS) and all(len(p) >= 24 for p in passwords)
    assert not passwords & {line.split(":", 1)[1] for line in again.dictionary.read_text().split()}
    router = zenoh.Config.from_file(str(profile.router_config))
    assert router.get_json("access_control/enabled") == "true"
    assert str(profile.dictionary) in router.get_json("transport/auth/usrpwd/dictionary_file")
    client = zenoh.Config.from_file(str(profile.client_config("local_planner")))
    assert client.get_json("mode") == '"client"'
    assert client.get_json("transport/auth/usrpwd/user") == '"local_planner"'
    assert client.get_json("scouting/multicast/enabled") == "false"
    with pytest.raises(ValueError, match="no user"):
        profile.client_config("intruder")


def test_a_password_the_dictionary_cannot_hold_is_refused(tmp_path: Path) -> None:
    passwords = dict.fromkeys(USERS, "fine-password")
    with pytest.raises(ValueError, match="without ':'"):
        write_secure_profile(tmp_path, passwords={**passwords, "recorder": "a:b"})
    with pytest.raises(ValueError, match="exactly the users"):
        write_secure_profile(tmp_path, passwords={"recorder": "x"})


def test_through_the_profiles_hub_a_user_with_the_right_is_heard_and_one_without_is_not(
    tmp_path: Path,
) -> None:
    namespace = unique_namespace("antnav-acl")
    topics = Topics(namespace)
    profile = write_secure_profile(tmp_path / "profile", namespace=namespace)
    with open_local_hub(namespace, config_file=str(profile.router_config)) as hub:

        def as_user(user: str) -> BusOptions:
            config = str(profile.client_config(user))
            return BusOptions(namespace, config_file=config, connect=(hub.bus.endpoint,))

        anonymous = BusOptions(namespace, connect=(hub.bus.endpoint,), connect_timeout_s=0.5)
        with pytest.raises(BusError, match="Unable to connect"), open_session(anonymous):
            pass
        with (
            open_session(as_user("simulator")) as simulator,
            open_session(as_user("local_planner")) as planner,
            open_session(as_user(OBSERVER)) as observer,
        ):
            got: list[bytes] = []
            simulator.declare_subscriber(topics.cmd_vel, lambda s: got.append(s.payload.to_bytes()))
            time.sleep(0.2)  # the subscriber's declaration reaches the publishers
            observer.put(topics.cmd_vel, b"observer")
            planner.put(topics.cmd_vel, b"planner")
            deadline = time.monotonic() + WAIT_S
            while not got and time.monotonic() < deadline:
                time.sleep(0.02)
            time.sleep(0.2)  # the observer's put, had it passed, came first
    assert got == [b"planner"]


def test_the_command_line_writes_a_profile_and_says_how_to_start_the_router(
    tmp_path: Path,
) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "common.security", str(tmp_path / "p"), "--namespace", "demo"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert done.returncode == 0, done.stderr
    assert f"python -m common.router --config {tmp_path / 'p' / 'router.json5'}" in done.stdout
    assert (tmp_path / "p" / "local_planner.json5").exists()


# --- TLS (docs/security.md): the profile's files plus a transport/link/tls section ---------


def _openssl(*args: str) -> None:
    subprocess.run(["openssl", *args], check=True, capture_output=True, timeout=30)


def _self_signed_router_certificate(folder: Path) -> dict[str, Path]:
    """A throw-away CA and a router certificate it signed for localhost / 127.0.0.1."""
    files = {name: folder / name for name in ("ca.pem", "ca.key", "router.pem", "router.key")}
    _openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "1",
             "-subj", "/CN=antnav-test-ca", "-keyout", str(files["ca.key"]),
             "-out", str(files["ca.pem"]))  # fmt: skip
    csr = folder / "router.csr"
    _openssl("req", "-newkey", "rsa:2048", "-nodes", "-subj", "/CN=localhost",
             "-keyout", str(files["router.key"]), "-out", str(csr))  # fmt: skip
    extensions = folder / "router.ext"
    extensions.write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\n")
    _openssl("x509", "-req", "-in", str(csr), "-CA", str(files["ca.pem"]),
             "-CAkey", str(files["ca.key"]), "-CAcreateserial", "-days", "1",
             "-extfile", str(extensions), "-out", str(files["router.pem"]))  # fmt: skip
    return files


@pytest.mark.skipif(shutil.which("openssl") is None, reason="needs openssl for a certificate")
def test_over_tls_the_profile_still_authenticates_and_enforces_the_acl(tmp_path: Path) -> None:
    certificates = _self_signed_router_certificate(tmp_path)
    namespace = unique_namespace("antnav-tls")
    topics = Topics(namespace)
    port = free_tcp_port()
    endpoint = f"tls/localhost:{port}"
    passwords = {"simulator": "s-pw", "local_planner": "lp-pw", OBSERVER: "o-pw"}
    dictionary = tmp_path / "passwords.txt"
    dictionary.write_text("".join(f"{user}:{password}\n" for user, password in passwords.items()))

    def write(name: str, config: dict[str, object], tls: dict[str, object]) -> BusOptions:
        config["transport"]["link"]["tls"] = tls  # type: ignore[index]
        path = tmp_path / f"{name}.json5"
        path.write_text(json.dumps(config))
        return BusOptions(namespace, config_file=str(path))

    router_tls = {
        "listen_certificate": str(certificates["router.pem"]),
        "listen_private_key": str(certificates["router.key"]),
    }
    router = write("router", router_config(topics, f"tls/127.0.0.1:{port}", dictionary), router_tls)
    trust = {"root_ca_certificate": str(certificates["ca.pem"])}
    users = {
        user: write(user, client_config(user, password, endpoint), trust)
        for user, password in passwords.items()
    }

    def outsider(name: str, endpoint: str, tls: dict[str, object]) -> BusOptions:
        config = client_config(OBSERVER, passwords[OBSERVER], endpoint)
        config["connect"]["timeout_ms"] = 300  # type: ignore[index]
        return write(name, config, tls)

    outsiders = [
        outsider("untrusting", endpoint, {}),  # does not know the CA
        outsider("plain-tcp", f"tcp/127.0.0.1:{port}", trust),  # no TLS at all
    ]
    with open_session(router):
        for options in outsiders:
            with pytest.raises(BusError, match="Unable to connect"), open_session(options):
                pass
        with (
            open_session(users["simulator"]) as simulator,
            open_session(users["local_planner"]) as planner,
            open_session(users[OBSERVER]) as observer,
        ):
            got: list[bytes] = []
            simulator.declare_subscriber(topics.cmd_vel, lambda s: got.append(s.payload.to_bytes()))
            time.sleep(0.2)
            observer.put(topics.cmd_vel, b"observer")
            planner.put(topics.cmd_vel, b"planner")
            deadline = time.monotonic() + WAIT_S
            while not got and time.monotonic() < deadline:
                time.sleep(0.02)
            time.sleep(0.2)
    assert got == [b"planner"]
