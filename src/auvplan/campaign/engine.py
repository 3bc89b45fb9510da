"""Run many missions: the one implementation, on Ray or in this process.

An engine maps runs (:class:`~auvplan.campaign.spec.RunSpec`) to results
(:class:`~auvplan.campaign.runs.RunResult`), each made by
:func:`~auvplan.campaign.runs.execute_run`, as they finish:

* :class:`RayEngine`: Ray tasks, one CPU each. With no address it starts a local Ray on
  this machine (`num_cpus` = workers, no dashboard, loopback only) and stops it at the
  end; `address="auto"`, `"host:port"` or `"ray://host:port"` joins a running cluster.
  Ray schedules; the engine only keeps a bounded number of runs in flight (two per worker
  on a cluster of its own, one per worker when it shares a cluster) and applies the time
  limit. A worker process serves many runs, so the numba kernels are loaded once per
  worker (from numba's on-disk cache), not once per run; each worker process is warmed up
  before its first run, a worker Ray starts to retry a run included, so that no run's
  time limit counts a worker's start.
* :class:`InlineEngine`: one run after the other in this process (`auvplan demo`,
  `auvplan campaign run --inline`).

:func:`run_campaign` expands a spec, skips the keys already in the store, runs the rest on
an engine and stores each result as it comes back.
"""

from __future__ import annotations

import itertools
import logging
import os
import time
from collections import deque
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

from auvplan.campaign.runs import (
    RunResult,
    Simulate,
    error_row,
    execute_run,
    timeout_message,
    warm_up,
)
from auvplan.campaign.spec import CampaignError, LoadedCampaign, RunSpec, expand

if TYPE_CHECKING:  # pragma: no cover
    from pathlib import Path

__all__ = [
    "CampaignSummary",
    "Engine",
    "InlineEngine",
    "Progress",
    "RayEngine",
    "execute",
    "init_local_ray",
    "run_campaign",
]

log = logging.getLogger(__name__)

#: Extra seconds past the time limit before a worker that does not stop is killed.
HARD_LIMIT_GRACE_S = 10.0

#: Seconds a submitted run may take to start in a worker (Ray starting a worker process,
#: importing auvplan and warming it up) before it counts as lost.
WORKER_START_S = 120.0

#: Environment for Ray: no usage statistics, no log deduplication messages.
RAY_ENV = {"RAY_USAGE_STATS_ENABLED": "0", "RAY_DEDUP_LOGS": "0"}

#: With this set to 0 before Ray is imported, Ray keeps to the loopback interface: its
#: node address is 127.0.0.1 and its servers listen there only (a one-machine cluster).
RAY_LOOPBACK_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"


def is_loopback(address: str | None) -> bool:
    """Whether a Ray address names this machine's loopback interface."""
    if address is None:
        return False
    host = address.split("://", 1)[-1].rsplit(":", 1)[0].strip("[]")
    return host in ("localhost", "::1") or host.startswith("127.")


def probe_address(address: str, timeout_s: float = 5.0) -> None:
    """Fail fast, with a user error, when nothing listens at a `host:port` or
    `ray://host:port` address (Ray itself would retry for minutes); `auto` is Ray's."""
    import socket

    if address == "auto":
        return
    target = address.split("://", 1)[-1]
    host, sep, port = target.rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise CampaignError(f"--address: {address!r} is not auto, host:port or ray://host:port")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout_s):
            pass
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise CampaignError(
            f"--address: nothing answers at {host}:{port} ({reason}); is the Ray head "
            "running (`ray start --head`)?"
        ) from None


def ray_environment(address: str | None) -> None:
    """Set the environment Ray reads when it is imported: no usage statistics; and, for a
    local Ray (`address` None) or a cluster on the loopback, loopback addresses only."""
    for k, v in RAY_ENV.items():
        os.environ.setdefault(k, v)
    if address is None or is_loopback(address):
        os.environ.setdefault(RAY_LOOPBACK_ENV, "0")


