"""The recorder's writer thread: samples from a :class:`SampleQueue` into a :class:`RecorderCore`.

A write error (disk full, ...) ends the writing; any other error on one sample is
counted and the next sample is written.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

from common.recording import RecordingWriteError
from services.recorder.sample_queue import QueuedSample, SampleQueue

if TYPE_CHECKING:
    from services.recorder.core import RecorderCore

EXIT_WRITE_FAILED = 4
"""The recorder service's exit status when writing failed mid-run (disk full, I/O error);
its last log line is then ``recorder: error: cannot write FILE: ...``."""
WRITE_PERIOD_S = 0.1
"""How long the writer lets samples gather before it writes them (sooner when the queue
holds :data:`~services.recorder.sample_queue.WAKE_AT_MESSAGES`): with the file's flush
every 0.25 s, a killed recorder still loses at most its last half second."""
MAX_COUNTER_NAME = 256
"""Longest counter name a ServiceStatus carries (``ShortText``); longer ones (a foreign
key of 250 characters) are left out of the status, not of the file's metadata."""

log = logging.getLogger("antnav.recorder")


def schema_of_encoding(encoding: str | None) -> str | None:
    """``antnav.Odometry`` from the Zenoh encoding ``application/json;antnav.Odometry``."""
    if not encoding:
        return None
    _, _, schema = encoding.partition(";")
    return schema or None


class RecorderPipeline:
    """The writer thread: samples from a :class:`SampleQueue` into a :class:`RecorderCore`.

    :meth:`stop` drains the queue before it returns (everything that was
    queued is written), so a clean stop loses nothing.  A write error
    (:class:`~common.recording.RecordingWriteError`: disk full, ...) ends the
    writing: the queue is closed (later samples count as dropped),
    :attr:`failure` holds the error and ``on_failure`` is called once, on the
    writer thread.  Any other error on one sample is counted (``errors``) and
    logged at most once a second, and the next sample is written.
    """

    def __init__(
        self,
        core: RecorderCore,
        queue: SampleQueue,
        *,
        on_failure: Callable[[RecordingWriteError], None] | None = None,
    ) -> None:
        self.core = core
        self.queue = queue
        self.failure: RecordingWriteError | None = None
        self._on_failure = on_failure
        self._stopping = threading.Event()
        self._errors = 0
        self._last_error_log = 0.0
        self._thread = threading.Thread(target=self._run, name="recorder-writer", daemon=True)

    def start(self) -> None:
        self._thread.start()

    @property
    def write_failure(self) -> RecordingWriteError | None:
        """The error that ended the writing: the writer thread's, or the file's own
        (a failed flush or close)."""
        return self.failure or self.core.recorder.failure

    def stop(self, timeout_s: float | None = None) -> bool:
        """Write what is queued, then end the thread; True if it ended within ``timeout_s``."""
        self._stopping.set()
        self.queue.close()
        if self._thread.is_alive():
            self._thread.join(timeout_s)
        return not self._thread.is_alive()

    def _run(self) -> None:
        while True:
            batch = self.queue.take(WRITE_PERIOD_S)
            if not batch:
                if self._stopping.is_set():
                    return
                continue
            for position, sample in enumerate(batch):
                try:
                    self.core.on_sample(
                        sample.key,
                        sample.payload,
                        receive_ns=sample.receive_ns,
                        schema_hint=schema_of_encoding(sample.encoding),
                        clock_trusted=sample.clock_trusted,
                    )
                except RecordingWriteError as err:
                    self._fail(err, batch[position:])
                    return
                except Exception as err:  # one bad sample never stops the recording
                    self._error(sample.key, err)

    def _fail(self, err: RecordingWriteError, unwritten: list[QueuedSample]) -> None:
        self.failure = err
        self.queue.close()
        # What was taken or queued but not written counts as dropped.
        self.queue.count_dropped(unwritten)
        self.queue.discard()
        if self._on_failure is not None:
            self._on_failure(err)

    def _error(self, key: str, err: Exception) -> None:
        self._errors += 1
        now = time.monotonic()
        if now - self._last_error_log >= 1.0:
            self._last_error_log = now
            log.warning("could not record a sample on %s: %s: %s", key, type(err).__name__, err)

    def counters(self) -> dict[str, int]:
        """The core's and the queue's counters, ``errors``, and ``write_failed`` (0 or 1)
        with ``kept_messages`` once writing failed; names a ServiceStatus can carry."""
        counters = {**self.core.counters(), **self.queue.counters(), "errors": self._errors}
        failure = self.write_failure
        if failure is not None:
            counters["write_failed"] = 1
            counters["kept_messages"] = failure.kept_messages
        return {name: n for name, n in sorted(counters.items()) if len(name) <= MAX_COUNTER_NAME}

    def metadata(self) -> dict[str, str]:
        """The per-key counts for the file's :data:`~common.recording.RECORDER_METADATA`
        record: ``received:``, ``dropped:``, ``missed:``, ``recorded:<key>``, and ``state``."""
        queue_counts = self.queue.counters()
        recorded = {f"recorded:{key}": n for key, n in self.core.recorded().items()}
        entries = {name: str(n) for name, n in sorted({**queue_counts, **recorded}.items())}
        entries["state"] = "failed" if self.write_failure is not None else "complete"
        entries["errors"] = str(self._errors)
        return entries
