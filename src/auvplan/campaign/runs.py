"""One run of a campaign, as a worker executes it, and the row it becomes.

:func:`execute_run` is the one function that turns a :class:`~auvplan.campaign.spec.RunSpec`
into a :class:`RunResult` (a row of the store's `runs` table, and the run log compressed).
Every engine calls it: in this process (the demo, `--inline`), or in a Ray worker. A run
that raises, or passes its time limit, becomes a row with its error; it never stops the
campaign. The row is made from the run log's JSON (`RunLog.to_dict()`, what
`auvplan run --json` prints), so a stored row and `auvplan run --json` say the same.
"""

from __future__ import annotations

import contextlib
import json
import signal
import socket
import threading
import time
import traceback
import zlib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from auvplan.campaign.spec import RunSpec
    from auvplan.sim.log import RunLog

__all__ = [
    "LOG_ENCODING",
    "RunResult",
    "RunTimeout",
    "Simulate",
    "decode_log",
    "error_row",
    "execute_run",
    "row_from_log",
    "simulate_run",
    "warm_up",
]

Simulate = Callable[["RunSpec"], "RunLog"]

#: How the `logs` table stores a run log: zlib-compressed UTF-8 strict JSON of to_dict().
LOG_ENCODING = "json+zlib"


class RunTimeout(BaseException):  # not an Exception: `except Exception` in a simulation
    """The run passed its time limit."""  # must not swallow it


@dataclass
class RunResult:
    """What a worker hands back: the row, the compressed log (None: logs left out or the
    run failed) and, for in-process callers that asked for it, the RunLog itself."""

    row: dict[str, Any]
    log_blob: bytes | None = None
    log: RunLog | None = None

    @property
    def key(self) -> str:
        return str(self.row["key"])

    @property
    def failed(self) -> bool:
        return self.row.get("error") is not None


def simulate_run(run: RunSpec) -> RunLog:
    """Run the mission of `run` (its file's data after the overrides) with its seed and
    replan setting: what `auvplan run FILE --seed S [--no-replan]` does."""
    from auvplan.mission.mission import Mission
    from auvplan.mission.schema import parse_mission
    from auvplan.sim.runner import run_mission

    mission = Mission(parse_mission(run.data, run.source), run.source)
    return run_mission(mission, replan=run.replan, seed=run.seed)


def warm_up() -> float:
    """Import the simulator and load the compiled kernels (numba's on-disk cache) by running
    a tiny mission, so that the first real run of a worker pays nothing extra. Returns the
    seconds it took."""
    t0 = time.perf_counter()
    from auvplan.campaign.spec import make_run

    for name in ("pipeline-nominal", "whale-p100"):
        run = make_run(name)
        data = dict(run.data)
        data["max_steps"] = 30
        simulate_run(_replace_data(run, data))
    return time.perf_counter() - t0


def _replace_data(run: RunSpec, data: dict[str, Any]) -> RunSpec:
    from dataclasses import replace

    return replace(run, data=data)


# ---------------------------------------------------------------------- rows
def _percentile(values: list[float], q: float) -> float | None:
    if not values:
        return None
    import numpy as np

    return float(np.percentile(np.asarray(values, dtype=float), q))


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")


def _base_row(run: RunSpec) -> dict[str, Any]:
    from auvplan import __version__

    return {
        "key": run.key,
        "campaign": run.campaign,
        "mission": run.mission,
        "overrides": json.dumps(run.overrides, sort_keys=True, allow_nan=False),
        "seed": run.seed,
        "replan": run.replan,
        "repeat": run.repeat,
        "algorithm": run.algorithm,
        "auvplan_version": __version__,
        "host": socket.gethostname(),
        "finished_at": None,
    }


