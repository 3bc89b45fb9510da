"""Mission primitives (thesis 4.2, after JUNIOR 2014) and plans made of them.

A primitive is one instruction of a mission plan. It names the capabilities it needs (the
executive's capability check), its parameters, and either a fixed *expansion* (the simple
actions the mission adapter planned for it, with the cell and heading each should reach) or
a target that the executive steers to in closed loop.

| primitive | parameters | needs | effect |
| --- | --- | --- | --- |
| initializeVehicle |  |  | power on: mode initialized |
| heading | heading | thrusters, imu | turn to a compass heading |
| depth | z | thrusters, pressure_sensor | climb or dive to depth z |
| goto | x, y | thrusters, imu | go to <x, y> at this depth |
| trackPipeline | to (cell) or to_index; sensor | thrusters, imu, the sensor | follow the pipeline |
| waitForTarget | steps (timeout) | camera | hold until the whale is seen |
| followTarget |  | thrusters, imu, camera | follow the whale |
| hover | steps | thrusters | hold station |
| surface |  | thrusters, pressure_sensor | climb to z = 0 |
| emergencySurface |  | (none: it must always run) | climb to z = 0, end mission |
| stopVehicle |  |  | stop: mode stopped |
| alarm |  |  | report failed capabilities |
"""

from __future__ import annotations

from dataclasses import dataclass, field

from auvplan.world.grid import HEADING_NAMES, HEADING_VECTORS, Cell, SimpleAction

NEEDS: dict[str, tuple[str, ...]] = {
    "initializeVehicle": (),
    "heading": ("thrusters", "imu"),
    "depth": ("thrusters", "pressure_sensor"),
    "goto": ("thrusters", "imu"),
    "trackPipeline": ("thrusters", "imu"),
    "waitForTarget": ("camera",),
    "followTarget": ("thrusters", "imu", "camera"),
    "hover": ("thrusters",),
    "surface": ("thrusters", "pressure_sensor"),
    "emergencySurface": (),
    "stopVehicle": (),
    "alarm": (),
}


@dataclass(frozen=True)
class PlannedStep:
    """One simple action and the state the plan expects it to reach."""

    action: int
    cell: Cell
    heading: int


@dataclass
class Primitive:
    """One instruction of a plan; `steps` is its planned expansion, if the adapter made one."""

    name: str
    params: dict[str, object] = field(default_factory=dict)
    steps: list[PlannedStep] | None = None
    sensor: str | None = None
    closed_loop: bool = False  # steer to `to` step by step (no expansion to compare against)

    @property
    def needs(self) -> tuple[str, ...]:
        base = NEEDS[self.name]
        return base + ((self.sensor,) if self.sensor else ())

    @property
    def target(self) -> Cell | None:
        t = self.params.get("to")
        return t if isinstance(t, tuple) else None

    def describe(self) -> str:
        args = ", ".join(f"{k}={_fmt(v)}" for k, v in self.params.items() if v is not None)
        if self.sensor:
            args = f"{args}, sensor={self.sensor}" if args else f"sensor={self.sensor}"
        return f"{self.name}({args})"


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


# --------------------------------------------------------------- closed-loop steering
def steer(cell: Cell, heading: int, target: Cell) -> int | None:
    """The next simple action that brings the vehicle toward `target`, or None if there.

    Vertical first when the target is shallower (surfacing is the safe direction), then the
    horizontal axis with the larger gap: turn to face it, then move forward.
    """
    dz = target[2] - cell[2]
    if dz < 0:
        return int(SimpleAction.UP)
    dx, dy = target[0] - cell[0], target[1] - cell[1]
    if dx == 0 and dy == 0:
        return int(SimpleAction.DOWN) if dz > 0 else None
    if abs(dx) >= abs(dy):
        want = (1 if dx > 0 else -1, 0)
    else:
        want = (0, 1 if dy > 0 else -1)
    want_h = next(h for h in range(4) if tuple(HEADING_VECTORS[h][:2]) == want)
    if want_h == heading:
        return int(SimpleAction.FORWARD)
    if want_h == (heading + 2) % 4:
        return int(SimpleAction.BACKWARD)
    return int(SimpleAction.TURN_RIGHT if want_h == (heading + 1) % 4 else SimpleAction.TURN_LEFT)


def steer_heading(heading: int, target_heading: int) -> int | None:
    if heading == target_heading:
        return None
    return int(
        SimpleAction.TURN_RIGHT if target_heading == (heading + 1) % 4 else SimpleAction.TURN_LEFT
    )


def heading_name(h: int) -> str:
    return HEADING_NAMES[h]
