"""`antnav navigate`, run for real as a subprocess: JSON fields, exit statuses, errors, pictures."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

NAVIGATE_FIELDS: dict[str, type | tuple[type, ...]] = {
    "reached": bool,
    "collisions": int,
    "min_clearance_m": (int, float),
    "trajectory_length_m": (int, float),
    "time_to_goal_s": (int, float),
    "steps": int,
    "replans": int,
    "compute_ms_per_step": (int, float),
    "samples_per_step": (int, float),
    "reason": str,
    "trajectory": list,
}

SMALL_SCENARIO = """\
name = "small"
time_limit_s = {time_limit_s}
seed = 0

[map]
inline = '''
........
........
........
........
'''

[start]
cell = [1, 0]

[goal]
cell = [1, 6]

[[moving_obstacles]]
shape = "disc"
size_m = 0.3
speed_mps = 0.4
route_cells = [[3, 1], [3, 6]]
mode = "pingpong"
"""
"""An open 4×8 room: the improved DWA crosses it in a few simulated seconds."""


def antnav(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "antnav.cli", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def write(folder: Path, name: str, text: str) -> str:
    path = folder / name
    path.write_text(text)
    return str(path)


def assert_one_line_error(proc: subprocess.CompletedProcess[str], status: int) -> str:
    assert proc.returncode == status, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("antnav: error: ")
    return lines[0].removeprefix("antnav: error: ")


def no_non_finite(text: str) -> None:
    """Strict JSON: Python's parser accepts NaN/Infinity unless told otherwise."""

    def refuse(name: str) -> None:
        raise AssertionError(f"non-finite number {name} in JSON")

    json.loads(text, parse_constant=refuse)


@pytest.fixture(scope="module")
def improved_20x20() -> tuple[subprocess.CompletedProcess[str], dict[str, object]]:
    proc = antnav(
        "navigate", "--scenario", "paper-20x20-dynamic", "--planner", "improved", "--json"
    )
    no_non_finite(proc.stdout)
    return proc, json.loads(proc.stdout)


def test_improved_reaches_the_20x20_goal(improved_20x20) -> None:
    proc, out = improved_20x20
    assert proc.returncode == 0, proc.stderr
    assert out["reached"] is True
    assert out["time_to_goal_s"] is not None
    assert out["time_to_goal_s"] > 0
    assert out["collisions"] == 0
    assert out["reason"] == "goal reached"


def test_json_has_every_field_with_its_type(improved_20x20) -> None:
    _, out = improved_20x20
    for name, kind in NAVIGATE_FIELDS.items():
        assert name in out, name
        assert isinstance(out[name], kind), (name, out[name])
        if kind in (int, (int, float)):
            assert not isinstance(out[name], bool), name
    assert len(out["trajectory"]) >= 2
    for row in out["trajectory"]:
        assert len(row) == 6
        assert all(isinstance(v, int | float) and math.isfinite(v) for v in row)
    assert out["trajectory"][0][0] == 0.0
    assert out["trajectory"][-1][0] == pytest.approx(out["time_to_goal_s"])
    assert out["trajectory_length_m"] > 0
    assert out["steps"] > 0


def test_summary_without_json() -> None:
    proc = antnav("navigate", "--scenario", "paper-20x20-dynamic")
    assert proc.returncode == 0, proc.stderr
    for word in ("reached", "reason", "trajectory length", "time to goal", "replans",
                 "collisions", "min clearance", "ms/step", "per step"):  # fmt: skip
        assert word in proc.stdout, word
    assert not proc.stdout.lstrip().startswith("{")


# --- bad scenarios: exit 2, one line naming the field -----------------------------