class Engine(Protocol):
    """What runs a campaign's runs."""

    name: str
    workers: int
    address: str | None
    cluster: str | None

    @property
    def running(self) -> bool:
        """Started and not stopped (a caller that finds it running leaves it running)."""
        ...

    def start(self) -> None: ...

    def map(
        self,
        runs: Sequence[RunSpec],
        simulate: Simulate | None = None,
        timeout_s: float | None = None,
        store_log: bool = True,
        keep_log: bool = False,
    ) -> Iterator[RunResult]: ...

    def stop(self) -> None: ...


# ---------------------------------------------------------------------- in this process
class InlineEngine:
    """One run after the other, in this process (the time limit by SIGALRM)."""

    name = "inline"
    address: str | None = None
    cluster: str | None = None

    def __init__(self) -> None:
        self.workers = 1

    @property
    def running(self) -> bool:
        return False

    def start(self) -> None:
        pass

    def map(
        self,
        runs: Sequence[RunSpec],
        simulate: Simulate | None = None,
        timeout_s: float | None = None,
        store_log: bool = True,
        keep_log: bool = False,
    ) -> Iterator[RunResult]:
        for run in runs:
            yield execute_run(run, simulate, timeout_s, store_log, keep_log)

    def stop(self) -> None:
        pass


# ---------------------------------------------------------------------- Ray
#: This worker process's warm-up time, once it has been warmed up (None before).
_warmed_s: float | None = None


def _warm_worker() -> float:
    """Warm this worker process up once (:func:`~auvplan.campaign.runs.warm_up`); the
    seconds it took."""
    global _warmed_s
    if _warmed_s is None:
        _warmed_s = warm_up()
    return _warmed_s


def _ray_run(
    run: RunSpec,
    simulate: Simulate | None,
    timeout_s: float | None,
    store_log: bool,
    keep_log: bool,
    warm: bool = False,
    start: tuple[Any, int] | None = None,
) -> RunResult:
    """The Ray task: one run in a worker process. With `warm`, a process not warmed up yet
    is warmed up first; then the run reports its start to the engine's clock (`start`: the
    clock actor and this run's token), and its time limit begins."""
    if warm:
        _warm_worker()
    if start is not None:
        clock, token = start
        clock.started.remote(token)
    return execute_run(run, simulate, timeout_s, store_log, keep_log)


def _ray_warm_up() -> tuple[str, int, float]:
    """The Ray task that loads the simulator and its kernels into a worker."""
    import socket

    return socket.gethostname(), os.getpid(), _warm_worker()


class RunClock:
    """When each run started in its worker, by one clock (a Ray actor's): the driver's
    hard limit counts from a run's start, not from its submission, so neither the wait in
    Ray's queue nor a retry on a fresh worker is counted; a retried run starts again."""

    def __init__(self) -> None:
        self._started: dict[int, float] = {}

    def started(self, token: int) -> None:
        self._started[token] = time.monotonic()

    def ages(self, tokens: list[int]) -> dict[int, float]:
        """Seconds since each started run began (runs not started yet are left out); the
        tokens not asked for are forgotten."""
        now = time.monotonic()
        self._started = {t: self._started[t] for t in tokens if t in self._started}
        return {t: now - s for t, s in self._started.items()}


@dataclass
class _Pending:
    run: RunSpec
    token: int
    submitted: float
    attempt: int = 0

    def left(self, age: float | None, limit: float, grace: float) -> float:
        """Seconds before the run is past its hard limit: `limit` + `grace` after its start
        (`age` seconds ago), or, not started yet, `WORKER_START_S` + 2 (`limit` + `grace`)
        after its submission (it may wait for a run ahead of it in its worker)."""
        if age is not None:
            return limit + grace - age
        return self.submitted + WORKER_START_S + 2 * (limit + grace) - time.monotonic()


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def sigterm_interrupts() -> None:
    """Make SIGTERM raise KeyboardInterrupt in this process's main thread (so that a
    driver stopped by SIGTERM ends as one stopped by Ctrl-C: the runs finished are stored,
    the campaign's row says interrupted)."""
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _raise_interrupt)


