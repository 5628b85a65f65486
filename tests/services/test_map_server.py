"""The map server as a real process on an isolated loopback bus."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import zenoh

from common.bus import open_local_hub, open_session, unique_namespace, wait_for_services
from common.grid import OccupancyGrid
from common.map_formats import format_text_grid, load_map
from common.messages import MapMsg, MapUpdate, ServiceStatus, Time, decode, msg_to_grid
from common.topics import Topics
from services.map_server.core import MapSource, MapState, diff_grids
from tests.services.helpers import REPO, collect, is_alive, run_service

SERVICE = "map_server"
MAP_20 = REPO / "common" / "data" / "maps" / "paper-20x20.txt"
STARTUP_TIMEOUT_S = 10.0
WAIT_S = 5.0
T1 = Time(sec=1, nsec=0)


def query_map(session: zenoh.Session, topics: Topics) -> list[MapMsg]:
    """Every MapMsg answering one query on ``{ns}/map``."""
    replies = session.get(topics.map, timeout=WAIT_S)
    return [decode(r.ok.payload.to_bytes(), MapMsg) for r in replies if r.ok is not None]


def assert_same_grid(msg: MapMsg, expected: OccupancyGrid) -> None:
    grid = msg_to_grid(msg)
    assert grid.shape == expected.shape
    assert np.array_equal(grid.blocked, expected.blocked)
    assert grid.cell_size_m == expected.cell_size_m
    assert tuple(grid.origin_xy_m) == tuple(expected.origin_xy_m)


def write_grid(path: Path, grid: OccupancyGrid, mtime_step_s: int) -> None:
    """Rewrite a text map and move its mtime forward (coarse-mtime file systems too)."""
    write_whole(path, format_text_grid(grid), mtime_step_s)


def write_whole(path: Path, text: str, mtime_step_s: int) -> None:
    """Replace ``path`` at once (written beside it, then renamed, as editors save), its
    mtime ``mtime_step_s`` past the old one: the 0.5 s poller never reads half a file."""
    stamp = path.stat().st_mtime_ns + mtime_step_s * 1_000_000_000
    staged = path.with_name(path.name + ".tmp")
    staged.write_text(text, encoding="utf-8")
    os.utime(staged, ns=(stamp, stamp))
    os.replace(staged, path)


def bump_mtime(path: Path, step_s: int) -> None:
    st = path.stat()
    stamp = st.st_mtime_ns + step_s * 1_000_000_000
    os.utime(path, ns=(stamp, stamp))


# --- the core, no network -------------------------------------------------------------


def test_core_diffs_grids_and_counts_revisions() -> None:
    old = OccupancyGrid(np.array([[0, 1, 0], [0, 0, 1]], dtype=bool))
    new = OccupancyGrid(np.array([[1, 1, 0], [0, 0, 0]], dtype=bool))
    assert diff_grids(old, new) == ([(0, 0)], [(1, 2)])
    assert diff_grids(old, OccupancyGrid(np.zeros((3, 3), dtype=bool))) is None

    state = MapState(old)
    assert state.revision == 0
    assert state.apply(OccupancyGrid(old.blocked.copy(), source="other"), T1) is None
    change = state.apply(new, T1)
    assert change is not None and change.update is not None
    assert (change.update.revision, change.update.added, change.update.removed) == (
        1,
        [(0, 0)],
        [(1, 2)],
    )
    assert change.msg.revision == 1 and state.snapshot()[0] == change.msg
    resized = state.apply(OccupancyGrid(np.zeros((4, 4), dtype=bool)), T1)
    assert resized is not None and resized.update is None and resized.msg.revision == 2
    moved = state.apply(OccupancyGrid(np.zeros((4, 4), dtype=bool), cell_size_m=0.5), T1)
    assert moved is not None and moved.update is not None and moved.update.added == []


def test_core_scenario_source_watches_the_scenario_and_its_map() -> None:
    scenario = REPO / "sim" / "scenarios" / "paper-20x20-dynamic.toml"
    loaded = MapSource(scenario, "scenario").load()
    assert np.array_equal(loaded.grid.blocked, load_map(MAP_20).blocked)
    assert [p.resolve() for p in loaded.files] == [scenario.resolve(), MAP_20.resolve()]


# --- the service ----------------------------------------------------------------------


def test_serves_the_loaded_map_latched_to_late_joiners(tmp_path: Path) -> None:
    map_file = tmp_path / "map.txt"
    shutil.copy(MAP_20, map_file)
    expected = load_map(map_file)
    with open_local_hub(namespace=unique_namespace("map-server-test")) as hub:
        topics = hub.bus.topics
        with (
            collect(hub.session, topics.map, MapMsg) as published,
            run_service("services.map_server", ["--map", str(map_file)], hub) as service,
        ):
            wait_for_services(hub.session, topics, [SERVICE], STARTUP_TIMEOUT_S)
            (answer,) = query_map(hub.session, topics)
            assert answer.revision == 0
            assert_same_grid(answer, expected)
            assert answer.source.endswith("map.txt")
            # Published once at start, before the token: the subscriber above saw it.
            (first,) = published.wait_for(lambda msgs: len(msgs) >= 1, WAIT_S)
            assert first == answer

            # A session opened after the map was published gets it from the queryable.
            with open_session(hub.bus.client_options()) as late:
                assert query_map(late, topics) == [answer]
                # A query under a wildcard, with a payload it ignores, is answered too.
                replies = late.get(f"{topics.namespace}/*", payload=b"\x00junk", timeout=WAIT_S)
                keys = [str(r.ok.key_expr) for r in replies if r.ok is not None]
                assert topics.map in keys
            assert service.alive()


def test_scenario_name_serves_its_map() -> None:
    with open_local_hub(namespace=unique_namespace("map-server-test")) as hub:
        topics = hub.bus.topics
        with run_service("services.map_server", ["--scenario", "paper-20x20-dynamic"], hub):
            wait_for_services(hub.session, topics, [SERVICE], STARTUP_TIMEOUT_S)
            (answer,) = query_map(hub.session, topics)
            assert_same_grid(answer, load_map(MAP_20))


def test_file_changes_publish_an_update_then_the_map(tmp_path: Path) -> None:
    map_file = tmp_path / "map.txt"
    shutil.copy(MAP_20, map_file)
    original = load_map(map_file)
    assert not original.blocked[5, 5] and original.blocked[0, 11]
    changed = original.blocked.copy()
    changed[5, 5] = True  # blocked
    changed[0, 11] = False  # freed
    changed_grid = OccupancyGrid(changed)

    with open_local_hub(namespace=unique_namespace("map-server-test")) as hub:
        topics = hub.bus.topics
        with (
            collect(hub.session, topics.map, MapMsg) as maps,
            collect(hub.session, topics.map_updates, MapUpdate) as updates,
            collect(hub.session, topics.status(SERVICE), ServiceStatus) as status,
            run_service("services.map_server", ["--map", str(map_file)], hub) as service,
        ):
            wait_for_services(hub.session, topics, [SERVICE], STARTUP_TIMEOUT_S)
            maps.wait_for(lambda msgs: len(msgs) == 1, WAIT_S)

            write_grid(map_file, changed_grid, 1)
            (update,) = updates.wait_for(lambda msgs: len(msgs) >= 1, WAIT_S)
            assert (update.revision, update.added, update.removed) == (1, [(5, 5)], [(0, 11)])
            received = maps.wait_for(lambda msgs: len(msgs) >= 2, WAIT_S)
            assert received[1].revision == 1
            assert_same_grid(received[1], load_map(map_file))
            assert [m.revision for m in query_map(hub.session, topics)] == [1]

            # Touched, not changed: reloaded, but no new revision.
            bump_mtime(map_file, 2)
            status.wait_for(
                lambda msgs: bool(msgs) and msgs[-1].counters.get("reloads_unchanged") == 1,
                WAIT_S,
            )
            # Unreadable: logged, the old map kept and still served.
            write_whole(map_file, "0 1 0\n0 x 0\n", 3)
            last = status.wait_for(
                lambda msgs: bool(msgs) and msgs[-1].counters.get("reload_failures") == 1,
                WAIT_S,
            )[-1]
            assert last.counters["map_revision"] == 1
            assert [m.revision for m in query_map(hub.session, topics)] == [1]
            assert len(updates.messages) == 1 and len(maps.messages) == 2

            # Fixed again (back to the original): revision 2 undoes the first change.
            write_grid(map_file, original, 4)
            (_, update2) = updates.wait_for(lambda msgs: len(msgs) >= 2, WAIT_S)
            assert (update2.revision, update2.added, update2.removed) == (2, [(0, 11)], [(5, 5)])
            received = maps.wait_for(lambda msgs: len(msgs) >= 3, WAIT_S)
            assert received[2].revision == 2
            assert_same_grid(received[2], original)

            # Removed (e.g. mid-way through an editor's rename): the old map is kept.
            map_file.unlink()
            status.wait_for(
                lambda msgs: bool(msgs) and msgs[-1].counters.get("reload_failures") == 2,
                WAIT_S,
            )
            assert service.alive() and is_alive(hub.session, topics, SERVICE)
            assert [m.revision for m in query_map(hub.session, topics)] == [2]
        text = service.stderr()
    assert "map.txt:2: unknown character 'x'" in text
    assert "keeping map revision 1" in text


@pytest.mark.parametrize(
    ("content", "where"),
    [("010\n0x0\n", ":2: "), ("", ": file is empty")],
)
def test_a_bad_map_file_at_start_is_one_line_and_exit_2(
    tmp_path: Path, content: str, where: str
) -> None:
    bad = tmp_path / "bad.txt"
    bad.write_text(content, encoding="utf-8")
    result = subprocess.run(
        [sys.executable, "-m", "services.map_server", "--map", str(bad)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("map_server: error: ")
    assert f"{bad}{where}" in lines[0]


def test_bad_arguments_exit_2() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "services.map_server", "--scenario", "u-trap", "--cell-size", "2"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert result.returncode == 2
    assert "--cell-size applies to --map" in result.stderr
