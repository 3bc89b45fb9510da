"""What every primitive is, and what the executive gives it while it runs.

A primitive is an object: its class names the primitive (`name`), its parameters (typed
dataclass fields), the capabilities it needs (`base_needs`, plus its `sensor`), the
parameters an operator must give (`required`) and the mission kinds it belongs to
(`missions`). The executive runs every primitive through one protocol:

``check(vehicle, ctx)``
    the capability check before it starts: None when it may run, else the reason;
``start(vehicle, ctx)``
    begin (an instant primitive does all it does here);
``done(vehicle, ctx)``
    has it achieved what it is for? Asked before every step;
``step(vehicle, ctx)``
    the next simple action (a :class:`Decision`, with the state the plan expects it to
    reach, if any). An action of None means the primitive failed; it has then told the
    context why (``ctx.fail``).

Between steps the executive may also ask for ``battery_short`` (the battery part of the
capability check for the rest of a running primitive), ``remaining`` (the planned steps
still ahead, for the obstacle check) and tell it ``on_deviation`` (the status monitor saw
the vehicle miss the planned state, with no replanner to call).

The context (:class:`Context`) is what a primitive may use of the world around it: the
mission, the world model, the step, the target tracker, the surfacing guidance, and a few
requests to the executive. Primitives never import the executive, the adapter or the
simulator.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, ClassVar, Protocol

import numpy as np

from auvplan.errors import AuvplanError
from auvplan.vehicle import Mode, VehicleState
from auvplan.world.grid import Cell
from auvplan.world.model import WorldModel

if TYPE_CHECKING:
    from auvplan.mission.mission import Mission
    from auvplan.mission.schema import PrimitiveSpec


@dataclass(frozen=True)
class PlannedStep:
    """One simple action and the state the plan expects it to reach."""

    action: int
    cell: Cell
    heading: int


@dataclass
class Decision:
    """What the executive wants done this step: an action, or the end of the mission."""

    action: int | None
    primitive: str
    expected: PlannedStep | None = None
    end: bool = False


class Guidance(Protocol):
    """The surfacing guidance's answer: the next action, or why there is none."""

    @property
    def action(self) -> int | None: ...
    @property
    def reason(self) -> str: ...


class SurfacingGuide(Protocol):
    """The way up (control/surfacing.py SurfaceGuide)."""

    def action(self, model: WorldModel, cell: Cell, heading: int) -> Guidance: ...


class TargetTracker(Protocol):
    """waitForTarget and followTarget's tracker (following.py, trackers.py)."""

    failure: str | None

    def wait(self, prim: Primitive, model: WorldModel, taken: int) -> Decision | None: ...
    def follow(
        self, prim: Primitive, vehicle: VehicleState, model: WorldModel, step: int
    ) -> Decision | None: ...


class Context(Protocol):
    """What a running primitive may see and ask of the executive."""

    @property
    def mission(self) -> Mission: ...
    @property
    def model(self) -> WorldModel: ...
    @property
    def step(self) -> int: ...
    @property
    def tracker(self) -> TargetTracker | None: ...
    @property
    def surfacing(self) -> SurfacingGuide: ...

    def fail(self, cause: str, final: bool = False) -> None:
        """The primitive cannot go on: `cause` is the reason. `final`: nothing can still
        achieve the mission (the mission ends as failed and the vehicle surfaces), rather
        than a cause to replan."""

    def note(self, text: str) -> None:
        """A message for the run log (an alarm)."""

    def stop_plan(self) -> None:
        """End the plan after the running primitive."""

    def avoid_target(self, vehicle: VehicleState, action: int) -> int:
        """`action`, or a move away from the tracked target if it would come too near."""


BASE_FIELDS = ("steps", "sensor", "closed_loop")


