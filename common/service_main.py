"""The one `main()` every service shares: logging, arguments, exit codes.

Exit codes: 0 after a clean stop, 1 when the bus cannot be joined, 2 for bad
arguments or bad input files (one line on stderr, never a traceback), 130 when
a second signal interrupts the shutdown.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable, Sequence
from typing import TypeVar

from common.bus import BusError
from common.topics import TopicError

Prepared = TypeVar("Prepared")


def service_main(
    service: str,
    argv: Sequence[str] | None,
    parser: argparse.ArgumentParser,
    setup: Callable[[argparse.Namespace], Prepared],
    run: Callable[[argparse.Namespace, Prepared], int],
    input_errors: tuple[type[BaseException], ...] = (),
) -> int:
    """Parse ``argv``, ``setup`` (validate everything up front), then ``run`` the service."""
    logging.basicConfig(level=logging.INFO, format=f"{service}: %(message)s", stream=sys.stderr)
    args = parser.parse_args(argv)
    setup_errors: tuple[type[BaseException], ...] = (BusError, TopicError, *input_errors)
    try:
        prepared = setup(args)
    except setup_errors as err:
        return _fail(service, err, 2)
    try:
        return run(args, prepared)
    except input_errors as err:
        return _fail(service, err, 2)
    except BusError as err:
        return _fail(service, err, 1)
    except KeyboardInterrupt:  # a second signal while stopping
        return 130


def _fail(service: str, err: BaseException, status: int) -> int:
    print(f"{service}: error: {err}", file=sys.stderr)
    return status
