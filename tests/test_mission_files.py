"""Mission files: every way a user can get one wrong is one clear MissionError.

Each bad file is a small modification of a valid base mission (or raw YAML text, for what
goes wrong before there is a dict). The message must name the field path (``world.start:``),
say why, and carry no Python noise. Also: the bundled scenarios load and round-trip, the JSON
Schema has the top-level properties, the pipeline rewards default to the thesis values, and
the example in docs/missions.md is a valid mission file.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

from auvplan.errors import AuvplanError
from auvplan.mission.mission import bundled_scenarios, load_mission
from auvplan.mission.schema import (
    MissionError,
    MissionFile,
    PipelineRewards,
    SonarRewards,
    load_mission_file,
    parse_mission,
)

DOCS = Path(__file__).resolve().parents[1] / "docs"

PIPELINE_BASE: dict[str, Any] = {
    "name": "base-pipeline",
    "max_steps": 300,
    "world": {"size": [30, 30, 30], "start": [2, 2, 0], "start_heading": "E"},
    "vehicle": {"battery_wh": 1500, "reserve_fraction": 0.1},
    "mission": {
        "type": "pipeline_tracking",
        "pipeline": [[5, 5, 27], [20, 5, 27], [20, 22, 27]],
    },
    "plan": "auto",
    "adapter": {"algorithm": "value_iteration", "gamma": 0.98},
}

WHALE_BASE: dict[str, Any] = {
    "name": "base-whale",
    "max_steps": 200,
    "world": {"size": [30, 30, 30], "start": [15, 7, 10], "start_heading": "N"},
    "vehicle": {"sensors": {"camera": {"range": 6, "fov_deg": 180, "detection_prob": 0.5}}},
    "mission": {
        "type": "whale_tracking",
        "whale": {"path": [[2, 12, 10], [28, 12, 10], [28, 24, 10]], "speed": 0.5},
        "area": {"lo": [1, 2, 5], "hi": [28, 27, 15]},
        "standoff": [2, 4],
    },
}

BASES = {"pipeline": PIPELINE_BASE, "whale": WHALE_BASE}

_MISSING = object()
_TOKEN = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def _walk(data: Any, path: str) -> tuple[Any, str | int]:
    """The container holding the last key of a dotted path like `events[0].obstacle.hi`."""
    keys: list[str | int] = [
        m.group(1) if m.group(1) is not None else int(m.group(2)) for m in _TOKEN.finditer(path)
    ]
    for key in keys[:-1]:
        data = data[key]
    return data, keys[-1]


def put(path: str, value: Any = _MISSING) -> Callable[[dict[str, Any]], None]:
    """A modification: set the value at `path` (delete it when no value is given)."""

    def apply(data: dict[str, Any]) -> None:
        holder, key = _walk(data, path)
        if value is _MISSING:
            del holder[key]
        elif isinstance(holder, list) and key == len(holder):
            holder.append(value)
        else:
            holder[key] = copy.deepcopy(value)

    return apply


def both(*mods: Callable[[dict[str, Any]], None]) -> Callable[[dict[str, Any]], None]:
    def apply(data: dict[str, Any]) -> None:
        for mod in mods:
            mod(data)

    return apply


def event(**fields: Any) -> Callable[[dict[str, Any]], None]:
    return put("events", [fields])


ON_ENTER = {"lo": [19, 12, 25], "hi": [21, 14, 29]}

# (id, base, modification, field path that must start an error line, fragment of the reason)
BAD_MISSIONS: list[tuple[str, str, Callable[[dict[str, Any]], None], str, str]] = [
    # unknown keys
    ("unknown-top-level-key", "pipeline", put("colour", "yellow"), "colour",
     "Extra inputs are not permitted"),
    ("unknown-nested-key", "pipeline", put("vehicle.sensors", {"camera": {"zoom": 4}}),
     "vehicle.sensors.camera.zoom", "Extra inputs are not permitted"),
    ("missing-name", "pipeline", put("name"), "name", "Field required"),
    # wrong types and out-of-range values
    ("world-size-string", "pipeline", put("world.size", "big"), "world.size", "valid tuple"),
    ("world-size-float", "pipeline", put("world.size", [30.5, 30, 30]), "world.size[0]",
     "valid integer"),
    ("world-size-too-small", "pipeline", put("world.size", [1, 30, 30]), "world.size",
     "each side must be in [2, 500]"),
    ("start-heading-unknown", "pipeline", put("world.start_heading", "NE"),
     "world.start_heading", "Input should be 'N', 'E', 'S' or 'W'"),
    ("battery-negative", "pipeline", put("vehicle.battery_wh", -5), "vehicle.battery_wh",
     "greater than 0"),
    ("battery-zero", "pipeline", put("vehicle.battery_wh", 0), "vehicle.battery_wh",
     "greater than 0"),
    ("reserve-fraction-one", "pipeline", put("vehicle.reserve_fraction", 1.0),
     "vehicle.reserve_fraction", "less than 1"),
    ("detection-prob-above-one", "pipeline",
     put("vehicle.sensors", {"camera": {"detection_prob": 1.5}}),
     "vehicle.sensors.camera.detection_prob", "less than or equal to 1"),
    ("gamma-one", "pipeline", put("adapter.gamma", 1.0), "adapter.gamma",
     "less than or equal to 0.9999"),
    ("gamma-zero", "pipeline", put("adapter.gamma", 0), "adapter.gamma", "greater than 0"),
    ("algorithm-unknown", "pipeline", put("adapter.algorithm", "simulated_annealing"),
     "adapter.algorithm", "Input should be 'value_iteration'"),
    ("mission-type-unknown", "pipeline", put("mission.type", "survey"), "mission",
     "does not match any of the expected tags"),
    ("whale-speed-above-one", "whale", put("mission.whale.speed", 1.5), "mission.whale.speed",
     "less than or equal to 1"),
    # points outside the world
    ("start-outside", "pipeline", put("world.start", [2, 2, 30]), "world.start",
     "outside the world of size [30, 30, 30]"),
    ("pipeline-point-outside", "pipeline", put("mission.pipeline[2]", [20, 40, 27]),
     "mission.pipeline[2]", "outside the world"),
    ("current-lo-outside", "pipeline",
     put("currents", [{"lo": [-1, 2, 22], "hi": [14, 8, 29], "direction": "-x",
                       "strength": 1.0}]),
     "currents[0].lo", "outside the world"),
    ("event-obstacle-hi-outside", "pipeline",
     event(at_step=0, kind="obstacle_appears", obstacle={"lo": [19, 11, 26], "hi": [21, 12, 30]}),
     "events[0].obstacle.hi", "outside the world"),
    ("event-on-enter-outside", "pipeline",
     event(on_enter={"lo": [19, 12, 25], "hi": [31, 14, 29]}, kind="camera_fails"),
     "events[0].on_enter.hi", "outside the world"),
    ("whale-path-outside", "whale", put("mission.whale.path[1]", [40, 12, 10]),
     "mission.whale.path[1]", "outside the world"),
    ("area-outside", "whale", put("mission.area.hi", [28, 27, 35]), "mission.area.hi",
     "outside the world"),
    # pipeline geometry and boxes
    ("pipeline-leg-diagonal", "pipeline", put("mission.pipeline[1]", [20, 6, 27]),
     "mission.pipeline[1]", "axis-aligned"),
    ("pipeline-repeated-point", "pipeline", put("mission.pipeline[1]", [5, 5, 27]),
     "mission.pipeline[1]", "must change exactly one coordinate"),
    ("pipeline-one-point", "pipeline", put("mission.pipeline", [[5, 5, 27]]),
     "mission.pipeline", "at least 2 items"),
    ("box-lo-above-hi", "pipeline",
     put("world.obstacles", [{"lo": [10, 10, 20], "hi": [9, 12, 22]}]),
     "world.obstacles[0]", "must not exceed hi"),
    ("area-lo-above-hi", "whale", put("mission.area", {"lo": [5, 5, 5], "hi": [4, 5, 5]}),
     "mission.area", "must not exceed hi"),
    # checks added after review
    ("seed-negative", "pipeline", put("seed", -1), "seed", "greater than or equal to 0"),
    ("current-lo-above-hi", "pipeline",
     put("currents", [{"lo": [14, 8, 29], "hi": [10, 2, 22], "direction": "-x", "strength": 1}]),
     "currents[0]", "must not exceed hi"),
    ("coordinate-boolean", "pipeline", put("world.start", [True, 2, 0]), "world.start[0]",
     "valid integer"),
    ("capability-unknown", "pipeline",
     event(at_step=3, kind="capability_fails", capability="laser"), "events[0].capability",
     "no capability 'laser'"),
    ("to-index-beyond-pipeline", "pipeline",
     put("plan", [{"primitive": "trackPipeline", "to_index": 999}]), "plan[0].to_index",
     "not a pipeline cell index"),
    ("track-in-whale-mission", "whale", put("plan", [{"primitive": "trackPipeline"}]),
     "plan[0]", "does not belong in a whale_tracking mission"),
    ("whale-without-camera", "whale", put("vehicle.sensors", {"camera": None}),
     "vehicle.sensors.camera", "whale tracking needs a camera"),
    ("start-inside-obstacle", "pipeline",
     put("world.obstacles", [{"lo": [1, 1, 0], "hi": [3, 3, 1]}]), "world.start",
     "lies inside world.obstacles[0]"),
    ("plan-word-and-list-branch", "pipeline", put("plan", 7), "plan",
     "must be 'auto' or a list of primitives"),
    # events
    ("event-both-triggers", "pipeline",
     event(at_step=3, on_enter=ON_ENTER, kind="camera_fails"),
     "events[0]", "exactly one trigger: at_step or on_enter"),
    ("event-no-trigger", "pipeline", event(kind="camera_fails"), "events[0]",
     "exactly one trigger: at_step or on_enter"),
    ("event-kind-unknown", "pipeline", event(at_step=3, kind="meteor_strike"), "events[0]",
     "does not match any of the expected tags"),
    ("event-kind-missing", "pipeline", event(at_step=3), "events[0]",
     "Unable to extract tag using discriminator 'kind'"),
    ("battery-drop-above-capacity", "pipeline",
     event(at_step=3, kind="battery_drops", to_wh=2000),
     "events[0].to_wh", "exceeds the battery capacity 1500.0"),
    ("battery-drop-negative", "pipeline", event(at_step=3, kind="battery_drops", to_wh=-1),
     "events[0].to_wh", "greater than or equal to 0"),
    ("camera-fails-without-camera", "pipeline",
     both(put("vehicle.sensors", {"camera": None}), event(at_step=3, kind="camera_fails")),
     "events[0]", "vehicle.sensors.camera is not fitted"),
    ("sonar-fails-without-sonar", "pipeline",
     both(put("vehicle.sensors", {"imaging_sonar": None}), event(at_step=3, kind="sonar_fails")),
     "events[0]", "vehicle.sensors.imaging_sonar is not fitted"),
    ("capability-fails-unnamed", "pipeline", event(at_step=3, kind="capability_fails"),
     "events[0].capability", "needs the capability's name"),
    ("at-step-beyond-max-steps", "pipeline", event(at_step=300, kind="camera_fails"),
     "events[0].at_step", "not before max_steps (300)"),
    ("at-step-negative", "pipeline", event(at_step=-1, kind="camera_fails"),
     "events[0].at_step", "greater than or equal to 0"),
    ("current-direction-unknown", "pipeline",
     event(at_step=3, kind="current_appears",
           current={"lo": [0, 0, 0], "hi": [3, 3, 3], "direction": "north", "strength": 0.5}),
     "events[0].current.direction", "Input should be '+x'"),
    ("current-strength-above-one", "pipeline",
     put("currents", [{"lo": [0, 0, 0], "hi": [3, 3, 3], "direction": "+y", "strength": 2}]),
     "currents[0].strength", "less than or equal to 1"),
    # operator plans
    ("plan-primitive-unknown", "pipeline", put("plan", [{"primitive": "teleport"}]),
     "plan[0].primitive", "Input should be 'initializeVehicle'"),
    ("plan-word-unknown", "pipeline", put("plan", "manual"), "plan",
     "must be 'auto' or a list of primitives"),
    ("goto-missing-y", "pipeline",
     put("plan", [{"primitive": "depth", "z": 27}, {"primitive": "goto", "x": 5}]),
     "plan[1]", "goto needs the parameter 'y'"),
    ("hover-missing-steps", "pipeline", put("plan", [{"primitive": "hover"}]), "plan[0]",
     "hover needs the parameter 'steps'"),
    ("depth-outside", "pipeline", put("plan", [{"primitive": "depth", "z": 30}]), "plan[0].z",
     "30 is outside the world (size 30)"),
    ("primitive-unknown-parameter", "pipeline",
     put("plan", [{"primitive": "goto", "x": 5, "y": 5, "speed": 2}]),
     "plan[0].speed", "Extra inputs are not permitted"),
    # whale mission settings
    ("standoff-min-above-max", "whale", put("mission.standoff", [4, 2]), "mission.standoff",
     "the band must satisfy 1 <= min <= max < window (6) (got [4, 2])"),
    ("standoff-beyond-window", "whale", put("mission.standoff", [2, 6]), "mission.standoff",
     "the band must satisfy 1 <= min <= max < window (6) (got [2, 6])"),
    ("standoff-zero", "whale", put("mission.standoff", [0, 3]), "mission.standoff",
     "must satisfy 1 <= min"),
]


def _check_message(message: str, path: str, reason: str) -> None:
    lines = message.splitlines()
    hits = [line for line in lines if f": {path}: " in line]
    assert hits, f"no error line for field {path!r} in:\n{message}"
    assert any(reason in line for line in hits), f"{reason!r} not said of {path!r}:\n{message}"
    for noise in ("<class", "Traceback", "errors.pydantic.dev", "ValidationError", "Value error,"):
        assert noise not in message, f"{noise!r} in:\n{message}"


@pytest.mark.parametrize("base", sorted(BASES))
def test_the_bases_are_valid(base: str) -> None:
    mission = parse_mission(copy.deepcopy(BASES[base]), "base.yaml")
    assert mission.name == f"base-{base}"


@pytest.mark.parametrize(
    ("base", "modify", "path", "reason"),
    [pytest.param(b, m, p, r, id=i) for i, b, m, p, r in BAD_MISSIONS],
)
def test_a_bad_mission_names_the_field(
    base: str, modify: Callable[[dict[str, Any]], None], path: str, reason: str
) -> None:
    data = copy.deepcopy(BASES[base])
    modify(data)
    with pytest.raises(MissionError) as info:
        parse_mission(data, "bad.yaml")
    err = info.value
    assert isinstance(err, AuvplanError)
    assert isinstance(err, ValueError)
    message = str(err)
    assert all(line.startswith("bad.yaml: ") for line in message.splitlines()), message
    _check_message(message, path, reason)


def test_the_table_is_large_and_ids_are_unique() -> None:
    ids = [case[0] for case in BAD_MISSIONS]
    assert len(ids) >= 25
    assert len(set(ids)) == len(ids)


def test_every_problem_of_a_file_is_reported_at_once() -> None:
    data = copy.deepcopy(PIPELINE_BASE)
    data["world"]["start"] = [2, 2, 31]
    data["mission"]["pipeline"][2] = [20, 22, 40]
    with pytest.raises(MissionError) as info:
        parse_mission(data, "two.yaml")
    message = str(info.value)
    _check_message(message, "world.start", "outside the world")
    _check_message(message, "mission.pipeline[2]", "outside the world")


def test_the_offending_value_is_shown() -> None:
    data = copy.deepcopy(PIPELINE_BASE)
    data["adapter"]["gamma"] = 1.5
    with pytest.raises(MissionError, match=r"adapter\.gamma: .*\(got 1\.5\)"):
        parse_mission(data, "bad.yaml")


# --------------------------------------------------------------------- files and names
BAD_FILES: list[tuple[str, str, str]] = [
    # (id, YAML text, fragment of the message besides the file's path)
    ("yaml-syntax-error", "name: x\nworld: {size: [30, 30\nmission: 1\n",
     "invalid YAML at line 3"),
    ("yaml-bad-indent", "name: x\n  mission: y\n", "invalid YAML at line 2"),
    ("yaml-tab", "\tname: x\n", "invalid YAML at line 1"),
    ("yaml-list", "- name: x\n- name: y\n", "must be a mapping of fields, got a list"),
    ("yaml-scalar", "just a sentence\n", "must be a mapping of fields, got a single value"),
    ("unknown-key-in-file", "name: x\nmision: {type: pipeline_tracking}\n",
     "mision: Extra inputs are not permitted"),
    ("duplicate-key", "name: x\nseed: 1\nseed: 2\n", "key 'seed' is given twice"),
    ("empty-file", "", "the mission file is empty"),
]


@pytest.mark.parametrize(
    ("text", "fragment"), [pytest.param(t, f, id=i) for i, t, f in BAD_FILES]
)
def test_a_bad_file_says_where(tmp_path: Path, text: str, fragment: str) -> None:
    path = tmp_path / "my-mission.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(MissionError) as info:
        load_mission_file(path)
    message = str(info.value)
    assert isinstance(info.value, AuvplanError) and isinstance(info.value, ValueError)
    assert message.startswith(f"{path}: "), message
    assert fragment in message, message
    assert "<class" not in message and "Traceback" not in message


def test_a_missing_file_cannot_be_read(tmp_path: Path) -> None:
    path = tmp_path / "nowhere.yaml"
    with pytest.raises(MissionError, match="cannot read mission file") as info:
        load_mission_file(path)
    assert str(path) in str(info.value)
    assert "<class" not in str(info.value)


@pytest.mark.parametrize("name", ["pipeline-nomnal", "/no/such/dir/mission.yaml"])
def test_load_mission_rejects_an_unknown_name_or_path(name: str) -> None:
    with pytest.raises(MissionError) as info:
        load_mission(name)
    message = str(info.value)
    assert isinstance(info.value, AuvplanError) and isinstance(info.value, ValueError)
    assert f"'{name}'" in message
    assert "neither a bundled scenario" in message
    assert "pipeline-nominal" in message  # the list of names to choose from
    assert "<class" not in message


def test_load_mission_reads_a_file_by_path(tmp_path: Path) -> None:
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump(PIPELINE_BASE), encoding="utf-8")
    mission = load_mission(path)
    assert mission.name == "base-pipeline"
    assert mission.source == str(path)


# --------------------------------------------------------------------- bundled scenarios
SCENARIOS = sorted(bundled_scenarios())


def test_the_thesis_scenarios_are_bundled() -> None:
    assert {
        "pipeline-nominal",
        "pipeline-current",
        "pipeline-obstacle",
        "pipeline-camera-loss",
        "pipeline-sensor-loss",
        "whale-p100",
        "whale-p75",
        "whale-p50",
        "whale-p25",
    } <= set(SCENARIOS)


@pytest.mark.parametrize("name", SCENARIOS)
def test_a_bundled_scenario_loads_and_round_trips(name: str) -> None:
    mission = load_mission(name)
    spec = mission.spec
    assert spec.name == name  # the file's stem is its name
    assert spec.description.strip()
    assert MissionFile.model_validate(spec.model_dump()) == spec
    assert MissionFile.model_validate_json(spec.model_dump_json()) == spec
    assert parse_mission(spec.model_dump(mode="json"), name) == spec


@pytest.mark.parametrize("name", SCENARIOS)
def test_every_bundled_scenario_is_documented(name: str) -> None:
    text = (DOCS / "scenarios.md").read_text(encoding="utf-8")
    assert re.search(rf"^## `?{re.escape(name)}`?\s*$", text, re.MULTILINE), name


# --------------------------------------------------------------------- schema and defaults
def test_the_json_schema_has_the_top_level_properties() -> None:
    schema = MissionFile.model_json_schema()
    assert set(schema["properties"]) == {
        "name",
        "description",
        "seed",
        "max_steps",
        "world",
        "vehicle",
        "mission",
        "currents",
        "plan",
        "events",
        "adapter",
    }
    assert set(schema["required"]) == {"name", "mission"}
    assert schema["additionalProperties"] is False
    events = schema["properties"]["events"]["items"]
    assert events["discriminator"]["propertyName"] == "kind"
    assert set(events["discriminator"]["mapping"]) == {
        "current_appears",
        "obstacle_appears",
        "camera_fails",
        "sonar_fails",
        "capability_fails",
        "battery_drops",
    }


def test_pipeline_rewards_default_to_the_thesis_values() -> None:
    r = PipelineRewards()
    assert r.entrance == 10.0  # reaching the pipeline at its entrance point
    assert r.tracking == 1.0  # on the pipeline
    assert r.drift_1 == 0.5  # drifted one cell
    assert r.drift_2 == 0.25  # drifted two cells
    assert r.lost == -2.0  # beyond two cells: the camera cannot see it


def test_sonar_rewards_are_below_the_camera_ones() -> None:
    cam, sonar = PipelineRewards(), SonarRewards()
    assert sonar.tracking < cam.tracking
    assert sonar.tracking >= sonar.drift_1 >= sonar.drift_2 >= sonar.drift_3 > 0


def test_the_documented_example_is_a_valid_mission(tmp_path: Path) -> None:
    text = (DOCS / "missions.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```yaml\n(# my-mission\.yaml\n.*?)```", text, re.DOTALL)
    assert len(blocks) == 1, "docs/missions.md must hold one example starting '# my-mission.yaml'"
    path = tmp_path / "my-mission.yaml"
    path.write_text(blocks[0], encoding="utf-8")
    spec = load_mission_file(path)
    assert spec.mission.type == "pipeline_tracking"
    assert spec.events and isinstance(spec.plan, list)
