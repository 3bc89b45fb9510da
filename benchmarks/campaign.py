"""Campaign engine benchmarks: throughput on Ray against the sequential loop, and the
engine's per-run overhead against an in-process call, measured side by side in one run.

    python -m benchmarks.campaign                 # 200 short missions, 2 workers (~3 min)
    python -m benchmarks.campaign --quick         # 100 missions (~1.5 min)
    python -m benchmarks.campaign --runs 400 --workers 2 --rounds 2 --out campaign.json

`throughput`: the same short missions (the whale mission at four perception levels, over
seeds: 0.1 to 0.4 s each) run by the sequential loop (`simulate_run` one after the other
in this process: what a shell loop over `auvplan run` does, without its interpreter
starts) and by `run_campaign` on a local Ray with `--workers` workers into a SQLite store
with the logs. The speedup is the loop's time over the campaign's time from the first run
submitted to the last row stored; the start-up of the local Ray (ray.init and loading
auvplan and its compiled kernels into each worker) is reported apart, and an end-to-end
speedup that includes it. Target: >= 1.8x with 2 workers on 2 cores.

`overhead`: 100 tiny runs (whale-p25 cut to 30 steps, about 60 ms) as plain in-process
calls of `simulate_run`, through the campaign on Ray with one worker (store and logs
included), and through the inline engine; the engine's overhead per run is the
difference of the totals over the number of runs. Target: <= 20 ms. The numba kernels
load once per worker (from numba's on-disk cache, at warm-up): the median run time in a
worker equals the in-process one.

Rounds alternate the peers (loop, campaign, loop, campaign, ...) so that the machine's
background load falls on both alike; each figure is the median over rounds. The result is
one JSON object, on stdout, and in --out.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml

from benchmarks.common import Config, Row, register_suite

THROUGHPUT_TARGET = 1.8
OVERHEAD_TARGET_MS = 20.0


def _spec(
    tmp: Path, name: str, seeds: int, overrides: dict[str, list[Any]], missions: list[str]
) -> Path:
    path = tmp / f"{name}.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "name": name,
                "missions": missions,
                "seeds": {"from": 0, "to": seeds - 1},
                "overrides": overrides,
            }
        )
    )
    return path


def _loop(runs: list[Any]) -> tuple[float, list[float]]:
    """The sequential loop: each run's simulation, one after the other, in this process."""
    from auvplan.campaign.runs import simulate_run

    each = []
    t0 = time.perf_counter()
    for r in runs:
        t = time.perf_counter()
        simulate_run(r)
        each.append(time.perf_counter() - t)
    return time.perf_counter() - t0, each


def _campaign(spec: Path, store: Path, engine: Any) -> tuple[float, float, list[dict[str, Any]]]:
    """(start-up s, runs s, rows) of one campaign into a fresh store."""
    from auvplan.campaign.engine import run_campaign
    from auvplan.campaign.spec import load_campaign
    from auvplan.campaign.store import Store

    t0 = time.perf_counter()
    engine.start()
    startup = time.perf_counter() - t0
    try:
        summary = run_campaign(load_campaign(spec), store, engine)
    finally:
        engine.stop()
    assert summary.failed == 0, summary
    with Store(store) as db:
        rows = db.rows()
    return startup, summary.wall_s, rows


