"""Fuzzing the mission loader: every hostile file loads, or is one MissionError naming the
field or the line, in bounded memory; through the CLI it exits 2 without a traceback.

The generator and the claim live in tests/mission_fuzz.py (its docstring states the claim);
here a fast sample: hypothesis mutations of the bundled scenarios, hypothesis draws of every
kind of hostile text, a fixed slice of the seeded stream, and a sample through the CLI.
The large run (10,000 files and more) is `.venv/bin/python tests/mission_fuzz.py --files
10000 --seed 0`. Also here: the JSON the CLI and the reports write is strict JSON.
"""

from __future__ import annotations

import copy
import json
import math
import random
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from auvplan.cli import app
from auvplan.report import json_text
from auvplan.report.summary import ScenarioResult, write_summary_json
from auvplan.sim.log import RunLog
from mission_fuzz import (
    EDGES,
    HUGE_INTS,
    KINDS,
    MUTATIONS,
    ODD_FLOATS,
    TREES,
    check_file,
    cli_problem,
    cli_run,
    dump,
    hostile_file,
    make,
    mutate,
)

runner = CliRunner()
FUZZ = settings(
    max_examples=200,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    database=None,
)


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


def assert_claim(path: Path, data: bytes) -> str:
    """Write `data` to `path`, load it, and assert the claim; return the outcome's kind."""
    path.write_bytes(data)
    out = check_file(path)
    assert out.kind != "other", f"{path.name}: {out.detail}\n--- the file starts:\n{data[:600]!r}"
    return out.kind


# ---------------------------------------------------------------------- hypothesis
hostile_values = st.one_of(
    st.sampled_from([*HUGE_INTS, *ODD_FLOATS, *EDGES, True, False, None, "", "auto"]),
    st.floats(),
    st.integers(),
    st.text(max_size=40),
    st.builds(lambda n: "x" * n, st.sampled_from([201, 10_001, 100_000])),
    st.lists(st.integers(-3, 40), max_size=5),
    st.lists(st.lists(st.integers(-3, 40), min_size=3, max_size=3), max_size=4),
    st.dictionaries(st.sampled_from(["lo", "hi", "kind", "type", "x", "zoom"]), st.integers()),
)
mutations = st.lists(
    st.tuples(st.sampled_from(MUTATIONS), st.integers(0, 10**6), hostile_values),
    min_size=1,
    max_size=3,
)


@FUZZ
@given(scenario=st.sampled_from(sorted(TREES)), changes=mutations)
def test_a_mutated_scenario_loads_or_names_the_field(
    workdir: Path, scenario: str, changes: list[tuple[str, int, Any]]
) -> None:
    tree = copy.deepcopy(TREES[scenario])
    for op, where, value in changes:
        try:
            mutate(tree, op, where, value)
        except (KeyError, IndexError, TypeError, ZeroDivisionError):
            pass  # the node the mutation picked is gone, or is not a container
    assert_claim(workdir / "mutated.yaml", dump(tree))


@FUZZ
@given(kind=st.sampled_from(sorted(set(KINDS) - {"data", "many_values"})), seed=st.integers(0))
def test_hostile_text_loads_or_names_the_line(workdir: Path, kind: str, seed: int) -> None:
    assert_claim(workdir / f"{kind}.yaml", make(kind, random.Random(seed)))


# ---------------------------------------------------------------------- a fixed sample
SLOW_KINDS = {"many_values"}  # about 100,000 values each: the test below
SAMPLE = [
    (kind, make(kind, random.Random(f"{kind}:{j}")))
    for kind in sorted(set(KINDS) - SLOW_KINDS)
    for j in range(3)
] + [hostile_file(0, i) for i in range(60)]


def test_a_fixed_sample_of_every_kind_keeps_the_claim(workdir: Path) -> None:
    outcomes = {assert_claim(workdir / f"sample-{i}.yaml", d) for i, (_, d) in enumerate(SAMPLE)}
    assert outcomes == {"loaded", "rejected"}


@pytest.mark.parametrize("seed", [0, 1])
def test_too_many_values_is_refused_in_bounded_memory(workdir: Path, seed: int) -> None:
    path = workdir / "many.yaml"
    data = make("many_values", random.Random(seed))
    path.write_bytes(data)
    out = check_file(path)
    assert out.kind == "rejected", out.detail
    if data.count(b", 1") + 1 > 100_000:  # over the limit: refused while reading, with a line
        assert "more than 100,000 values" in out.detail and "line" in out.detail, out.detail
    else:  # under it: read, then refused by the field that holds the list
        assert out.detail.startswith(f"{path}: ") and "Input should be" in out.detail


