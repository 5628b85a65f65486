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

Threading: the queryable hands each query to :class:`~services.global_planner.workers.PlanWorkers`,
a pool of threads (one per CPU), so plans for several robots run at once (the numba
kernels release the GIL).  A plan works on the map it snapshotted when it began; map
messages swap the map under a short lock of their own, so a slow plan neither blocks
nor is corrupted by a map change.  Each GlobalPath goes to the key of the robot that
asked (the ``robot`` prefix of its request id), so a fleet's paths stay apart.

The map and the requests live beside this module: :mod:`~services.global_planner.map_holder`
(:class:`MapHolder`), :mod:`~services.global_planner.map_follower` (:class:`MapFollower`)
and :mod:`~services.global_planner.plan_requests` (:class:`RequestError`,
:func:`check_limits`, :func:`planning_grid`); every name is still importable from here.
"""

from __future__ import annotations

import logging
import threading
from collections import Counter
from collections.abc import Callable

import zenoh

from common.bus import BusCounters
from common.grid import Cell, GridError
from common.messages import (
    GlobalPath,
    MessageError,
    PlanError,
    PlanErrorCode,
    PlanRequest,
    PlanResultMsg,
    Time,
    decode,
    encode,
    plan_result_to_msg,
)
from common.topics import Topics
from services.global_planner.map_follower import MAP_QUERY_TIMEOUT_S, MAP_SERVER, MapFollower
from services.global_planner.map_holder import HeldMap, MapHolder, UpdateOutcome
from services.global_planner.plan_requests import (
    MAX_MESSAGE_CHARS,
    RequestError,
    check_limits,
    planning_grid,
    request_id_of,
)
from services.global_planner.planner import NoPathError, PlanTooLargeError, params_for, plan

log = logging.getLogger("antnav.global_planner")

RESULT_ENCODING = zenoh.Encoding.APPLICATION_JSON.with_schema(PlanResultMsg.SCHEMA)
ERROR_ENCODING = zenoh.Encoding.APPLICATION_JSON.with_schema(PlanError.SCHEMA)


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
        self._stats_lock = threading.Lock()
        self.stats: Counter[str] = Counter()
        self.path_revision = 0

    # -- the core ------------------------------------------------------------------

    def answer(self, payload: bytes | None) -> PlanResultMsg | PlanError:
        """The reply to one query payload; never raises."""
        answer = self.answer_with_path(payload)[0]
        assert answer is not None  # a query that waited no time has not expired
        return answer

    def answer_with_path(
        self, payload: bytes | None, waited_s: float = 0.0
    ) -> tuple[PlanResultMsg | PlanError | None, GlobalPath | None]:
        """The reply to one query payload and, for a plan, the GlobalPath to publish; no
        reply (None) for a request that waited ``waited_s`` ≥ its ``timeout_s`` (counted
        ``queries_expired``: a fleet's burst of first plans outlasting the askers' 10 s
        was planned for nobody while their next attempts queued behind it).  One reached
        just before its timeout is still planned, and may answer nobody."""
        request_id = ""
        try:
            request = self._decode(payload)
            request_id = request.request_id
            if 0.0 < request.timeout_s <= waited_s:
                self._count("queries_expired")
                log.info("plan %s waited %.1f s for a worker, over its %g s: dropped",
                         request_id, waited_s, request.timeout_s)  # fmt: skip
                return None, None
            result, path = self._plan(request)
        except RequestError as failure:
            if failure.code == "bad_request" and payload is not None and not request_id:
                request_id = request_id_of(payload)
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
        start, goal = _cell(request.start), _cell(request.goal)
        try:
            grid.require_free(start, "start")
            grid.require_free(goal, "goal")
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
        # plans run concurrently (PlanWorkers), each on the map snapshot it began with
        try:
            result = plan(
                grid,
                start,
                goal,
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
        with self._stats_lock:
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

    def handle_query(self, query: zenoh.Query, waited_s: float = 0.0) -> None:
        """A worker's call (``waited_s`` in the queue): reply (or reply_err), then publish
        the GlobalPath; an expired query ends with no reply."""
        try:
            with query:
                payload = query.payload
                data = None if payload is None else payload.to_bytes()
                answer, path = self.answer_with_path(data, waited_s)
                if answer is None:
                    return
                if isinstance(answer, PlanResultMsg):
                    query.reply(self.topics.plan, encode(answer), encoding=RESULT_ENCODING)
                else:
                    query.reply_err(encode(answer), encoding=ERROR_ENCODING)
            if path is not None and self.on_path is not None:
                self.on_path(path)
        except Exception:  # never raise into Zenoh
            log.exception("could not answer a plan query")


def _cell(pair: tuple[int, int]) -> Cell:
    """A request's ``[row, col]`` as the grid's cell (a tuple, however the request was built)."""
    row, col = pair
    return (row, col)


__all__ = [
    "ERROR_ENCODING",
    "MAP_QUERY_TIMEOUT_S",
    "MAP_SERVER",
    "MAX_MESSAGE_CHARS",
    "RESULT_ENCODING",
    "HeldMap",
    "MapFollower",
    "MapHolder",
    "PlannerServer",
    "RequestError",
    "UpdateOutcome",
    "check_limits",
    "planning_grid",
]
