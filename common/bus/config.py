"""The Zenoh configuration of :class:`~common.bus.options.BusOptions`: loopback mesh,
client, peer or hub (router), with the lease every process announces."""

from __future__ import annotations

import json

import zenoh

from common.bus.errors import BusError, zenoh_reason
from common.bus.options import ANY_LOOPBACK_PORT, DEFAULT_HUB_ENDPOINT, BusOptions
from common.qos import hub_qos_overrides, transport_overrides

LEASE_MS = 1000
"""Link lease announced to other Zenoh nodes: a frozen process is declared gone after this."""
KEEP_ALIVE_PER_LEASE = 4
"""Keep-alive messages per lease (one every 250 ms when there is no other traffic)."""
CONNECT_RETRY = {"period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2}
"""How often a client retries its hub while ``connect_timeout_s`` runs, and a mesh
peer its meeting point (for as long as it runs)."""


def _insert(config: zenoh.Config, key: str, value: object) -> None:
    try:
        config.insert_json5(key, json.dumps(value))
    except zenoh.ZError as err:
        raise BusError(f"Zenoh config {key} = {value!r}: {zenoh_reason(err)}") from None


def make_config(options: BusOptions, *, meeting_point: bool = False) -> zenoh.Config:
    """The Zenoh configuration of ``options``.

    Mesh options (:attr:`BusOptions.is_mesh`): a peer with gossip on and
    multicast scouting off; with ``meeting_point`` it listens on the meeting
    endpoint and connects nowhere, else it listens on
    :data:`ANY_LOOPBACK_PORT` and connects to the meeting endpoint, retrying
    (:data:`CONNECT_RETRY`) in the background for as long as it runs.
    :func:`open_session` tries the first and falls back to the second.

    Without a config file: loopback only, explicit TCP endpoints, multicast
    scouting off, a short lease (:data:`LEASE_MS`).  A client connects to
    ``options.connect`` (default :data:`DEFAULT_HUB_ENDPOINT`) and listens on
    nothing; a peer also listens (default :data:`ANY_LOOPBACK_PORT`) with
    gossip on, so peers meeting at one endpoint connect to each other; a
    router (the hub) listens on ``options.listen`` (default the hub endpoint).

    With ``options.config_file``: the file as Zenoh reads it (Zenoh's own
    defaults for what it leaves out — including multicast scouting *on* and a
    10 s lease), then ``mode``, ``connect`` and ``listen`` replaced by the
    options that are given.
    """
    if options.config_file is not None:
        try:
            config = zenoh.Config.from_file(options.config_file)
        except zenoh.ZError as err:
            raise BusError(
                f"cannot read Zenoh config {options.config_file}: {zenoh_reason(err)}"
            ) from None
        if options.mode is not None:
            _insert(config, "mode", options.mode)
        if options.connect:
            _insert(config, "connect/endpoints", list(options.connect))
        if options.listen:
            _insert(config, "listen/endpoints", list(options.listen))
        if options.mode == "router" and not json.loads(config.get_json("qos/network") or "null"):
            _insert(config, "qos/network", hub_qos_overrides())
        return config

    if options.is_mesh:
        return _mesh_config(options.mesh_endpoint, meeting_point)
    mode = options.mode or "client"
    config = _loopback_config(mode)
    if mode == "client":
        if options.listen:
            raise BusError("a client does not listen; use --mode peer to listen")
        connect = options.connect or (DEFAULT_HUB_ENDPOINT,)
        listen: tuple[str, ...] = ()
        _insert(config, "connect/timeout_ms", round(options.connect_timeout_s * 1000))
        _insert(config, "connect/retry", CONNECT_RETRY)
    elif mode == "peer":
        connect = options.connect or (DEFAULT_HUB_ENDPOINT,)
        listen = options.listen or (ANY_LOOPBACK_PORT,)
        _insert(config, "scouting/gossip/enabled", True)
    else:
        connect = options.connect
        listen = options.listen or (DEFAULT_HUB_ENDPOINT,)
        _insert(config, "qos/network", hub_qos_overrides())
    _insert(config, "connect/endpoints", list(connect))
    _insert(config, "listen/endpoints", list(listen))
    return config


def _loopback_config(mode: str) -> zenoh.Config:
    config = zenoh.Config()
    _insert(config, "mode", mode)
    _insert(config, "scouting/multicast/enabled", False)
    _insert(config, "transport/link/tx/lease", LEASE_MS)
    _insert(config, "transport/link/tx/keep_alive", KEEP_ALIVE_PER_LEASE)
    for key, value in transport_overrides().items():
        _insert(config, key, value)
    return config


def _mesh_config(endpoint: str, meeting_point: bool) -> zenoh.Config:
    config = _loopback_config("peer")
    _insert(config, "scouting/gossip/enabled", True)
    if meeting_point:
        _insert(config, "listen/endpoints", [endpoint])
        _insert(config, "listen/exit_on_failure", True)  # so a taken endpoint is an error
        _insert(config, "connect/endpoints", [])
    else:
        _insert(config, "listen/endpoints", [ANY_LOOPBACK_PORT])
        _insert(config, "connect/endpoints", [endpoint])
        _insert(config, "connect/exit_on_failure", False)  # no meeting point yet: keep trying
        _insert(config, "connect/timeout_ms", -1)
        _insert(config, "connect/retry", CONNECT_RETRY)
    return config


def describe(options: BusOptions) -> str:
    """One line saying how ``options`` joins the bus (for logs and errors)."""
    if options.config_file is not None:
        where = f"config {options.config_file}"
    elif options.is_mesh:
        where = f"loopback mesh meeting at {options.mesh_endpoint}"
    else:
        mode = options.mode or "client"
        parts: list[str] = [mode]
        if options.connect or mode != "router":
            parts.append(f"connect {', '.join(options.connect or (DEFAULT_HUB_ENDPOINT,))}")
        if mode != "client":
            default_listen = ANY_LOOPBACK_PORT if mode == "peer" else DEFAULT_HUB_ENDPOINT
            parts.append(f"listen {', '.join(options.listen or (default_listen,))}")
        where = ", ".join(parts)
    return f"{where}; namespace {options.namespace}, robot {options.robot}"
