"""The execution layer's design (issue 9): primitives as objects in a registry, mission kinds
as task objects, one world stepper, and the run log's adapter calls and round trip."""

from __future__ import annotations

import ast
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar, get_args

import numpy as np
import pytest

from auvplan.adapter.adapter import MissionAdapter
from auvplan.errors import AuvplanError
from auvplan.executive import Executive
from auvplan.mission.mission import Mission, load_mission
from auvplan.mission.primitives import (
    PRIMITIVES,
    Context,
    Decision,
    Plan,
    PlannedStep,
    Primitive,
    make_primitive,
    primitive_class,
)
from auvplan.mission.schema import PipelineMission, PrimitiveSpec, WhaleMission, parse_mission
from auvplan.sim.log import RunLog
from auvplan.sim.runner import run_mission
from auvplan.sim.stepper import WorldStepper
from auvplan.tasks import TASKS
from auvplan.vehicle import VehicleState
from auvplan.world.grid import SimpleAction

SRC = Path(__file__).resolve().parents[1] / "src" / "auvplan"
_RUNS: dict[str, RunLog] = {}


def run(name: str) -> RunLog:
    if name not in _RUNS:
        _RUNS[name] = run_mission(load_mission(name))
    return _RUNS[name]


# ------------------------------------------------------------------ primitives
def test_the_registry_holds_every_primitive_of_the_mission_file() -> None:
    names = PrimitiveSpec.model_json_schema()["properties"]["primitive"]["enum"]
    assert names == list(PRIMITIVES)
    assert len(names) == 13
    for name, cls in PRIMITIVES.items():
        assert cls.name == name and issubclass(cls, Primitive)
        module = cls.__module__.rsplit(".", 1)[-1]
        assert (SRC / "mission" / "primitives" / f"{module}.py").exists()


def test_make_primitive_builds_typed_primitives_and_names_bad_parameters() -> None:
    goto = make_primitive("goto", {"x": 3, "y": 2})
    assert goto.describe() == "goto(x=3, y=2)" and goto.params == {"x": 3, "y": 2}
    assert goto.needs == ("thrusters", "imu")
    track = make_primitive("trackPipeline", {"to": (8, 22, 27)}, [], "imaging_sonar")
    assert track.describe() == "trackPipeline(to=(8, 22, 27), sensor=imaging_sonar)"
    assert track.needs == ("thrusters", "imu", "imaging_sonar")
    hover = make_primitive("hover", {"steps": 4})
    assert hover.describe() == "hover(steps=4)"
    depth = make_primitive("depth")
    depth.params = {"z": 5}  # how the adapter names a primitive's end
    assert depth.describe() == "depth(z=5)"
    with pytest.raises(AuvplanError, match=r"goto: unknown parameter 'z' .*x, y, to"):
        make_primitive("goto", {"z": 1})
    with pytest.raises(AuvplanError, match="unknown primitive 'teleport'"):
        primitive_class("teleport")


def test_an_operator_plan_is_built_through_the_registry() -> None:
    base = load_mission("pipeline-nominal").spec.model_dump(mode="json")
    base["plan"] = [
        {"primitive": "depth", "z": 27},
        {"primitive": "heading", "heading": "N"},
        {"primitive": "trackPipeline", "to_index": 3},
        {"primitive": "hover", "steps": 2},
        {"primitive": "alarm"},
        {"primitive": "surface"},
    ]
    mission = Mission(parse_mission(base, "plan"), "plan")
    plan = mission.operator_plan()
    assert plan is not None
    assert [type(p) for p in plan.primitives] == [
        PRIMITIVES[n] for n in ("depth", "heading", "trackPipeline", "hover", "alarm", "surface")
    ]
    assert plan.describe() == [
        "depth(z=27)",
        "heading(heading=N)",
        "trackPipeline(to_index=3, sensor=camera)",
        "hover(steps=2)",
        "alarm()",
        "surface()",
    ]


