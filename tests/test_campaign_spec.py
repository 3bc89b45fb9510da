"""The campaign spec: its error table (as for mission files: exit 2, no traceback, the field
named), its expansion into the cross product of runs, the dotted overrides, the run keys."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import yaml
from typer.testing import CliRunner

import auvplan
from auvplan.campaign.spec import (
    CampaignError,
    apply_overrides,
    expand,
    load_campaign,
    make_run,
    parse_campaign,
)
from auvplan.cli import app

runner = CliRunner()
DOCS = Path(__file__).resolve().parent.parent / "docs" / "campaigns"


def spec_file(tmp_path: Path, text: str, name: str = "spec.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# ---------------------------------------------------------------------- the error table
ERRORS: list[tuple[str, str, str]] = [
    # (spec text, what the message must contain, why)
    (
        "missions: [whale-p25]\nseed: 3\n",
        "spec.yaml: seed: Extra inputs are not permitted (got 3)",
        "unknown key",
    ),
    ("missions: []\n", "spec.yaml: missions: List should have at least 1 item", "no mission"),
    ("seeds: [1]\n", "spec.yaml: missions: Field required", "missions missing"),
    (
        "missions: [no-such-mission]\n",
        "missions[0]: 'no-such-mission' is neither a bundled scenario",
        "unknown mission",
    ),
    (
        "missions: ['nowhere/*.yaml']\n",
        "missions[0]: 'nowhere/*.yaml' matches no file",
        "empty glob",
    ),
    (
        "missions: [whale-p25]\nseeds: {from: 5, to: 2}\n",
        "spec.yaml: seeds: `to` (2) must not be below `from` (5)",
        "reversed range",
    ),
    (
        "missions: [whale-p25]\nseeds: {from: 1}\n",
        "spec.yaml: seeds.to: Field required",
        "half a range",
    ),
    (
        "missions: [whale-p25]\nseeds: [1, 2, 1]\n",
        "spec.yaml: seeds: the seed 1 is given twice (items 0 and 2)",
        "duplicate seed",
    ),
    (
        "missions: [whale-p25]\nseeds: [-1]\n",
        "spec.yaml: seeds[0]: Input should be greater than or equal to 0 (got -1)",
        "negative seed",
    ),
    (
        "missions: [whale-p25]\nseeds: [1.5]\n",
        "spec.yaml: seeds[0]: Input should be a valid integer",
        "float seed",
    ),
    (
        "missions: [whale-p25]\nseeds: 5\n",
        "spec.yaml: seeds: must be a list of seeds, or {from: A, to: B} (got 5)",
        "scalar seeds",
    ),
    (
        "missions: [whale-p25]\noverrides: {adapter.algorithm: value_iteration}\n",
        "spec.yaml: overrides.adapter.algorithm: Input should be a valid list "
        "(got 'value_iteration')",
        "override not a list",
    ),
    (
        "missions: [whale-p25]\noverrides: {adapter.algorithm: []}\n",
        "spec.yaml: overrides.adapter.algorithm: List should have at least 1 item",
        "empty values",
    ),
    (
        "missions: [whale-p25]\noverrides: {adapter.algorithm: [value_iteration, nope]}\n",
        "spec.yaml: overrides.adapter.algorithm[1]: the value 'nope' makes mission 'whale-p25' "
        "invalid:\n    whale-p25: adapter.algorithm: Input should be 'value_iteration'",
        "invalid override value",
    ),
    (
        "missions: [whale-p25]\noverrides: {vehicle.sensors.camera.detection_prob: [1.0, 1.5]}\n",
        "overrides.vehicle.sensors.camera.detection_prob[1]: the value 1.5 makes mission "
        "'whale-p25' invalid:\n    whale-p25: vehicle.sensors.camera.detection_prob: Input should "
        "be less than or equal to 1 (got 1.5)",
        "out of range",
    ),
    (
        "missions: [whale-p25]\noverrides: {adapter.algorithmm: [dyna_q]}\n",
        "whale-p25: adapter.algorithmm: Extra inputs are not permitted",
        "misspelt path",
    ),
    (
        "missions: [whale-p25]\noverrides: {mission.window: [3], mission.standoff: [[2, 4]]}\n",
        "overrides.mission.window[0]: the value 3 makes mission 'whale-p25' invalid",
        "cross-field",
    ),
    (
        "missions: [whale-p25]\noverrides: {mission.type.x: [1]}\n",
        "mission.type is a value ('whale_tracking'), not a mapping or a list",
        "path into a value",
    ),
    (
        "missions: [whale-p25]\noverrides: {events.0.at_step: [3]}\n",
        "the mission has no list events, so no item 0",
        "index into nothing",
    ),
    (
        "missions: [pipeline-sensor-loss]\noverrides: {events.5.at_step: [3]}\n",
        "events has 2 items, no item 5",
        "index out of range",
    ),
    (
        "missions: [whale-p25]\noverrides: {seed: [1, 2]}\n",
        "spec.yaml: overrides: 'seed' cannot be overridden: the campaign's `seeds`",
        "reserved seed",
    ),
    (
        "missions: [whale-p25]\noverrides: {adapter.replan: [true]}\n",
        "'adapter.replan' cannot be overridden: the campaign's `replan`",
        "reserved replan",
    ),
    (
        "missions: [whale-p25]\noverrides: {'bad path!': [1]}\n",
        "spec.yaml: overrides: 'bad path!' is not a dotted path",
        "bad path",
    ),
    (
        "missions: [whale-p25]\noverrides: {adapter: [{}], adapter.gamma: [0.9]}\n",
        "'adapter' and 'adapter.gamma' overlap",
        "overlapping paths",
    ),
    (
        "missions: [whale-p25]\noverrides: {adapter.gamma: [0.9, 0.9]}\n",
        "the value of 'adapter.gamma' 0.9 is given twice",
        "duplicate value",
    ),
    (
        "missions: [whale-p25]\nreplan: maybe\n",
        "spec.yaml: replan: Input should be a valid boolean",
        "replan not a bool",
    ),
    (
        "missions: [whale-p25]\nreplan: [true, true]\n",
        "replan: the value True is given twice",
        "replan twice",
    ),
    (
        "missions: [whale-p25]\nrepeats: 0\n",
        "spec.yaml: repeats: Input should be greater than or equal to 1 (got 0)",
        "no repeats",
    ),
    (
        "missions: [whale-p25]\nrepeats: true\n",
        "spec.yaml: repeats: Input should be a valid integer (got True)",
        "bool repeats",
    ),
    (
        "missions: [whale-p25]\ntimeout_s: 0\n",
        "spec.yaml: timeout_s: Input should be greater than 0 (got 0)",
        "zero timeout",
    ),
    (
        "missions: [whale-p25]\ntimeout_s: .nan\n",
        "spec.yaml: timeout_s: Input should be a finite",
        "NaN timeout",
    ),
    (
        "missions: [whale-p25]\nseeds: {from: 0, to: 999999}\nreplan: [true, false]\n",
        "the campaign makes 2,000,000 runs",
        "too many runs",
    ),
    ("missions: [whale-p25\n", "spec.yaml: invalid YAML at line 2", "YAML syntax"),
    (
        "missions: [whale-p25]\nmissions: [whale-p50]\n",
        "spec.yaml: line 2, column 1: key 'missions' is given twice",
        "duplicate key",
    ),
    (
        "- whale-p25\n",
        "spec.yaml: a campaign spec must be a mapping of fields, got a list",
        "a list",
    ),
    ("", "spec.yaml: the campaign spec is empty", "empty file"),
    (
        "missions: !!python/object:os.system [whale-p25]\n",
        "the tag !!python/object:os.system is not allowed",
        "a tag",
    ),
]


@pytest.mark.parametrize(("text", "expected", "why"), ERRORS, ids=[e[2] for e in ERRORS])
def test_spec_errors_exit_2_name_the_field(
    tmp_path: Path, text: str, expected: str, why: str
) -> None:
    spec = spec_file(tmp_path, text)
    store = tmp_path / "s.sqlite"
    res = runner.invoke(app, ["campaign", "run", str(spec), "--store", str(store), "--inline"])
    assert res.exit_code == 2, (why, res.output)
    assert res.stdout == ""
    assert res.stderr.startswith(f"auvplan: error: {spec}"), res.stderr
    assert expected in res.stderr, res.stderr
    assert "Traceback" not in res.stderr
    assert not store.exists()  # nothing is created for a spec that does not validate


def test_an_invalid_mission_file_is_named(tmp_path: Path) -> None:
    (tmp_path / "bad.yaml").write_text("name: bad\nmission: {type: whale_tracking}\n")
    spec = spec_file(tmp_path, "missions: [bad.yaml]\n")
    res = runner.invoke(app, ["campaign", "run", str(spec), "--store", str(tmp_path / "s")])
    assert res.exit_code == 2
    assert "missions: 'bad.yaml' is not a valid mission file" in res.stderr
    assert "mission.whale: Field required" in res.stderr


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--store", "{d}"], "--store: '{d}' is a directory"),
        (["--store", "{d}/nodir/s.sqlite"], "--store: directory '{d}/nodir' does not exist"),
        (["--store", "{d}/text.sqlite"], "is not an auvplan campaign store"),
        (["--store", "{d}/s.sqlite", "--inline", "--address", "auto"], "--inline and --address"),
        (["--store", "{d}/s.sqlite", "--address", " "], "--address: empty"),
        (["--store", "{d}/s.sqlite", "--address", "nohost"], "is not auto, host:port or ray://"),
        (["--store", "{d}/s.sqlite", "--address", "127.0.0.1:1"], "nothing answers at 127.0.0.1:1"),
    ],
)
def test_option_errors(tmp_path: Path, args: list[str], expected: str) -> None:
    spec = spec_file(tmp_path, "missions: [whale-p25]\nseeds: [0]\n")
    (tmp_path / "text.sqlite").write_text("not a database, just text\n" * 100)
    filled = [a.format(d=tmp_path) for a in args]
    res = runner.invoke(app, ["campaign", "run", str(spec), *filled])
    assert res.exit_code == 2, res.output
    assert expected.format(d=tmp_path) in res.stderr
    assert "Traceback" not in res.stderr


@pytest.mark.parametrize("args", [["--workers", "0"], ["--timeout-s", "0"], ["--timeout-s", "x"]])
def test_bad_numbers_are_usage_errors(tmp_path: Path, args: list[str]) -> None:
    spec = spec_file(tmp_path, "missions: [whale-p25]\n")
    res = runner.invoke(app, ["campaign", "run", str(spec), "--store", "s.sqlite", *args])
    assert res.exit_code == 2
    assert "Traceback" not in res.output


def test_schema_is_json_schema() -> None:
    res = runner.invoke(app, ["campaign", "schema"])
    assert res.exit_code == 0
    schema = json.loads(res.stdout)
    props = schema["properties"]
    assert {"missions", "seeds", "overrides", "replan", "repeats", "timeout_s"} <= set(props)
    assert schema["additionalProperties"] is False
    assert "from" in schema["$defs"]["SeedRange"]["properties"]


# ---------------------------------------------------------------------- expansion
def test_the_runs_are_the_cross_product(tmp_path: Path) -> None:
    spec = spec_file(
        tmp_path,
        """