GOOD_HEAD = 'name = "bad"\ntime_limit_s = 5.0\n'
GOOD_BODY = "[map]\ninline = '''\n....\n....\n'''\n[start]\ncell = [1, 0]\n[goal]\ncell = [1, 3]\n"


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ('name = "bad"\ntime_limit_s = "long"\n' + GOOD_BODY, "time_limit_s"),
        (GOOD_HEAD + "speed = 3\n" + GOOD_BODY, "speed"),
        (GOOD_HEAD + GOOD_BODY.replace("cell = [1, 0]", "cell = [1, 0]\ncolour = 1"), "colour"),
        (GOOD_HEAD + GOOD_BODY.replace("....\n....", "#...\n#..."), "start.cell"),
        (GOOD_HEAD + GOOD_BODY.replace("[goal]", "[goal"), "line 10"),
    ],
    ids=["wrong-type", "unknown-field", "unknown-nested-field", "start-blocked", "toml-syntax"],
)
def test_bad_scenario_is_one_line_exit_2(tmp_path: Path, text: str, field: str) -> None:
    path = write(tmp_path, "bad.toml", text)
    message = assert_one_line_error(antnav("navigate", "--scenario", path), 2)
    assert path in message
    assert field in message


def test_bad_scenario_with_json_is_a_json_error(tmp_path: Path) -> None:
    path = write(tmp_path, "bad.toml", GOOD_HEAD + "speed = 3\n" + GOOD_BODY)
    proc = antnav("navigate", "--scenario", path, "--json")
    assert_one_line_error(proc, 2)
    assert json.loads(proc.stdout)["error"]["code"] == "bad_scenario"


def test_unknown_scenario_name_lists_the_shipped_ones() -> None:
    message = assert_one_line_error(antnav("navigate", "--scenario", "no-such-scenario"), 2)
    assert "paper-20x20-dynamic" in message


@pytest.mark.parametrize(
    "args",
    [
        ["--planner", "fastest"],
        ["--seed", "-1"],
        ["--seed", "x"],
        ["--animate", "out.mp4"],
        ["--plot", "no/such/folder/x.png"],
    ],
)
def test_bad_arguments_exit_2(args: list[str]) -> None:
    assert_one_line_error(antnav("navigate", "--scenario", "paper-20x20-dynamic", *args), 2)


def test_missing_scenario_argument_exits_2() -> None:
    assert_one_line_error(antnav("navigate"), 2)


# --- not reached: exit 3 with a reason -----------------------------------------------


def test_time_limit_exits_3_with_reason(tmp_path: Path) -> None:
    path = write(tmp_path, "short.toml", SMALL_SCENARIO.format(time_limit_s=1.0))
    proc = antnav("navigate", "--scenario", path, "--json")
    assert proc.returncode == 3, proc.stderr
    no_non_finite(proc.stdout)
    out = json.loads(proc.stdout)
    assert out["reached"] is False
    assert out["time_to_goal_s"] is None
    assert out["reason"] == "time limit"
    assert out["trajectory"][-1][0] == pytest.approx(1.0)


def test_time_limit_summary_exits_3(tmp_path: Path) -> None:
    path = write(tmp_path, "short.toml", SMALL_SCENARIO.format(time_limit_s=1.0))
    proc = antnav("navigate", "--scenario", path)
    assert proc.returncode == 3, proc.stderr
    assert "time limit" in proc.stdout


def test_goal_walled_off_exits_3(tmp_path: Path) -> None:
    text = GOOD_HEAD + GOOD_BODY.replace("....\n....", "..#.\n..#.")
    path = write(tmp_path, "walled.toml", text)
    message = assert_one_line_error(antnav("navigate", "--scenario", path), 3)
    assert "no path" in message


# --- pictures ------------------------------------------------------------------------