def test_a_parameter_the_primitive_does_not_take_is_named() -> None:
    base = load_mission("pipeline-nominal").spec.model_dump(mode="json")
    base["plan"] = [
        {"primitive": "goto", "x": 5, "y": 5, "z": 3},
        {"primitive": "alarm", "steps": 3},
        {"primitive": "trackPipeline", "to_index": 2, "sensor": "imaging_sonar"},
    ]
    with pytest.raises(AuvplanError) as info:
        parse_mission(base, "m.yaml")
    lines = str(info.value).splitlines()
    assert lines == [
        "m.yaml: plan[0].z: goto takes no parameter 'z' (it takes x, y)",
        "m.yaml: plan[1].steps: alarm takes no parameter 'steps' (it takes no parameters)",
    ]


def _names_compared(path: Path) -> list[str]:
    """String constants that name a primitive or a mission kind, compared in `path`."""
    names = set(PRIMITIVES) | set(TASKS)
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Compare):
            for side in [node.left, *node.comparators]:
                for leaf in ast.walk(side):
                    if isinstance(leaf, ast.Constant) and leaf.value in names:
                        found.append(leaf.value)
    return found


@pytest.mark.parametrize("module", ["executive.py", "sim/runner.py"])
def test_the_executive_and_the_simulator_branch_on_no_primitive_or_mission_kind(
    module: str,
) -> None:
    assert _names_compared(SRC / module) == []


@dataclass(kw_only=True)
class Spin(Primitive):
    """A primitive the executive has never heard of: turn right `turns` times."""

    name: ClassVar[str] = "spin"
    base_needs: ClassVar[tuple[str, ...]] = ("thrusters",)
    turns: int | None = None
    _done: int = field(default=0, init=False, compare=False)

    def start(self, vehicle: VehicleState, ctx: Context) -> None:
        self._done = 0

    def done(self, vehicle: VehicleState, ctx: Context) -> bool:
        return self._done >= int(self.turns or 0)

    def step(self, vehicle: VehicleState, ctx: Context) -> Decision:
        self._done += 1
        return Decision(int(SimpleAction.TURN_RIGHT), self.describe())


def test_a_new_primitive_runs_without_a_change_to_the_executive() -> None:
    mission = load_mission("pipeline-nominal")
    adapter = MissionAdapter(mission, seed=0)
    ex = Executive(mission, adapter, replan=True)
    vehicle, model = mission.new_vehicle(), mission.new_world_model()
    stepper = WorldStepper.for_mission(mission)
    dive = make_primitive("depth", {"z": 3})
    ex.set_plan(Plan([dive, Spin(turns=3), make_primitive("surface")]), vehicle)
    rng = np.random.default_rng(0)
    actions = []
    for step in range(200):
        decision = ex.decide(vehicle, model, step)
        if decision.end:
            break
        assert decision.action is not None
        actions.append((decision.primitive, decision.action))
        done = stepper.move(vehicle, decision.action, step, rng, decision.expected)
        ex.monitor(decision, done, vehicle, model)
    turns = [a for p, a in actions if p == "spin(turns=3)"]
    assert turns == [int(SimpleAction.TURN_RIGHT)] * 3
    assert vehicle.cell[2] == 0, "then the vehicle surfaced"
    assert [p for p, _ in actions][-1] == "surface()"


# ------------------------------------------------------------------ tasks
def test_every_mission_kind_has_a_task() -> None:
    kinds = {
        get_args(m.model_fields["type"].annotation)[0] for m in (PipelineMission, WhaleMission)
    }
    assert kinds == set(TASKS)
    for kind, cls in TASKS.items():
        assert cls.kind == kind


def test_the_pipeline_task_owns_its_phase_and_summary() -> None:
    log = run("pipeline-current")
    assert log.pipeline is not None and log.pipeline["reached_end"]
    phases = [r.phase for r in log.step_records]
    assert phases[0] == 0 and phases[-1] == log.pipeline["legs"] + 1
    assert phases == sorted(phases)


def test_the_whale_task_records_its_first_policy_as_the_initial_call() -> None:
    log = run("whale-p50")
    assert log.whale is not None and log.whale["first_perceived_step"] is not None
    kinds = [r.kind for r in log.adapter_calls]
    assert kinds[0] == "initial" and set(kinds[1:]) <= {"replan"}
    assert log.adapter_calls[0].step >= log.whale["first_perceived_step"]
    assert log.replans == log.adapter_calls[1:]


