"""The map on the wire: the whole grid (:class:`MapMsg`, latched) and its changes
(:class:`MapUpdate`)."""

from __future__ import annotations

import math
from typing import Annotated, ClassVar

import msgspec

from common.messages.fields import CellList, Count, Finite, Positive, ShortText
from common.messages.limits import MAX_COORDINATE_M, MAX_MAP_CELLS, MIN_CELL_SIZE_M
from common.messages.stamp import Time


class MapMsg(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """The occupancy grid with its metric placement (latched: published and served).

    ``cells`` is the grid bit-packed row-major, first cell in the most
    significant bit of the first byte (``numpy.packbits(blocked.ravel())``),
    ``ceil(rows * cols / 8)`` bytes, padding bits zero; base64 in JSON.
    ``revision`` increments whenever the map changes.
    """

    SCHEMA: ClassVar[str] = "antnav.Map"
    VERSION: ClassVar[int] = 1

    revision: Count
    rows: Annotated[int, msgspec.Meta(ge=1, le=MAX_MAP_CELLS)]
    cols: Annotated[int, msgspec.Meta(ge=1, le=MAX_MAP_CELLS)]
    cell_size_m: Positive
    origin_x_m: Finite
    """World x of the grid's lower-left corner (ROS map_server convention)."""
    origin_y_m: Finite
    cells: bytes
    source: ShortText = ""
    """Where the map came from (a file name), for humans."""

    def __post_init__(self) -> None:
        n_cells = self.rows * self.cols
        if n_cells > MAX_MAP_CELLS:
            raise ValueError(
                f"map of {self.rows}×{self.cols} = {n_cells} cells exceeds {MAX_MAP_CELLS}"
            )
        expected = (n_cells + 7) // 8
        if len(self.cells) != expected:
            raise ValueError(
                f"cells hold {len(self.cells)} bytes; a {self.rows}×{self.cols} map "
                f"needs {expected}"
            )
        padding = expected * 8 - n_cells
        if padding and self.cells[-1] & ((1 << padding) - 1):
            raise ValueError("padding bits after the last cell must be zero")
        if self.cell_size_m < MIN_CELL_SIZE_M:
            raise ValueError(f"cell_size_m = {self.cell_size_m!r} is below {MIN_CELL_SIZE_M:g} m")
        reach_m = max(abs(self.origin_x_m), abs(self.origin_y_m)) + (
            max(self.rows, self.cols) * self.cell_size_m
        )
        if math.isfinite(reach_m) and reach_m > MAX_COORDINATE_M:
            raise ValueError(
                f"a {self.rows}×{self.cols} map of {self.cell_size_m:g} m cells at origin "
                f"({self.origin_x_m:g}, {self.origin_y_m:g}) m reaches beyond "
                f"±{MAX_COORDINATE_M:g} m"
            )


class MapUpdate(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """Cells that became blocked (``added``) or free (``removed``); applying it to revision
    ``revision - 1`` gives ``revision``.

    A receiver that holds an older revision than ``revision - 1`` has missed an
    update and should fetch the whole map again.
    """

    SCHEMA: ClassVar[str] = "antnav.MapUpdate"
    VERSION: ClassVar[int] = 1

    stamp: Time
    revision: Count
    added: CellList
    removed: CellList = []
