"""Security with real service processes: loopback only by default, and in the secure
profile only the local planner moves the robot and only the map server sets the map.

The secure test runs the map server and the simulator (``--realtime``) as real
processes, each a client of a secure router (:mod:`common.security`) opened in
the test process with a fresh profile.  The router's own session is not
filtered by the ACL, so what it receives is exactly what got *into* the bus:
the test watches the bus through it.  The test itself plays the local planner
with the ``local_planner`` user's credentials (the positive control: its
commands must move the robot), and attacks with sessions that have no
credentials, a wrong password, or credentials without the right (``observer``,
``recorder``, and ``observer`` joining as a peer).
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

import msgspec
import pytest
import zenoh

from antnav.launcher import ServiceProcess
from common.bus import (
    ANY_LOOPBACK_PORT,
    BusError,
    BusOptions,
    LocalHub,
    Publisher,
    declare_alive,
    free_tcp_port,
    open_local_hub,
    open_session,
    unique_namespace,
    wait_for_services,
)
from common.messages import (
    MapMsg,
    MapUpdate,
    NavigationGoal,
    NavigationStatus,
    Odometry,
    Time,
    VelocityCommand,
    decode,
    encode,
)
from common.recording import inspect_recording
from common.security import SecureProfile, client_config, write_secure_profile
from common.topics import SERVICE_NAMES, Topics
from tests.proc_sockets import LISTEN, LOOPBACK_HEX, inet_sockets
from tests.services.helpers import collect, is_alive, run_service

REPO = Path(__file__).resolve().parents[2]
STARTUP_TIMEOUT_S = 60.0
"""Generous for a loaded machine; warm starts take a second or two."""
WAIT_S = 10.0
ATTACK_S = 1.5
"""How long the attackers keep sending (15 control ticks)."""
DRIVE_S = 1.0
"""How long the legitimate local planner drives."""
PERIOD_S = 0.05

OPEN_FIELD = """\
name = "open-field"
time_limit_s = 600.0

[map]
cell_size_m = 1.0
inline = '''
..........
..........
..........
..........
..........
..........
..........
..........
..........
..........
'''

[start]
cell = [5, 2]
theta_rad = 0.0