# ---------------------------------------------------------------------- through the CLI
def _rejected(workdir: Path, count: int) -> list[Path]:
    """The first `count` files of the stream the loader rejects, one per kind first."""
    paths: list[Path] = []
    seen: set[str] = set()
    for order in ("new kinds", "the rest"):
        for i, (kind, data) in enumerate(SAMPLE):
            path = workdir / f"cli-{i}-{kind}.yaml"
            if len(paths) == count or path in paths or (order == "new kinds" and kind in seen):
                continue
            path.write_bytes(data)
            if check_file(path, memory=False).kind == "rejected":
                paths.append(path)
                seen.add(kind)
    return paths


def test_hostile_files_exit_2_without_a_traceback_in_a_fresh_interpreter(workdir: Path) -> None:
    paths = _rejected(workdir, 12)
    assert len(paths) == 12
    problems = [(p.name, cli_problem(cli_run(p))) for p in paths]
    assert not [(name, why) for name, why in problems if why]


def test_hostile_files_exit_2_without_a_traceback_in_process(workdir: Path) -> None:
    for path in _rejected(workdir, 40):
        result = runner.invoke(app, ["run", str(path)])
        assert result.exit_code == 2, (path.name, result.output, result.exception)
        assert isinstance(result.exception, SystemExit), (path.name, result.exception)
        assert "Traceback" not in result.output
        assert result.stderr.startswith(f"auvplan: error: {path}: "), result.stderr


# ---------------------------------------------------------------------- strict JSON
def _refuse(constant: str) -> Any:
    raise AssertionError(f"{constant} in the JSON output: not strict JSON")


def strict_loads(text: str) -> Any:
    return json.loads(text, parse_constant=_refuse)


TINY: dict[str, Any] = {
    "name": "tiny",
    "max_steps": 100,
    "world": {"size": [8, 8, 8], "start": [1, 1, 0]},
    "mission": {"type": "pipeline_tracking", "pipeline": [[2, 2, 6], [5, 2, 6]]},
}


@pytest.fixture(scope="module")
def tiny_file(workdir: Path) -> Path:
    path = workdir / "tiny.yaml"
    path.write_text(yaml.safe_dump(TINY), encoding="utf-8")
    return path


def test_run_json_is_strict_json(tiny_file: Path, workdir: Path) -> None:
    out = workdir / "out"
    result = runner.invoke(app, ["run", str(tiny_file), "--json", "--out", str(out)])
    assert result.exit_code in (0, 1), result.output
    assert strict_loads(result.stdout)["scenario"] == "tiny"
    assert strict_loads((out / "tiny.json").read_text())["scenario"] == "tiny"


def test_a_non_finite_value_in_the_log_is_written_as_null(
    tiny_file: Path, workdir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = RunLog.to_dict

    def poisoned(self: RunLog) -> dict[str, Any]:
        data = real(self)
        data["energy_used"] = math.nan
        data["poison"] = {"inf": math.inf, "list": [-math.inf, 1.5]}
        return data

    monkeypatch.setattr(RunLog, "to_dict", poisoned)
    out = workdir / "poisoned"
    result = runner.invoke(app, ["run", str(tiny_file), "--json", "--out", str(out)])
    assert result.exit_code in (0, 1), result.output
    for text in (result.stdout, (out / "tiny.json").read_text()):
        data = strict_loads(text)
        assert data["energy_used"] is None
        assert data["poison"] == {"inf": None, "list": [None, 1.5]}


def test_summary_json_is_strict_json(workdir: Path) -> None:
    log = RunLog("nan-run", "pipeline_tracking", 0, True, energy_used_wh=math.nan)
    log.pipeline = {"inspected_fraction": math.inf}
    path = write_summary_json([ScenarioResult("nan-run", log)], workdir / "summary.json")
    row = strict_loads(path.read_text())["scenarios"][0]
    assert row["energy_used_wh"] is None and row["inspected_fraction"] is None


def test_json_text_maps_every_non_finite_float_to_null() -> None:
    value = {"a": [math.nan, (math.inf, 2)], "b": -math.inf, "c": "NaN", "d": 1e308}
    assert strict_loads(json_text(value)) == {
        "a": [None, [None, 2]],
        "b": None,
        "c": "NaN",
        "d": 1e308,
    }