def throughput(runs_n: int = 200, workers: int = 2, rounds: int = 1) -> list[Row]:
    from auvplan.campaign.engine import RayEngine
    from auvplan.campaign.runs import simulate_run
    from auvplan.campaign.spec import expand, load_campaign

    tmp = Path(tempfile.mkdtemp(prefix="auvplan-bench-"))
    levels = [1.0, 0.75, 0.5, 0.25]
    spec = _spec(
        tmp,
        "throughput",
        max(1, runs_n // len(levels)),
        {"vehicle.sensors.camera.detection_prob": levels},
        ["whale-p100"],
    )
    loaded = load_campaign(spec)
    runs = expand(loaded.spec, loaded.base_dir, loaded.source)
    simulate_run(runs[0])  # the loop's process loads the kernels once, as each worker does
    loops, camps, startups, worker_sums = [], [], [], []
    for i in range(rounds):
        loops.append(_loop(runs)[0])
        engine = RayEngine(workers=workers)
        startup, wall, rows = _campaign(spec, tmp / f"t{i}.sqlite", engine)
        startups.append(startup)
        camps.append(wall)
        worker_sums.append(sum(r["wall_s"] for r in rows))
    loop_s, camp_s, start_s = (statistics.median(x) for x in (loops, camps, startups))
    speedup = statistics.median(a / b for a, b in zip(loops, camps, strict=True))
    end_to_end = statistics.median(
        a / (b + c) for a, b, c in zip(loops, camps, startups, strict=True)
    )
    return [
        {
            "runs": len(runs),
            "workers": workers,
            "rounds": rounds,
            "sequential loop s": round(loop_s, 2),
            "campaign s": round(camp_s, 2),
            "campaign runs/s": round(len(runs) / camp_s, 2),
            "sequential runs/s": round(len(runs) / loop_s, 2),
            "speedup": round(speedup, 3),
            "ray start-up s": round(start_s, 2),
            "speedup incl. start-up": round(end_to_end, 3),
            "runs' own time in workers s": round(statistics.median(worker_sums), 2),
            "target": f"speedup >= {THROUGHPUT_TARGET}",
            "met": bool(speedup >= THROUGHPUT_TARGET),
        }
    ]


def overhead(runs_n: int = 100, rounds: int = 3) -> list[Row]:
    from auvplan.campaign.engine import InlineEngine, RayEngine, run_campaign
    from auvplan.campaign.spec import expand, load_campaign
    from auvplan.campaign.store import Store

    tmp = Path(tempfile.mkdtemp(prefix="auvplan-bench-"))
    spec = _spec(tmp, "overhead", runs_n, {"max_steps": [30]}, ["whale-p25"])
    loaded = load_campaign(spec)
    runs = expand(loaded.spec, loaded.base_dir, loaded.source)
    engine = RayEngine(workers=1)
    t0 = time.perf_counter()
    engine.start()  # one worker, warmed up: the kernels are loaded once, here
    startup = time.perf_counter() - t0
    _loop(runs[:3])
    calls, rays, inlines, call_each, worker_each = [], [], [], [], []
    try:
        for i in range(rounds):
            total, each = _loop(runs)
            calls.append(total)
            call_each += each
            s = run_campaign(loaded, tmp / f"ray{i}.sqlite", engine)  # leaves it running
            rays.append(s.wall_s)
            with Store(tmp / f"ray{i}.sqlite") as db:
                worker_each += [r["wall_s"] for r in db.rows()]
            inlines.append(run_campaign(loaded, tmp / f"in{i}.sqlite", InlineEngine()).wall_s)
    finally:
        engine.stop()
    n = len(runs)
    ray_ms = statistics.median((r - c) / n * 1e3 for r, c in zip(rays, calls, strict=True))
    inline_ms = statistics.median((r - c) / n * 1e3 for r, c in zip(inlines, calls, strict=True))
    return [
        {
            "runs": n,
            "rounds": rounds,
            "in-process call ms/run": round(statistics.median(calls) / n * 1e3, 2),
            "campaign on Ray ms/run": round(statistics.median(rays) / n * 1e3, 2),
            "campaign inline ms/run": round(statistics.median(inlines) / n * 1e3, 2),
            "Ray engine overhead ms/run": round(ray_ms, 2),
            "inline engine overhead ms/run": round(inline_ms, 2),
            "median run ms, in process": round(statistics.median(call_each) * 1e3, 2),
            "median run ms, in the worker": round(statistics.median(worker_each) * 1e3, 2),
            "worker start-up and warm-up s": round(startup, 2),
            "target": f"Ray overhead <= {OVERHEAD_TARGET_MS} ms/run",
            "met": bool(ray_ms <= OVERHEAD_TARGET_MS),
        }
    ]


def _numba_cache() -> str:
    import numba

    configured = numba.config.CACHE_DIR
    return configured or "next to the sources (src/auvplan/**/__pycache__), else ~/.cache/numba"


def run_campaign_suite(cfg: Config) -> list[Row]:
    runs = 100 if cfg.quick else 200
    return [
        {"suite": "throughput", **throughput(runs, 2, 1)[0]},
        {"suite": "overhead", **overhead(100, 3)[0]},
    ]


register_suite("campaign", run_campaign_suite, "Campaign engine on Ray", default=False)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m benchmarks.campaign",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("--quick", action="store_true", help="100 missions instead of 200")
    ap.add_argument("--runs", type=int, default=None, help="missions of the throughput test")
    ap.add_argument("--workers", type=int, default=2, help="Ray workers (default 2)")
    ap.add_argument("--rounds", type=int, default=1, help="throughput rounds (default 1)")
    ap.add_argument("--overhead-rounds", type=int, default=3, help="overhead rounds (default 3)")
    ap.add_argument("--out", default=None, help="also write the JSON here")
    args = ap.parse_args(argv)
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    from benchmarks.machine import machine_info

    runs = args.runs or (100 if args.quick else 200)
    t0 = time.perf_counter()
    out: dict[str, Any] = {
        "command": " ".join(["python -m benchmarks.campaign", *(argv or sys.argv[1:])]),
        "machine": machine_info(),
        "numba_cache": _numba_cache(),
    }
    out["throughput"] = throughput(runs, args.workers, args.rounds)[0]
    print(json.dumps(out["throughput"], indent=2), file=sys.stderr)
    out["overhead"] = overhead(100, args.overhead_rounds)[0]
    print(json.dumps(out["overhead"], indent=2), file=sys.stderr)
    out["seconds"] = round(time.perf_counter() - t0, 1)
    out["all_met"] = bool(out["throughput"]["met"] and out["overhead"]["met"])
    text = json.dumps(out, indent=2)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