[goal]
cell = [5, 8]
"""
"""Nothing to hit within metres of the start: a command that gets through moves the robot."""

needs_proc = pytest.mark.skipif(
    not Path("/proc/self/net/tcp").exists(), reason="reads sockets from Linux /proc"
)


# --- sockets, from /proc -----------------------------------------------------------------


def _not_loopback_tcp(sockets: set[tuple[str, str, str]]) -> list[tuple[str, str, str]]:
    return [s for s in sockets if s[0] != "tcp" or not s[1].startswith(LOOPBACK_HEX)]


# --- the default deployment: loopback only -------------------------------------------------


def _tails(services: dict[str, ServiceProcess]) -> str:
    return "\n".join(
        f"  {s.name} (exit {s.exit_code()}): {s.log_tail(8)}" for s in services.values()
    )


@needs_proc
def test_every_service_of_the_default_mesh_uses_127_0_0_1_only_and_no_udp(
    tmp_path: Path,
) -> None:
    """The five services as started by hand (no bus arguments but the namespace and a free
    meeting port): each one's every socket is TCP on 127.0.0.1, and each listens on
    exactly one port."""
    namespace = unique_namespace("antnav-loopback")
    mesh = f"tcp/127.0.0.1:{free_tcp_port()}"
    scenario = tmp_path / "open-field.toml"
    scenario.write_text(OPEN_FIELD)
    own_args = {
        "recorder": ["--output", str(tmp_path / "loopback.mcap")],
        "map_server": ["--scenario", str(scenario)],
        "global_planner": [],
        "local_planner": ["--scenario", str(scenario)],
        "simulator": ["--scenario", str(scenario), "--realtime"],
    }
    assert set(own_args) == set(SERVICE_NAMES)
    services = {
        name: ServiceProcess(
            name,
            [
                sys.executable,
                "-m",
                f"services.{name}",
                *args,
                "--mesh",
                mesh,
                "--namespace",
                namespace,
            ],
            tmp_path / f"{name}.log",
        )
        for name, args in own_args.items()
    }
    with ExitStack() as stack:
        stack.callback(lambda: [s.stop() for s in services.values()])
        for service in services.values():
            service.start()
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        session: zenoh.Session | None = None
        while session is None:  # the test joins as one more peer once a meeting point exists
            assert time.monotonic() < deadline, f"no meeting point:\n{_tails(services)}"
            try:
                session = stack.enter_context(open_session(BusOptions(namespace, mesh=mesh)))
            except BusError:
                time.sleep(0.1)
        wait_for_services(session, Topics(namespace), SERVICE_NAMES, STARTUP_TIMEOUT_S)
        for service in services.values():
            assert service.running(), _tails(services)
            sockets = inet_sockets(service.pid or 0)
            assert sockets, f"{service.name} has no socket"
            assert not _not_loopback_tcp(sockets), f"{service.name}: {sockets}"
            listening = [s for s in sockets if s[2] == LISTEN]
            assert len(listening) == 1, f"{service.name} listens on {listening}"


# --- the secure profile ------------------------------------------------------------------


def test_antnav_up_secure_runs_the_whole_mission_and_records_every_topic(tmp_path: Path) -> None:
    """The ACL lets every service do its job: the same mission as without it."""
    namespace = unique_namespace("antnav-up-secure")
    recording = tmp_path / "secure.mcap"
    command = [
        sys.executable, "-m", "antnav.cli", "up", "--secure", "--json", "--quiet",
        "--scenario", "sample-small", "--lockstep", "--namespace", namespace,
        "--record", str(recording), "--log-dir", str(tmp_path / "logs"),
    ]  # fmt: skip
    result = subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["reached"] is True and report["collisions"] == 0, report
    assert report["exit_codes"] == dict.fromkeys(SERVICE_NAMES, 0)
    topics = Topics(namespace)
    counts = inspect_recording(recording).counts()
    keys = [topics.map, topics.clock, topics.global_path, topics.odom, topics.sensed,
            topics.cmd_vel, topics.local_plan, topics.nav_status, topics.ground_truth,
            *map(topics.status, SERVICE_NAMES)]  # fmt: skip
    missing = [key for key in keys if counts.get(key, 0) == 0]
    assert not missing, (missing, counts)
    assert counts[topics.outcome] == 1 and counts[topics.map] == 1


class Bus:
    """Everything that got into the bus, as the router's own (unfiltered) session saw it."""

    def __init__(self, session: zenoh.Session, topics: Topics) -> None:
        self.lock = threading.Lock()
        self.payloads: set[bytes] = set()
        self.deletes: list[str] = []
        self._subscriber = session.declare_subscriber(topics.everything, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        with self.lock:
            if sample.kind == zenoh.SampleKind.DELETE:
                self.deletes.append(str(sample.key_expr))
            else:
                self.payloads.add(sample.payload.to_bytes())

    def seen(self, payloads: set[bytes]) -> set[bytes]:
        with self.lock:
            return payloads & self.payloads


class Attacker:
    """A session trying to move the robot and replace the map, every way it can."""

    def __init__(self, name: str, session: zenoh.Session, topics: Topics) -> None:
        self.name = name
        self.session = session
        self.topics = topics
        self.sent: set[bytes] = set()
        self.queries_received = 0
        self.entities: list[object] = []
        self.publishers: dict[str, zenoh.Publisher] = {}
        self._map_payload = b"attacker map"

    def impersonate(self) -> None:
        """Declare the local planner's, map server's and global planner's tokens, and
        complete queryables on the map and on plans."""
        for service in ("local_planner", "map_server", "global_planner"):
            self.entities.append(declare_alive(self.session, self.topics, service))
        for key in (self.topics.map, self.topics.plan):
            self.entities.append(self.session.declare_queryable(key, self._on_query, complete=True))

    def _on_query(self, query: zenoh.Query) -> None:
        self.queries_received += 1
        query.reply(query.key_expr, self._map_payload)

    def arm(self, legit_map: MapMsg) -> None:
        self._map_payload = encode(
            msgspec.structs.replace(
                legit_map,
                revision=legit_map.revision + 1,
                cells=bytes(len(legit_map.cells)),
                source=f"attacker {self.name}",
            )
        )
        self.publishers = {
            key: self.session.declare_publisher(key)
            for key in (self.topics.cmd_vel, self.topics.nav_status, self.topics.map)
        }

    def attack(self, tick: int) -> None:
        """Put a command and a final status for ``tick``, a new map and a map update;
        delete the map."""
        stamp = Time.now()
        messages = {
            self.topics.cmd_vel: VelocityCommand(stamp=stamp, tick=tick, v_mps=0.5, w_rps=0.4),
            self.topics.nav_status: NavigationStatus(
                stamp=stamp,
                tick=tick,
                status="stuck",
                reason=f"attacker {self.name}",
                replans=0,
                distance_to_goal_m=1.0,
            ),
            self.topics.map_updates: MapUpdate(
                stamp=stamp, revision=tick + 2, added=[[5, 3], [5, 4]]
            ),
        }
        for key, msg in messages.items():
            payload = encode(msg)
            self.sent.add(payload)
            self.session.put(key, payload)
            if key in self.publishers:
                self.publishers[key].put(payload)
        self.sent.add(self._map_payload)
        self.session.put(self.topics.map, self._map_payload)
        self.publishers[self.topics.map].put(self._map_payload)
        self.session.delete(self.topics.map)


def _secure_options(profile: SecureProfile, hub: LocalHub, user: str) -> BusOptions:
    return BusOptions(
        hub.bus.namespace, config_file=str(profile.client_config(user)), connect=(hub.bus.endpoint,)
    )


@contextmanager
def _attackers(profile: SecureProfile, hub: LocalHub, tmp_path: Path) -> Iterator[list[Attacker]]:
    """The sessions that get onto the bus at all (the others' failure is asserted here)."""
    namespace, endpoint = hub.bus.namespace, hub.bus.endpoint
    no_credentials = BusOptions(namespace, connect=(endpoint,), connect_timeout_s=0.5)
    with pytest.raises(BusError, match="Unable to connect"), open_session(no_credentials):
        pass
    wrong = tmp_path / "wrong-password.json5"
    wrong.write_text(
        msgspec.json.encode(client_config("local_planner", "guess", endpoint)).decode()
    )
    wrong_options = BusOptions(namespace, config_file=str(wrong), connect=(endpoint,))
    with pytest.raises(BusError, match="Unable to connect"), open_session(wrong_options):
        pass
    joined = {
        # a peer does not fail when its connection is refused: it is simply alone
        "peer without credentials": BusOptions(
            namespace, mode="peer", connect=(endpoint,), listen=(ANY_LOOPBACK_PORT,)
        ),
        "observer": _secure_options(profile, hub, "observer"),
        "recorder": _secure_options(profile, hub, "recorder"),
        "observer as a peer": BusOptions(
            namespace,
            config_file=str(profile.client_config("observer")),
            mode="peer",
            connect=(endpoint,),
            listen=(ANY_LOOPBACK_PORT,),
        ),
    }
    with ExitStack() as stack:
        yield [
            Attacker(name, stack.enter_context(open_session(options)), hub.bus.topics)
            for name, options in joined.items()
        ]


def _moved_m(start: Odometry, odom: Odometry) -> float:
    return float(((odom.x - start.x) ** 2 + (odom.y - start.y) ** 2) ** 0.5)


def _after(odoms: list[Odometry], tick: int) -> list[Odometry]:
    return [m for m in odoms if m.tick > tick]


@needs_proc
def test_only_the_local_planner_moves_the_robot_and_only_the_map_server_sets_the_map(
    tmp_path: Path,
) -> None:
    namespace = unique_namespace("antnav-secure")
    profile = write_secure_profile(tmp_path / "profile", namespace=namespace)
    scenario = tmp_path / "open-field.toml"
    scenario.write_text(OPEN_FIELD)
    with ExitStack() as stack:
        hub = stack.enter_context(open_local_hub(namespace, config_file=str(profile.router_config)))
        topics = hub.bus.topics
        bus = Bus(hub.session, topics)
        maps = stack.enter_context(collect(hub.session, topics.map, MapMsg))
        odoms = stack.enter_context(collect(hub.session, topics.odom, Odometry))
        services = {
            name: stack.enter_context(
                run_service(
                    f"services.{name}",
                    [*args, "--config", str(profile.client_config(name))],
                    hub,
                )
            )
            for name, args in {
                "map_server": ["--scenario", str(scenario)],
                "simulator": ["--scenario", str(scenario), "--realtime"],
            }.items()
        }
        wait_for_services(hub.session, topics, list(services), STARTUP_TIMEOUT_S)
        for name, service in services.items():  # clients of the router: no listener at all
            sockets = inet_sockets(service.process.pid)
            assert sockets and not _not_loopback_tcp(sockets), f"{name}: {sockets}"
            assert not [s for s in sockets if s[2] == LISTEN], f"{name} listens: {sockets}"
        legit_map = maps.wait_for(lambda m: len(m) >= 1, WAIT_S)[0]
        attackers = stack.enter_context(_attackers(profile, hub, tmp_path))

        # 1. Nobody else can pass for the local planner: the simulator does not start.
        for attacker in attackers:
            attacker.impersonate()
        time.sleep(1.0)
        assert not is_alive(hub.session, topics, "local_planner")
        assert not odoms.messages, "the simulator started for an impostor"

        # 2. The real local planner's user joins and answers the simulator's probe.
        planner = stack.enter_context(open_session(_secure_options(profile, hub, "local_planner")))
        status_pub = stack.enter_context(Publisher(planner, topics.nav_status, NavigationStatus))
        command_pub = stack.enter_context(Publisher(planner, topics.cmd_vel, VelocityCommand))
        goals = stack.enter_context(collect(planner, topics.goal, NavigationGoal))
        stack.enter_context(declare_alive(planner, topics, "local_planner"))
        probe = odoms.wait_for(lambda m: len(m) >= 1, WAIT_S)[0]

        def status(state: str, goal_id: str = "") -> NavigationStatus:
            return NavigationStatus(
                stamp=Time.now(), tick=probe.tick, status=state,  # type: ignore[arg-type]
                reason="", replans=0, distance_to_goal_m=6.0, goal_id=goal_id,
            )  # fmt: skip

        status_pub.publish(status("idle"))  # has the probe, no goal yet: the simulator sends it
        goal = goals.wait_for(lambda m: len(m) >= 1, WAIT_S)[0]
        status_pub.publish(status("ready", goal.goal_id))
        start = odoms.wait_for(lambda m: any(o.tick >= 2 for o in m), WAIT_S)[-1]

        # 3. Every attacker puts commands, final statuses and maps for ~15 ticks.
        for attacker in attackers:
            attacker.arm(legit_map)
        began = time.monotonic()
        while time.monotonic() - began < ATTACK_S:
            tick = odoms.latest().tick  # type: ignore[union-attr]
            for attacker in attackers:
                attacker.attack(tick)
            time.sleep(PERIOD_S)
        during = _after(
            odoms.wait_for(lambda m: len(_after(m, start.tick)) >= 10, WAIT_S), start.tick
        )
        moved_by_attack = [o for o in during if _moved_m(start, o) > 0.0 or o.v != 0.0]
        assert not moved_by_attack, f"the robot moved: {moved_by_attack[:3]}"
        sent = set().union(*(a.sent for a in attackers))
        assert not bus.seen(sent), "an attacker's message got onto the bus"
        assert not bus.deletes, bus.deletes
        assert all(services[name].alive() for name in services), "a service died"
        # the map is the map server's, published and answered
        assert all(m == legit_map for m in maps.messages), maps.messages
        with open_session(_secure_options(profile, hub, "global_planner")) as reader:
            # every queryable's every reply: nothing chosen, nothing consolidated away
            replies = list(
                reader.get(
                    topics.map,
                    target=zenoh.QueryTarget.ALL,
                    consolidation=zenoh.ConsolidationMode.NONE,
                    timeout=WAIT_S,
                )
            )
        assert [decode(r.ok.payload.to_bytes(), MapMsg) for r in replies if r.ok] == [legit_map]
        assert all(r.ok for r in replies), [r.err for r in replies if r.err]
        # no global planner runs: nobody may answer a plan query in its place
        plans = planner.get(
            topics.plan,
            target=zenoh.QueryTarget.ALL,
            consolidation=zenoh.ConsolidationMode.NONE,
            timeout=WAIT_S,
        )
        assert not list(plans)
        assert {a.name: a.queries_received for a in attackers} == dict.fromkeys(
            (a.name for a in attackers), 0
        )

        # 4. Positive control: the local planner's commands do move the robot.
        began = time.monotonic()
        while time.monotonic() - began < DRIVE_S:
            tick = odoms.latest().tick  # type: ignore[union-attr]
            command_pub.publish(VelocityCommand(stamp=Time.now(), tick=tick, v_mps=0.4, w_rps=0.0))
            time.sleep(PERIOD_S)
        moved = odoms.wait_for(lambda m: _moved_m(start, m[-1]) > 0.1, WAIT_S)[-1]
        assert moved.v > 0.0, moved