def init_local_ray(workers: int, temp_dir: str | None = None) -> None:
    """Start a local Ray in this process: `workers` CPUs, no dashboard, loopback only,
    a small object store, worker output not copied to this terminal."""
    ray_environment(None)
    import ray

    kwargs: dict[str, Any] = {
        "num_cpus": workers,
        "include_dashboard": False,
        "log_to_driver": False,
        "logging_level": logging.WARNING,
        "namespace": "auvplan-campaign",
        "object_store_memory": 256 * 1024 * 1024,
    }
    if temp_dir:
        kwargs["_temp_dir"] = temp_dir
    try:
        ray.init(**kwargs)
    except Exception as exc:  # Ray's own errors are of many types
        raise CampaignError(f"cannot start a local Ray ({type(exc).__name__}: {exc})") from None


class RayEngine:
    """Ray tasks: a local Ray started here (address None) or a running cluster.

    `workers`: runs at a time (a local Ray gets that many CPUs; default: this machine's
    cores, or the cluster's CPUs); `hard_grace_s`: how long past twice the time limit a run
    may go before its worker is killed (the time limit itself is enforced in the worker);
    `interrupt_on_sigterm`: once Ray is up, SIGTERM raises KeyboardInterrupt in the driver
    (as Ctrl-C does) instead of Ray's handler (the command line's choice)."""

    name = "ray"

    def __init__(
        self,
        address: str | None = None,
        workers: int | None = None,
        temp_dir: str | None = None,
        warm: bool = True,
        hard_grace_s: float = HARD_LIMIT_GRACE_S,
        interrupt_on_sigterm: bool = False,
    ) -> None:
        if workers is not None and workers < 1:
            raise CampaignError(f"--workers: must be >= 1 (got {workers})")
        self.address = address
        self.requested = workers
        self.workers = workers or (os.cpu_count() or 1)
        self.temp_dir = temp_dir
        self.warm = warm
        self.hard_grace_s = hard_grace_s
        self.interrupt_on_sigterm = interrupt_on_sigterm
        self.cluster: str | None = None
        self.ray_version: str | None = None
        self.warm_up_s: list[float] = []
        self._owns_ray = False
        self._started = False
        self._run_clock: Any = None

    # ------------------------------------------------------------------ life
    @property
    def running(self) -> bool:
        return self._started

    def start(self) -> None:
        if self._started:
            return
        ray_environment(self.address)
        import ray

        self.ray_version = ray.__version__
        if ray.is_initialized():  # a session this process already has (tests, notebooks)
            self._owns_ray = False
        elif self.address is None:
            init_local_ray(self.workers, self.temp_dir)
            self._owns_ray = True
        else:
            probe_address(self.address)
            try:
                ray.init(
                    address=self.address,
                    log_to_driver=False,
                    logging_level=logging.WARNING,
                    namespace="auvplan-campaign",
                )
            except Exception as exc:
                raise CampaignError(
                    f"--address: cannot connect to Ray at {self.address!r} ({exc})"
                ) from None
            self._owns_ray = True
        self._started = True
        if self.interrupt_on_sigterm:
            sigterm_interrupts()
        try:
            self.cluster = str(ray.get_runtime_context().gcs_address)
        except Exception:  # Ray Client has no GCS address in its context
            self.cluster = self.address
        cpus = int(ray.cluster_resources().get("CPU", 0) or 0)
        if self.requested is None:
            self.workers = max(1, cpus)
        elif cpus and self.requested > cpus:
            log.warning("--workers %d: the cluster has %d CPUs", self.requested, cpus)
        # Ray caps the runs executing at its CPUs; one queued run per worker hides the
        # round trip. On a shared cluster with more CPUs than --workers, no queue: the
        # runs in flight are what --workers allows.
        cap = cpus if cpus else self.workers
        self._in_flight = 2 * self.workers if cap <= self.workers else self.workers
        # no retries by Ray: the engine runs a run whose worker died once more itself, so
        # that the retry is a new submission, timed from its own start
        self._task = ray.remote(_ray_run).options(num_cpus=1, max_retries=0)
        if self.warm:
            self._warm_up(ray)

    def _warm_up(self, ray: Any) -> None:
        task = ray.remote(_ray_warm_up).options(num_cpus=1, max_retries=1)
        refs = [task.remote() for _ in range(self.workers)]
        try:
            done = ray.get(refs, timeout=300)
        except Exception as exc:
            raise CampaignError(
                f"the Ray workers could not load auvplan ({type(exc).__name__}: {exc}); is "
                "auvplan installed in the Python environment of every node?"
            ) from None
        self.warm_up_s = [float(d[2]) for d in done]

    def stop(self) -> None:
        if not self._started:
            return
        import ray

        self._started = False
        clock, self._run_clock = self._run_clock, None
        if self._owns_ray:
            ray.shutdown()
        elif clock is not None:
            try:
                ray.kill(clock)
            except Exception:  # the cluster may be gone already
                pass

    # ------------------------------------------------------------------ runs
    def map(
        self,
        runs: Sequence[RunSpec],
        simulate: Simulate | None = None,
        timeout_s: float | None = None,
        store_log: bool = True,
        keep_log: bool = False,
    ) -> Iterator[RunResult]:
        import ray

        if not self._started:
            self.start()
        queue = deque((run, 0) for run in runs)
        pending: dict[Any, _Pending] = {}
        clock = None if timeout_s is None else self._clock(ray)
        tokens = itertools.count()
        due = time.monotonic() + 1.0  # the next look at the runs' hard limits
        try:
            while queue or pending:
                while queue and len(pending) < self._in_flight:
                    (run, attempt), token = queue.popleft(), next(tokens)
                    start = None if clock is None else (clock, token)
                    ref = self._task.remote(
                        run, simulate, timeout_s, store_log, keep_log, self.warm, start
                    )
                    pending[ref] = _Pending(run, token, time.monotonic(), attempt)
                wait = max(0.0, min(1.0, due - time.monotonic()))
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=wait)
                if ready:
                    rest = [r for r in pending if r not in ready]
                    more, _ = ray.wait(rest, num_returns=len(rest), timeout=0) if rest else ([], [])
                    ready = ready + more
                finished = [(ref, pending.pop(ref)) for ref in ready]
                settled = [(p, self._result(ray, p, ref, timeout_s)) for ref, p in finished]
                left = self._left(ray, clock, pending, timeout_s)
                for ref in [r for r, seconds in left.items() if seconds < 0]:
                    p = pending.pop(ref)
                    settled.append((p, self._kill(ray, p, ref, timeout_s)))
                due = time.monotonic() + min([1.0, *(s for s in left.values() if s >= 0)])
                for p, result in settled:
                    if result is None:  # its worker died: once more, first in the queue
                        queue.appendleft((p.run, p.attempt + 1))
                    else:
                        yield result
        finally:
            for ref in pending:
                try:
                    ray.cancel(ref, force=True)
                except Exception:  # the cluster may be gone already
                    pass

    def _clock(self, ray: Any) -> Any:
        """The run clock actor (no CPU of its own), started once per engine."""
        if self._run_clock is None:
            self._run_clock = ray.remote(RunClock).options(num_cpus=0).remote()
        return self._run_clock

    def _left(
        self, ray: Any, clock: Any, pending: dict[Any, _Pending], timeout_s: float | None
    ) -> dict[Any, float]:
        """Seconds before each pending run is past its hard limit (none without a limit)."""
        if clock is None or timeout_s is None or not pending:
            return {}
        try:
            ages = ray.get(clock.ages.remote([p.token for p in pending.values()]), timeout=60)
        except Exception as exc:
            raise CampaignError(
                f"the Ray cluster failed: the run clock does not answer ({_short(exc)}); the "
                "runs stored so far are kept: run the same command again to resume"
            ) from exc
        return {
            ref: p.left(ages.get(p.token), timeout_s, self.hard_grace_s)
            for ref, p in pending.items()
        }

    def _kill(self, ray: Any, p: _Pending, ref: Any, timeout_s: float | None) -> RunResult | None:
        """Kill a run past its hard limit with its worker, then read what became of it. A
        run killed (or whose result cannot be read) is stored as a timeout; a worker that
        had died by itself before (Ray may take seconds to notice on a busy machine) is a
        lost worker, and a run that finished meanwhile keeps its result."""
        ray.cancel(ref, force=True)
        killed = RunResult(error_row(p.run, timeout_message(timeout_s or 0, True)))
        return self._result(ray, p, ref, timeout_s, killed, wait_s=30.0)

    def _result(
        self,
        ray: Any,
        p: _Pending,
        ref: Any,
        timeout_s: float | None,
        unread: RunResult | None = None,
        wait_s: float = 60.0,
    ) -> RunResult | None:
        """The result of a finished task: the run's own, or a row saying why there is none
        (`unread` when it cannot be read in `wait_s`); None when its worker died on the
        run's first attempt (it is to run once more)."""
        from ray.exceptions import GetTimeoutError, RayTaskError, TaskCancelledError

        try:
            return ray.get(ref, timeout=wait_s)
        except TaskCancelledError:
            assert timeout_s is not None
            return RunResult(error_row(p.run, timeout_message(timeout_s, True)))
        except RayTaskError as exc:
            return RunResult(error_row(p.run, _short(exc), str(exc)))
        except GetTimeoutError:
            return unread or RunResult(error_row(p.run, "the run's result could not be read"))
        except Exception as exc:
            return self._lost(p, exc)

    def _lost(self, p: _Pending, exc: Exception) -> RunResult | None:
        """A run whose worker died runs once more (None); dying twice, it is stored with the
        error. Losing the cluster itself ends the campaign, storing nothing for the run."""
        from ray.exceptions import (
            NodeDiedError,
            ObjectLostError,
            OutOfMemoryError,
            WorkerCrashedError,
        )

        if isinstance(exc, WorkerCrashedError | OutOfMemoryError | NodeDiedError):
            if p.attempt == 0:
                return None
            return RunResult(error_row(p.run, f"worker died: {_short(exc)}"))
        if isinstance(exc, ObjectLostError):
            return RunResult(error_row(p.run, f"result lost: {_short(exc)}"))
        raise CampaignError(
            f"the Ray cluster failed ({type(exc).__name__}: {_short(exc)}); the runs stored "
            "so far are kept: run the same command again to resume"
        ) from exc


