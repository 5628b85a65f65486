"""Between the wire and the cores: maps, plan results and sensor readings."""

from __future__ import annotations

from typing import Protocol, get_args

import numpy as np

from common.grid import OccupancyGrid
from common.messages.codec import MessageError, one_line
from common.messages.fields import Algorithm
from common.messages.limits import MAX_MAP_CELLS
from common.messages.map_messages import MapMsg
from common.messages.planning import PlanResultMsg
from common.messages.sensing import MovingObstacle, SensedObstaclesMsg
from common.messages.stamp import Time
from common.obstacles import MovingObstacleEstimate, SensedObstacles


def map_to_msg(grid: OccupancyGrid, revision: int) -> MapMsg:
    """The wire form of ``grid`` at map revision ``revision``."""
    if grid.rows * grid.cols > MAX_MAP_CELLS:
        raise MessageError(
            f"map of {grid.rows}×{grid.cols} cells exceeds the {MAX_MAP_CELLS}-cell limit"
        )
    try:
        return MapMsg(
            revision=revision,
            rows=grid.rows,
            cols=grid.cols,
            cell_size_m=float(grid.cell_size_m),
            origin_x_m=float(grid.origin_xy_m[0]),
            origin_y_m=float(grid.origin_xy_m[1]),
            cells=np.packbits(grid.blocked.ravel(), bitorder="big").tobytes(),
            source=grid.source[-256:],
        )
    except ValueError as err:  # the map reaches beyond MAX_COORDINATE_M
        raise MessageError(f"{MapMsg.SCHEMA}: {one_line(err)}") from None


def msg_to_grid(msg: MapMsg) -> OccupancyGrid:
    """The :class:`OccupancyGrid` a :class:`MapMsg` carries (already validated on decode)."""
    n_cells = msg.rows * msg.cols
    bits = np.unpackbits(np.frombuffer(msg.cells, dtype=np.uint8), count=n_cells, bitorder="big")
    return OccupancyGrid(
        bits.reshape(msg.rows, msg.cols).astype(np.bool_),
        cell_size_m=msg.cell_size_m,
        origin_xy_m=(msg.origin_x_m, msg.origin_y_m),
        source=msg.source or f"map revision {msg.revision}",
    )


class PlanResultLike(Protocol):
    """What :func:`plan_result_to_msg` reads (``services.global_planner.planner.PlanResult``)."""

    @property
    def algorithm(self) -> str: ...
    @property
    def path(self) -> list[tuple[int, int]]: ...
    @property
    def length(self) -> float: ...
    @property
    def pruned_path(self) -> list[tuple[int, int]]: ...
    @property
    def pruned_length(self) -> float: ...
    @property
    def turning_points(self) -> int: ...
    @property
    def convergence_iteration(self) -> int | None: ...
    @property
    def runtime_s(self) -> float: ...


_ALGORITHMS: tuple[Algorithm, ...] = get_args(Algorithm)


def _algorithm(name: str) -> Algorithm:
    """``name`` as a planner algorithm; :class:`MessageError` if it is none."""
    for algorithm in _ALGORITHMS:
        if algorithm == name:
            return algorithm
    raise MessageError(
        f"{PlanResultMsg.SCHEMA}: algorithm {name!r} is not one of {', '.join(_ALGORITHMS)}"
    )


def plan_result_to_msg(request_id: str, result: PlanResultLike) -> PlanResultMsg:
    """The wire form of a planner result answering ``request_id``."""
    return PlanResultMsg(
        request_id=request_id,
        algorithm=_algorithm(result.algorithm),
        path=[(int(r), int(c)) for r, c in result.path],
        length=float(result.length),
        pruned_path=[(int(r), int(c)) for r, c in result.pruned_path],
        pruned_length=float(result.pruned_length),
        turning_points=int(result.turning_points),
        convergence_iteration=(
            None if result.convergence_iteration is None else int(result.convergence_iteration)
        ),
        runtime_s=float(result.runtime_s),
    )


def sensed_to_msg(sensed: SensedObstacles, tick: int) -> SensedObstaclesMsg:
    """The wire form of a sensor reading taken at control tick ``tick``."""
    return SensedObstaclesMsg(
        stamp=Time.from_seconds(sensed.time_s),
        tick=tick,
        cells=[(int(r), int(c)) for r, c in sensed.cells],
        moving=[
            MovingObstacle(id=o.id, x=o.x, y=o.y, vx=o.vx, vy=o.vy, shape=o.shape, size_m=o.size_m)
            for o in sensed.moving
        ],
        cleared=[(int(r), int(c)) for r, c in sensed.cleared],
    )


def msg_to_sensed(msg: SensedObstaclesMsg) -> SensedObstacles:
    """The :class:`SensedObstacles` the local planner's core consumes."""
    return SensedObstacles(
        time_s=msg.stamp.to_seconds(),
        cells=[(r, c) for r, c in msg.cells],
        moving=[
            MovingObstacleEstimate(
                id=o.id, x=o.x, y=o.y, vx=o.vx, vy=o.vy, shape=o.shape, size_m=o.size_m
            )
            for o in msg.moving
        ],
        cleared=[(r, c) for r, c in msg.cleared],
    )