def test_plot_writes_a_png(tmp_path: Path) -> None:
    out = tmp_path / "run.png"
    proc = antnav("navigate", "--scenario", "paper-20x20-dynamic", "--plot", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    assert out.read_bytes().startswith(PNG_SIGNATURE)
    json.loads(proc.stdout)  # the plot does not disturb the JSON


def test_animate_writes_a_gif(tmp_path: Path) -> None:
    scenario = write(tmp_path, "small.toml", SMALL_SCENARIO.format(time_limit_s=30.0))
    out = tmp_path / "run.gif"
    proc = antnav("navigate", "--scenario", scenario, "--animate", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    assert out.read_bytes()[:4] == b"GIF8"
    from PIL import Image

    with Image.open(out) as gif:
        frames = gif.n_frames
    time_to_goal = json.loads(proc.stdout)["time_to_goal_s"]
    assert 2 <= frames <= min(120, math.ceil(time_to_goal) + 1)


# --- metres in the map frame -----------------------------------------------------------


def test_json_gives_the_paths_in_metres_beside_the_cells(improved_20x20) -> None:
    _, out = improved_20x20
    assert out["cell_size_m"] == 1.0
    assert out["goal"] == [19, 19]
    assert out["goal_xy_m"] == [19.5, 0.5]  # y up: row 19 is the bottom row
    assert out["start_xy_m"] == out["trajectory"][0][1:3]
    for cells in ("global_path", "followed_nodes"):
        metres = f"{cells}_xy_m"
        assert len(out[metres]) == len(out[cells])
        for (row, col), (x, y) in zip(out[cells], out[metres], strict=True):
            assert (x, y) == (col + 0.5, 20 - row - 0.5)


def test_summary_names_start_and_goal_in_metres_then_cells(tmp_path: Path) -> None:
    text = (
        SMALL_SCENARIO.format(time_limit_s=30.0)
        .replace("[map]\n", "[map]\ncell_size_m = 0.25\n")
        .replace("size_m = 0.3", "size_m = 0.1")
        .replace("speed_mps = 0.4", "speed_mps = 0.1")
    )
    proc = antnav("navigate", "--scenario", write(tmp_path, "quarter.toml", text))
    assert proc.returncode == 0, proc.stderr
    lines = {line[:21].strip(): line[21:] for line in proc.stdout.splitlines()}
    assert lines["map"] == "4 × 8 cells of 0.25 m, origin (0, 0) m"
    assert lines["start"] == "(0.125, 0.625) m, cell (1, 0)"
    assert lines["goal"] == "(1.625, 0.625) m, cell (1, 6)"
    assert lines["global path"].startswith("1.50 m (6.00 cells), 7 cells")


# --- progress while animating -----------------------------------------------------------


def run_on_a_terminal(*args: str, timeout: float = 300) -> tuple[int, str]:
    """``antnav`` with stderr on a pseudo-terminal (100 columns); its exit status and what
    reached the terminal."""
    import fcntl
    import os
    import pty
    import struct
    import termios

    controller, terminal = pty.openpty()
    fcntl.ioctl(terminal, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    proc = subprocess.Popen(
        [sys.executable, "-m", "antnav.cli", *args],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=terminal,
    )
    os.close(terminal)
    seen = b""
    while True:
        try:
            chunk = os.read(controller, 4096)
        except OSError:  # the other end closed: the process is gone
            break
        if not chunk:
            break
        seen += chunk
    os.close(controller)
    return proc.wait(timeout=timeout), seen.decode(errors="replace")


def test_animate_shows_progress_on_a_terminal(tmp_path: Path) -> None:
    scenario = write(tmp_path, "small.toml", SMALL_SCENARIO.format(time_limit_s=30.0))
    out = tmp_path / "run.gif"
    status, terminal = run_on_a_terminal("navigate", "--scenario", scenario, "--animate", str(out))
    assert status == 0, terminal
    assert "animating run.gif" in terminal
    assert "frame/s" in terminal or "frame]" in terminal
    assert out.read_bytes()[:4] == b"GIF8"


def test_animate_progress_is_off_with_no_progress_and_off_a_terminal(tmp_path: Path) -> None:
    scenario = write(tmp_path, "small.toml", SMALL_SCENARIO.format(time_limit_s=30.0))
    args = ("navigate", "--scenario", scenario, "--animate", str(tmp_path / "run.gif"))
    status, terminal = run_on_a_terminal(*args, "--no-progress")
    assert status == 0, terminal
    assert "animating" not in terminal
    piped = antnav(*args)
    assert piped.returncode == 0, piped.stderr
    assert piped.stderr == ""