def _short(exc: BaseException) -> str:
    """The first line of an exception's message, with its type."""
    cause = getattr(exc, "cause", None)
    if isinstance(cause, BaseException):
        exc = cause
    text = str(exc).strip().splitlines()
    first = text[0] if text else ""
    return f"{type(exc).__name__}: {first}"[:500]


# ---------------------------------------------------------------------- many runs
def execute(
    runs: Sequence[RunSpec],
    engine: Engine | None = None,
    simulate: Simulate | None = None,
    timeout_s: float | None = None,
    store_log: bool = False,
    keep_log: bool = True,
) -> Iterator[RunResult]:
    """Run `runs` on `engine` (default: in this process), yielding each result as it
    finishes (in this process: in order). An engine not running yet is started here and
    stopped at the end; one already running is left running."""
    eng = engine or InlineEngine()
    owned = not eng.running
    eng.start()
    try:
        yield from eng.map(runs, simulate, timeout_s, store_log, keep_log)
    finally:
        if owned:
            eng.stop()


class Progress(Protocol):
    """What run_campaign reports to (the CLI's progress bar)."""

    def note(self, text: str) -> None:
        """What the driver is doing before the first run (starting or joining Ray)."""
        ...

    def start(self, total: int, skipped: int, planned: int) -> None: ...

    def advance(self, result: RunResult) -> None: ...


