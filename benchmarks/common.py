"""What every suite shares: the run configuration, the suite registry, timing helpers.

A *suite* is a function ``fn(cfg: Config) -> list[Row]``; a row is a flat dict of
JSON-serialisable values (str, int, float, bool, None) whose keys become the columns of
the suite's table. Register one with :func:`register_suite`; ``benchmarks.run`` prints
each suite's rows as a table and writes them all to JSON.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

Row = dict[str, Any]
SuiteFn = Callable[["Config"], list[Row]]


@dataclass
class Config:
    """Options of one run of the benchmark suite."""

    quick: bool = False
    repeats: int = 7
    mushroom_python: str | None = None
    cold_jit: bool = True
    extra: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def make(cls, quick: bool, repeats: int | None = None, **kw: Any) -> Config:
        reps = repeats if repeats is not None else (5 if quick else 11)
        return cls(quick=quick, repeats=reps, **kw)


@dataclass(frozen=True)
class Suite:
    name: str
    fn: SuiteFn
    title: str
    default: bool = True


SUITES: dict[str, Suite] = {}


def register_suite(name: str, fn: SuiteFn, title: str = "", default: bool = True) -> None:
    """Add a suite (``--only NAME`` selects it; ``default=False`` suites run only when
    named). Registering a name again replaces it."""
    SUITES[name] = Suite(name, fn, title or name, default)


# --------------------------------------------------------------------------- timing


def timed(fn: Callable[[], Any]) -> tuple[float, Any]:
    """(seconds, result) of one call."""
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def interleaved(
    fns: dict[str, Callable[[], Any]], repeats: int, warmup: bool = True
) -> dict[str, list[float]]:
    """Time every function ``repeats`` times, one of each per round (so that the machine's
    background load falls on all of them alike). Returns the seconds of each run."""
    if warmup:
        for fn in fns.values():
            fn()
    out: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            out[k].append(timed(fn)[0])
    return out


def median(xs: list[float]) -> float:
    return float(statistics.median(xs))


def paired_ratio(num: list[float], den: list[float]) -> float:
    """Median over rounds of num[i] / den[i] (a speedup measured within each round)."""
    return float(statistics.median(n / d for n, d in zip(num, den, strict=True)))


def ms(x: float) -> float:
    return round(x * 1e3, 3)