def test_the_pipeline_task_records_the_initial_plan_and_the_replans() -> None:
    log = run("pipeline-current")
    assert log.adapter_calls[0].kind == "initial" and log.adapter_calls[0].cause == "initial plan"
    assert log.replans and all(r.kind == "replan" for r in log.replans)
    assert len(log.replans) == len(log.adapter_calls) - 1
    data = log.to_dict()
    assert data["replans"] == [r for r in data["adapter_calls"] if r["kind"] == "replan"]


# ------------------------------------------------------------------ the run log
@pytest.mark.parametrize("name", ["pipeline-current", "whale-p50", "whale-p25-belief"])
def test_the_run_log_round_trips_through_json(name: str) -> None:
    data = json.loads(json.dumps(run(name).to_dict()))
    back = RunLog.from_dict(data)
    assert json.loads(json.dumps(back.to_dict())) == data
    assert back.adapter_calls == run(name).adapter_calls


def test_an_older_log_without_adapter_calls_still_loads() -> None:
    data = run("pipeline-current").to_dict()
    calls = data.pop("adapter_calls")
    for r in calls:
        r.pop("kind")
    data["replans"] = calls  # the old format: every call, the initial plan first
    back = RunLog.from_dict(data)
    assert [r.kind for r in back.adapter_calls] == ["initial"] + ["replan"] * (len(calls) - 1)


def test_replans_that_disagree_with_the_adapter_calls_are_refused() -> None:
    data = run("pipeline-current").to_dict()
    data["replans"] = data["replans"][1:]
    with pytest.raises(AuvplanError, match="field 'replans'"):
        RunLog.from_dict(data)
    data = run("pipeline-current").to_dict()
    data["adapter_calls"][0]["kind"] = "first"
    with pytest.raises(AuvplanError, match="kind must be initial or replan"):
        RunLog.from_dict(data)


@pytest.mark.parametrize("name", ["pipeline-current", "whale-p50"])
def test_a_saved_log_redraws_its_figure_and_its_report(name: str, tmp_path: Path) -> None:
    from auvplan.report.figures import plot_run
    from auvplan.report.html import render_html

    log = run(name)
    saved = tmp_path / "run.json"
    saved.write_text(json.dumps(log.to_dict()))
    back = RunLog.from_dict(json.loads(saved.read_text()))
    assert render_html(back, title=name) == render_html(log, title=name)
    png = plot_run(back, tmp_path / "run.png", title=name)
    assert Path(png).stat().st_size > 10_000


# ------------------------------------------------------------------ one stepper
def test_the_simulator_and_the_environments_step_through_one_function() -> None:
    for path in ("sim/runner.py", "gym/pipeline_env.py", "gym/whale_env.py"):
        text = (SRC / path).read_text()
        assert "truth.move(" not in text and "step_energy(" not in text, path
    assert "WorldStepper" in (SRC / "sim/runner.py").read_text()
    assert "WorldStepper" in (SRC / "gym/pipeline_env.py").read_text()


def test_the_stepper_moves_pays_and_fires_events() -> None:
    mission = load_mission("pipeline-current")
    stepper = WorldStepper.for_mission(mission)
    vehicle = mission.new_vehicle()
    battery = vehicle.battery_wh
    out = stepper.move(vehicle, int(SimpleAction.FORWARD), 0, np.random.default_rng(1))
    assert vehicle.cell == out.move.cell and out.origin == mission.spec.world.start
    assert vehicle.battery_wh == pytest.approx(battery - out.energy_wh)
    assert out.energy_wh > 0
    fired = [e.kind for step in range(200) for e in stepper.fire_events(step, vehicle)]
    assert fired == [e.kind for e in mission.spec.events if e.at_step is not None][: len(fired)]
    assert stepper.fire_events(0, vehicle) == [], "an event fires once"


def test_planned_step_is_a_value() -> None:
    assert PlannedStep(0, (1, 2, 3), 1) == PlannedStep(0, (1, 2, 3), 1)