@dataclass
class CampaignSummary:
    """What one `run_campaign` call did."""

    name: str
    store: str
    campaign_id: int | None
    engine: str
    address: str | None
    cluster: str | None
    workers: int
    planned: int
    skipped: int
    done: int = 0
    failed: int = 0
    failed_stored: int = 0
    wall_s: float = 0.0
    status: str = "finished"
    warm_up_s: list[float] = field(default_factory=list)

    @property
    def runs_per_s(self) -> float | None:
        return self.done / self.wall_s if self.wall_s > 0 and self.done else None

    def to_dict(self) -> dict[str, Any]:
        from dataclasses import asdict

        out = asdict(self)
        out["runs_per_s"] = self.runs_per_s
        return out


def run_campaign(
    loaded: LoadedCampaign,
    store: str | Path,
    engine: Engine,
    timeout_s: float | None = None,
    store_logs: bool = True,
    retry_failed: bool = False,
    progress: Progress | None = None,
    simulate: Simulate | None = None,
) -> CampaignSummary:
    """Run the campaign into `store`: every run of the spec whose key is not stored yet.

    Each result is stored as it comes back (one transaction, row and log together), so
    stopping the driver at any moment loses at most the runs in flight; running the same
    call again resumes. `timeout_s` (else the spec's `timeout_s`) limits each run;
    `retry_failed` runs again the stored runs that have an error. An engine not running
    yet is started (only when there is something to run) and stopped at the end."""
    from auvplan import __version__
    from auvplan.campaign.store import Store

    spec = loaded.spec
    assert spec.name is not None
    runs = expand(spec, loaded.base_dir, loaded.source)
    owned = not engine.running
    limit = timeout_s if timeout_s is not None else spec.timeout_s
    db = Store(store, write=True)
    try:
        planned = {r.key for r in runs}
        if retry_failed:
            db.delete(db.failed_keys() & planned)
        stored = db.keys()
        todo = [r for r in runs if r.key not in stored]
        summary = CampaignSummary(
            name=spec.name,
            store=str(store),
            campaign_id=None,
            engine=engine.name,
            address=engine.address,
            cluster=None,
            workers=engine.workers,
            planned=len(runs),
            skipped=len(runs) - len(todo),
        )
        if todo:
            if progress is not None and not engine.running and engine.name == "ray":
                where = "a local Ray" if engine.address is None else f"Ray at {engine.address}"
                progress.note(f"starting {where}, loading auvplan into the workers")
            engine.start()
        summary.cluster, summary.workers = engine.cluster, engine.workers
        summary.warm_up_s = list(getattr(engine, "warm_up_s", []))
        cid = db.begin_campaign(
            name=spec.name,
            spec_hash=loaded.hash,
            spec=_spec_json(loaded),
            spec_text=loaded.text,
            spec_path=loaded.source,
            engine=engine.name,
            address=engine.address,
            cluster=engine.cluster,
            workers=engine.workers,
            timeout_s=limit,
            store_logs=int(store_logs),
            auvplan_version=__version__,
            ray_version=getattr(engine, "ray_version", None),
            runs_planned=len(runs),
            runs_skipped=summary.skipped,
        )
        summary.campaign_id = cid
        if progress is not None:
            progress.start(len(todo), summary.skipped, len(runs))
        t0 = time.perf_counter()
        summary.status = "interrupted"
        try:
            results = engine.map(todo, simulate, limit, store_logs, False) if todo else iter(())
            for result in results:
                db.add([result], cid)
                summary.done += 1
                summary.failed += int(result.failed)
                if progress is not None:
                    progress.advance(result)
            summary.status = "finished"
        except CampaignError:
            summary.status = "failed"
            raise
        finally:
            summary.wall_s = time.perf_counter() - t0
            summary.failed_stored = len(db.failed_keys() & planned)
            try:
                db.end_campaign(
                    cid,
                    status=summary.status,
                    runs_done=summary.done,
                    runs_failed=summary.failed,
                )
            finally:
                if owned:
                    engine.stop()
    finally:
        db.close()
    return summary


def _spec_json(loaded: LoadedCampaign) -> str:
    from auvplan.report import json_text

    return json_text(loaded.spec.model_dump(mode="json", by_alias=True))
