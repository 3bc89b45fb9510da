"""Campaigns on a real local Ray: the same rows as `auvplan run --json`, failures isolated
(a run that raises, one that hangs, one that ignores the time limit, a worker killed), and
resume after `kill -9` of the driver.

One local Ray session (2 CPUs, loopback only) serves the tests of this module; the driver
subprocesses start their own local Ray, as `auvplan campaign run` does. The test with a
separate `ray start --head` cluster is in test_campaign_cluster.py.
"""

from __future__ import annotations

import functools
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml
from typer.testing import CliRunner

from auvplan.campaign.engine import InlineEngine, RayEngine, init_local_ray, run_campaign
from auvplan.campaign.runs import simulate_run
from auvplan.campaign.spec import RunSpec, expand, load_campaign
from auvplan.campaign.store import Store
from auvplan.cli import app
from auvplan.sim.log import RunLog
from campaign_helpers import descendants, end

#: Columns that depend on wall-clock time or on where and when a run ran.
TIMING = {
    "wall_s",
    "host",
    "finished_at",
    "campaign_id",
    "latency_median_s",
    "latency_p95_s",
    "latency_max_s",
    "latencies_s",
    "planning_s_total",
    "first_plan_s",
}

SPEC_40 = {
    "name": "forty",
    "missions": ["whale-p25", "pipeline-sensor-loss"],
    "seeds": {"from": 0, "to": 4},
    "replan": [True, False],
    "overrides": {"max_steps": [150, 200]},
}


@pytest.fixture(scope="module")
def local_ray() -> Iterator[None]:
    """One local Ray for the module: 2 CPUs, no dashboard, loopback only."""
    init_local_ray(2)
    import ray

    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    try:
        yield
    finally:
        ray.shutdown()


def write_spec(tmp_path: Path, spec: dict[str, Any], name: str = "spec.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def comparable(row: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in row.items() if k not in TIMING}


def without_seconds(log: dict[str, Any]) -> dict[str, Any]:
    """A run log without the replans' wall-clock seconds (the one field that differs
    between two runs of the same mission and seed)."""
    out = dict(log)
    for key in ("adapter_calls", "replans"):
        out[key] = [{k: v for k, v in r.items() if k != "seconds"} for r in log[key]]
    return out


# ---------------------------------------------------------------------- same rows
def test_rows_equal_auvplan_run_json(tmp_path: Path, local_ray: None) -> None:
    """40 runs on Ray give, run for run, what `auvplan run FILE --seed S [--no-replan]
    --json` prints for the same mission file (the overrides written into it)."""
    spec = write_spec(tmp_path, SPEC_40)
    loaded = load_campaign(spec)
    store = tmp_path / "r.sqlite"
    summary = run_campaign(loaded, store, RayEngine(workers=2))
    assert (summary.planned, summary.done, summary.failed) == (40, 40, 0)
    with Store(store) as db:
        rows = {r["key"]: r for r in db.rows()}
        assert len(rows) == 40
        runs = expand(loaded.spec, loaded.base_dir, loaded.source)
        runner = CliRunner()
        for run in runs:
            mission = tmp_path / f"{run.key}.yaml"
            mission.write_text(yaml.safe_dump(run.data, sort_keys=False))
            args = ["run", str(mission), "--seed", str(run.seed), "--json"]
            if not run.replan:
                args.append("--no-replan")
            res = runner.invoke(app, args)
            assert res.exit_code in (0, 1), res.output
            ref = json.loads(res.stdout)
            row = rows[run.key]
            replans = ref["replans"]  # the adapter calls after the initial one
            assert row["mission"] == run.mission
            assert row["overrides"] == {"max_steps": run.data["max_steps"]}
            assert row["seed"] == ref["seed"] == run.seed
            assert row["replan"] is ref["replanner"] is run.replan
            assert row["scenario"] == ref["scenario"]
            assert row["mission_type"] == ref["mission_type"]
            assert row["outcome"] == ref["outcome"]
            assert row["reason"] == ref["reason"]
            assert row["steps"] == ref["steps"]
            assert row["energy_used"] == ref["energy_used"]
            assert row["battery_start"] == ref["battery_start"]
            assert row["duration_s"] == pytest.approx(ref["steps"] * 10.0)
            assert row["replans"] == len(replans)
            assert row["adapter_calls"] == len(ref["adapter_calls"])
            assert len(row["latencies_s"]) == len(replans)
            assert row["first_perceived_step"] == ref.get("first_perceived_step")
            assert row["tracking_steps"] == ref.get("tracking_steps")
            assert row["returned_to_start"] == ref.get("returned_to_start")
            assert row["inspected_fraction"] == (ref.get("pipeline") or {}).get(
                "inspected_fraction"
            )
            assert row["surfaced"] is ref["surfaced"]
            assert row["error"] is None
            stored = db.log(run.key)
            assert stored is not None
            assert without_seconds(stored) == without_seconds(ref)
    # the outcomes differ across the grid: the comparison is not of 40 equal rows
    assert len({(r["outcome"], r["steps"]) for r in rows.values()}) > 4


# ---------------------------------------------------------------------- failures
#: The time limit of the failure test's runs: 25 times an ordinary run's 0.2 s, so that an
#: ordinary run on a loaded machine stays within it.
LIMIT_S = 5.0


def flaky_simulate(marker_dir: str, run: RunSpec) -> RunLog:
    """Seed 1 raises; seed 2 sleeps past the time limit; seed 3 ignores the limit (SIGALRM
    blocked) and sleeps; seed 4 kills its worker the first time; seed 5 kills its worker
    every time; the others are ordinary runs."""
    if run.seed == 1:
        raise RuntimeError("boom: a planner bug")
    if run.seed == 2:
        time.sleep(120)
    if run.seed == 3:
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM})
        time.sleep(120)
    if run.seed == 4:
        marker = Path(marker_dir) / f"{run.key}.crashed"
        if not marker.exists():
            marker.write_text("once")
            os.kill(os.getpid(), signal.SIGKILL)
    if run.seed == 5:
        os.kill(os.getpid(), signal.SIGKILL)
    return simulate_run(run)


