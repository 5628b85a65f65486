"""The global planner's shell around :func:`services.global_planner.planner.plan`.

- :class:`MapHolder` keeps the planner's copy of the map: a whole
  :class:`~common.messages.MapMsg` replaces it, a
  :class:`~common.messages.MapUpdate` is applied when it is the next revision
  (otherwise the map is fetched again).
- :class:`PlannerServer` answers plan requests: :meth:`PlannerServer.answer`
  decodes and validates a payload and plans (no network; the tests call it
  directly), :meth:`PlannerServer.handle_query` is the Zenoh queryable
  callback (reply / reply_err, then the :class:`~common.messages.GlobalPath`).

Large maps: an ACO request whose colony the map makes too costly
(``iterations × ants × cells`` over
:data:`~services.global_planner.planner.ACO_WORK_BUDGET`, or over ACO's
memory limits; a 2000×2000 map always is) is answered with an A* path
instead of ``too_large``: the reply's ``algorithm`` is ``"astar"`` (and its
``convergence_iteration`` null), the status counts ``fallbacks:astar``, and the
log names the reason (``aco budget exceeded on 4,000,000 cells (…): A* path``).
Only a map over the planner's cell limit or colony parameters over theirs
(iterations, ants, iterations × ants) are still ``too_large``.

Threading: Zenoh runs every callback on its own Python thread.  Plans are
serialized by one lock; map messages never take it (they swap the map under
a short lock of their own), and a plan works on the map it snapshotted when
it began, so a slow plan neither blocks nor is corrupted by a map change.
(The numba kernels hold the GIL while they run, so a map message that
arrives during a plan is applied as soon as the kernel returns.)
"""

from __future__ import annotations

import logging
import threading
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import msgspec
import numpy as np
import zenoh

from common.bus import FOREIGN, BusCounters, TokenHolders, TypedSubscriber
from common.grid import GridError, OccupancyGrid
from common.messages import (
    MAX_PAYLOAD_BYTES,
    GlobalPath,
    MapMsg,
    MapUpdate,
    MessageError,
    PlanError,
    PlanErrorCode,
    PlanRequest,
    PlanResultMsg,
    Time,
    decode,
    encode,
    msg_to_grid,
    plan_result_to_msg,
)
from common.topics import Topics
from services.global_planner.planner import (
    NoPathError,
    PlanTooLargeError,
    check_budget,
    params_for,
    plan,
)

log = logging.getLogger("antnav.global_planner")

MAX_MESSAGE_CHARS = 4096
"""PlanError.message's limit."""
MAP_QUERY_TIMEOUT_S = 2.0
MAP_SERVER = "map_server"

RESULT_ENCODING = zenoh.Encoding.APPLICATION_JSON.with_schema(PlanResultMsg.SCHEMA)
ERROR_ENCODING = zenoh.Encoding.APPLICATION_JSON.with_schema(PlanError.SCHEMA)


class RequestError(Exception):
    """A request that gets a :class:`PlanError` (code and one-line message)."""

    def __init__(self, code: PlanErrorCode, message: str) -> None:
        super().__init__(message)
        self.code: PlanErrorCode = code
        self.message = " ".join(message.split())[:MAX_MESSAGE_CHARS]


# --- the map ----------------------------------------------------------------------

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


class MapFollower:
    """Keeps a :class:`MapHolder` current from the bus: subscribes to ``{ns}/map`` and
    ``{ns}/map/updates`` and queries ``{ns}/map`` (at start, and after a missed update)."""

    def __init__(
        self,
        session: zenoh.Session,
        topics: Topics,
        maps: MapHolder,
        *,
        counters: BusCounters | None = None,
    ) -> None:
        self.session = session
        self.topics = topics
        self.maps = maps
        self.counters = counters
        self.queries = 0
        # The map has one authority: whoever holds the map server's token (issue 9).
        self.servers = TokenHolders(session, topics, MAP_SERVER)
        self._subscribers = [
            TypedSubscriber(
                session,
                topics.map,
                MapMsg,
                self.maps.on_map,
                counters=counters,
                logger=log,
                senders=self.servers,
            ),
            TypedSubscriber(
                session,
                topics.map_updates,
                MapUpdate,
                self._on_update,
                counters=counters,
                logger=log,
                senders=self.servers,
            ),
        ]

    def request(self) -> None:
        """Ask the map server for the whole map (answered asynchronously).

        Waits (up to the query timeout) until the map server's token is known, so its
        answer is not taken for a stranger's."""
        self.servers.wait(MAP_QUERY_TIMEOUT_S)
        self.queries += 1
        self.session.get(self.topics.map, self._on_reply, timeout=MAP_QUERY_TIMEOUT_S)

    def _on_update(self, update: MapUpdate) -> None:
        if self.maps.on_update(update) == "gap":
            log.info("missed a map update (got revision %d): fetching the map", update.revision)
            self.request()

    def _on_reply(self, reply: zenoh.Reply) -> None:
        try:
            sample = reply.ok
            if sample is None:
                return
            if not self.servers.replied(reply):
                if self.counters is not None:
                    self.counters.add_rejected(str(sample.key_expr), FOREIGN)
                log.warning("ignored a map reply from a session that is not the map server")
                return
            try:
                msg = decode(sample.payload.to_bytes(), MapMsg)
            except MessageError as err:
                if self.counters is not None:
                    self.counters.add_rejected(str(sample.key_expr))
                log.warning("rejected a map reply on %s: %s", sample.key_expr, err)
                return
            self.maps.on_map(msg, from_query=True)
        except Exception:  # never raise into Zenoh
            log.exception("could not take a map reply")

    def undeclare(self) -> None:
        for subscriber in self._subscribers:
            subscriber.undeclare()
        self.servers.undeclare()


