"""Run the benchmark suite, print one table per suite and write every figure as JSON.

    python -m benchmarks.run                 # full suite (about 10 minutes on 2 cores)
    python -m benchmarks.run --quick         # under 2 minutes
    python -m benchmarks.run --only vi,learn --out results.json

Suites (``--only`` takes a comma-separated list of names):

  machine     CPU, cores, memory, library versions, load average
  bandwidth   single-thread memory bandwidth (DRAM, L2-, L3-resident triad, numpy copy)
  latency     single-thread dependent-load latency (pointer chase; L2, L3, DRAM)
  vi          value_iteration variants vs the numpy loop, 30^3 grid
  toolbox     value_iteration vs pymdptoolbox's ValueIteration on to_sparse(), 12^3 (15^3)
  learn       q_learning / sarsa / dyna_q updates/s vs pure Python, 30^3 grid
  learn-small Q-learning: auvplan vs pure Python vs mushroom-rl, 10^3 grid
  jit         first-call (cache load / compile) vs second-call times
  replan, scale   (the mission adapter's suites: see "plug-in suites" below)
  goal_directed   LRTDP / ILAO* / topological VI vs full VI; the pipeline MDP at 100^3
                  (not in the default run: --only goal_directed)
  large_worlds    whole missions on 120^3 .. 500 x 500 x 100 round a counter-flow larger
                  than any margin: adapter, fixed box, whole grid (--only large_worlds)

Every suite is a function ``fn(cfg) -> list[dict]`` registered with
:func:`benchmarks.common.register_suite`; the rows' keys are the table's columns.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from benchmarks.common import SUITES, Config, Row, register_suite
from benchmarks.jit import run_jit
from benchmarks.learning import run_learn, run_learn_small
from benchmarks.machine import machine_info, run_bandwidth, run_latency, run_machine
from benchmarks.planning import run_pymdptoolbox, run_vi

register_suite("machine", run_machine, "Machine")
register_suite("bandwidth", run_bandwidth, "Memory bandwidth (single thread)")
register_suite("latency", run_latency, "Memory latency (single thread, dependent loads)")
register_suite("vi", run_vi, "Value iteration, 30^3 grid (27,000 states, 6 actions, K = 1)")
register_suite("toolbox", run_pymdptoolbox, "Value iteration vs pymdptoolbox (to_sparse())")
register_suite("learn", run_learn, "Learners, 30^3 grid: updates per second")
register_suite("learn-small", run_learn_small, "Q-learning on a 10^3 grid: all peers")
register_suite("jit", run_jit, "First call (JIT compile or cache load) vs steady state")

# ============================================================================ plug-in suites
# The mission adapter's suites live in their own modules, maintained with the adapter:
#   benchmarks/replan.py  -> register_suite("replan", run_replan, "Replanning ...")
#   benchmarks/scale.py   -> register_suite("scale", run_scale, "Scale: 100^3 ...")
# Each module calls register_suite at import time with a function ``fn(cfg: Config) ->
# list[Row]`` (rows are flat dicts; keys are columns; cfg.quick selects the short form).
# They are imported here when present, so ``--only replan`` / ``--only scale`` work without
# any change to this file; a suite that must not run by default registers default=False.
PLUGIN_MODULES = (
    "benchmarks.replan",
    "benchmarks.scale",
    "benchmarks.dynamics",
    "benchmarks.goal_directed",
    "benchmarks.large_worlds",
    "benchmarks.continuous",
)


def _load_plugins() -> None:
    for mod in PLUGIN_MODULES:
        if importlib.util.find_spec(mod) is None:
            continue
        try:
            importlib.import_module(mod)
        except Exception as exc:  # a broken plug-in is reported as a failing suite
            message = f"import {mod} failed: {type(exc).__name__}: {exc}"

            def failed(cfg: Config, message: str = message) -> list[Row]:
                raise RuntimeError(message)

            register_suite(mod.rsplit(".", 1)[1], failed, mod, default=False)


_load_plugins()
# ========================================================================================


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "NO"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if v != 0 and (abs(v) < 1e-3 or abs(v) >= 1e6):
            return f"{v:.3g}"
        return f"{v:,.4g}" if abs(v) < 1e4 else f"{v:,.0f}"
    if isinstance(v, int):
        return f"{v:,}"
    return str(v)


def print_table(console: Console, title: str, rows: list[Row]) -> None:
    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k not in cols]
    table = Table(title=title, title_justify="left", show_lines=False)
    for c in cols:
        table.add_column(c, overflow="fold")
    for r in rows:
        table.add_row(*(_fmt(r.get(c)) for c in cols))
    console.print(table)


def _jsonable(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if hasattr(v, "item"):
        return v.item()
    return v


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.run", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="the short form (under 2 minutes)")
    ap.add_argument("--only", default="", help="comma-separated suite names")
    ap.add_argument("--out", default="benchmarks/results.json", help="JSON output path")
    ap.add_argument("--repeats", type=int, default=None, help="timing rounds per case")
    ap.add_argument("--mushroom-python", default=None,
                    help="interpreter with mushroom-rl installed (default: "
                         "$AUVPLAN_MUSHROOM_PYTHON, else this one if it has mushroom-rl)")
    ap.add_argument("--no-cold-jit", action="store_true",
                    help="skip the empty-cache compile timings of the jit suite")
    args = ap.parse_args(argv)
    cfg = Config.make(args.quick, args.repeats, mushroom_python=args.mushroom_python,
                      cold_jit=not args.no_cold_jit)
    if args.only:
        names = [n.strip() for n in args.only.split(",") if n.strip()]
        unknown = [n for n in names if n not in SUITES]
        if unknown:
            ap.error(f"unknown suite(s) {unknown}; known: {sorted(SUITES)}")
    else:
        names = [n for n, s in SUITES.items() if s.default]
    console = Console(width=200)
    t_start = time.perf_counter()
    out: dict[str, Any] = {
        "command": " ".join(["python -m benchmarks.run", *(argv or sys.argv[1:])]),
        "quick": cfg.quick,
        "repeats": cfg.repeats,
        "machine": machine_info(),
        "suites": {},
    }
    for name in names:
        suite = SUITES[name]
        t0 = time.perf_counter()
        try:
            rows = suite.fn(cfg)
        except Exception as exc:  # a failing suite is reported, the others still run
            rows = [{"error": f"{type(exc).__name__}: {exc}"}]
        dt = time.perf_counter() - t0
        print_table(console, f"{suite.title}  [{name}, {dt:.1f} s]", rows)
        out["suites"][name] = {
            "title": suite.title,
            "seconds": round(dt, 2),
            "rows": [{k: _jsonable(v) for k, v in r.items()} for r in rows],
        }
    out["seconds"] = round(time.perf_counter() - t_start, 1)
    out["loadavg_1min_end"] = machine_info()["loadavg_1min"]
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2) + "\n")
    console.print(f"total {out['seconds']} s; figures written to {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