def test_failures_are_isolated(tmp_path: Path, local_ray: None) -> None:
    spec = write_spec(
        tmp_path,
        {"name": "flaky", "missions": ["whale-p25"], "seeds": {"from": 0, "to": 9}},
    )
    loaded = load_campaign(spec)
    store = tmp_path / "f.sqlite"
    engine = RayEngine(workers=2, hard_grace_s=1.0)
    summary = run_campaign(
        loaded,
        store,
        engine,
        timeout_s=LIMIT_S,
        simulate=functools.partial(flaky_simulate, str(tmp_path)),
    )
    assert summary.done == 10
    with Store(store) as db:
        rows = {r["seed"]: r for r in db.rows()}
        assert sorted(rows) == list(range(10))
        assert rows[1]["error"] == "RuntimeError: boom: a planner bug"
        assert "flaky_simulate" in rows[1]["traceback"]
        assert rows[2]["error"] == f"timeout: the run passed the time limit of {LIMIT_S:g} s"
        assert rows[2]["wall_s"] == pytest.approx(LIMIT_S, abs=1.0)
        assert rows[3]["error"].startswith(
            f"timeout: the run passed the time limit of {LIMIT_S:g} s"
        )
        assert "killed" in rows[3]["error"]
        assert rows[4]["error"] is None and rows[4]["outcome"] is not None  # run once more
        assert rows[5]["error"].startswith("worker died")
        for seed in (0, 6, 7, 8, 9):
            assert rows[seed]["error"] is None
            assert rows[seed]["outcome"] in ("completed", "aborted", "failed")
        assert {r["seed"] for r in rows.values() if r["error"]} == {1, 2, 3, 5}
        assert db.log(rows[1]["key"]) is None and db.log(rows[0]["key"]) is not None
        assert db.integrity() == "ok"
    assert summary.failed == 4 and summary.failed_stored == 4
    # run again: every key is stored, errors included; nothing runs
    again = run_campaign(loaded, store, RayEngine(workers=2), timeout_s=LIMIT_S)
    assert (again.skipped, again.done, again.failed_stored) == (10, 0, 4)
    # --retry-failed runs the four again (now without the faults)
    retry = run_campaign(loaded, store, RayEngine(workers=2), retry_failed=True)
    assert (retry.skipped, retry.done, retry.failed, retry.failed_stored) == (6, 4, 0, 0)


