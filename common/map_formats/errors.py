"""A map file that cannot be read (:class:`MapFormatError`, one line naming the file and
the line), and the size limit's message every format shares."""

from __future__ import annotations

import os
import re
from typing import Any

from common.grid import GridError
from common.messages import MAX_MAP_CELLS

PathLike = str | os.PathLike[str]


class MapFormatError(GridError):
    """A map file that cannot be read; ``str()`` is ``path:line: reason`` (or ``path: reason``)."""

    def __init__(self, path: PathLike, reason: str, line: int | None = None) -> None:
        self.path: str = os.fspath(path)
        self.line: int | None = line
        self.reason: str = re.sub(r"\s*[\r\n]+\s*", " ", reason).strip()
        super().__init__(str(self))

    def __str__(self) -> str:
        where = self.path if self.line is None else f"{self.path}:{self.line}"
        return f"{where}: {self.reason}"

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.path, self.reason, self.line))


def too_many_cells(rows: int, cols: int) -> str:
    """Why a ``rows`` × ``cols`` map is refused (more than :data:`MAX_MAP_CELLS` cells)."""
    return (
        f"a {rows}×{cols} map has {rows * cols} cells, more than antnav's limit of "
        f"{MAX_MAP_CELLS} (e.g. 2000×2000)"
    )
