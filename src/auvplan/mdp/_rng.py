"""A small random number generator that lives inside numba kernels.

The learners do not use numba's global ``np.random`` state: it is per-thread, is seeded
separately from NumPy's and would make results depend on what ran before. Instead each run
owns a xoshiro256** state (Blackman & Vigna 2018) held in a ``uint64[4]`` array. The state is
seeded from ``numpy.random.default_rng(seed)``, so a run's results depend on its seed only.

Inside a kernel the state is a tuple of four uint64 values, loaded from the array before the
loop (:func:`load`) and stored back after it (:func:`store`): passing it by value keeps it in
registers (an array would be re-read after every store to the value table, since the
compiler cannot rule out aliasing), which roughly doubles the learners' speed. Every drawing
function takes the state and returns ``(value, new_state)``. A run split into chunks stores
and reloads the state between them and so continues the same stream exactly.

All arithmetic is done on ``np.uint64`` values: mixing them with Python ints would make numba
promote to float64.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

_U64 = np.uint64
_INV_2_53 = 1.0 / 9007199254740992.0  # 2**-53


def seed_state(rng: np.random.Generator) -> NDArray[np.uint64]:
    """A fresh xoshiro256** state drawn from a NumPy Generator (never all zero)."""
    state = rng.integers(0, 2**64, size=4, dtype=np.uint64, endpoint=False)
    if not state.any():  # the one forbidden state; probability 2**-256
        state[0] = _U64(0x9E3779B97F4A7C15)
    return np.ascontiguousarray(state)


@njit(cache=True, inline="always")
def load(arr: Any) -> Any:
    """The state tuple from its ``uint64[4]`` array."""
    return (arr[0], arr[1], arr[2], arr[3])


@njit(cache=True, inline="always")
def store(arr: Any, st: Any) -> None:
    """Write the state tuple back into its array."""
    arr[0] = st[0]
    arr[1] = st[1]
    arr[2] = st[2]
    arr[3] = st[3]


@njit(cache=True, inline="always")
def next_u64(st: Any) -> Any:
    """The next 64-bit output of xoshiro256** and the advanced state."""
    s0, s1, s2, s3 = st
    x = s1 * _U64(5)
    result = ((x << _U64(7)) | (x >> _U64(57))) * _U64(9)
    t = s1 << _U64(17)
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = (s3 << _U64(45)) | (s3 >> _U64(19))
    return result, (s0, s1, s2, s3)


@njit(cache=True, inline="always")
def next_float(st: Any) -> Any:
    """A uniform float64 in [0, 1) with 53 random bits, and the advanced state."""
    x, st = next_u64(st)
    return float(x >> _U64(11)) * _INV_2_53, st


@njit(cache=True, inline="always")
def next_int(st: Any, n: int) -> Any:
    """A uniform integer in [0, n) for 1 <= n < 2**53 (53-bit float scaling, bias <= n/2**53),
    and the advanced state."""
    u, st = next_float(st)
    i = int(u * n)
    if i >= n:  # cannot happen for n < 2**53, kept as a guard
        i = n - 1
    return i, st


@njit(cache=True)
def draw_u64(arr: Any, n: int) -> Any:
    """``n`` raw outputs (advances the state array; used by the tests)."""
    out = np.empty(n, dtype=np.uint64)
    st = load(arr)
    for i in range(n):
        out[i], st = next_u64(st)
    store(arr, st)
    return out


@njit(cache=True)
def draw_floats(arr: Any, n: int) -> Any:
    """``n`` uniform floats in [0, 1) (advances the state array)."""
    out = np.empty(n, dtype=np.float64)
    st = load(arr)
    for i in range(n):
        out[i], st = next_float(st)
    store(arr, st)
    return out


@njit(cache=True)
def draw_ints(arr: Any, n: int, high: int) -> Any:
    """``n`` uniform integers in [0, high) (advances the state array)."""
    out = np.empty(n, dtype=np.int64)
    st = load(arr)
    for i in range(n):
        out[i], st = next_int(st, high)
    store(arr, st)
    return out