# --- requests ---------------------------------------------------------------------


class _RequestIdOnly(msgspec.Struct):
    """Just the ``request_id`` of a JSON object (every other field skipped, not built)."""

    request_id: str = ""


_request_id_decoder = msgspec.json.Decoder(_RequestIdOnly)


def _request_id_of(payload: bytes) -> str:
    """The ``request_id`` of a payload that is not a valid PlanRequest, if it has a usable one."""
    if len(payload) > MAX_PAYLOAD_BYTES:
        return ""  # not parsed at all: decode refused it for its size
    try:
        value = _request_id_decoder.decode(payload).request_id
    except (msgspec.DecodeError, msgspec.ValidationError, RecursionError):
        return ""
    return value if len(value) <= 128 else ""


def check_limits(request: PlanRequest, grid: OccupancyGrid) -> str | None:
    """Raise :class:`RequestError` for ``iterations`` / ``ants`` out of range (``bad_parameter``)
    or beyond the planner's limits (``too_large``, :func:`~planner.check_budget`).

    A colony that is only too costly for this map is not an error: the reason it will be
    planned with A* instead is returned (None: planned as asked)."""
    for name, value in (("iterations", request.iterations), ("ants", request.ants)):
        if value is not None and value < 1:
            raise RequestError("bad_parameter", f"{name}={value} must be at least 1")
    params = None
    if request.algorithm != "astar":
        overrides = {
            name: value
            for name, value in (("iterations", request.iterations), ("ants", request.ants))
            if value is not None
        }
        params = params_for(request.algorithm, **overrides)
    try:
        return check_budget(grid, request.algorithm, params, astar_fallback=True)
    except PlanTooLargeError as err:
        raise RequestError("too_large", str(err)) from None


def planning_grid(request: PlanRequest, grid: OccupancyGrid) -> OccupancyGrid:
    """The map with ``extra_blocked`` added (off-map cells ignored, as ``with_blocked`` does)."""
    if not request.extra_blocked:
        return grid
    cells = np.asarray(request.extra_blocked, dtype=np.int64).reshape(-1, 2)
    inside = (
        (cells[:, 0] >= 0)
        & (cells[:, 0] < grid.rows)
        & (cells[:, 1] >= 0)
        & (cells[:, 1] < grid.cols)
    )
    cells = cells[inside]
    blocked = grid.blocked.copy()
    blocked[cells[:, 0], cells[:, 1]] = True
    return OccupancyGrid(blocked, grid.cell_size_m, grid.origin_xy_m, grid.source)


