"""A whole map, YAML or ``.scen`` text file read safely: a regular file, at most
:data:`MAX_MAP_FILE_BYTES`, UTF-8 text."""

from __future__ import annotations

import os
import stat

from common.map_formats.errors import MapFormatError, PathLike
from common.messages import MAX_MAP_CELLS

MAX_MAP_FILE_BYTES = 64 * 1024 * 1024
"""Largest text file :func:`read_text_file` reads (a 2000 × 2000 grid written ``0, 1, ...``
takes 12 MB)."""


def read_text_file(path: PathLike) -> str:
    """A whole UTF-8 text file, or :class:`MapFormatError` (missing, directory, not a regular
    file, larger than :data:`MAX_MAP_FILE_BYTES`, binary, empty)."""
    try:
        info = os.stat(path)
        if stat.S_ISDIR(info.st_mode):
            raise IsADirectoryError(21, "Is a directory")
        if not stat.S_ISREG(info.st_mode):
            raise MapFormatError(path, "cannot read file: not a regular file")
        if info.st_size > MAX_MAP_FILE_BYTES:
            raise MapFormatError(path, _file_too_large(info.st_size))
        with open(path, "rb") as handle:
            data = handle.read()
    except MapFormatError:
        raise
    except OSError as err:
        raise MapFormatError(path, f"cannot read file: {err.strerror or err}") from err
    except ValueError as err:  # e.g. a NUL byte in the path
        raise MapFormatError(path, f"cannot read file: {err}") from err
    if len(data) > MAX_MAP_FILE_BYTES:  # grew since the stat
        raise MapFormatError(path, _file_too_large(len(data)))
    if not data.strip():
        raise MapFormatError(path, "file is empty")
    if b"\x00" in data:
        raise MapFormatError(path, "binary file (contains NUL bytes), not a text map")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise MapFormatError(
            path, f"not a UTF-8 text file (invalid byte at offset {err.start})"
        ) from err


def _file_too_large(size: int) -> str:
    return (
        f"file of {size} bytes is larger than the {MAX_MAP_FILE_BYTES}-byte limit "
        f"(maps hold at most {MAX_MAP_CELLS} cells)"
    )


def numbered_lines(text: str) -> list[tuple[int, str]]:
    """``(1-based line number, line without its line ending)`` for every line."""
    return [(number, line.removesuffix("\r")) for number, line in enumerate(text.split("\n"), 1)]
