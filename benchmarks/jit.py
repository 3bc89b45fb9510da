"""First-call times: what the first call of each fast path costs in a fresh process, with
numba's on-disk cache present (a cache load) and, unless --quick, with an empty cache
directory (a full compile). Steady-state times are in the other suites."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from benchmarks.common import Config, Row

# Run in a fresh interpreter: each case's first call, then a second call for comparison.
_SCRIPT = r"""
import json, time
t0 = time.perf_counter()
import numpy as np
from auvplan.mdp import value_iteration, q_learning, sarsa, dyna_q
from benchmarks.grids import grid
t_import = time.perf_counter() - t0
det = grid(5)
slip = grid(5, slip=0.2)
cases = [
    ("value_iteration jacobi, deterministic", lambda: value_iteration(det)),
    ("value_iteration gauss-seidel, deterministic",
     lambda: value_iteration(det, variant="gauss-seidel")),
    ("value_iteration symmetric-gauss-seidel, deterministic",
     lambda: value_iteration(det, variant="symmetric-gauss-seidel")),
    ("value_iteration jacobi, parallel=True, deterministic",
     lambda: value_iteration(det, parallel=True)),
    ("value_iteration jacobi, stochastic (K = 5)", lambda: value_iteration(slip)),
    ("value_iteration symmetric-gauss-seidel, stochastic",
     lambda: value_iteration(slip, variant="symmetric-gauss-seidel")),
    ("q_learning", lambda: q_learning(det, n_steps=1000, seed=0)),
    ("sarsa", lambda: sarsa(det, n_steps=1000, seed=0)),
    ("dyna_q", lambda: dyna_q(det, n_steps=1000, seed=0)),
]
out = {"import s": t_import, "cases": []}
for name, fn in cases:
    t = time.perf_counter(); fn(); first = time.perf_counter() - t
    t = time.perf_counter(); fn(); second = time.perf_counter() - t
    out["cases"].append([name, first, second])
print(json.dumps(out))
"""


def _first_calls(cache_dir: str | None) -> dict[str, object]:
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    root = Path(__file__).resolve().parent.parent
    env["PYTHONPATH"] = os.pathsep.join([str(root), env.get("PYTHONPATH", "")])
    proc = subprocess.run([sys.executable, "-c", _SCRIPT], capture_output=True, text=True,
                          env=env, cwd=root, check=False, timeout=1800)
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr.strip().splitlines()[-1] if proc.stderr else "failed")
    result: dict[str, object] = json.loads(proc.stdout.strip().splitlines()[-1])
    return result


def run_jit(cfg: Config) -> list[Row]:
    """First call (compile, or load from numba's disk cache) vs second call."""
    _first_calls(None)  # make sure the default cache is populated
    warm = _first_calls(None)
    cold = None
    if cfg.cold_jit and not cfg.quick:
        with tempfile.TemporaryDirectory() as tmp:
            cold = _first_calls(tmp)
    rows: list[Row] = []
    warm_cases = warm["cases"]
    assert isinstance(warm_cases, list)
    cold_cases = cold["cases"] if cold is not None else None
    for i, (name, first, second) in enumerate(warm_cases):
        row: Row = {
            "call": name,
            "first call, cache on disk, ms": round(first * 1e3, 1),
            "second call, ms": round(second * 1e3, 2),
        }
        if isinstance(cold_cases, list):
            row["first call, empty cache (compile), s"] = round(cold_cases[i][1], 2)
        rows.append(row)
    import_s = warm["import s"]
    assert isinstance(import_s, float)
    rows.append({"call": "import auvplan.mdp (fresh process)",
                 "first call, cache on disk, ms": round(import_s * 1e3, 1)})
    return rows
