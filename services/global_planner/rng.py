"""A tiny seeded generator shared bit-for-bit by the numba kernels and their references.

xorshift64* (Vigna 2016), seeded through splitmix64.  numba's own np.random
cannot be reproduced from plain Python, and the tests compare the compiled ant
walk with a plain-Python one draw by draw.
"""

from __future__ import annotations

import numpy as np
from numba import njit

MASK64 = (1 << 64) - 1
_MULT = 0x2545F4914F6CDD1D
_GOLDEN = 0x9E3779B97F4A7C15


def seed_state(seed: int) -> np.ndarray:
    """A one-element uint64 state array from any integer seed (splitmix64 finaliser)."""
    z = (seed * 1 + _GOLDEN) & MASK64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK64
    z ^= z >> 31
    if z == 0:
        z = _GOLDEN
    return np.array([z], dtype=np.uint64)


@njit(cache=True)
def next_uniform(state: np.ndarray) -> float:
    """A uniform draw in [0, 1) with 53 random bits; advances ``state`` in place."""
    x = state[0]
    x ^= x >> np.uint64(12)
    x ^= x << np.uint64(25)
    x ^= x >> np.uint64(27)
    state[0] = x
    r = x * np.uint64(_MULT)
    # Through int64 (exact below 2^53): one signed conversion, not the unsigned sequence.
    return float(np.int64(r >> np.uint64(11))) * (1.0 / 9007199254740992.0)


def next_uniform_reference(state: list[int]) -> float:
    """Plain-Python twin of :func:`next_uniform` on a one-element list of int."""
    x = state[0]
    x ^= x >> 12
    x ^= (x << 25) & MASK64
    x ^= x >> 27
    state[0] = x
    r = (x * _MULT) & MASK64
    return float(r >> 11) * (1.0 / 9007199254740992.0)
