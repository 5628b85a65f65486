"""Hypothesis strategies that corrupt a valid file: byte edits, truncation, line shuffles."""

from __future__ import annotations

from hypothesis import strategies as st

INTERESTING_BYTES = (
    b"\x00", b"\xff", b"\xfe\xff", b"\r", b"\n", b"\t", b" ", b",", b"#", b".", b"0", b"1",
    b"@", b"-", b"9" * 30, b"nan", b"inf", b"-1", b"1e999", b"[", b"]", b"{", b"}", b":",
    b'"', b"'", b"=", b"\xc3\x28", b"\xef\xbb\xbf",
)  # fmt: skip
"""Bytes and tokens that break parsers: NUL, invalid UTF-8, separators, huge and non-finite
numbers, brackets, quotes, a BOM."""


@st.composite
def mutated(draw: st.DrawFn, original: bytes, max_edits: int = 4) -> bytes:
    """``original`` with a few edits: replace, insert or delete a span, truncate, duplicate or
    drop a line."""
    data = bytearray(original)
    for _ in range(draw(st.integers(1, max_edits))):
        op = draw(st.sampled_from(["replace", "insert", "delete", "truncate", "line", "drop"]))
        at = draw(st.integers(0, max(0, len(data))))
        token = draw(
            st.one_of(st.sampled_from(INTERESTING_BYTES), st.binary(min_size=1, max_size=8))
        )
        if op == "replace" and data:
            at = min(at, len(data) - 1)
            data[at : at + len(token)] = token
        elif op == "insert":
            data[at:at] = token
        elif op == "delete":
            del data[at : at + draw(st.integers(1, 40))]
        elif op == "truncate":
            del data[at:]
        else:
            lines = bytes(data).split(b"\n")
            i = draw(st.integers(0, max(0, len(lines) - 1)))
            if op == "line":
                lines.insert(i, lines[i])
            elif len(lines) > 1:
                del lines[i]
            data = bytearray(b"\n".join(lines))
    return bytes(data)