def row_from_log(run: RunSpec, log: Mapping[str, Any], wall_s: float = 0.0) -> dict[str, Any]:
    """The `runs` row of a finished run, from its log's JSON (`RunLog.to_dict()`).

    `replans` counts the adapter's calls after the initial one (the log's `replans`, as
    `auvplan run` and the figures count them); the latencies are over those calls
    (`ReplanRecord.seconds`), `planning_s_total` over all calls (`adapter_calls`);
    `duration_s` is the mission's simulated time (steps x `vehicle.energy.step_seconds`);
    `wall_s` the run's wall-clock time."""
    calls = list(log.get("adapter_calls") or [])
    replans = list(log.get("replans") or [])
    latencies = [float(r["seconds"]) for r in replans]
    initial = [float(r["seconds"]) for r in calls if r.get("kind") == "initial"]
    pipeline = log.get("pipeline") or {}
    steps = int(log["steps"])
    follow = [
        r for r in log.get("step_records") or [] if str(r["primitive"]).startswith("followTarget")
    ]
    whale = log.get("mission_type") == "whale_tracking"
    row = _base_row(run)
    row.update(
        {
            "scenario": log.get("scenario"),
            "mission_type": log.get("mission_type"),
            "outcome": log["outcome"],
            "reason": log.get("reason"),
            "steps": steps,
            "energy_used": log.get("energy_used"),
            "battery_start": log.get("battery_start"),
            "duration_s": round(steps * run.step_seconds, 6),
            "replans": len(replans),
            "adapter_calls": len(calls),
            "planning_s_total": sum(float(r["seconds"]) for r in calls),
            "first_plan_s": initial[0] if initial else None,
            "latency_median_s": _percentile(latencies, 50),
            "latency_p95_s": _percentile(latencies, 95),
            "latency_max_s": max(latencies) if latencies else None,
            "latencies_s": json.dumps(latencies),
            "first_perceived_step": log.get("first_perceived_step"),
            "tracking_steps": log.get("tracking_steps"),
            "returned_to_start": log.get("returned_to_start"),
            "track_lost_step": log.get("track_lost_step"),
            "follow_energy_wh": sum(float(r["energy_wh"]) for r in follow) if whale else None,
            "follow_steps": len(follow) if whale else None,
            "inspected_fraction": pipeline.get("inspected_fraction"),
            "surfaced": log.get("surfaced"),
            "wall_s": round(wall_s, 6),
            "error": None,
            "traceback": None,
            "finished_at": _now(),
        }
    )
    return row


def error_row(
    run: RunSpec, error: str, tb: str | None = None, wall_s: float = 0.0
) -> dict[str, Any]:
    """The `runs` row of a run that raised, timed out or lost its worker."""
    row = _base_row(run)
    row.update(
        {
            "outcome": None,
            "reason": None,
            "wall_s": round(wall_s, 6),
            "error": error[:2000],
            "traceback": tb[-20_000:] if tb else None,
            "finished_at": _now(),
        }
    )
    return row


def encode_log(log: Mapping[str, Any]) -> bytes:
    from auvplan.report import json_text

    return zlib.compress(json_text(log).encode("utf-8"), 6)


def decode_log(blob: bytes) -> dict[str, Any]:
    """A stored run log (the `logs` table's `log`) as the dict `auvplan run --json` prints."""
    out = json.loads(zlib.decompress(blob).decode("utf-8"))
    assert isinstance(out, dict)
    return out


# ---------------------------------------------------------------------- the time limit
@contextlib.contextmanager
def _deadline(timeout_s: float | None) -> Iterator[None]:
    """Raise RunTimeout in this thread once `timeout_s` has passed (SIGALRM; only on the
    main thread of a process: elsewhere the engine's hard limit alone applies)."""
    usable = (
        timeout_s is not None
        and hasattr(signal, "setitimer")
        and threading.current_thread() is threading.main_thread()
    )
    if not usable:
        yield
        return
    assert timeout_s is not None

    def _alarm(signum: int, frame: Any) -> None:
        raise RunTimeout()

    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, timeout_s)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)


def timeout_message(timeout_s: float, killed: bool = False) -> str:
    how = "; its worker did not stop and was killed" if killed else ""
    return f"timeout: the run passed the time limit of {timeout_s:g} s{how}"


def execute_run(
    run: RunSpec,
    simulate: Simulate | None = None,
    timeout_s: float | None = None,
    store_log: bool = True,
    keep_log: bool = False,
) -> RunResult:
    """Run `run` and make its row. Never raises for a failing run: an exception, or the
    time limit `timeout_s` passing, gives a row with `error` set (and the traceback).

    `simulate` replaces :func:`simulate_run` (a module-level function, so that it can be
    sent to a worker); `store_log` compresses the run log for the `logs` table;
    `keep_log` hands back the RunLog object itself (in-process callers: the demo)."""
    sim = simulate or simulate_run
    t0 = time.perf_counter()
    try:
        with _deadline(timeout_s):
            log = sim(run)
        wall = time.perf_counter() - t0
        data = log.to_dict()
        row = row_from_log(run, data, wall)
        blob = encode_log(data) if store_log else None
        return RunResult(row, blob, log if keep_log else None)
    except BaseException as exc:  # a failing run is a row, never the campaign's end
        wall = time.perf_counter() - t0
        cause = _signalled(exc)
        if isinstance(cause, KeyboardInterrupt):  # Ctrl-C, SIGTERM, Ray's cancel: stop
            raise cause from None
        if isinstance(cause, RunTimeout):
            assert timeout_s is not None
            return RunResult(error_row(run, timeout_message(timeout_s), None, wall))
        text = f"{type(exc).__name__}: {exc}".strip()
        return RunResult(error_row(run, text, traceback.format_exc(), wall))


def _signalled(exc: BaseException) -> BaseException | None:
    """The KeyboardInterrupt or RunTimeout behind `exc`, if any: a signal that arrives in
    compiled code surfaces as the compiled function's SystemError, with the interrupt as
    its context."""
    seen: set[int] = set()
    e: BaseException | None = exc
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt | RunTimeout):
            return e
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return None
