"""The `antnav` command line, run for real as a subprocess: outputs, exit statuses, errors."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

import pytest

from common.data import paper_map_path
from tests.shared_data import MOVINGAI_DIR

REPO = Path(__file__).resolve().parents[2]
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

PLAN_FIELDS = {
    "start",
    "start_xy_m",
    "goal",
    "goal_xy_m",
    "cell_size_m",
    "path",
    "path_xy_m",
    "length",
    "length_m",
    "pruned_path_xy_m",
    "pruned_length_m",
    "pruned_path",
    "pruned_length",
    "turning_points",
    "convergence_iteration",
    "history",
    "runtime_s",
}


def antnav(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "antnav.cli", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def write_map(folder: Path, name: str, text: str) -> str:
    path = folder / name
    path.write_text(text)
    return str(path)


@pytest.fixture
def open_map(tmp_path: Path) -> str:
    return write_map(tmp_path, "open.txt", "......\n......\n......\n......\n")


def assert_one_line_error(proc: subprocess.CompletedProcess[str], status: int) -> str:
    assert proc.returncode == status, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("antnav: error: ")
    return lines[0].removeprefix("antnav: error: ")


@pytest.mark.parametrize("algorithm", ["astar", "aco", "improved-aco"])
def test_plan_json_fields(algorithm: str) -> None:
    grid_path = str(paper_map_path("20x20"))
    proc = antnav(
        "plan",
        "--map",
        grid_path,
        "--start",
        "0,0",
        "--goal",
        "19,19",
        "--algorithm",
        algorithm,
        "--iterations",
        "10",
        "--json",
    )
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stdout.splitlines()
    assert len(lines) == 1
    result = json.loads(lines[0])
    assert set(result) >= PLAN_FIELDS, PLAN_FIELDS - set(result)
    assert result["path"][0] == [0, 0]
    assert result["path"][-1] == [19, 19]
    assert result["pruned_path"][0] == [0, 0]
    assert result["pruned_path"][-1] == [19, 19]
    assert result["length"] > 0
    assert result["pruned_length"] <= result["length"] + 1e-9
    assert isinstance(result["turning_points"], int)
    assert isinstance(result["runtime_s"], float)
    assert result["runtime_s"] >= 0
    if algorithm == "astar":
        assert result["convergence_iteration"] is None
        assert result["history"] == []
    else:
        assert isinstance(result["convergence_iteration"], int)
        assert 1 <= result["convergence_iteration"] <= 10
        assert len(result["history"]) == 10
        assert result["history"][-1] == pytest.approx(result["length"])


def test_plan_queries_match_movingai_optimal_lengths() -> None:
    scen = MOVINGAI_DIR / "arena.map.scen"
    grid_path = MOVINGAI_DIR / "arena.map"
    if not (scen.is_file() and grid_path.is_file()):
        pytest.skip(f"shared MovingAI maps not found in {MOVINGAI_DIR}")
    proc = antnav(
        "plan",
        "--queries",
        str(scen),
        "--map",
        str(grid_path),
        "--algorithm",
        "astar",
        "--json",
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    lines = [json.loads(line) for line in proc.stdout.splitlines()]
    assert len(lines) == 130
    for line in lines:
        assert {"start", "goal", "optimal", "length"} <= set(line)
        assert line["length"] == pytest.approx(line["optimal"], abs=1e-6)
        assert line["path"][0] == line["start"]
        assert line["path"][-1] == line["goal"]


BAD_INPUTS = {
    "missing map file": (["--map", "{tmp}/no-such-map.txt"], "bad_map"),
    "malformed map": (["--map", "{ragged}"], "bad_map"),
    "start off the map": (["--map", "{open}", "--start", "9,0"], "bad_cell"),
    "goal blocked": (["--map", "{blocked_goal}", "--goal", "0,3"], "bad_cell"),
    "malformed start": (["--map", "{open}", "--start", "1,x"], "bad_argument"),
    "unknown algorithm": (["--map", "{open}", "--algorithm", "dijkstra"], "bad_argument"),
    "zero iterations": (["--map", "{open}", "--iterations", "0"], "bad_argument"),
}


def bad_input_args(tmp_path: Path, case: str) -> tuple[list[str], str]:
    files = {
        "tmp": str(tmp_path),
        "open": write_map(tmp_path, "open.txt", "......\n......\n......\n......\n"),
        "ragged": write_map(tmp_path, "ragged.txt", "......\n.....\n......\n"),
        "blocked_goal": write_map(tmp_path, "blocked.txt", "...#..\n......\n......\n"),
    }
    template, code = BAD_INPUTS[case]
    given = [arg.format(**files) for arg in template]
    defaults = {"--start": "0,0", "--goal": "2,5"}
    for option, value in defaults.items():
        if option not in given:
            given += [option, value]
    return ["plan", *given], code


@pytest.mark.parametrize("case", list(BAD_INPUTS))
def test_bad_input_is_one_line_exit_2(tmp_path: Path, case: str) -> None:
    args, _ = bad_input_args(tmp_path, case)
    proc = antnav(*args)
    assert_one_line_error(proc, 2)
    assert proc.stdout == ""


@pytest.mark.parametrize("case", list(BAD_INPUTS))
def test_bad_input_with_json_prints_error_object(tmp_path: Path, case: str) -> None:
    args, code = bad_input_args(tmp_path, case)
    proc = antnav(*args, "--json")
    message = assert_one_line_error(proc, 2)
    lines = proc.stdout.splitlines()
    assert len(lines) == 1
    payload = json.loads(lines[0])
    assert set(payload) == {"error"}
    assert set(payload["error"]) == {"code", "message"}
    assert payload["error"]["code"] == code
    assert payload["error"]["message"] == message


def test_unreachable_goal_is_exit_3_no_path(tmp_path: Path) -> None:
    walled = write_map(tmp_path, "wall.txt", "..#...\n..#...\n..#...\n..#...\n")
    args = ["plan", "--map", walled, "--start", "0,0", "--goal", "3,5"]
    proc = antnav(*args, "--json")
    message = assert_one_line_error(proc, 3)
    payload = json.loads(proc.stdout)
    assert payload["error"]["code"] == "no_path"
    assert payload["error"]["message"] == message
    plain = antnav(*args)
    assert_one_line_error(plain, 3)
    assert plain.stdout == ""


def test_readable_summary_gives_lengths_in_metres_then_cells_rounded(open_map: str) -> None:
    args = ["plan", "--map", open_map, "--start", "0,0", "--goal", "3,5", "--algorithm", "astar"]
    as_json = json.loads(antnav(*args, "--json").stdout)
    proc = antnav(*args)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    lines = {line[:21].strip(): line[21:] for line in proc.stdout.splitlines()}
    assert lines["path"].startswith(f"{as_json['length_m']:.2f} m ({as_json['length']:.2f} cells)")
    assert lines["pruned path"].startswith(
        f"{as_json['pruned_length_m']:.2f} m ({as_json['pruned_length']:.2f} cells)"
    )
    assert lines["start"] == "(0.5, 3.5) m, cell (0, 0)"  # y up: row 0 is the top row
    assert lines["goal"] == "(5.5, 0.5) m, cell (3, 5)"
    assert repr(as_json["length"]) not in proc.stdout  # rounded for a reader


# --- metres in the map frame ---------------------------------------------------------

ROS_ORIGIN = (-1.0, 2.0)
"""The lower-left corner of the test ROS map, in metres."""


def write_ros_map(folder: Path, blocked: Sequence[tuple[int, int]] = ()) -> str:
    """A 4-row × 8-column ROS map_server map (YAML + binary PGM) with 0.25 m cells."""
    rows, cols = 4, 8
    pixels = bytearray([254] * (rows * cols))  # white: free
    for row, col in blocked:
        pixels[row * cols + col] = 0  # black: occupied
    (folder / "room.pgm").write_bytes(f"P5\n{cols} {rows}\n255\n".encode() + bytes(pixels))
    yaml_path = folder / "room.yaml"
    yaml_path.write_text(
        "image: room.pgm\nresolution: 0.25\n"
        f"origin: [{ROS_ORIGIN[0]}, {ROS_ORIGIN[1]}, 0.0]\n"
        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    return str(yaml_path)


def test_ros_map_with_quarter_metre_cells_plans_between_points_in_metres(tmp_path: Path) -> None:
    ros_map = write_ros_map(tmp_path)
    args = ["plan", "--map", ros_map, "--start-xy", "-0.9,2.9", "--goal-xy", "0.9,2.1"]
    proc = antnav(*args, "--algorithm", "astar", "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    # x right and y up from the origin: (-0.9, 2.9) is in the top row's first cell and
    # (0.9, 2.1) in the bottom row's last one.
    assert result["start"] == [0, 0]
    assert result["goal"] == [3, 7]
    assert result["cell_size_m"] == 0.25
    straight_then_diagonal = 4 + 3 * math.sqrt(2)  # cells
    assert result["length"] == pytest.approx(straight_then_diagonal)
    assert result["length_m"] == pytest.approx(0.25 * straight_then_diagonal)
    assert result["pruned_length_m"] == pytest.approx(0.25 * result["pruned_length"])
    assert result["path_xy_m"][0] == pytest.approx([-0.875, 2.875])
    assert result["path_xy_m"][-1] == pytest.approx([0.875, 2.125])
    assert result["start_xy_m"] == result["path_xy_m"][0]
    assert len(result["path_xy_m"]) == len(result["path"])
    summary = antnav(*args, "--algorithm", "astar")
    assert summary.returncode == 0, summary.stderr
    assert f"{0.25 * straight_then_diagonal:.2f} m ({straight_then_diagonal:.2f} cells)" in (
        summary.stdout
    )
    assert "room.yaml (4 × 8 cells of 0.25 m, origin (-1, 2) m)" in summary.stdout


@pytest.mark.parametrize(
    ("option", "value", "problem"),
    [
        ("--start-xy", "-1.5,2.5", "is off the map (x -1 to 1 m, y 2 to 3 m)"),
        ("--goal-xy", "1.0,2.5", "is off the map"),  # the far edge belongs to no cell
        ("--goal-xy", "-0.4,2.6", "is in blocked cell (1, 2)"),
    ],
)
def test_a_point_off_the_map_or_blocked_is_one_line_naming_option_and_value(
    tmp_path: Path, option: str, value: str, problem: str
) -> None:
    ros_map = write_ros_map(tmp_path, blocked=[(1, 2)])
    other = "--goal-xy" if option == "--start-xy" else "--start-xy"
    proc = antnav("plan", "--map", ros_map, option, value, other, "-0.9,2.9", "--json")
    message = assert_one_line_error(proc, 2)
    x, y = (float(v) for v in value.split(","))
    assert message.startswith(f"{option} ({x:g}, {y:g}) m ")
    assert problem in message
    assert json.loads(proc.stdout) == {"error": {"code": "bad_cell", "message": message}}


@pytest.mark.parametrize(
    "args",
    [
        ["--start-xy", "1,nan", "--goal", "0,0"],
        ["--start-xy", "1", "--goal", "0,0"],
        ["--start", "0,0", "--start-xy", "0.5,0.5", "--goal", "1,1"],
        ["--goal", "1,1"],
    ],
    ids=["not-finite", "one-number", "cell-and-point", "no-start"],
)
def test_bad_start_arguments_are_one_line_exit_2(open_map: str, args: list[str]) -> None:
    proc = antnav("plan", "--map", open_map, *args, "--json")
    message = assert_one_line_error(proc, 2)
    assert "--start" in message
    assert json.loads(proc.stdout)["error"]["code"] == "bad_argument"


# --- shipped maps by name --------------------------------------------------------------


def test_a_shipped_map_is_found_by_name() -> None:
    by_name = antnav(
        "plan", "--map", "paper-20x20", "--start", "0,0", "--goal", "19,19", "--algorithm",
        "astar", "--json",
    )  # fmt: skip
    by_file = antnav(
        "plan", "--map", str(paper_map_path("20x20")), "--start", "0,0", "--goal", "19,19",
        "--algorithm", "astar", "--json",
    )  # fmt: skip
    assert by_name.returncode == 0, by_name.stderr
    name_result, file_result = json.loads(by_name.stdout), json.loads(by_file.stdout)
    assert name_result["path"] == file_result["path"]


def test_an_unknown_map_name_lists_the_shipped_ones() -> None:
    proc = antnav("plan", "--map", "paper-21x21", "--start", "0,0", "--goal", "1,1", "--json")
    message = assert_one_line_error(proc, 2)
    assert message.startswith("paper-21x21: no such map file or shipped map")
    assert "paper-20x20" in message and "paper-30x30" in message
    assert json.loads(proc.stdout)["error"]["code"] == "bad_map"


# --- a .scen file of queries, for a reader -------------------------------------------


def test_queries_without_json_print_a_table_and_a_total(tmp_path: Path) -> None:
    grid_path = write_map(tmp_path, "room.txt", "......\n......\n..#...\n......\n")
    scen = tmp_path / "room.scen"
    scen.write_text(
        "version 1\n"
        "0\troom.txt\t6\t4\t0\t0\t5\t3\t6.24264069\n"  # x = col, y = row
        "0\troom.txt\t6\t4\t0\t0\t2\t2\t3\n"  # the blocked cell (2, 2)
    )
    args = ["plan", "--map", grid_path, "--queries", str(scen), "--algorithm", "astar"]
    as_json = [json.loads(line) for line in antnav(*args, "--json").stdout.splitlines()]
    proc = antnav(*args)
    assert proc.returncode == 2
    assert proc.stderr.strip() == "antnav: error: goal cell (2, 2) is blocked"
    lines = proc.stdout.splitlines()
    assert lines[0] == "room.scen on room.txt (4 × 6 cells of 1 m, origin (0, 0) m); astar (seed 0)"
    assert lines[1].split()[:4] == ["query", "start", "(m)", "goal"]
    first = lines[2].split()
    assert first[:5] == ["1", "(0.5,", "3.5)", "(5.5,", "0.5)"]
    assert first[5:8] == [f"{as_json[0]['length_m']:.2f}", f"{as_json[0]['length']:.2f}", "6.24"]
    assert lines[3].split()[-2:] == ["error:", "bad_cell"]
    assert lines[4] == (
        "2 queries: 1 planned, 1 failed; 1 of 1 at the .scen optimal length; planning "
        + lines[4].split("planning ")[1]
    )
    assert not any(line.lstrip().startswith("{") for line in lines)
    assert as_json[0]["length_m"] == as_json[0]["length"]  # 1 m cells
    assert as_json[1]["error"]["code"] == "bad_cell"
    assert as_json[1]["goal_xy_m"] == [2.5, 1.5]


def test_plot_writes_a_png(open_map: str, tmp_path: Path) -> None:
    out = tmp_path / "out.png"
    proc = antnav(
        "plan",
        "--map",
        open_map,
        "--start",
        "0,0",
        "--goal",
        "3,5",
        "--iterations",
        "10",
        "--plot",
        str(out),
    )
    assert proc.returncode == 0, proc.stderr
    assert out.read_bytes()[:8] == PNG_SIGNATURE


def test_plot_to_an_unwritable_path_is_one_line_exit_2(open_map: str, tmp_path: Path) -> None:
    out = tmp_path / "no-such-folder" / "out.png"
    proc = antnav(
        "plan", "--map", open_map, "--start", "0,0", "--goal", "3,5", "--plot", str(out), "--json"
    )
    message = assert_one_line_error(proc, 2)
    assert json.loads(proc.stdout) == {"error": {"code": "bad_output", "message": message}}


def test_experiment_global_writes_table_and_figures(tmp_path: Path) -> None:
    out = tmp_path / "exp"
    proc = antnav(
        "experiment",
        "global",
        "--seeds",
        "2",
        "--maps",
        "20x20",
        "--out",
        str(out),
        "--no-progress",
    )
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    table = (out / "global.md").read_text()
    assert (
        "| map | algorithm | path length | pruned length | convergence iter. | turning points "
        "| runtime (ms) | octile-optimal | paper (length / iter. / turns / s) |"
    ) in table
    for label in ("A*", "Traditional ACO", "Improved ACO (paper)", "Improved ACO + shortcut"):
        assert f"| 20x20 | {label} |" in table
    for figure in ("global-20x20-paths.png", "global-20x20-convergence.png"):
        assert (out / figure).read_bytes()[:8] == PNG_SIGNATURE
