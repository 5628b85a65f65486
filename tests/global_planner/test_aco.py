"""The ACO kernels: legality, determinism, the numba kernel against its plain-Python twin."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from common.data import paper_map_path
from common.geometry import step_allowed
from common.grid import OccupancyGrid
from common.map_formats import load_map
from services.global_planner.aco import (
    convergence_iteration,
    initial_pheromone,
    plan_aco,
    warm_up,
)
from services.global_planner.aco_kernel import (
    WORK_FIELDS,
    allowed_moves,
    heuristic_table,
    run_colony,
)
from services.global_planner.aco_params import ACOParams
from services.global_planner.aco_reference import run_colony_reference
from services.global_planner.astar import astar
from services.global_planner.rng import next_uniform, next_uniform_reference, seed_state


@pytest.fixture(scope="module", autouse=True)
def _compiled() -> None:
    warm_up()


def random_grid(seed: int, size: int = 12, density: float = 0.25) -> OccupancyGrid:
    rng = np.random.default_rng(seed)
    blocked = rng.random((size, size)) < density
    blocked[0, 0] = blocked[-1, -1] = False
    return OccupancyGrid(blocked)


def assert_legal(grid: OccupancyGrid, path: list[tuple[int, int]], corner_cutting: bool) -> None:
    assert len(set(path)) == len(path), "a path never revisits a cell"
    for (r0, c0), (r1, c1) in itertools.pairwise(path):
        assert max(abs(r1 - r0), abs(c1 - c0)) == 1
        move = {(-1, 0): 0, (-1, 1): 1, (0, 1): 2, (1, 1): 3, (1, 0): 4, (1, -1): 5, (0, -1): 6}
        k = move.get((r1 - r0, c1 - c0), 7)
        assert step_allowed(grid.blocked, r0, c0, k, corner_cutting)


def test_generator_matches_its_reference_draw_for_draw() -> None:
    compiled, plain = seed_state(42), [int(seed_state(42)[0])]
    for _ in range(1000):
        assert next_uniform(compiled) == next_uniform_reference(plain)


@pytest.mark.parametrize(
    "params",
    [
        ACOParams.traditional(),
        ACOParams.improved(),
        ACOParams.improved_paper(),
        ACOParams.improved(alpha=1.7),  # τ^α by math.pow (α = 1 skips it)
    ],
    ids=["traditional", "improved", "improved-paper", "improved-alpha-1.7"],
)
def test_numba_colony_equals_plain_python_colony_for_the_same_seed(params: ACOParams) -> None:
    grid = random_grid(1, size=10, density=0.2)
    start, goal = (0, 0), (9, 9)
    seed_path = astar(grid, start, goal)
    assert seed_path is not None and len(seed_path) > 9
    cols = grid.cols
    allowed = allowed_moves(grid.blocked, False)
    eta = heuristic_table(allowed, cols, 99, params.beta, params.sigma, params.goal_heuristic)
    args = dict(iterations=6, ants=8, alpha=params.alpha, evaporation=params.evaporation)
    tau_fast = initial_pheromone(grid, params, seed_path)
    tau_plain = tau_fast.copy()
    fast_path, fast_hist, _, _ = run_colony(
        allowed, eta, tau_fast, cols, 0, 99, args["iterations"], args["ants"], params.alpha,
        params.evaporation, params.q, params.best_worst, params.min_max, params.tau_min,
        params.tau_max, 0, params.shortcut, seed_state(7), np.zeros(4, dtype=np.int64),
    )  # fmt: skip
    plain_path, plain_hist = run_colony_reference(
        allowed, eta, tau_plain, cols, 0, 99, args["iterations"], args["ants"], params.alpha,
        params.evaporation, params.q, params.best_worst, params.min_max, params.tau_min,
        params.tau_max, params.shortcut, [int(seed_state(7)[0])],
    )  # fmt: skip
    assert fast_path.tolist() == plain_path
    assert fast_hist.tolist() == plain_hist
    np.testing.assert_array_equal(tau_fast, tau_plain)


@pytest.mark.parametrize("corner_cutting", [False, True])
@pytest.mark.parametrize("algorithm", ["traditional", "improved"])
def test_every_returned_path_is_legal(algorithm: str, corner_cutting: bool) -> None:
    for seed in range(8):
        grid = random_grid(seed)
        start, goal = (0, 0), (grid.rows - 1, grid.cols - 1)
        seed_path = astar(grid, start, goal, allow_corner_cutting=corner_cutting)
        if seed_path is None:
            continue
        params = getattr(ACOParams, algorithm)(
            iterations=10, ants=10, allow_corner_cutting=corner_cutting
        )
        result = plan_aco(grid, start, goal, params, seed, seed_path)
        assert result.path[0] == start and result.path[-1] == goal
        assert_legal(grid, result.path, corner_cutting)


def test_same_seed_same_result_and_other_seed_other_walks() -> None:
    grid = load_map(paper_map_path("20x20"))
    seed_path = astar(grid, (0, 0), (19, 19))
    a = plan_aco(grid, (0, 0), (19, 19), ACOParams.traditional(iterations=5), 11, seed_path)
    b = plan_aco(grid, (0, 0), (19, 19), ACOParams.traditional(iterations=5), 11, seed_path)
    c = plan_aco(grid, (0, 0), (19, 19), ACOParams.traditional(iterations=5), 12, seed_path)
    assert a.path == b.path and a.history == b.history
    assert a.iteration_best != c.iteration_best


def test_history_is_monotone_and_convergence_iteration_is_where_it_reaches_the_final_value() -> (
    None
):
    grid = load_map(paper_map_path("30x30"))
    seed_path = astar(grid, (0, 0), (29, 29))
    result = plan_aco(grid, (0, 0), (29, 29), ACOParams.improved(), 5, seed_path)
    assert len(result.history) == 100
    assert all(a >= b for a, b in zip(result.history, result.history[1:], strict=False))
    assert result.convergence_iteration is not None
    k = result.convergence_iteration
    assert result.history[k - 1] == result.length
    assert k == 1 or result.history[k - 2] > result.length
    assert all(0 < n <= 50 for n in result.arrived_per_iteration)


def test_convergence_iteration_is_one_based_and_none_without_a_path() -> None:
    assert convergence_iteration([5.0, 4.0, 4.0]) == 2
    assert convergence_iteration([3.0]) == 1
    assert convergence_iteration([float("inf")]) is None
    assert convergence_iteration([]) is None


def test_astar_region_gets_rho_times_tau_init_and_the_rest_tau_init() -> None:
    grid = OccupancyGrid(np.zeros((5, 5), dtype=bool))
    params = ACOParams.improved()
    tau = initial_pheromone(grid, params, [(0, 0), (1, 1), (2, 2)])
    cols = grid.cols
    east = 2
    assert tau[0 * cols + 0, east] == pytest.approx(params.rho * params.tau_init)  # (0,0)->(0,1)
    assert tau[3 * cols + 2, east] == pytest.approx(params.rho * params.tau_init)  # in R: row 3
    assert tau[4 * cols + 0, east] == pytest.approx(params.tau_init)  # (4,0) is outside R
    flat = initial_pheromone(grid, ACOParams.traditional(), [(0, 0), (1, 1)])
    assert np.all(flat == params.tau_init)


def test_min_max_bounds_hold_after_every_update() -> None:
    grid = load_map(paper_map_path("20x20"))
    params = ACOParams.improved(iterations=20)
    seed_path = astar(grid, (0, 0), (19, 19))
    allowed = allowed_moves(grid.blocked, False)
    eta = heuristic_table(allowed, 20, 399, params.beta, params.sigma, True)
    tau = initial_pheromone(grid, params, seed_path)
    run_colony(
        allowed, eta, tau, 20, 0, 399, 20, 50, params.alpha, params.evaporation, params.q,
        True, True, params.tau_min, params.tau_max, 0, True, seed_state(1),
        np.zeros(4, dtype=np.int64),
    )  # fmt: skip
    assert tau.min() >= params.tau_min and tau.max() <= params.tau_max


def test_goal_heuristic_prefers_the_neighbour_closer_to_the_goal() -> None:
    grid = OccupancyGrid(np.zeros((5, 5), dtype=bool))
    allowed = allowed_moves(grid.blocked, False)
    eta = heuristic_table(allowed, 5, 24, 5.0, 0.6, True)
    centre = 2 * 5 + 2
    south_east, north_west = 3, 7
    assert eta[centre, south_east] > eta[centre, north_west]
    plain = heuristic_table(allowed, 5, 24, 5.0, 0.6, False)
    assert plain[centre, south_east] == plain[centre, north_west]


def test_improved_aco_is_no_longer_than_traditional_on_the_paper_maps() -> None:
    for size in ("20x20", "30x30"):
        grid = load_map(paper_map_path(size))
        goal = (grid.rows - 1, grid.cols - 1)
        seed_path = astar(grid, (0, 0), goal)
        trad = [
            plan_aco(grid, (0, 0), goal, ACOParams.traditional(), s, seed_path) for s in range(5)
        ]
        imp = [plan_aco(grid, (0, 0), goal, ACOParams.improved(), s, seed_path) for s in range(5)]
        assert np.mean([r.length for r in imp]) <= np.mean([r.length for r in trad])


def test_dead_end_pocket_ants_back_out_and_still_arrive() -> None:
    # A pocket next to the start: ants that wander in must backtrack.
    text = ["....#", ".##.#", ".#..#", ".####", "....."]
    blocked = np.array([[ch == "#" for ch in row] for row in text])
    grid = OccupancyGrid(blocked)
    result = plan_aco(grid, (0, 0), (4, 4), ACOParams.traditional(iterations=5, ants=20), 3)
    assert all(n == 20 for n in result.arrived_per_iteration)
    assert result.path[-1] == (4, 4)


def test_bad_parameter_is_named() -> None:
    with pytest.raises(ValueError, match="evaporation"):
        ACOParams(evaporation=0.0).validate()
    with pytest.raises(ValueError, match="tau_max"):
        ACOParams(tau_min=2.0, tau_max=1.0).validate()


def test_the_colony_counts_its_work() -> None:
    """The profile's counters (benchmarks/compare_pmp.py): every ant walks once, each node
    of a returned path beyond the start was a step, no cell is weighed twice an iteration."""
    grid = random_grid(3, size=12, density=0.2)
    start, goal = (0, 0), (11, 11)
    seed_path = astar(grid, start, goal)
    assert seed_path is not None
    params = ACOParams.improved(iterations=7, ants=9)
    result = plan_aco(grid, start, goal, params, 5, seed_path)
    work = result.work
    assert list(work) == list(WORK_FIELDS)
    assert work["ant walks"] == 7 * 9
    assert work["steps"] >= work["ant walks"] * 11  # any path to (11, 11) has 11 steps or more
    assert 0 < work["cells weighed"] <= 7 * int((~grid.blocked).sum())
    assert work["backtracks"] >= 0


@pytest.mark.parametrize("cols", [1, 2, 3])
def test_narrow_maps_give_the_plain_python_colony_paths(cols: int) -> None:
    """Rows of fewer than 3 cells: a move is told from the rows and columns, not from the
    index difference (aco_kernel.move_between)."""
    grid = OccupancyGrid(np.zeros((7, cols), dtype=bool))
    goal = 7 * cols - 1
    seed_path = astar(grid, (0, 0), (6, cols - 1))
    assert seed_path is not None
    params = ACOParams.improved()
    allowed = allowed_moves(grid.blocked, False)
    eta = heuristic_table(allowed, cols, goal, params.beta, params.sigma, True)
    tau_fast = initial_pheromone(grid, params, seed_path)
    tau_plain = tau_fast.copy()
    common = (params.alpha, params.evaporation, params.q, params.best_worst, params.min_max,
              params.tau_min, params.tau_max)  # fmt: skip
    fast_path, fast_hist, _, _ = run_colony(
        allowed, eta, tau_fast, cols, 0, goal, 4, 5, *common, 0, params.shortcut,
        seed_state(3), np.zeros(4, dtype=np.int64),
    )  # fmt: skip
    plain_path, plain_hist = run_colony_reference(
        allowed, eta, tau_plain, cols, 0, goal, 4, 5, *common, params.shortcut,
        [int(seed_state(3)[0])],
    )  # fmt: skip
    assert fast_path.tolist() == plain_path and fast_hist.tolist() == plain_hist
    np.testing.assert_array_equal(tau_fast, tau_plain)