class PlannerServer:
    """Answers PlanRequests on the map of a :class:`MapHolder`; publishes GlobalPaths."""

    def __init__(
        self,
        maps: MapHolder,
        topics: Topics,
        *,
        counters: BusCounters | None = None,
        on_path: Callable[[GlobalPath], object] | None = None,
    ) -> None:
        self.maps = maps
        self.topics = topics
        self.counters = counters
        self.on_path = on_path
        self._plan_lock = threading.Lock()
        self._stats_lock = threading.Lock()
        self.stats: Counter[str] = Counter()
        self.path_revision = 0

    # -- the core ------------------------------------------------------------------

    def answer(self, payload: bytes | None) -> PlanResultMsg | PlanError:
        """The reply to one query payload; never raises."""
        return self.answer_with_path(payload)[0]

    def answer_with_path(
        self, payload: bytes | None
    ) -> tuple[PlanResultMsg | PlanError, GlobalPath | None]:
        """The reply to one query payload and, for a plan, the GlobalPath to publish."""
        request_id = ""
        try:
            request = self._decode(payload)
            request_id = request.request_id
            result, path = self._plan(request)
        except RequestError as failure:
            if failure.code == "bad_request" and payload is not None and not request_id:
                request_id = _request_id_of(payload)
            return self._error(request_id, failure.code, failure.message), None
        except Exception as err:  # a bug, not the request: say so, stay up
            log.exception("planning failed unexpectedly")
            return self._error(request_id, "bad_request", f"planner error: {err}"), None
        self._count("plans")
        return result, path

    def _decode(self, payload: bytes | None) -> PlanRequest:
        self._count("requests")
        if payload is None:
            self._reject()
            raise RequestError("bad_request", "query has no payload (expected a PlanRequest)")
        try:
            return decode(payload, PlanRequest)
        except MessageError as err:
            self._reject()
            raise RequestError("bad_request", str(err)) from None

    def _plan(self, request: PlanRequest) -> tuple[PlanResultMsg, GlobalPath]:
        held = self.maps.snapshot()
        if held is None:
            raise RequestError("no_map", "the global planner has no map yet")
        grid = planning_grid(request, held.grid)
        try:
            grid.require_free(tuple(request.start), "start")  # type: ignore[arg-type]
            grid.require_free(tuple(request.goal), "goal")  # type: ignore[arg-type]
        except GridError as err:
            raise RequestError("bad_cell", f"{err} (map revision {held.revision})") from None
        check_limits(request, grid)
        overrides = {
            name: value
            for name, value in (("iterations", request.iterations), ("ants", request.ants))
            if value is not None
        }
        params = (
            None if request.algorithm == "astar" else params_for(request.algorithm, **overrides)
        )
        with self._plan_lock:
            try:
                result = plan(
                    grid,
                    tuple(request.start),  # type: ignore[arg-type]
                    tuple(request.goal),  # type: ignore[arg-type]
                    request.algorithm,
                    seed=request.seed,
                    allow_corner_cutting=request.allow_corner_cutting,
                    aco_params=params,
                    astar_fallback=True,
                )
            except NoPathError as err:
                raise RequestError("no_path", f"{err} (map revision {held.revision})") from None
            except GridError as err:
                raise RequestError("bad_cell", str(err)) from None
            except PlanTooLargeError as err:
                raise RequestError("too_large", str(err)) from None
            except (MemoryError, OverflowError) as err:
                raise RequestError("too_large", f"the request is too large: {err}") from None
            except ValueError as err:
                text = str(err)
                too_large = "too large" in text or "too much memory" in text
                code: PlanErrorCode = "too_large" if too_large else "bad_parameter"
                raise RequestError(code, str(err)) from None
            if result.fallback is not None:
                self._count("fallbacks:astar")
                log.warning(
                    "plan %s: %s asked on map revision %d: %s (%.2f s)",
                    request.request_id, request.algorithm, held.revision, result.fallback,
                    result.runtime_s,
                )  # fmt: skip
            msg = plan_result_to_msg(request.request_id, result)
            encode(msg)  # validate here, so a bad result is an error reply, not a crash
            self.path_revision += 1
            revision = self.path_revision
        path = GlobalPath(
            stamp=Time.now(),
            revision=revision,
            path=msg.path,
            pruned_path=msg.pruned_path,
            request_id=request.request_id,
        )
        return msg, path

    def _error(self, request_id: str, code: PlanErrorCode, message: str) -> PlanError:
        self._count(f"plan_errors:{code}")
        text = " ".join(message.split())[:MAX_MESSAGE_CHARS]  # one line that always encodes
        return PlanError(request_id=request_id[:128], code=code, message=text)

    def _count(self, name: str) -> None:
        with self._stats_lock:
            self.stats[name] += 1

    def _reject(self) -> None:
        if self.counters is not None:
            self.counters.add_rejected(self.topics.plan)

    def status_counters(self) -> dict[str, int]:
        """Counters for the ServiceStatus (requests, plans, plan_errors:<code>,
        fallbacks:astar, map_revision, map_updates_applied)."""
        with self._stats_lock:
            out = dict(sorted(self.stats.items()))
        revision = self.maps.revision
        if revision is not None:
            out["map_revision"] = revision
        out["map_updates_applied"] = self.maps.updates_applied
        return out

    # -- the Zenoh side ------------------------------------------------------------

    def handle_query(self, query: zenoh.Query) -> None:
        """The queryable callback: reply (or reply_err), then publish the GlobalPath."""
        try:
            with query:
                payload = query.payload
                data = None if payload is None else payload.to_bytes()
                answer, path = self.answer_with_path(data)
                if isinstance(answer, PlanResultMsg):
                    query.reply(self.topics.plan, encode(answer), encoding=RESULT_ENCODING)
                else:
                    query.reply_err(encode(answer), encoding=ERROR_ENCODING)
            if path is not None and self.on_path is not None:
                self.on_path(path)
        except Exception:  # never raise into Zenoh
            log.exception("could not answer a plan query")
