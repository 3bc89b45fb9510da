"""``thruster_fails``: a thruster loses part or all of its thrust (a fouled propeller, a
failed motor), as labs test it (SUAVE).

Fields: ``thruster``, a name of the dynamics spec's thrusters (``port``, ``starboard``,
``vertical_fore``, ``vertical_aft``, ``lateral`` by default) or its index; ``remaining``,
the fraction of its thrust it still gives, in [0, 1) (0: lost). Several events compose:
each thruster keeps the smallest fraction any of them left it.

The effect
----------
* the truth: the thruster's true health h_i becomes ``remaining``
  (``WorldTruth.thruster_health``; continuous: ``VehicleModel.set_health``);
* what the vehicle believes, at once: a thruster's own current sensor reports the loss
  the moment it happens, so the believed health is the true one
  (``VehicleState.thruster_health``; continuous: the autopilot's ``set_health``
  reallocates over the thrusters left and narrows every loop's saturation);
* the speeds it can plan with: ``max_speed(spec, h)`` (auvplan.dynamics); the *speed
  factor* f = min(1, surge_ms(h) / v_cruise), v_cruise the LOS cruise speed the
  manoeuvres fly a cell with (``vehicle.controllers.los.cruise_speed_ms``, 0.6 m/s) is
  ``VehicleState.speed_factor``. In continuous mode a forward move then lasts Δt / f
  (sim/continuous.py) at the speed left; on the grid it still reaches its cell in one
  step, which lasts Δt / f and pays E_f, the planner's slowed move (sim/stepper.py);
* holding depth and heading (``holdable``): the thrusters can still hold the mission's
  depth and heading while
      heave_up_ms(h) >= HOLD_HEAVE_MS and heave_down_ms(h) >= HOLD_HEAVE_MS  (depth),
      yaw_rate_rads(h) >= HOLD_YAW_RATE_RADS                                 (heading),
      surge_ms(h) >= MIN_SURGE_MS                                            (transit),
  i.e. 0.1 m/s of heave either way (a 5 m cell in 50 s), 0.1 rad/s of yaw (a quarter turn
  in 16 s) and 0.05 m/s ahead. Below any of them the ``thrusters`` capability fails (with
  a note naming the thruster and the bound missed), the executive's capability check
  finds it, the adapter has no plan without thrusters, and the vehicle makes an emergency
  surface on what thrust is left. With the default layout a lost longitudinal thruster
  leaves no surge and no yaw (docs/dynamics.md), so it is the surfacing case; the same
  rule holds in grid mode.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import Field

from auvplan.mission.events.base import EventEffect, EventSpec, EventWorld, Inside
from auvplan.mission.fields import Int, Real

if TYPE_CHECKING:
    from auvplan.dynamics import DynamicsSpec, MaxSpeeds
    from auvplan.mission.mission import Mission
    from auvplan.mission.schema import MissionFile

HOLD_HEAVE_MS = 0.1  # m/s either way: below it depth cannot be held
HOLD_YAW_RATE_RADS = 0.1  # rad/s: below it heading cannot be held
MIN_SURGE_MS = 0.05  # m/s: below it the vehicle cannot transit

ThrusterName = Annotated[str, Field(min_length=1, max_length=64)]
ThrusterIndex = Annotated[Int, Field(ge=0, le=31)]


def _dynamics(m: MissionFile) -> DynamicsSpec:
    from auvplan.dynamics import DynamicsSpec

    return m.vehicle.dynamics or DynamicsSpec()


class ThrusterFails(EventSpec):
    kind: Literal["thruster_fails"]
    thruster: ThrusterName | ThrusterIndex = Field(
        description="a thruster of vehicle.dynamics.thrusters: its name (1 to 64 "
        "characters) or its index, an int in [0, 31] below the number of thrusters"
    )
    remaining: Real = Field(
        default=0.0,
        ge=0.0,
        lt=1.0,
        description="the fraction of its thrust it still gives; in [0, 1) (0: lost)",
    )

    def index_in(self, dyn: DynamicsSpec) -> int | None:
        """The thruster's index in `dyn`, None when it has no such thruster."""
        names = [t.name for t in dyn.thrusters]
        if isinstance(self.thruster, str):
            return names.index(self.thruster) if self.thruster in names else None
        return self.thruster if self.thruster < len(names) else None

    def check(self, where: str, m: MissionFile, inside: Inside, problems: list[str]) -> None:
        dyn = _dynamics(m)
        if self.index_in(dyn) is None:
            names = ", ".join(t.name for t in dyn.thrusters)
            problems.append(
                f"{where}.thruster: the vehicle has no thruster {self.thruster!r} "
                f"(it has: {names}; or an index in [0, {dyn.n_thrusters - 1}])"
            )

    def apply(self, world: EventWorld) -> EventEffect:
        """{thruster, index, remaining, health, max_speeds, speed_factor, holdable}."""
        from auvplan.dynamics import max_speed

        dyn = _dynamics(world.mission.spec)
        i = self.index_in(dyn)
        assert i is not None  # validated
        name = dyn.thrusters[i].name
        truth, vehicle = world.truth, world.vehicle
        health = list(truth.thruster_health or [1.0] * dyn.n_thrusters)
        health[i] = min(health[i], float(self.remaining))
        truth.thruster_health = tuple(health)
        vehicle.thruster_health = tuple(health)  # its current sensor reports it at once
        speeds = max_speed(dyn, health)
        factor = speed_factor(speeds, world.mission)
        vehicle.speed_factor = factor
        missed = unholdable(speeds)
        if missed:
            vehicle.capabilities["thrusters"] = False
            vehicle.failure_notes["thrusters"] = (
                f"{name} thruster at {self.remaining:.0%} of its thrust: {'; '.join(missed)}"
            )
        detail = (
            f"{name} thruster at {self.remaining:.0%} of its thrust; top surge "
            f"{speeds.surge_ms:.2f} m/s, speed factor {factor:.2f}"
            + (f"; {'; '.join(missed)}: thrusters failed" if missed else "")
        )
        data: dict[str, Any] = {
            "thruster": name,
            "index": i,
            "remaining": float(self.remaining),
            "health": [round(h, 6) for h in health],
            "max_speeds": speeds_fields(speeds),
            "speed_factor": round(factor, 6),
            "holdable": not missed,
        }
        return EventEffect(detail, data)


