"""Encoding and decoding: msgspec JSON, every field checked at the sender and at each
reader, one :class:`MessageError` with a one-line reason for anything invalid."""

from __future__ import annotations

from functools import cache
from typing import TypeVar

import msgspec

from common.messages.limits import FLOAT_MAX, MAX_PAYLOAD_BYTES


class MessageError(ValueError):
    """A payload that is not a valid message of the expected type (one-line reason)."""


M = TypeVar("M", bound=msgspec.Struct)


def encode(msg: msgspec.Struct) -> bytes:
    """``msg`` as msgspec JSON, after checking every field against its type.

    Raises :class:`MessageError` for a value the type forbids, e.g. a NaN or
    infinite float (which JSON would turn into ``null``) or an out-of-range
    integer: a bad message fails at the sender, not at every reader.
    """
    cls = type(msg)
    schema = getattr(cls, "SCHEMA", None)
    if schema is None:
        raise MessageError(f"{cls.__name__} is not an antnav message type")
    try:
        msgspec.convert(msgspec.to_builtins(msg, builtin_types=(bytes,)), cls)
    except (msgspec.ValidationError, ValueError) as err:
        raise MessageError(f"{schema}: {one_line(err)}") from None
    return msgspec.json.encode(msg)


@cache
def _decoder(cls: type[M]) -> msgspec.json.Decoder[M]:
    return msgspec.json.Decoder(cls)


def decode(data: bytes | bytearray | memoryview, cls: type[M]) -> M:
    """Decode one ``cls`` message; :class:`MessageError` (one line) if it is not one."""
    name = getattr(cls, "SCHEMA", cls.__name__)
    if len(data) > MAX_PAYLOAD_BYTES:
        raise MessageError(f"{name}: payload of {len(data)} bytes exceeds {MAX_PAYLOAD_BYTES}")
    decoder: msgspec.json.Decoder[M] = _decoder(cls)
    try:
        return decoder.decode(data)
    except (msgspec.DecodeError, msgspec.ValidationError) as err:
        raise MessageError(f"{name}: {one_line(err)}") from None
    except RecursionError:  # nesting deeper than the decoder follows
        raise MessageError(f"{name}: JSON is nested too deeply") from None


_FINITE_BOUNDS = (f"`float` >= {-FLOAT_MAX!r}", f"`float` <= {FLOAT_MAX!r}")


def one_line(err: Exception) -> str:
    """``err``'s text on one line, the bounds of ``Finite`` said as "a finite float"."""
    text = " ".join(str(err).split())
    for bound in _FINITE_BOUNDS:
        text = text.replace(bound, "a finite `float`")
    return text
