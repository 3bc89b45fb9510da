"""Scale: the pipeline MDP with headings on N^3 worlds, N = 20 .. 100 (4 million states).

Each size runs in a fresh subprocess so its peak resident memory is its own: the child reads
its own address space's high-water mark (VmHWM in /proc/self/status); getrusage's ru_maxrss
would not do, since Linux hands a child spawned by vfork (as subprocess does) the parent's
peak at exec, which made every row of a full run show the harness's own ~0.4 GB. The model is a
straight pipeline leg near the seabed on the whole grid (no planning box), the vehicle's
state (cell, heading); the solve is value iteration to epsilon = 1e-3 (its stopping rule
bounds the returned V within 1e-3 of V*).
"""

from __future__ import annotations

import json
import subprocess
import sys
from typing import Any

from benchmarks.common import Config, Row, register_suite

CHILD = r"""
import json, resource, sys, time


def peak_rss_gb():
    try:
        with open("/proc/self/status") as f:
            kb = next(int(line.split()[1]) for line in f if line.startswith("VmHWM:"))
        return kb * 1024 / 1e9
    except (OSError, StopIteration):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6

from auvplan.adapter.pipeline import PipelineModelCache, PipelineRewardSpec, SensorLevels
from auvplan.mdp import value_iteration
from auvplan.vehicle import EnergyModel
from auvplan.world.grid import Grid
from auvplan.world.model import WorldModel
from auvplan.world.objects import Pipeline

n, variant, start = int(sys.argv[1]), sys.argv[2], sys.argv[3]
grid = Grid(n, n, n)
pipe = Pipeline(((n // 10, n // 2, n - 3), (n - 1 - n // 10, n // 2, n - 3)))
model = WorldModel(grid, pipeline=pipe)
camera = SensorLevels("camera", (1.0, 0.5, 0.25), -2.0)
t0 = time.perf_counter()
rewards = PipelineRewardSpec(10.0, 100.0, 0.03)
cache = PipelineModelCache(grid, pipe, rewards, EnergyModel(), 0.98, None)
pm = cache.mdp(model, camera, 1, (0, 0, 0))
t1 = time.perf_counter()
r = value_iteration(pm.mdp, epsilon=1e-3, variant=variant, V0=None if start == "zero" else start)
t2 = time.perf_counter()
print(json.dumps({
    "states": pm.mdp.n_states, "build s": t1 - t0, "solve s": t2 - t1,
    "sweeps": r.iterations, "converged": r.converged,
    "peak RSS GB": peak_rss_gb(),
    "MDP GB": pm.mdp.nbytes / 1e9,
}))
"""


def scale(
    sizes: tuple[int, ...] = (20, 40, 60, 80, 100),
    variant: str = "symmetric-gauss-seidel",
    start: str = "lower-bound",
) -> list[dict[str, Any]]:
    rows = []
    for n in sizes:
        out = subprocess.run(
            [sys.executable, "-c", CHILD, str(n), variant, start],
            capture_output=True,
            text=True,
            check=True,
            timeout=900,
        )
        row = json.loads(out.stdout.strip().splitlines()[-1])
        total = row["build s"] + row["solve s"]
        per = row["solve s"] / (row["states"] * max(row["sweeps"], 1)) * 1e9
        rows.append(
            {
                "world": f"{n}^3",
                "solver": f"{variant}, V0 {start}",
                "states": row["states"],
                "build s": round(row["build s"], 2),
                "solve s": round(row["solve s"], 2),
                "sweeps": row["sweeps"],
                "ns per state-sweep": round(per, 2),
                "total s": round(total, 2),
                "peak RSS GB": round(row["peak RSS GB"], 2),
                "MDP GB": round(row["MDP GB"], 2),
            }
        )
    return rows


def run_scale(cfg: Config) -> list[Row]:
    """Quick: 20^3 to 60^3; full: 20^3 to 100^3 (4 million states). The solver the adapter
    uses for a cold plan (symmetric Gauss-Seidel rising from a lower bound), and plain Jacobi
    from zero up to 60^3 for reference (at 100^3 it needs 241 sweeps)."""
    sizes = (20, 40, 60) if cfg.quick else (20, 40, 60, 80, 100)
    rows = scale(sizes)
    rows += scale(tuple(n for n in sizes if n <= 60), variant="jacobi", start="zero")
    return rows


register_suite("scale", run_scale, "Scale: the pipeline MDP with headings on N^3 worlds")