def speed_factor(speeds: MaxSpeeds, mission: Mission) -> float:
    """f = min(1, surge_ms / v_cruise) (module docstring)."""
    from auvplan.control.spec import ControllersSpec

    ctl = mission.spec.vehicle.controllers or ControllersSpec()
    return min(1.0, speeds.surge_ms / ctl.los.cruise_speed_ms)


def unholdable(speeds: MaxSpeeds) -> list[str]:
    """The bounds of the module docstring the speeds miss, as sentences ([] : holdable)."""
    missed = []
    heave = min(speeds.heave_up_ms, speeds.heave_down_ms)
    if heave < HOLD_HEAVE_MS:
        missed.append(f"depth cannot be held (heave {heave:.2f} m/s < {HOLD_HEAVE_MS} m/s)")
    if speeds.yaw_rate_rads < HOLD_YAW_RATE_RADS:
        missed.append(
            f"heading cannot be held (yaw rate {speeds.yaw_rate_rads:.2f} rad/s < "
            f"{HOLD_YAW_RATE_RADS} rad/s)"
        )
    if speeds.surge_ms < MIN_SURGE_MS:
        missed.append(f"no way ahead (surge {speeds.surge_ms:.2f} m/s < {MIN_SURGE_MS} m/s)")
    return missed


def speeds_fields(speeds: MaxSpeeds) -> dict[str, float]:
    """The speeds as plain data (m/s, rad/s), rounded to 6 digits."""
    return {
        "surge_ms": round(speeds.surge_ms, 6),
        "surge_astern_ms": round(speeds.surge_astern_ms, 6),
        "sway_ms": round(speeds.sway_ms, 6),
        "heave_down_ms": round(speeds.heave_down_ms, 6),
        "heave_up_ms": round(speeds.heave_up_ms, 6),
        "yaw_rate_rads": round(speeds.yaw_rate_rads, 6),
    }
