"""Mission files: every way a user can get one wrong is one clear MissionError.

Each bad file is a small modification of a valid base mission (or raw YAML text, for what
goes wrong before there is a dict). The message must name the field path (``world.start:``),
say why, and carry no Python noise. Also: the bundled scenarios load and round-trip, the JSON
Schema has the top-level properties, the pipeline rewards default to the thesis values, and
the example in docs/missions.md is a valid mission file.
"""

from __future__ import annotations

import copy
import json
import math
import re
import tracemalloc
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
# a pipeline of axis-aligned legs across a 500-cell world, 210 * 499 + 209 cells long
ZIGZAG = [[x, y, 27] for y in range(210) for x in ((0, 499) if y % 2 == 0 else (499, 0))]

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
    # every number finite and in a physical range; no boolean as a number
    ("drift-reward-nan", "pipeline", put("mission.rewards", {"drift_1": math.nan}),
     "mission.rewards.drift_1", "finite number"),
    ("battery-inf", "pipeline", put("vehicle.battery_wh", math.inf), "vehicle.battery_wh",
     "finite number"),
    ("battery-above-1e6", "pipeline", put("vehicle.battery_wh", 2e6), "vehicle.battery_wh",
     "less than or equal to 1000000"),
    ("thruster-power-huge", "pipeline", put("vehicle.energy", {"thruster_power_w": 1e9}),
     "vehicle.energy.thruster_power_w", "less than or equal to 100000"),
    ("hotel-power-minus-inf", "pipeline", put("vehicle.energy", {"hotel_power_w": -math.inf}),
     "vehicle.energy.hotel_power_w", "finite number"),
    ("step-seconds-a-day", "pipeline", put("vehicle.energy", {"step_seconds": 86400}),
     "vehicle.energy.step_seconds", "less than or equal to 3600"),
    ("reward-huge", "whale", put("mission.rewards", {"collision": -1e30}),
     "mission.rewards.collision", "greater than or equal to -1000000"),
    ("sonar-reward-nan", "pipeline", put("mission.sonar_rewards", {"tracking": math.nan}),
     "mission.sonar_rewards.tracking", "finite number"),
    ("max-iter-float-1e30", "pipeline", put("adapter.max_iter", 1e30), "adapter.max_iter",
     "valid integer"),
    ("max-iter-int-1e30", "pipeline", put("adapter.max_iter", 10**30), "adapter.max_iter",
     "less than or equal to 1000000"),
    ("learning-steps-1e30", "pipeline", put("adapter.learning_steps", 10**30),
     "adapter.learning_steps", "less than or equal to 1000000000"),
    ("planning-steps-1e30", "pipeline", put("adapter.planning_steps", 10**30),
     "adapter.planning_steps", "less than or equal to 1000"),
    ("planning-margin-1e30", "pipeline", put("adapter.planning_margin", 10**30),
     "adapter.planning_margin", "less than or equal to 500"),
    ("epsilon-unreachable", "pipeline", put("adapter.epsilon", 1e-300), "adapter.epsilon",
     "greater than or equal to 0.000000001"),
    ("max-steps-boolean", "pipeline", put("max_steps", True), "max_steps", "valid integer"),
    ("battery-boolean", "pipeline", put("vehicle.battery_wh", True), "vehicle.battery_wh",
     "valid number"),
    ("seed-huge", "pipeline", put("seed", 2**64), "seed", "less than or equal to 4294967295"),
    ("at-step-huge", "pipeline", event(at_step=10**12, kind="camera_fails"),
     "events[0].at_step", "less than or equal to 1000000"),
    ("to-index-huge", "pipeline", put("plan", [{"primitive": "trackPipeline", "to_index": 10**9}]),
     "plan[0].to_index", "less than or equal to 100000"),
    ("hover-steps-huge", "pipeline", put("plan", [{"primitive": "hover", "steps": 10**15}]),
     "plan[0].steps", "less than or equal to 1000000"),
    ("whale-start-step-huge", "whale", put("mission.whale.start_step", 10**12),
     "mission.whale.start_step", "less than or equal to 1000000"),
    ("wait-timeout-huge", "whale", put("mission.wait_timeout", 10**12), "mission.wait_timeout",
     "less than or equal to 1000000"),
    ("coordinate-huge", "pipeline", put("world.start", [2, 2, 10**20]), "world.start[2]",
     "less than or equal to 10000"),
    # strings and lists bounded
    ("name-too-long", "pipeline", put("name", "x" * 201), "name", "at most 200 characters"),
    ("description-too-long", "pipeline", put("description", "x" * 10_001), "description",
     "at most 10000 characters"),
    ("capability-name-too-long", "pipeline", put("vehicle.extra_capabilities", ["x" * 101]),
     "vehicle.extra_capabilities[0]", "at most 100 characters"),
    ("pipeline-too-many-points", "pipeline",
     put("mission.pipeline", [[5, 5, 27], [6, 5, 27]] * 5001), "mission.pipeline",
     "at most 10000 items"),
    ("plan-too-long", "pipeline", put("plan", [{"primitive": "alarm"}] * 10_001), "plan",
     "at most 10000 items"),
    ("obstacles-too-many-cells", "pipeline",
     both(put("world.size", [500, 500, 500]),
          put("world.obstacles", [{"lo": [0, 0, 28], "hi": [499, 499, 499]}])),
     "world.obstacles", "at most 200,000"),
    ("pipeline-too-many-cells", "pipeline",
     both(put("world.size", [500, 500, 30]), put("mission.pipeline", ZIGZAG)),
     "mission.pipeline", "at most 100,000"),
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


