"""The machine: CPU, cores, memory, library versions, and measured memory bandwidth.

Bandwidth is measured single-threaded (the kernels it bounds are single-threaded) with
STREAM-style loops: a numpy copy ``b[:] = a`` (16 bytes per element counted: one read, one
write) and a compiled triad ``a[i] = b[i] + s * c[i]`` (24 bytes per element), on arrays
far larger than the caches (DRAM) and on arrays that fit in L2 and in L3, so that each
kernel's bytes per sweep can be compared with the level of the hierarchy it streams from.
"""

from __future__ import annotations

import os
import platform
import re
import subprocess
import time
from typing import Any

import numba
import numpy as np
from numba import njit

from benchmarks.common import Config, Row, median, timed


@njit(cache=True)
def _triad(a: Any, b: Any, c: Any, s: float, reps: int) -> None:
    for _ in range(reps):
        for i in range(a.shape[0]):
            a[i] = b[i] + s * c[i]


@njit(cache=True)
def _chase(nxt: Any, steps: int) -> int:
    i = 0
    for _ in range(steps):
        i = nxt[i]
    return i


def _latency_rows(cfg: Config) -> list[Row]:
    """Dependent-load latency: a pointer chase around one random cycle through an int64
    array of the given size (every load waits for the previous one)."""
    rows: list[Row] = []
    rng = np.random.default_rng(0)
    steps = 2_000_000 if cfg.quick else 5_000_000
    sizes = ((256, "L2"), (3 * 1024, "L2/L3 (a 30^3 model's size)"), (32 * 1024, "L3"),
             ((64 if cfg.quick else 256) * 1024, "DRAM"))
    for kib, level in sizes:
        n = kib * 1024 // 8
        perm = rng.permutation(n)
        nxt = np.empty(n, dtype=np.int64)
        nxt[perm] = np.roll(perm, -1)  # one cycle through all n slots
        _chase(nxt, 1000)
        ts = []
        for _ in range(3):
            t0 = time.perf_counter()
            _chase(nxt, steps)
            ts.append(time.perf_counter() - t0)
        rows.append({"test": f"pointer chase, {kib} KiB", "level": level,
                     "ns per load (median)": round(median(ts) / steps * 1e9, 1),
                     "ns per load (best)": round(min(ts) / steps * 1e9, 1)})
    return rows


def _lscpu() -> dict[str, str]:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=False).stdout
    except OSError:
        return {}
    info = {}
    for line in out.splitlines():
        k, _, v = line.partition(":")
        info[k.strip()] = v.strip()
    return info


def _mem_total_gib() -> float | None:
    try:
        with open("/proc/meminfo") as f:
            m = re.search(r"MemTotal:\s+(\d+) kB", f.read())
    except OSError:
        return None
    return round(int(m.group(1)) / 2**20, 1) if m else None


def machine_info() -> dict[str, Any]:
    cpu = _lscpu()
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    return {
        "cpu": cpu.get("Model name", platform.processor()),
        "cores": os.cpu_count(),
        "threads_per_core": cpu.get("Thread(s) per core"),
        "l2": cpu.get("L2 cache"),
        "l3": cpu.get("L3 cache"),
        "memory_gib": _mem_total_gib(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "numba_threads": numba.config.NUMBA_NUM_THREADS,  # type: ignore[attr-defined]
        "loadavg_1min": round(load[0], 2),
    }


def _bandwidth_rows(cfg: Config) -> list[Row]:
    rows: list[Row] = []
    reps = 3 if cfg.quick else cfg.repeats
    big = (32 if cfg.quick else 64) * 2**20 // 8  # elements per array: 32 or 64 MiB
    a, b, c = np.zeros(big), np.ones(big), np.full(big, 2.0)
    _triad(a[:16], b[:16], c[:16], 3.0, 1)  # compile / load
    copies = [timed(lambda: np.copyto(a, b))[0] for _ in range(reps)]
    rows.append(_bw_row("numpy copy b[:] = a", "DRAM", 2 * 8 * big, copies))
    triads = [timed(lambda: _triad(a, b, c, 3.0, 1))[0] for _ in range(reps)]
    rows.append(_bw_row("triad a = b + s c (numba)", "DRAM", 3 * 8 * big, triads))
    for level, kib in (("L2", 512), ("L3", 4096)):
        n = kib * 1024 // 8
        inner = max(1, (256 * 2**20) // (24 * n))  # about 256 MiB of traffic per timing
        x, y, z = np.zeros(n), np.ones(n), np.full(n, 2.0)
        _triad(x, y, z, 3.0, 2)
        ts = []
        for _ in range(reps):
            t0 = time.perf_counter()
            _triad(x, y, z, 3.0, inner)
            ts.append(time.perf_counter() - t0)
        rows.append(_bw_row(f"triad, 3 x {kib} KiB arrays", level, 3 * 8 * n * inner, ts))
    return rows


def _bw_row(test: str, level: str, nbytes: int, ts: list[float]) -> Row:
    return {
        "test": test,
        "level": level,
        "MiB moved": round(nbytes / 2**20, 1),
        "median ms": round(median(ts) * 1e3, 3),
        "GB/s (median)": round(nbytes / median(ts) / 1e9, 1),
        "GB/s (best)": round(nbytes / min(ts) / 1e9, 1),
    }


def run_machine(cfg: Config) -> list[Row]:
    """One row per property of the machine and the libraries."""
    return [{"property": k, "value": str(v)} for k, v in machine_info().items()]


def run_bandwidth(cfg: Config) -> list[Row]:
    """Single-thread memory bandwidth: DRAM, L2- and L3-resident."""
    return _bandwidth_rows(cfg)


def run_latency(cfg: Config) -> list[Row]:
    """Single-thread dependent-load latency (the floor of the learners' serial chain)."""
    return _latency_rows(cfg)