@dataclass(kw_only=True)
class Primitive:
    """One instruction of a plan; `steps` is its planned expansion, if the adapter made one.

    Subclasses declare their parameters as dataclass fields (None: not given) and their
    run state as fields with ``init=False, compare=False``.
    """

    name: ClassVar[str] = ""
    base_needs: ClassVar[tuple[str, ...]] = ()
    required: ClassVar[tuple[str, ...]] = ()
    """The parameters an operator's plan must give."""
    missions: ClassVar[tuple[str, ...]] = ()
    """The mission kinds it belongs in; () for any."""
    runs_when_off: ClassVar[bool] = False
    """Whether it may run before initializeVehicle."""

    steps: list[PlannedStep] | None = None
    sensor: str | None = None
    closed_loop: bool = False  # steer to `to` step by step (no expansion to compare against)

    # ------------------------------------------------------------------ description
    @classmethod
    def _param_fields(cls) -> dict[str, str]:
        """{parameter name: attribute}, in the order `describe` prints them."""
        return {
            f.metadata.get("param", f.name): f.name
            for f in fields(cls)
            if f.init and f.name not in BASE_FIELDS
        }

    @classmethod
    def param_names(cls) -> tuple[str, ...]:
        """The primitive's own parameters, as a mission file names them."""
        return tuple(cls._param_fields())

    @property
    def params(self) -> dict[str, Any]:
        """The parameters given (None: not given, left out)."""
        values = ((k, getattr(self, a)) for k, a in self._param_fields().items())
        return {k: v for k, v in values if v is not None}

    @params.setter
    def params(self, values: dict[str, Any]) -> None:
        """Set every parameter: those in `values`, the others back to None."""
        check_params(type(self), values)
        for k, a in self._param_fields().items():
            setattr(self, a, values.get(k))

    @property
    def needs(self) -> tuple[str, ...]:
        return self.base_needs + ((self.sensor,) if self.sensor else ())

    @property
    def target(self) -> Cell | None:
        t = getattr(self, "to", None)
        return t if isinstance(t, tuple) else None

    def describe(self) -> str:
        args = ", ".join(f"{k}={_fmt(v)}" for k, v in self.params.items())
        if self.sensor:
            args = f"{args}, sensor={self.sensor}" if args else f"sensor={self.sensor}"
        return f"{self.name}({args})"

    @classmethod
    def from_spec(cls, spec: PrimitiveSpec) -> Primitive:
        """The primitive of one entry of an operator's plan (mission/schema.py)."""
        prim = cls(sensor=spec.sensor)
        prim.params = {k: getattr(spec, k, None) for k in cls.param_names()}
        return prim

    # ------------------------------------------------------------------ the protocol
    def check(self, vehicle: VehicleState, ctx: Context) -> str | None:
        """The capability check of figure 4.4: the capabilities it needs, the vehicle
        initialized, and the battery to do it and still surface with the reserve."""
        missing = [c for c in self.needs if not vehicle.has(c)]
        if missing:
            return f"capability check failed for {self.describe()}: {vehicle.failed_text(missing)}"
        if not self.runs_when_off and vehicle.mode == Mode.OFF:
            return f"capability check failed for {self.describe()}: vehicle not initialized"
        return self.energy_problem(vehicle, ctx)

    def energy_problem(self, vehicle: VehicleState, ctx: Context) -> str | None:
        """Does the battery cover the primitive's steps, the way up and the reserve?"""
        steps = self.energy_steps(vehicle, ctx.mission)
        need = energy_need(steps, vehicle, ctx.mission)
        if need > vehicle.battery_wh:
            return (
                f"capability check failed for {self.describe()}: needs {need:.1f} Wh with "
                f"surfacing and reserve, {vehicle.battery_wh:.1f} Wh left"
            )
        return None

    def energy_steps(self, vehicle: VehicleState, mission: Mission) -> list[PlannedStep]:
        """The steps the energy check counts: the planned expansion, if any."""
        return list(self.steps) if self.steps is not None else []

    def start(self, vehicle: VehicleState, ctx: Context) -> None:
        """Begin; the default has nothing to prepare."""

    def done(self, vehicle: VehicleState, ctx: Context) -> bool:
        """Has the primitive achieved its purpose? The default: at once (instant)."""
        return True

    def step(self, vehicle: VehicleState, ctx: Context) -> Decision:
        """The next simple action; asked only while `done` is False."""
        raise NotImplementedError(f"{self.name} has no steps")

    def battery_short(self, vehicle: VehicleState, ctx: Context) -> str | None:
        """The battery part of the capability check for the rest of a running primitive."""
        return None

    def remaining(self) -> list[PlannedStep]:
        """The planned steps still ahead of a running primitive."""
        return []

    def on_deviation(self) -> None:
        """The vehicle missed the planned state and no replanner will be called."""

    def inspects(self) -> str | None:
        """The sensor this primitive images the pipeline with, if it inspects it."""
        return None


def check_params(cls: type[Primitive], values: dict[str, Any]) -> None:
    """Raise AuvplanError, naming the primitive, for a parameter it does not take."""
    unknown = sorted(set(values) - set(cls.param_names()))
    if unknown:
        takes = ", ".join(cls.param_names()) or "no parameters"
        raise AuvplanError(f"{cls.name}: unknown parameter {unknown[0]!r} (it takes: {takes})")


def energy_need(steps: list[PlannedStep], vehicle: VehicleState, mission: Mission) -> float:
    """Energy of `steps` from the vehicle's heading in still water, plus the way up from
    their last depth and the mission's reserve (Wh). A forward step costs what the adapter
    plans it with at the vehicle's speed factor f (adapter/pipeline.py's E_f: its hotel
    load over Δt / f after a thruster loss)."""
    from auvplan.adapter.pipeline import move_energy

    need = mission.reserve_wh
    if steps:
        heads = [vehicle.heading] + [s.heading for s in steps[:-1]]
        actions = np.array([s.action for s in steps])
        f = vehicle.speed_factor
        need += float(move_energy(mission.energy, actions, np.array(heads), speed_factor=f).sum())
    end_depth = steps[-1].cell[2] if steps else vehicle.cell[2]
    return need + mission.energy.surface_energy(end_depth)


def _fmt(v: object) -> str:
    if isinstance(v, tuple):
        return "(" + ", ".join(str(x) for x in v) + ")"
    return str(v)


@dataclass
class Plan:
    """A mission plan: primitives in execution order, and who made it."""

    primitives: list[Primitive]
    source: str = "operator"

    def describe(self) -> list[str]:
        return [p.describe() for p in self.primitives]

    @property
    def n_steps(self) -> int:
        return sum(len(p.steps or ()) for p in self.primitives)