def test_a_quoted_value_is_cut_short() -> None:
    data = copy.deepcopy(PIPELINE_BASE)
    data["world"]["start_heading"] = "NE" * 100_000
    with pytest.raises(MissionError) as info:
        parse_mission(data, "bad.yaml")
    message = str(info.value)
    assert message.startswith("bad.yaml: world.start_heading: ")
    assert "…" in message and len(message) < 400, message


def test_the_list_of_problems_is_capped() -> None:
    data = copy.deepcopy(PIPELINE_BASE)
    data["mission"]["pipeline"] = [[99, 99, i] for i in range(500)]
    with pytest.raises(MissionError) as info:
        parse_mission(data, "bad.yaml")
    lines = str(info.value).splitlines()
    assert len(lines) == 21
    assert all(line.startswith("bad.yaml: ") for line in lines)
    assert lines[-1] == "bad.yaml: ... and 480 more problems"


def test_an_alias_bomb_of_a_few_hundred_bytes_stays_small(tmp_path: Path) -> None:
    path = tmp_path / "bomb.yaml"
    path.write_text(BILLION_LAUGHS, encoding="utf-8")
    assert path.stat().st_size < 1000
    tracemalloc.start()
    try:
        with pytest.raises(MissionError) as info:
            load_mission_file(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert len(str(info.value)) < 200
    assert peak < 20 * 2**20  # bytes: a memory bound, not a timing


def test_merge_keys_and_aliases_within_bounds_load(tmp_path: Path) -> None:
    text = yaml.safe_dump(PIPELINE_BASE) + (
        "currents:\n"
        "  - &c {lo: [0, 0, 0], hi: [3, 3, 3], direction: +x, strength: 0.5}\n"
        "  - {<<: *c, direction: -x}\n"
    )
    path = tmp_path / "merge.yaml"
    path.write_text(text, encoding="utf-8")
    spec = load_mission_file(path)
    assert [c.direction for c in spec.currents] == ["+x", "-x"]
    assert spec.currents[0].lo == spec.currents[1].lo


def _schemas(node: Any) -> list[dict[str, Any]]:
    """Every sub-schema of a JSON Schema."""
    if isinstance(node, list):
        return [s for item in node for s in _schemas(item)]
    if not isinstance(node, dict):
        return []
    return [node, *(s for value in node.values() for s in _schemas(value))]


def test_every_number_string_and_list_of_the_schema_is_bounded() -> None:
    unbounded = []
    for s in _schemas(MissionFile.model_json_schema()):
        kind = s.get("type")
        if kind in ("integer", "number"):
            bounded = {"minimum", "exclusiveMinimum"} & set(s) and {
                "maximum",
                "exclusiveMaximum",
            } & set(s)
        elif kind == "string":
            bounded = "maxLength" in s or "enum" in s or "const" in s
        else:
            bounded = kind != "array" or "maxItems" in s
        if not bounded:
            unbounded.append(s)
    assert not unbounded


def test_every_bounded_field_says_its_range() -> None:
    schema = MissionFile.model_json_schema()
    silent = []
    for model in [schema, *schema["$defs"].values()]:
        for name, prop in model.get("properties", {}).items():
            kinds = {s.get("type") for s in [prop, *prop.get("anyOf", [])]}
            if kinds & {"integer", "number"} and not re.search(
                r"[\[(].*, .*[\])]", prop.get("description", "")
            ):
                silent.append((model.get("title"), name))
    assert not silent


def test_the_schema_is_strict_json() -> None:
    json.dumps(MissionFile.model_json_schema(), allow_nan=False)


# --------------------------------------------------------------------- files and names
BILLION_LAUGHS = 'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n' + "".join(
    f"{c}: &{c} [*{p},*{p},*{p},*{p},*{p},*{p},*{p},*{p},*{p}]\n"
    for p, c in zip("abcdefgh", "bcdefghi", strict=True)
)

BAD_FILES: list[tuple[str, str | bytes, str]] = [
    # (id, YAML text or bytes, fragment of the message besides the file's path)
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
    ("only-comments", "# name: x\n", "the mission file is empty"),
    # hostile files
    ("billion-laughs", BILLION_LAUGHS, "line 6, column 8: aliases expand the file to more than"),
    ("recursive-alias", "name: &a [*a]\n", "line 1, column 11: the alias refers to the anchor"),
    ("deep-list", "name: " + "[" * 1000 + "]" * 1000 + "\n",
     "line 1, column 70: the file nests deeper than 64 levels"),
    ("deep-mapping", "name: " + "{a: " * 100 + "1" + "}" * 100 + "\n",
     "the file nests deeper than 64 levels"),
    ("deep-through-an-alias", "a: &a " + "[" * 60 + "]" * 60 + "\nname: [[[[[*a]]]]]\n",
     "line 2, column 12: the alias nests the file deeper than 64 levels"),
    ("too-many-values", "name: [" + ", ".join(["1"] * 100_001) + "]\n",
     "the file holds more than 100,000 values"),
    ("too-large", "name: '" + "x" * (1 << 20) + "'\n", "larger than 1,048,576 bytes"),
    ("not-utf8", b"name: caf\xe9\n", "line 1, column 10: the file is not UTF-8 text (byte 0xe9"),
    ("utf16", "name: x\n".encode("utf-16"), "line 1, column 1: the file is not UTF-8 text"),
    ("binary-garbage", bytes(range(256)) * 4, "the file is not UTF-8 text"),
    ("nul-byte", "name: x\x00\n", "invalid YAML at line 1, column 8: unacceptable character"),
    ("complex-key", "? [a, b]\n: 1\nname: x\n",
     "line 1, column 3: a key must be a name, not a list or a mapping"),
    ("int-key", "name: x\n1: 2\n", "line 2, column 1: key '1' reads as int 1, not as a name"),
    ("bool-key", "name: x\non: 2\n", "key 'on' reads as bool True, not as a name; quote it"),
    ("python-tag", "name: !!python/object/apply:os.system [echo]\n",
     "line 1, column 7: the tag !!python/object/apply:os.system is not allowed"),
    ("local-tag", "name: !mine x\n", "the tag !mine is not allowed"),
    ("integer-of-5000-digits", "name: x\nseed: " + "9" * 5000 + "\n",
     "line 2, column 7: an integer of 5,000 characters (at most 100)"),
    ("impossible-date", "name: x\nseed: 2024-02-30\n", "cannot read '2024-02-30' as !!timestamp"),
    ("bad-int-tag", "name: x\nseed: !!int many\n", "cannot read 'many' as !!int"),
    ("two-documents", "name: x\n---\nname: y\n", "invalid YAML at line 2"),
]


@pytest.mark.parametrize(
    ("text", "fragment"), [pytest.param(t, f, id=i) for i, t, f in BAD_FILES]
)
def test_a_bad_file_says_where(tmp_path: Path, text: str | bytes, fragment: str) -> None:
    path = tmp_path / "my-mission.yaml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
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
        "dynamics",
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
        "thruster_fails",
        "visibility_changes",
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
