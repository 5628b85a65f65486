"""A service's lifecycle state and counters (:class:`ServiceStatus`)."""

from __future__ import annotations

from typing import ClassVar

import msgspec

from common.messages.fields import Count, ServiceState, ShortText
from common.messages.stamp import Time


class ServiceStatus(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """A service's lifecycle state and counters (e.g. ``published:<key>``, ``rejected:<key>``).

    ``stamp`` is the wall clock.
    """

    SCHEMA: ClassVar[str] = "antnav.ServiceStatus"
    VERSION: ClassVar[int] = 1

    stamp: Time
    service: ShortText
    state: ServiceState
    counters: dict[ShortText, Count] = {}
