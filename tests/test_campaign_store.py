"""The campaign store (SQLite, WAL, one writer), resume, the statistics and the report,
on campaigns run in this process (`--inline`: no Ray needed here)."""

from __future__ import annotations

import csv
import json
import math
import sqlite3
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from PIL import Image
from typer.testing import CliRunner

from auvplan.campaign.engine import InlineEngine, execute, run_campaign
from auvplan.campaign.spec import CampaignError, load_campaign, make_run
from auvplan.campaign.stats import group_stats, mean_ci, percentiles, whale_statistics, wilson
from auvplan.campaign.store import COLUMN_NAMES, Store
from auvplan.cli import app

runner = CliRunner()

REQUIRED = (
    "key campaign mission overrides seed replan outcome reason steps energy_used duration_s "
    "replans latency_median_s latency_p95_s latency_max_s first_perceived_step tracking_steps "
    "returned_to_start wall_s host error"
).split()

GRID = {
    "name": "grid",
    "missions": ["whale-p25", "pipeline-sensor-loss"],
    "seeds": [0, 1, 2],
    "overrides": {"max_steps": [120, 200]},
    "replan": [True, False],
}


def write_spec(tmp_path: Path, spec: dict[str, Any], name: str = "spec.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def grid_store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A store holding the 24 runs of GRID, run in this process through the CLI."""
    d = tmp_path_factory.mktemp("grid")
    store = d / "grid.sqlite"
    res = runner.invoke(
        app, ["campaign", "run", str(write_spec(d, GRID)), "--store", str(store), "--inline"]
    )
    assert res.exit_code == 0, res.output
    assert "24 runs, 0 stored before, 24 run now (0 with an error)" in res.stdout
    return store


# ---------------------------------------------------------------------- the store
def test_the_store_has_the_documented_tables(grid_store: Path) -> None:
    con = sqlite3.connect(grid_store)
    try:
        assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        columns = [r[1] for r in con.execute("PRAGMA table_info(runs)")]
        assert set(REQUIRED) <= set(columns)
        assert columns == list(COLUMN_NAMES)
        n, distinct = con.execute("SELECT count(*), count(DISTINCT key) FROM runs").fetchone()
        assert n == distinct == 24
        assert con.execute("SELECT count(*) FROM logs").fetchone()[0] == 24
        camp = con.execute(
            "SELECT name, spec_hash, engine, address, status, runs_planned, runs_done, spec_text "
            "FROM campaigns"
        ).fetchall()
        assert len(camp) == 1
        name, spec_hash, engine, address, status, planned, done, text = camp[0]
        assert (name, engine, address, status, planned, done) == (
            "grid",
            "inline",
            None,
            "finished",
            24,
            24,
        )
        assert len(spec_hash) == 32 and "pipeline-sensor-loss" in text
        overrides = {r[0] for r in con.execute("SELECT DISTINCT overrides FROM runs")}
        assert overrides == {'{"max_steps": 120}', '{"max_steps": 200}'}
        assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    finally:
        con.close()


def test_rows_hold_the_run_log_facts(grid_store: Path) -> None:
    with Store(grid_store) as db:
        rows = db.rows()
        for r in rows:
            log = db.log(r["key"])
            assert log is not None
            assert (r["outcome"], r["steps"], r["energy_used"]) == (
                log["outcome"],
                log["steps"],
                log["energy_used"],
            )
            assert r["replan"] is log["replanner"]
            assert r["replans"] == sum(1 for x in log["replans"] if x["cause"] != "initial plan")
            if r["latencies_s"]:
                assert r["latency_max_s"] == max(r["latencies_s"])
                assert r["latency_median_s"] == pytest.approx(np.median(r["latencies_s"]))
            else:
                assert r["latency_median_s"] is None
            assert r["duration_s"] == pytest.approx(10.0 * r["steps"])
            assert r["wall_s"] > 0 and r["host"] and r["error"] is None
        whales = [r for r in rows if r["mission"] == "whale-p25"]
        for r in whales:
            log = db.log(r["key"])
            assert log is not None
            follow = [x for x in log["step_records"] if x["primitive"].startswith("followT")]
            assert r["track_lost_step"] == log["track_lost_step"]
            assert r["follow_steps"] == len(follow) > 0
            assert r["follow_energy_wh"] == pytest.approx(sum(x["energy_wh"] for x in follow))
        assert any(r["track_lost_step"] is not None for r in whales)  # the thesis's 25 %
        assert all(r["follow_steps"] is None for r in rows if r not in whales)
        assert all(r["first_perceived_step"] is not None for r in whales)
        assert all(r["inspected_fraction"] is None for r in whales)
        assert all(r["returned_to_start"] is None for r in rows if r not in whales)


def test_resume_skips_what_is_stored(tmp_path: Path) -> None:
    spec = write_spec(tmp_path, {"name": "r", "missions": ["whale-p25"], "seeds": [0, 1, 2]})
    store = tmp_path / "r.sqlite"
    small = write_spec(tmp_path, {"name": "r", "missions": ["whale-p25"], "seeds": [1]}, "s.yaml")
    first = run_campaign(load_campaign(small), store, InlineEngine())
    assert (first.planned, first.done) == (1, 1)
    second = run_campaign(load_campaign(spec), store, InlineEngine())
    assert (second.planned, second.skipped, second.done) == (3, 1, 2)
    third = run_campaign(load_campaign(spec), store, InlineEngine())
    assert (third.skipped, third.done) == (3, 0)
    with Store(store) as db:
        assert db.count() == 3
        assert [c["runs_done"] for c in db.campaigns()] == [1, 2, 0]


def test_no_logs_leaves_the_logs_out(tmp_path: Path) -> None:
    spec = write_spec(tmp_path, {"missions": ["whale-p25"], "seeds": [0]})
    store = tmp_path / "n.sqlite"
    res = runner.invoke(
        app, ["campaign", "run", str(spec), "--store", str(store), "--inline", "--no-logs", "-q"]
    )
    assert res.exit_code == 0 and res.stdout == ""
    with Store(store) as db:
        assert db.count() == 1 and db.log(db.rows()[0]["key"]) is None
        assert db.campaigns()[0]["store_logs"] == 0


def test_a_run_past_the_time_limit_is_stored_and_exit_1(tmp_path: Path) -> None:
    spec = write_spec(tmp_path, {"name": "t", "missions": ["whale-p50"], "seeds": [0, 1]})
    store = tmp_path / "t.sqlite"
    args = ["campaign", "run", str(spec), "--store", str(store), "--inline", "--json"]
    res = runner.invoke(app, [*args, "--timeout-s", "0.01"])
    assert res.exit_code == 1, res.output
    summary = json.loads(res.stdout)
    assert (summary["done"], summary["failed"], summary["failed_stored"]) == (2, 2, 2)
    with Store(store) as db:
        errors = {r["error"] for r in db.rows()}
    assert errors == {"timeout: the run passed the time limit of 0.01 s"}
    # a second run does not try them again, --retry-failed does
    assert runner.invoke(app, args).exit_code == 1
    res = runner.invoke(app, [*args, "--retry-failed"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["done"] == 2


def test_dry_run_counts(tmp_path: Path, grid_store: Path) -> None:
    spec = write_spec(tmp_path, GRID)
    res = runner.invoke(
        app, ["campaign", "run", str(spec), "--store", str(grid_store), "--dry-run", "--json"]
    )
    assert res.exit_code == 0, res.output
    info = json.loads(res.stdout)
    assert (info["runs"], info["stored"], info["to_run"]) == (24, 24, 0)


def test_the_store_refuses_what_is_not_one(tmp_path: Path) -> None:
    other = tmp_path / "other.sqlite"
    con = sqlite3.connect(other)
    con.execute("CREATE TABLE people (name TEXT)")
    con.commit()
    con.close()
    for write in (True, False):
        with pytest.raises(CampaignError, match="not an auvplan campaign store"):
            Store(other, write=write)
    with pytest.raises(CampaignError, match="no such campaign store"):
        Store(tmp_path / "missing.sqlite")


# ---------------------------------------------------------------------- statistics
def test_wilson_interval() -> None:
    assert wilson(0, 0) == (None, None)
    lo, hi = wilson(5, 10)
    assert (round(lo, 4), round(hi, 4)) == (0.2366, 0.7634)
    lo, hi = wilson(0, 10)
    assert lo == 0.0 and round(hi, 4) == 0.2775
    lo, hi = wilson(10, 10)
    assert round(lo, 4) == 0.7225 and hi == 1.0
    lo, hi = wilson(190, 200)
    assert lo < 0.95 < hi and hi - lo < 0.07


def test_mean_interval_is_students_t() -> None:
    from scipy import stats

    xs = [3.0, 4.5, 5.0, 7.5, 2.0, 6.0]
    m = mean_ci(xs)
    lo, hi = stats.t.interval(0.95, len(xs) - 1, loc=np.mean(xs), scale=stats.sem(xs))
    assert m["mean"] == pytest.approx(np.mean(xs))
    assert (m["lo"], m["hi"]) == (pytest.approx(lo), pytest.approx(hi))
    assert m["sd"] == pytest.approx(np.std(xs, ddof=1))
    assert mean_ci([])["mean"] is None and mean_ci([2.0])["lo"] is None
    p = percentiles([1.0, 2.0, 3.0, 4.0])
    assert p["p50"] == 2.5 and p["max"] == 4.0 and percentiles([])["p95"] is None


def test_group_stats_count_errors_apart() -> None:
    rows = [
        {"outcome": "completed", "energy_used": 10.0, "error": None, "latencies_s": [0.1]},
        {"outcome": "failed", "energy_used": 20.0, "error": None, "latencies_s": []},
        {"outcome": None, "energy_used": None, "error": "timeout: ...", "latencies_s": []},
    ]
    g = group_stats(rows)
    assert (g["runs"], g["errors"], g["timeouts"]) == (3, 1, 1)
    assert g["success"]["k"] == 1 and g["success"]["n"] == 2
    assert g["energy_wh"]["mean"] == 15.0 and g["latency_s"]["max"] == 0.1


def test_whale_statistics_from_rows_equal_those_from_logs() -> None:
    """The demo's table, now from campaign rows, says what it said from run logs."""
    runs = [make_run("whale-p25", seed=s, label=str(s)) for s in range(4)]
    results = list(execute(runs, InlineEngine(), keep_log=True))
    from_rows = whale_statistics("whale-p25", [r.row for r in results])
    from_logs = whale_statistics("whale-p25", [r.log.to_dict() for r in results if r.log])
    assert from_rows == from_logs  # the stored rows carry the logs' figures exactly
    assert from_rows["returned_to_start_rate_ci95"][0] <= from_rows["returned_to_start_rate"]


def test_whale_group_stats_say_what_the_trackers_table_says(grid_store: Path) -> None:
    """The report's lost-track rate and energy per step followed, from the rows, equal the
    demo's trackers' table, from the logs, on the same runs."""
    from auvplan.demo import tracker_statistics

    with Store(grid_store) as db:
        rows = [r for r in db.rows() if r["mission"] == "whale-p25"]
        logs = [db.log(r["key"]) for r in rows]
    g = group_stats(rows)["whale"]
    t = tracker_statistics("whale-p25", [x for x in logs if x is not None])
    assert g["lost"]["rate"] == pytest.approx(t["lost_rate"], abs=1e-4)
    assert g["energy_per_step_followed_wh"] == pytest.approx(
        t["energy_per_step_followed_wh"], abs=1e-4
    )


def test_a_store_from_before_a_column_reads_none_and_gains_it(tmp_path: Path) -> None:
    """A store written before `follow_steps` existed: read, the column is None; opened to
    write, the column is added and new rows fill it."""
    store = tmp_path / "old.sqlite"
    with Store(store, write=True):
        pass
    con = sqlite3.connect(store)
    con.execute("ALTER TABLE runs DROP COLUMN follow_steps")
    con.execute(
        "INSERT INTO runs (key, campaign, mission, overrides, seed, replan, repeat) "
        "VALUES ('k', 'c', 'whale-p25', '{}', 0, 1, 0)"
    )
    con.commit()
    con.close()
    with Store(store) as db:
        (row,) = db.rows()
        assert row["key"] == "k" and row["follow_steps"] is None
    with Store(store, write=True) as db:
        assert "follow_steps" in db._run_columns()
        (row,) = db.rows()
        assert row["follow_steps"] is None


# ---------------------------------------------------------------------- the report
def _strict(text: str) -> Any:
    def refuse(name: str) -> Any:
        raise ValueError(f"not strict JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def test_report_writes_every_file(tmp_path: Path, grid_store: Path) -> None:
    out = tmp_path / "report"
    res = runner.invoke(
        app,
        [
            "campaign",
            "report",
            str(grid_store),
            "--out",
            str(out),
            "--by",
            "mission",
            "--by",
            "max_steps",
            "--by",
            "replan",
            "--format",
            "csv",
            "--format",
            "parquet",
        ],
    )
    assert res.exit_code == 0, res.output
    names = {p.name for p in out.iterdir()}
    assert {
        "report.md",
        "report.json",
        "report.html",
        "success_rates.png",
        "energy.png",
        "latency.png",
        "runs.csv",
        "runs.parquet",
    } <= names
    assert not [n for n in names if n.startswith(".")]
    doc = _strict((out / "report.json").read_text())
    assert doc["by"] == ["mission", "max_steps", "replan"] and doc["runs"] == 24
    assert len(doc["groups"]) == 8
    for g in doc["groups"]:
        assert g["runs"] == 3 and g["errors"] == 0
        s = g["success"]
        lo, hi = wilson(s["k"], s["n"])
        assert (s["lo"], s["hi"]) == (pytest.approx(lo), pytest.approx(hi))
        assert g["energy_wh"]["n"] == 3
    whale = [g for g in doc["groups"] if g["group"]["mission"] == "whale-p25"]
    assert all("whale" in g and "pipeline" not in g for g in whale)
    md = (out / "report.md").read_text()
    assert "| mission | max_steps | replan | runs |" in md and "success [95 % CI]" in md
    assert "## Whale tracking" in md and "## Pipeline inspection" in md
    assert "track lost [95 % CI]" in md and "Wh per step followed" in md
    page = (out / "report.html").read_text()
    assert "http://" not in page and "https://" not in page  # offline: nothing fetched
    assert page.count("src='data:image/png;base64,") == 3
    for png in ("success_rates.png", "energy.png", "latency.png"):
        img = np.asarray(Image.open(out / png).convert("L"))
        assert img.shape[0] > 200 and img.std() > 5  # drawn, not blank
    with (out / "runs.csv").open() as f:
        lines = list(csv.DictReader(f))
    assert len(lines) == 24 and {line["max_steps"] for line in lines} == {"120", "200"}
    import pyarrow.parquet as pq

    table = pq.read_table(out / "runs.parquet")
    assert table.num_rows == 24 and "max_steps" in table.column_names
    assert set(REQUIRED) <= set(table.column_names)
    assert sorted(set(table.column("max_steps").to_pylist())) == [120, 200]


def test_report_default_grouping_and_json_has_no_nan(tmp_path: Path, grid_store: Path) -> None:
    out = tmp_path / "r2"
    res = runner.invoke(app, ["campaign", "report", str(grid_store), "--out", str(out), "-q"])
    assert res.exit_code == 0 and res.stdout == ""
    doc = _strict((out / "report.json").read_text())
    assert doc["by"] == ["mission", "replan", "max_steps"]  # the mission and what varies
    # a group with no replans has no latencies: null, not NaN
    assert any(g["latency_s"]["p50"] is None for g in doc["groups"]) or all(
        isinstance(g["latency_s"]["p50"], float) and math.isfinite(g["latency_s"]["p50"])
        for g in doc["groups"]
    )


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--by", "nosuch"], "--by: no field 'nosuch' in the runs (fields: campaign, mission"),
        (["--format", "xml"], "--format: must be one of csv, parquet (got 'xml')"),
        (["--campaign", "other"], "--campaign: no campaign 'other'"),
    ],
)
def test_report_errors(tmp_path: Path, grid_store: Path, args: list[str], expected: str) -> None:
    res = runner.invoke(
        app, ["campaign", "report", str(grid_store), "--out", str(tmp_path / "o"), *args]
    )
    assert res.exit_code == 2 and expected in res.stderr, res.output
    assert "Traceback" not in res.stderr


def test_report_of_a_missing_or_empty_store(tmp_path: Path) -> None:
    res = runner.invoke(
        app, ["campaign", "report", str(tmp_path / "none.sqlite"), "--out", str(tmp_path / "o")]
    )
    assert res.exit_code == 2 and "no such campaign store" in res.stderr
    Store(tmp_path / "empty.sqlite", write=True).close()
    res = runner.invoke(
        app, ["campaign", "report", str(tmp_path / "empty.sqlite"), "--out", str(tmp_path / "o")]
    )
    assert res.exit_code == 2 and "holds no runs yet" in res.stderr


def test_sigterm_ends_the_driver_as_ctrl_c_does(tmp_path: Path) -> None:
    """SIGTERM mid-campaign: exit 130, the finished runs stored, the campaign marked
    interrupted, an intact store; the same command then resumes."""
    import os
    import signal
    import subprocess
    import sys
    import time

    spec = write_spec(
        tmp_path, {"name": "term", "missions": ["whale-p25"], "seeds": {"from": 0, "to": 39}}
    )
    store = tmp_path / "term.sqlite"
    cmd = [
        sys.executable,
        "-c",
        "from auvplan.cli import main; main()",
        "campaign",
        "run",
        str(spec),
        "--store",
        str(store),
        "--inline",
        "--quiet",
    ]
    driver = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)

    def stored() -> int:
        if not store.exists():
            return 0
        try:
            con = sqlite3.connect(store, timeout=5)
            try:
                return int(con.execute("SELECT count(*) FROM runs").fetchone()[0])
            finally:
                con.close()
        except sqlite3.Error:
            return 0

    deadline = time.monotonic() + 120
    while stored() < 3:
        assert driver.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    os.kill(driver.pid, signal.SIGTERM)
    _, err = driver.communicate(timeout=60)
    assert driver.returncode == 130, err
    assert "interrupted: the runs finished so far are stored" in err
    assert "Traceback" not in err
    with Store(store) as db:
        assert db.integrity() == "ok"
        done = db.count()
        assert 3 <= done < 40
        assert [c["status"] for c in db.campaigns()] == ["interrupted"]
    resumed = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    with Store(store) as db:
        assert db.count() == 40
        assert db.campaigns()[1]["runs_skipped"] == done