# ---------------------------------------------------------------------- kill -9 and resume
def _driver(spec: Path, store: Path, *extra: str) -> subprocess.Popen[str]:
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0")
    return subprocess.Popen(
        [
            sys.executable,
            "-c",
            "from auvplan.cli import main; main()",
            "campaign",
            "run",
            str(spec),
            "--store",
            str(store),
            "--workers",
            "2",
            "--quiet",
            *extra,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def _stored(store: Path) -> int:
    if not store.exists():
        return 0
    try:
        con = sqlite3.connect(f"file:{store}?mode=ro", uri=True, timeout=5)
        try:
            return int(con.execute("SELECT count(*) FROM runs").fetchone()[0])
        finally:
            con.close()
    except sqlite3.Error:
        return 0


def test_resume_after_kill_9_of_the_driver(tmp_path: Path) -> None:
    """kill -9 of the driver midway, then the same command again: the rows equal those of
    an uninterrupted campaign, no duplicates, an intact store."""
    spec = write_spec(
        tmp_path,
        {"name": "resume", "missions": ["whale-p25"], "seeds": {"from": 0, "to": 29}},
    )
    store = tmp_path / "resume.sqlite"
    driver = _driver(spec, store)
    deadline = time.monotonic() + 240
    while _stored(store) < 8:
        assert driver.poll() is None, driver.communicate()
        assert time.monotonic() < deadline, "the campaign stored no runs in time"
        time.sleep(0.05)
    family = descendants([driver.pid])  # its local Ray: gcs, raylet, agents, workers
    driver.send_signal(signal.SIGKILL)
    driver.communicate(timeout=60)
    end([p for p in family if p != driver.pid], grace_s=2.0)  # Ray's agents linger ~1 min
    killed_at = _stored(store)
    assert 8 <= killed_at < 30

    resumed = _driver(spec, store)
    _out, err = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, err

    reference = tmp_path / "reference.sqlite"
    run_campaign(load_campaign(spec), reference, InlineEngine())
    con = sqlite3.connect(store)
    try:
        assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        n, distinct = con.execute("SELECT count(*), count(DISTINCT key) FROM runs").fetchone()
        assert n == distinct == 30
        assert con.execute("SELECT count(*) FROM logs").fetchone()[0] == 30
        statuses = [r[0] for r in con.execute("SELECT status FROM campaigns ORDER BY id")]
        assert statuses == ["running", "finished"]  # the killed one never finished
        skipped = con.execute("SELECT runs_skipped FROM campaigns WHERE id = 2").fetchone()[0]
        assert skipped >= killed_at
    finally:
        con.close()
    with Store(store) as a, Store(reference) as b:
        got = sorted((comparable(r) for r in a.rows()), key=lambda r: r["key"])
        want = sorted((comparable(r) for r in b.rows()), key=lambda r: r["key"])
        assert got == want
        for r in a.rows():
            log_a, log_b = a.log(r["key"]), b.log(r["key"])
            assert log_a is not None and log_b is not None
            assert without_seconds(log_a) == without_seconds(log_b)


def test_second_driver_on_the_same_store_is_refused(tmp_path: Path) -> None:
    store = tmp_path / "one.sqlite"
    with Store(store, write=True):
        res = CliRunner().invoke(
            app,
            ["campaign", "run", str(write_spec(tmp_path, SPEC_40)), "--store", str(store)],
        )
    assert res.exit_code == 2
    assert "another campaign driver is writing" in res.stderr


# ---------------------------------------------------------------------- the run clock
def test_the_run_clock_times_each_run_from_its_own_start() -> None:
    from auvplan.campaign.engine import RunClock

    clock = RunClock()
    clock.started(1)
    time.sleep(0.05)
    clock.started(2)
    ages = clock.ages([1, 2, 3])
    assert set(ages) == {1, 2}  # run 3 has not started
    assert ages[1] > ages[2] >= 0.0
    clock.started(1)  # run 1 again (its worker died): its clock starts again
    again = clock.ages([1, 2])
    assert again[1] < again[2]
    assert set(clock.ages([2])) == {2}
    assert clock.ages([1]) == {}  # a run no longer asked for is forgotten


def test_a_run_is_past_its_hard_limit_by_its_start_or_else_by_its_submission() -> None:
    from auvplan.campaign.engine import WORKER_START_S, _Pending

    p = _Pending(run=None, token=0, submitted=time.monotonic() - 100.0)  # type: ignore[arg-type]
    assert p.left(4.0, 5.0, 1.0) == pytest.approx(2.0)
    assert p.left(7.0, 5.0, 1.0) == pytest.approx(-1.0)
    # not started: the worker's start and one run ahead of it are allowed
    assert p.left(None, 5.0, 1.0) == pytest.approx(WORKER_START_S + 12.0 - 100.0, abs=0.5)
