"""The `auvplan` command line: output contracts, exit codes, user errors, determinism."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml
from typer.testing import CliRunner

from auvplan import __version__
from auvplan.cli import _first_sentence, app
from auvplan.mission.mission import bundled_scenarios

runner = CliRunner()

TINY_PIPELINE: dict[str, Any] = {
    "name": "tiny-pipeline",
    "description": "A short pipeline in a small world. Nothing goes wrong.",
    "seed": 3,
    "max_steps": 200,
    "world": {"size": [10, 10, 10], "start": [1, 1, 0]},
    "mission": {"type": "pipeline_tracking", "pipeline": [[2, 2, 8], [7, 2, 8], [7, 7, 8]]},
}


def cli_main(*args: str) -> subprocess.CompletedProcess[str]:
    """Run the real console entry point in a fresh interpreter."""
    return subprocess.run(
        [sys.executable, "-c", "from auvplan.cli import main; main()", *args],
        capture_output=True,
        text=True,
        timeout=300,
    )


def write_yaml(path: Path, data: dict[str, Any]) -> Path:
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def nominal_json() -> tuple[int, str]:
    result = runner.invoke(app, ["run", "pipeline-nominal", "--json"])
    return result.exit_code, result.stdout


# ---------------------------------------------------------------------- run --json
def test_run_json_is_exactly_one_object(nominal_json: tuple[int, str]) -> None:
    code, stdout = nominal_json
    data = json.loads(stdout)  # fails on anything but one JSON document
    assert isinstance(data, dict)
    assert stdout.strip().count("\n") == 0  # one line: nothing else printed on stdout
    assert code == 0
    assert data["outcome"] == "completed"


def test_run_json_keys_and_shapes(nominal_json: tuple[int, str]) -> None:
    _, stdout = nominal_json
    data = json.loads(stdout)
    for key in ("outcome", "reason", "steps", "energy_used", "replans", "trajectory", "events"):
        assert key in data, key
    assert isinstance(data["reason"], str) and data["reason"]
    assert isinstance(data["steps"], int) and data["steps"] > 0
    assert data["energy_used"] > 0
    assert isinstance(data["replans"], list)
    assert isinstance(data["adapter_calls"], list) and data["adapter_calls"]
    for r in data["adapter_calls"]:
        assert {"cause", "step", "seconds", "kind"} <= set(r)
    assert data["replans"] == [r for r in data["adapter_calls"] if r["kind"] == "replan"]
    traj = data["trajectory"]
    assert len(traj) == data["steps"] + 1
    assert all(isinstance(c, list) and len(c) == 3 for c in traj)
    start = yaml.safe_load(bundled_scenarios()["pipeline-nominal"].read_text())["world"]["start"]
    assert traj[0] == start
    assert isinstance(data["events"], list)


def test_run_sensor_loss_exits_1_aborted() -> None:
    result = runner.invoke(app, ["run", "pipeline-sensor-loss", "--json"])
    assert result.exit_code == 1
    data = json.loads(result.stdout)
    assert data["outcome"] == "aborted"
    assert "emergency surface" in data["reason"]


def test_run_human_summary(tmp_path: Path) -> None:
    path = write_yaml(tmp_path / "tiny.yaml", TINY_PIPELINE)
    result = runner.invoke(app, ["run", str(path)])
    assert result.exit_code in (0, 1)
    out = result.stdout
    for word in ("tiny-pipeline", "outcome", "reason", "steps", "energy used", "plan"):
        assert word in out, word
    assert "initial plan" in out  # the table of adapter calls


def test_run_quiet_prints_nothing(tmp_path: Path) -> None:
    path = write_yaml(tmp_path / "tiny.yaml", TINY_PIPELINE)
    result = runner.invoke(app, ["run", str(path), "--quiet"])
    assert result.exit_code in (0, 1)
    assert result.stdout == ""


def test_run_out_writes_png_and_json(tmp_path: Path) -> None:
    path = write_yaml(tmp_path / "tiny.yaml", TINY_PIPELINE)
    out = tmp_path / "results" / "deeper"
    result = runner.invoke(app, ["run", str(path), "--out", str(out), "--json"])
    assert result.exit_code in (0, 1)
    json.loads(result.stdout)  # still exactly one JSON object on stdout
    png = out / "tiny-pipeline.png"
    js = out / "tiny-pipeline.json"
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = json.loads(js.read_text())
    assert data["scenario"] == "tiny-pipeline"
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temp files left


def test_run_out_is_a_file_is_a_user_error(tmp_path: Path) -> None:
    path = write_yaml(tmp_path / "tiny.yaml", TINY_PIPELINE)
    afile = tmp_path / "afile"
    afile.write_text("x")
    result = runner.invoke(app, ["run", str(path), "--out", str(afile)])
    assert result.exit_code == 2
    assert "not a directory" in result.stderr
    assert afile.read_text() == "x"


def test_same_seed_same_json_apart_from_timings(tmp_path: Path) -> None:
    path = write_yaml(tmp_path / "tiny.yaml", TINY_PIPELINE)

    def run_once() -> dict[str, Any]:
        result = runner.invoke(app, ["run", str(path), "--json", "--seed", "7"])
        data = json.loads(result.stdout)
        for r in data["adapter_calls"] + data["replans"]:
            r.pop("seconds")
        return data

    a, b = run_once(), run_once()
    assert a["seed"] == 7
    assert a == b


def test_no_replan_is_recorded(tmp_path: Path) -> None:
    path = write_yaml(tmp_path / "tiny.yaml", TINY_PIPELINE)
    result = runner.invoke(app, ["run", str(path), "--json", "--no-replan"])
    assert json.loads(result.stdout)["replanner"] is False


# ---------------------------------------------------------------------- user errors
def test_unknown_scenario_exits_2_without_traceback() -> None:
    proc = cli_main("run", "nonexistent")
    assert proc.returncode == 2
    assert "nonexistent" in proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    assert proc.stdout == ""


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (lambda d: d["world"].update(colour="red"), "world.colour"),
        (lambda d: d["world"].update(start=[50, 1, 0]), "world.start"),
        (lambda d: d["mission"]["pipeline"].append([7, 7, 42]), "mission.pipeline[3]"),
    ],
    ids=["unknown-key", "start-outside", "pipeline-point-outside"],
)
def test_invalid_mission_file_exits_2_naming_the_field(
    tmp_path: Path, change: Any, field: str
) -> None:
    data = json.loads(json.dumps(TINY_PIPELINE))
    change(data)
    path = write_yaml(tmp_path / "bad.yaml", data)
    proc = cli_main("run", str(path), "--json")
    assert proc.returncode == 2
    assert field in proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stdout == ""


def test_invalid_yaml_exits_2(tmp_path: Path) -> None:
    path = tmp_path / "broken.yaml"
    path.write_text("name: [unclosed\n", encoding="utf-8")
    result = runner.invoke(app, ["run", str(path)])
    assert result.exit_code == 2
    assert "invalid YAML" in result.stderr


@pytest.mark.parametrize(
    "args",
    [["run", "pipeline-nominal", "--seed", "-1"], ["run"], ["run", "x", "--bogus"], ["nope"]],
    ids=["negative-seed", "missing-argument", "unknown-option", "unknown-command"],
)
def test_bad_usage_exits_2(args: list[str]) -> None:
    result = runner.invoke(app, args)
    assert result.exit_code == 2
    assert "Traceback" not in result.output


def test_main_converts_usage_errors_to_exit_2() -> None:
    proc = cli_main("run", "pipeline-nominal", "--seed", "minus-one")
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr


# ---------------------------------------------------------------------- other commands
def test_schema_is_json_schema() -> None:
    result = runner.invoke(app, ["schema"])
    assert result.exit_code == 0
    schema = json.loads(result.stdout)
    assert "properties" in schema
    assert {"name", "world", "mission"} <= set(schema["properties"])


def test_scenarios_lists_every_bundled_name() -> None:
    result = runner.invoke(app, ["scenarios"])
    assert result.exit_code == 0
    lines = result.stdout.strip().splitlines()
    names = [line.split()[0] for line in lines]
    assert names == sorted(bundled_scenarios())
    assert all(len(line.split(maxsplit=1)) == 2 for line in lines)  # each has a description


def test_version() -> None:
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0
    assert __version__ in result.stdout


def test_first_sentence() -> None:
    assert _first_sentence("The camera fails.  Then the sonar.") == "The camera fails."
    assert _first_sentence("A leg\n  of pipe; e.g. 5.5 m. Rest.") == "A leg of pipe; e.g. 5.5 m."
    assert _first_sentence("Thesis figure 5.1. The vehicle dives. More.") == (
        "Thesis figure 5.1. The vehicle dives."
    )
    assert _first_sentence("") == ""


def test_demo_out_is_a_file_is_a_user_error(tmp_path: Path) -> None:
    afile = tmp_path / "afile"
    afile.write_text("x")
    result = runner.invoke(app, ["demo", "--out", str(afile), "--quiet"])
    assert result.exit_code == 2
    assert "not a directory" in result.stderr


# ---------------------------------------------------------------------- run --html
def test_run_html_writes_the_report(tmp_path: Path) -> None:
    path = write_yaml(tmp_path / "tiny.yaml", TINY_PIPELINE)
    page = tmp_path / "report.html"
    result = runner.invoke(app, ["run", str(path), "--html", str(page), "--json"])
    assert result.exit_code in (0, 1)
    data = json.loads(result.stdout)  # still exactly one JSON object on stdout
    assert result.stdout.strip().count("\n") == 0
    assert data["scenario"] == "tiny-pipeline"
    doc = page.read_text(encoding="utf-8")
    assert doc.startswith("<!DOCTYPE html>") and "tiny-pipeline" in doc
    assert "Plotly.newPlot(" in doc
    assert f"wrote {page}" in result.stderr
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp files


def test_run_continuous_html_and_out_report_in_metres(tmp_path: Path) -> None:
    """--dynamics continuous: the figures and the page drawn in metres, the page with its
    time slider, and the figure against time beside the state evolution."""
    path = write_yaml(tmp_path / "tiny.yaml", TINY_PIPELINE)
    out = tmp_path / "results"
    page = tmp_path / "tiny.html"
    args = ["run", str(path), "--dynamics", "continuous", "--out", str(out), "--html", str(page)]
    result = runner.invoke(app, args)
    assert result.exit_code in (0, 1), result.output
    names = {p.name for p in out.iterdir()}
    assert names == {"tiny-pipeline.png", "tiny-pipeline-time.png", "tiny-pipeline.json"}
    doc = page.read_text(encoding="utf-8")
    assert 'id="time-slider"' in doc and "x (m)" in doc
    grid = tmp_path / "grid.html"
    result = runner.invoke(
        app, ["run", str(path), "--out", str(tmp_path / "g"), "--html", str(grid)]
    )
    assert result.exit_code in (0, 1)
    assert "time-slider" not in grid.read_text(encoding="utf-8")
    assert {p.name for p in (tmp_path / "g").iterdir()} == {
        "tiny-pipeline.png",
        "tiny-pipeline.json",
    }


def test_run_html_with_out_and_summary(tmp_path: Path) -> None:
    path = write_yaml(tmp_path / "tiny.yaml", TINY_PIPELINE)
    out = tmp_path / "results"
    page = tmp_path / "tiny.html"
    result = runner.invoke(app, ["run", str(path), "--out", str(out), "--html", str(page)])
    assert result.exit_code in (0, 1)
    assert page.is_file() and (out / "tiny-pipeline.png").is_file()
    assert "wrote" in result.stdout and "tiny.html" in result.stdout


@pytest.mark.parametrize("kind", ["missing-directory", "a-directory", "parent-is-a-file"])
def test_run_html_bad_target_is_a_user_error(tmp_path: Path, kind: str) -> None:
    path = write_yaml(tmp_path / "tiny.yaml", TINY_PIPELINE)
    afile = tmp_path / "afile"
    afile.write_text("x")
    target, message = {
        "missing-directory": (tmp_path / "nowhere" / "r.html", "does not exist"),
        "a-directory": (tmp_path, "is a directory"),
        "parent-is-a-file": (afile / "r.html", "not a directory"),
    }[kind]
    result = runner.invoke(app, ["run", str(path), "--html", str(target), "--json"])
    assert result.exit_code == 2
    assert "--html" in result.stderr and message in result.stderr
    assert "Traceback" not in result.output
    assert result.stdout == ""  # checked before the run
    assert afile.read_text() == "x"
    assert not (tmp_path / "nowhere").exists()


# ---------------------------------------------------------------------- progress
LEARNING_PIPELINE: dict[str, Any] = {
    **TINY_PIPELINE,
    "name": "tiny-learning",
    "adapter": {"algorithm": "q_learning", "learning_steps": 1_000_000},
}


@pytest.mark.parametrize("quiet", [False, True], ids=["shown", "quiet"])
def test_run_learning_progress_keeps_json_one_object(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, quiet: bool
) -> None:
    """With a terminal (faked) the learner's progress bar runs, on stderr: stdout stays
    exactly one JSON object; --quiet turns the bar off."""
    import contextlib

    import auvplan.cli as cli_mod
    import auvplan.progress as progress_mod

    reports: list[tuple[str, int]] = []
    real = progress_mod.learning_progress

    @contextlib.contextmanager
    def spy(console: Any) -> Any:
        assert console.stderr  # never on stdout with --json
        with real(console) as factory:

            def counted(label: str, total: int) -> Any:
                reports.append((label, total))
                return factory(label, total)

            yield counted

    monkeypatch.setattr(cli_mod, "_isatty", lambda stream: True)
    monkeypatch.setattr(progress_mod, "learning_progress", spy)
    path = write_yaml(tmp_path / "learn.yaml", LEARNING_PIPELINE)
    args = ["run", str(path), "--json"] + (["--quiet"] if quiet else [])
    result = runner.invoke(app, args)
    assert result.exit_code in (0, 1), result.output
    data = json.loads(result.stdout)
    assert result.stdout.strip().count("\n") == 0
    assert data["adapter_calls"][0]["algorithm"] == "q_learning"
    if quiet:
        assert reports == []
    else:
        assert reports and reports[0] == ("q_learning, adapter call 1", 1_000_000)


def test_no_learning_progress_without_a_terminal_or_a_learner(tmp_path: Path) -> None:
    from auvplan.progress import wants_learning_progress

    assert wants_learning_progress("q_learning", 2_000_000)
    assert wants_learning_progress("dyna_q", 1_000_000)
    assert not wants_learning_progress("q_learning", 10_000)
    assert not wants_learning_progress("value_iteration", 10**9)
    # CliRunner's stdout is no terminal: no bar, nothing but the summary
    path = write_yaml(tmp_path / "learn.yaml", LEARNING_PIPELINE)
    result = runner.invoke(app, ["run", str(path)])
    assert result.exit_code in (0, 1)
    assert "adapter call 1" not in result.output
    assert "\x1b[" not in result.stdout


def test_learning_progress_bar_does_not_change_the_result() -> None:
    import io

    import numpy as np
    from rich.console import Console

    from auvplan.adapter import adapter as adapter_mod
    from auvplan.mission.schema import AdapterSpec
    from auvplan.progress import learning_progress
    from conftest import random_mdp

    mdp = random_mdp(3, 30, 4, n_successors=3, n_terminal=2)
    spec = AdapterSpec(algorithm="q_learning", learning_steps=200_000)
    plain = adapter_mod.solve(mdp, spec, 5, 11)
    buf = io.StringIO()
    console = Console(file=buf, force_terminal=True, width=100)
    seen: list[int] = []
    with learning_progress(console) as factory:
        bar = factory("q_learning, adapter call 1", 200_000)
        barred = adapter_mod.solve(mdp, spec, 5, 11, progress=lambda n: (seen.append(n), bar(n)))
    np.testing.assert_array_equal(plain.policy, barred.policy)
    assert plain.V is not None and barred.V is not None
    np.testing.assert_array_equal(plain.V, barred.V)
    assert seen and seen[-1] == 200_000
    text = buf.getvalue()
    assert "q_learning, adapter call 1" in text
