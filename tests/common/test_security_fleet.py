"""The secure profile of a fleet: one local planner user per robot, each allowed only its
robot's keys (tests/services/test_fleet_realtime.py runs ``antnav up --secure`` on one)."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path
from typing import Any, cast

import pytest

from common.bus import BusOptions, open_local_hub, open_session, unique_namespace
from common.security import (
    OBSERVER,
    OPERATOR,
    USERS,
    access_control,
    profile_users,
    service_rights,
    write_secure_profile,
)
from common.topics import Topics

REPO = Path(__file__).resolve().parents[2]
NAMESPACE = "antnav-fleet-acl"
ROBOTS = ("r1", "r2", "r3")
GROUPS = {"local_planners.1": ["r1", "r2"]}
WAIT_S = 5.0


def _acl() -> dict[str, list[dict[str, Any]]]:
    acl = access_control(Topics(NAMESPACE), ROBOTS, GROUPS)
    return {part: cast(list[dict[str, Any]], acl[part]) for part in ("rules", "policies",
                                                                     "subjects")}  # fmt: skip


def _allowed(messages: str, flow: str, key: str) -> set[str]:
    """The users an ``allow`` rule of the fleet's ACL lets send/receive ``messages`` on
    exactly ``key``."""
    acl = _acl()
    rules = {rule["id"]: rule for rule in acl["rules"]}
    users = set()
    for policy in acl["policies"]:
        for rule_id in policy["rules"]:
            rule = rules[rule_id]
            if messages in rule["messages"] and flow in rule["flows"] and key in rule["key_exprs"]:
                users.update(policy["subjects"])
    return users


def test_a_fleet_has_a_local_planner_user_per_robot_and_one_per_hosting_process() -> None:
    users = profile_users(ROBOTS, GROUPS)
    assert "local_planner" not in users
    assert {"local_planner.r1", "local_planner.r2", "local_planner.r3", "local_planners.1",
            "simulator", OBSERVER, OPERATOR} <= set(users)  # fmt: skip
    assert profile_users() == USERS  # one robot: as before
    assert [s["usernames"] for s in _acl()["subjects"]] == [[u] for u in users]


def test_each_robots_planner_may_command_only_its_robot_and_the_simulator_every_robot() -> None:
    for robot in ROBOTS:
        keys = Topics(NAMESPACE, robot)
        own = {f"local_planner.{robot}"} | ({"local_planners.1"} if robot != "r3" else set())
        for key in (keys.cmd_vel, keys.local_plan, keys.nav_status):
            assert _allowed("put", "ingress", key) == own, key
        assert _allowed("put", "ingress", keys.odom) == {"simulator"}
        assert _allowed("put", "ingress", keys.goal) == {"simulator", OPERATOR}
        assert _allowed("put", "egress", keys.odom) == own  # (and {ns}/** to the observers)
        assert _allowed("put", "egress", keys.cmd_vel) == {"simulator"}
        assert _allowed("put", "ingress", keys.global_path) == {"global_planner"}
    topics = Topics(NAMESPACE)
    assert _allowed("put", "ingress", topics.status("local_planner.r3")) == {"local_planner.r3"}
    assert _allowed("liveliness_token", "ingress", topics.alive("local_planner.r2")) == {
        "local_planner.r2", "local_planners.1"
    }  # fmt: skip


def test_each_global_planner_replica_is_its_own_user_with_the_shared_token() -> None:
    users = profile_users(planner_replicas=["1", "2"])
    assert "global_planner" not in users
    assert {"global_planner.1", "global_planner.2", "local_planner"} <= set(users)
    topics = Topics(NAMESPACE)
    rights = service_rights(topics, planner_replicas=["1", "2"])
    for name in ("1", "2"):
        replica = rights[f"global_planner.{name}"]
        assert topics.status(f"global_planner.{name}") in replica.put
        assert topics.status("global_planner") not in replica.put
        assert topics.alive("global_planner") in replica.token  # what the clients trust
        assert topics.alive(f"global_planner.{name}") in replica.token
        assert f"{topics.alive('global_planner')}/*" in replica.watch  # its fellow replicas
    assert topics.alive("global_planner.2") not in rights["global_planner.1"].token


def test_a_planner_group_names_only_robots_of_the_fleet() -> None:
    with pytest.raises(ValueError, match="no robot 'r9'"):
        service_rights(Topics(NAMESPACE), ROBOTS, {"local_planners.1": ["r9"]})
    with pytest.raises(ValueError, match="fleet"):
        service_rights(Topics(NAMESPACE), (), GROUPS)


def test_through_a_fleet_profiles_hub_a_robots_planner_is_heard_on_its_keys_only(
    tmp_path: Path,
) -> None:
    namespace = unique_namespace("antnav-fleet-acl")
    profile = write_secure_profile(
        tmp_path / "profile", namespace=namespace, robots=ROBOTS, planner_groups=GROUPS
    )
    r1, r3 = Topics(namespace, "r1"), Topics(namespace, "r3")
    with open_local_hub(namespace, config_file=str(profile.router_config)) as hub:

        def as_user(user: str) -> BusOptions:
            config = str(profile.client_config(user))
            return BusOptions(namespace, config_file=config, connect=(hub.bus.endpoint,))

        with (
            open_session(as_user("simulator")) as simulator,
            open_session(as_user("local_planner.r1")) as planner_r1,
            open_session(as_user("local_planners.1")) as group,
        ):
            got: list[tuple[str, bytes]] = []
            for key in (r1.cmd_vel, r3.cmd_vel):
                simulator.declare_subscriber(
                    key, lambda s: got.append((str(s.key_expr), s.payload.to_bytes()))
                )
            allowed = {(r1.cmd_vel, b"r1 on r1"), (r1.cmd_vel, b"group on r1")}
            deadline = time.monotonic() + WAIT_S
            while not allowed <= set(got) and time.monotonic() < deadline:
                # again and again: the subscribers' declarations may reach the publishers
                # late on a busy machine; two sessions' puts keep no order between them
                planner_r1.put(r3.cmd_vel, b"r1 on r3")  # not its robot: denied
                group.put(r3.cmd_vel, b"group on r3")  # r3 is not in the group: denied
                planner_r1.put(r1.cmd_vel, b"r1 on r1")
                group.put(r1.cmd_vel, b"group on r1")
                time.sleep(0.25)
            time.sleep(0.2)  # a denied put, had it passed, is in by now
    assert set(got) == allowed


def test_the_command_line_writes_a_fleets_profile(tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "common.security", str(tmp_path / "p"), "--robots", "r1,r2"],
        cwd=REPO, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "p" / "local_planner.r2.json5").exists()
    assert not (tmp_path / "p" / "local_planner.json5").exists()
    assert "--robot r2" in done.stdout and "services.local_planner" in done.stdout
