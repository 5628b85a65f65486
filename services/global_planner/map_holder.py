"""The global planner's copy of the map: a whole map replaces it, the next revision's
update is applied to it, and a plan works on the snapshot it took when it began."""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass
from typing import Literal

from common.grid import OccupancyGrid
from common.messages import MapMsg, MapUpdate, msg_to_grid

log = logging.getLogger("antnav.global_planner")

UpdateOutcome = Literal["applied", "stale", "gap"]


@dataclass(frozen=True)
class HeldMap:
    """The map a plan runs on, and its revision."""

    grid: OccupancyGrid
    revision: int


class MapHolder:
    """The planner's current map (thread-safe; every method is quick).

    A published MapMsg always replaces the map (the map server publishes its
    newest one; a restarted server starts again at revision 0).  A MapMsg
    that answers a query replaces it only when newer than the map held (the
    answer may have been overtaken by a publication).  A MapUpdate applies to
    revision ``revision - 1`` only; an older one is stale (the whole map that
    follows each update was already here), a newer one means one was missed.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._held: HeldMap | None = None
        self.ready = threading.Event()
        """Set once a map is held."""
        self.updates_applied = 0
        self.maps_received = 0

    def snapshot(self) -> HeldMap | None:
        with self._lock:
            return self._held

    @property
    def revision(self) -> int | None:
        held = self.snapshot()
        return None if held is None else held.revision

    def on_map(self, msg: MapMsg, *, from_query: bool = False) -> bool:
        """Take a whole map; True if it became the held map."""
        grid = msg_to_grid(msg)
        with self._lock:
            if from_query and self._held is not None and msg.revision <= self._held.revision:
                return False
            replaced = self._held is not None and self._held.revision != msg.revision
            self._held = HeldMap(grid, msg.revision)
            self.maps_received += 1
        if replaced:
            log.info("map revision %d (%d×%d)", msg.revision, msg.rows, msg.cols)
        self.ready.set()
        return True

    def on_update(self, update: MapUpdate) -> UpdateOutcome:
        """Apply an update; "gap" means the whole map should be fetched again."""
        with self._lock:
            held = self._held
            if held is None:
                return "gap"
            if update.revision <= held.revision:
                return "stale"
            if update.revision != held.revision + 1:
                return "gap"
            grid = held.grid
            cells = [*update.added, *update.removed]
            if not all(grid.contains((r, c)) for r, c in cells):
                return "gap"  # not an update of this map: fetch the real one
            blocked = grid.blocked.copy()
            for r, c in update.added:
                blocked[r, c] = True
            for r, c in update.removed:
                blocked[r, c] = False
            new = OccupancyGrid(blocked, grid.cell_size_m, grid.origin_xy_m, grid.source)
            self._held = HeldMap(new, update.revision)
            self.updates_applied += 1
        log.info(
            "map revision %d: %d cells blocked, %d freed",
            update.revision,
            len(update.added),
            len(update.removed),
        )
        return "applied"