name: grid
missions: [whale-p25, pipeline-nominal]
seeds: {from: 3, to: 5}
overrides:
  adapter.algorithm: [value_iteration, policy_iteration]
  max_steps: [100, 150]
replan: [true, false]
repeats: 2
""",
    )
    loaded = load_campaign(spec)
    runs = expand(loaded.spec, loaded.base_dir, loaded.source)
    assert len(runs) == 2 * 3 * 2 * 2 * 2 * 2 == loaded.spec.count() * 2
    assert len({r.key for r in runs}) == len(runs)
    combos = {
        (r.mission, r.seed, r.replan, r.repeat, r.data["adapter"]["algorithm"], r.data["max_steps"])
        for r in runs
    }
    assert len(combos) == len(runs)
    assert {r.campaign for r in runs} == {"grid"}
    assert [r.mission for r in runs[:48]] == ["whale-p25"] * 48  # mission by mission
    r = runs[0]
    assert r.overrides == {"adapter.algorithm": "value_iteration", "max_steps": 100}
    assert r.algorithm == "value_iteration" and r.step_seconds == 10.0
    # the file's own content survives the overrides
    assert r.data["mission"]["type"] == "whale_tracking"
    assert r.data["vehicle"]["sensors"]["camera"]["detection_prob"] == 0.25


def test_defaults_are_the_mission_files_own(tmp_path: Path) -> None:
    loaded = load_campaign(spec_file(tmp_path, "missions: [whale-p50, pipeline-nominal]\n"))
    runs = expand(loaded.spec, loaded.base_dir, loaded.source)
    assert [(r.mission, r.seed, r.replan) for r in runs] == [
        ("whale-p50", 11, True),
        ("pipeline-nominal", make_run("pipeline-nominal").seed, True),
    ]
    assert loaded.spec.name == "spec"  # the file's name


def test_missions_files_and_globs_relative_to_the_spec(tmp_path: Path) -> None:
    from auvplan.mission.mission import bundled_scenarios

    sub = tmp_path / "missions"
    sub.mkdir()
    for name in ("whale-p25", "whale-p50"):
        (sub / f"{name}.yaml").write_text(bundled_scenarios()[name].read_text())
    spec = spec_file(
        tmp_path, "missions: ['missions/*.yaml', missions/whale-p25.yaml, whale-p75]\nseeds: [0]\n"
    )
    loaded = load_campaign(spec)
    runs = expand(loaded.spec, loaded.base_dir, loaded.source)
    assert [r.mission for r in runs] == [
        "missions/whale-p25.yaml",
        "missions/whale-p50.yaml",
        "whale-p75",
    ]  # the file named twice runs once


def test_a_mission_reached_twice_is_one_run(tmp_path: Path) -> None:
    """The same content, seed and replan is the same key, however the grid reaches it."""
    loaded = load_campaign(
        spec_file(
            tmp_path,
            "missions: [whale-p25]\nseeds: [0]\n"
            "overrides: {vehicle.sensors.camera.detection_prob: [0.25, 0.5]}\n",
        )
    )
    runs = expand(loaded.spec, loaded.base_dir, loaded.source)
    plain = make_run("whale-p25", seed=0)
    assert runs[0].key == plain.key  # 0.25 is the file's own value
    assert runs[1].key != plain.key


def test_apply_overrides() -> None:
    data: dict[str, Any] = {"a": {"b": 1}, "l": [{"x": 1}, {"x": 2}], "n": None}
    out = apply_overrides(data, {"a.b": 2, "a.c.d": 3, "l.1.x": 9, "n.m": 4, "top": [1, 2]})
    assert out == {
        "a": {"b": 2, "c": {"d": 3}},
        "l": [{"x": 1}, {"x": 9}],
        "n": {"m": 4},
        "top": [1, 2],
    }
    assert data["a"] == {"b": 1}  # a copy
    with pytest.raises(ValueError, match=r"a\.b is a value"):
        apply_overrides(data, {"a.b.c": 1})
    with pytest.raises(ValueError, match="l has 2 items, no item 2"):
        apply_overrides(data, {"l.2.x": 1})


# ---------------------------------------------------------------------- keys
def test_keys_are_stable_and_say_what_was_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    text = "name: k\nmissions: [whale-p25]\nseeds: [0, 1]\nreplan: [true, false]\n"
    a = load_campaign(spec_file(tmp_path, text, "a.yaml"))
    b = load_campaign(spec_file(tmp_path, "# a comment\n" + text.replace(": ", ":  "), "b.yaml"))
    ka = [r.key for r in expand(a.spec, a.base_dir, a.source)]
    kb = [r.key for r in expand(b.spec, b.base_dir, b.source)]
    assert ka == kb  # comments and spacing do not count
    assert len(set(ka)) == 4  # seed and replan do
    assert a.hash == b.hash != load_campaign(spec_file(tmp_path, text + "repeats: 2\n")).hash
    rep = load_campaign(spec_file(tmp_path, text + "repeats: 3\n", "c.yaml"))
    runs = expand(rep.spec, rep.base_dir, rep.source)
    assert [r.key for r in runs if r.repeat == 0] == ka  # more repeats keep the first
    monkeypatch.setattr(auvplan, "__version__", "99.0")
    assert expand(a.spec, a.base_dir, a.source)[0].key != ka[0]


def test_parse_campaign_from_data() -> None:
    spec = parse_campaign({"missions": ["whale-p25"], "seeds": [3], "replan": False})
    assert spec.seed_list() == [3] and spec.replan_list() == [False] and spec.name == "campaign"
    with pytest.raises(CampaignError, match="campaign: missions: Field required"):
        parse_campaign({})


def test_the_documented_example_is_valid() -> None:
    loaded = load_campaign(DOCS / "whale-perception.yaml")
    runs = expand(loaded.spec, loaded.base_dir, loaded.source)
    assert len(runs) == 800
    levels = sorted({r.data["vehicle"]["sensors"]["camera"]["detection_prob"] for r in runs})
    assert levels == [0.25, 0.5, 0.75, 1.0]
    assert yaml.safe_load((DOCS / "whale-perception.yaml").read_text())["seeds"] == {
        "from": 0,
        "to": 199,
    }
