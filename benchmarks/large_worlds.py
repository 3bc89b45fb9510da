"""Large worlds: whole missions on 120^3, 200 x 200 x 60 and 500 x 500 x 100 grids with long
pipelines and a counter-flow (and, at 200, a charted obstacle) larger than any fixed
planning margin, closed loop (sim/runner.py), each adapter side by side:

* ``adapter, horizon H`` -- the mission adapter as it comes: ``adapter.horizon: auto``,
  which on these maps (250,000 cells and more) is H = AUTO_HORIZON = 32 cells: the route
  planned one stretch at a time along the coarse search's path (adapter/horizon.py), the
  whole route as its fallback;
* ``adapter, whole route`` -- the mission adapter with ``horizon: null``: the planning box
  around each phase, widened when it has no plan (adapter/budget.py, adapter/search.py),
  value_iteration / gauss_seidel / lrtdp / lao_star;
* ``fixed box`` -- the same adapter without widening (``MissionAdapter.widening = False``):
  the adapter of before, which surfaced when the way round lay outside its box;
* ``whole grid`` -- ``planning_margin: null``: every phase on the whole grid, given a time
  cap of WHOLE_CAP_S (``did not finish in N s`` when it runs past it).

On 120^3 every algorithm runs; on the larger worlds gauss_seidel (the fastest there), with
and without the horizon, against the two peers. ``--only TEXT`` runs the rows whose adapter
label contains TEXT.

Every world's counter-flow holds the vehicle in place (strength 1) and is unknown until
felt; the way round is over it or beside it, farther than the margin (6 cells): at 120^3 it
is 61 cells wide and 40 tall, at 200 x 200 x 60 81 wide and 40 tall, at 500 x 500 x 100 41
wide and 60 tall. The vehicle learns a current in patches (a push felt marks the cells
within ``adapter.current_spread`` = 3 as believed current), so a wide wall takes many
probes, and each probe a replan. The missions are long,
so they are set as long missions are: gamma = 0.999, completion bonus 1000, max_plan_steps
5000, a 50 kWh battery (with the thesis's 30^3 values, gamma = 0.98 and +100, a detour of
fifty cells out of the camera's view is worth less than hovering, and every adapter rightly
finds no plan).

Each run is a fresh subprocess, so its peak resident memory (VmHWM) is its own. Columns:
outcome, steps, replans, first plan (the initial plan's seconds), replan median, p95 and
max (the later calls), the largest model (states), the calls planned in a widened region
and in a stretch of the horizon, the energy used, peak RSS, wall time.

Run: ``python -m benchmarks.large_worlds`` (``--quick``: 120^3 only), or the suite
``large_worlds`` of ``python -m benchmarks.run --only large_worlds``.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from typing import Any

from auvplan.adapter.horizon import AUTO_HORIZON
from benchmarks.common import Config, Row, register_suite

#: The time cap of the whole-grid peer, seconds.
WHOLE_CAP_S = 120.0

LONG = {
    "gamma": 0.999,
    "max_plan_steps": 5000,
}


def world(name: str) -> dict[str, Any]:
    """The mission of world `name` (a mission file's fields)."""
    wall: dict[str, Any] = {"name": "counter-flow", "direction": "-x", "strength": 1.0}
    obstacles: list[dict[str, Any]] = []
    if name == "120^3":
        size, start = [120, 120, 60], [5, 60, 50]
        pipe = [[10, 60, 55], [110, 60, 55]]
        wall |= {"lo": [50, 30, 20], "hi": [60, 90, 59]}
    elif name == "200x200x60":
        size, start = [200, 200, 60], [5, 100, 50]
        pipe = [[10, 100, 55], [100, 100, 55], [100, 190, 55]]
        wall |= {"lo": [50, 60, 20], "hi": [60, 140, 59]}
        obstacles = [{"lo": [80, 130, 30], "hi": [120, 150, 59]}]  # charted, across leg 2
    elif name == "500x500x100":
        size, start = [500, 500, 100], [5, 250, 90]
        pipe = [[10, 250, 95], [410, 250, 95]]
        wall |= {"lo": [200, 230, 40], "hi": [215, 270, 99]}
    else:
        raise ValueError(name)
    return {
        "name": f"large world {name}",
        "max_steps": 4000,
        "world": {"size": size, "start": start, "start_heading": "E", "obstacles": obstacles},
        "vehicle": {"battery_wh": 50000},
        "mission": {
            "type": "pipeline_tracking",
            "pipeline": pipe,
            "rewards": {"completion": 1000.0},
        },
        "currents": [wall],
    }


CHILD = r"""
import json, sys, time

def peak_rss_gb():
    with open("/proc/self/status") as f:
        kb = next(int(line.split()[1]) for line in f if line.startswith("VmHWM:"))
    return kb * 1024 / 1e9

import numpy as np
from auvplan.adapter.adapter import MissionAdapter
from auvplan.mission.mission import Mission
from auvplan.mission.schema import MissionFile
from auvplan.sim.runner import run_mission

data, widening = json.loads(sys.argv[1]), sys.argv[2] == "1"
MissionAdapter.widening = widening
mission = Mission(MissionFile.model_validate(data), "large")
t0 = time.perf_counter()
log = run_mission(mission)
wall = time.perf_counter() - t0
secs = [r.seconds for r in log.adapter_calls]
later = secs[1:]
print(json.dumps({
    "outcome": log.outcome, "reason": log.reason[:160], "steps": log.steps,
    "replans": len(secs),
    "first plan s": secs[0] if secs else None,
    "replan median ms": 1000 * float(np.median(later)) if later else None,
    "replan p95 ms": 1000 * float(np.percentile(later, 95)) if later else None,
    "largest model": max((r.n_states for r in log.adapter_calls), default=0),
    "replan max ms": 1000 * max(later) if later else None,
    "widened": sum(r.region.startswith("widened") for r in log.adapter_calls),
    "stretches": sum(r.region.startswith("horizon: stretch") for r in log.adapter_calls),
    "energy Wh": log.energy_used_wh,
    "peak RSS GB": peak_rss_gb(), "wall s": wall,
}))
"""


def run_one(name: str, adapter: dict[str, Any], widening: bool, cap_s: float) -> Row:
    data = world(name)
    data["adapter"] = {**LONG, **adapter}
    t = time.perf_counter()
    try:
        out = subprocess.run(
            [sys.executable, "-c", CHILD, json.dumps(data), "1" if widening else "0"],
            capture_output=True,
            text=True,
            timeout=cap_s,
        )
    except subprocess.TimeoutExpired:
        return {"outcome": f"did not finish in {cap_s:.0f} s"}
    if out.returncode != 0:
        return {"outcome": f"failed: {out.stderr.strip().splitlines()[-1][:160]}"}
    row: Row = json.loads(out.stdout.strip().splitlines()[-1])
    row["wall s"] = round(time.perf_counter() - t, 1)
    return row


def peers(quick: bool, name: str = "120^3") -> list[tuple[str, dict[str, Any], bool]]:
    """Every adapter on 120^3; on the larger worlds the fastest one there (gauss_seidel)
    against the two peers (the others' replans are slower per 120^3 already)."""
    big = name != "120^3"
    gs_h = {"algorithm": "gauss_seidel"}  # horizon: auto, H = AUTO_HORIZON here
    vi_h = {"algorithm": "value_iteration"}
    whole = {"horizon": None}
    out: list[tuple[str, dict[str, Any], bool]] = [
        (f"adapter, horizon auto ({AUTO_HORIZON}), gauss_seidel", gs_h, True),
        (f"adapter, horizon auto ({AUTO_HORIZON}), value_iteration", vi_h, True),
        ("adapter, whole route, value_iteration", {"algorithm": "value_iteration", **whole}, True),
        ("adapter, whole route, gauss_seidel", {"algorithm": "gauss_seidel", **whole}, True),
        ("adapter, whole route, lrtdp", {"algorithm": "lrtdp", **whole}, True),
        (
            "fixed box (no widening), value_iteration",
            {"algorithm": "value_iteration", **whole},
            False,
        ),
        ("whole grid, gauss_seidel", {"algorithm": "gauss_seidel", "planning_margin": None}, True),
    ]
    if big:
        return [out[0], out[3], *out[5:]]
    if not quick:
        out.insert(5, ("adapter, whole route, lao_star", {"algorithm": "lao_star", **whole}, True))
    return out


def run_large_worlds(cfg: Config) -> list[Row]:
    """Quick: the 120^3 world; full: all three. The whole-grid peer gets a time cap of
    WHOLE_CAP_S; every other run gets 1200 s."""
    names = ["120^3"] if cfg.quick else ["120^3", "200x200x60", "500x500x100"]
    rows: list[Row] = []
    for name in names:
        for label, adapter, widening in peers(cfg.quick, name):
            cap = WHOLE_CAP_S if adapter.get("planning_margin", 6) is None else 1200.0
            row = run_one(name, adapter, widening, cap)
            rows.append({"world": name, "adapter": label, **_rounded(row)})
    return rows


def _rounded(row: Row) -> Row:
    out: Row = {}
    for k, v in row.items():
        out[k] = round(v, 4 if k.endswith(" s") else 2) if isinstance(v, float) else v
    return out


register_suite(
    "large_worlds",
    run_large_worlds,
    "Large worlds: whole missions round a counter-flow larger than any margin",
    default=False,
)


def main(argv: list[str]) -> None:
    only = argv[argv.index("--only") + 1] if "--only" in argv else ""
    names = [a for a in argv if not a.startswith("--") and a != only]
    quick = "--quick" in argv
    todo = names or (["120^3"] if quick else ["120^3", "200x200x60", "500x500x100"])
    for name in todo:
        for label, adapter, widening in peers(quick, name):
            if only not in label:
                continue
            cap = WHOLE_CAP_S if adapter.get("planning_margin", 6) is None else 1200.0
            row = _rounded(run_one(name, adapter, widening, cap))
            print(json.dumps({"world": name, "adapter": label, **row}), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
