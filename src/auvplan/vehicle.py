"""The vehicle: its state, its capabilities and its energy model (the reactive layer).

Energy model (defaults scaled on LUMA, thesis 2.3: five 1000 W thrusters). Each simple action
lasts `step_seconds`; its electrical energy is

    E(a, c) = (P_hotel + P_thrust(a) + P_current(a, c)) * step_seconds / 3600   [Wh]

- P_hotel: electronics, sensors and lights, drawn whenever the vehicle is on;
- P_thrust(a): forward uses the two longitudinal thrusters at half power (one thruster's
  power), backward the same pair in reverse, where propellers are less efficient (1.5x);
  up/down the two vertical ones at half power; a turn the longitudinal pair in differential
  at a quarter each; hover holds station at a quarter of one thruster's power;
- P_current(a, c): working against a sea current of strength c costs
  c * thruster_power * k(a), with k = 1 for a move against the flow, 0.5 for a move across
  it, a turn or hover, and 0 for a move with the flow.

The battery drains by E every step; the vehicle dies at 0 Wh.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

from auvplan.world.grid import HEADING_NAMES, Cell, SimpleAction, action_effect

DEFAULT_CAPABILITIES = ("thrusters", "camera", "imaging_sonar", "pressure_sensor", "imu")


class Mode(StrEnum):
    OFF = "off"
    INITIALIZED = "initialized"
    RUNNING = "running"
    SURFACED = "surfaced"
    STOPPED = "stopped"


@dataclass(frozen=True)
class EnergyModel:
    """Electrical power of each simple action and the cost of fighting a current."""

    thruster_power_w: float = 1000.0
    hotel_power_w: float = 200.0
    step_seconds: float = 10.0

    def thrust_power(self, action: NDArray[np.integer] | int) -> NDArray[np.float64]:
        a = np.asarray(action)
        p = self.thruster_power_w
        table = np.array([p, 1.5 * p, 0.5 * p, 0.5 * p, p, p, 0.25 * p])  # SimpleAction order
        return table[a]

    def step_energy(
        self,
        action: NDArray[np.integer] | int,
        heading: NDArray[np.integer] | int,
        current_dir: NDArray[np.integer] | None = None,
        current_strength: NDArray[np.floating] | float = 0.0,
    ) -> NDArray[np.float64]:
        """E(a, c) in Wh for arrays of actions, headings and the local current (see module)."""
        power = self.hotel_power_w + self.thrust_power(action)
        strength = np.asarray(current_strength, dtype=np.float64)
        if current_dir is not None and np.any(strength > 0):
            delta, _ = action_effect(action, heading)
            d = np.asarray(current_dir)
            along = np.sum(delta * d, axis=-1)
            moving = np.any(delta != 0, axis=-1)
            k = np.where(moving, np.where(along < 0, 1.0, np.where(along > 0, 0.0, 0.5)), 0.5)
            power = power + strength * self.thruster_power_w * k
        return np.asarray(power * self.step_seconds / 3600.0, dtype=np.float64)

    def surface_energy(self, depth: int) -> float:
        """Energy to climb `depth` cells to the surface in still water."""
        return float(depth * self.step_energy(SimpleAction.UP, 0))


@dataclass
class VehicleState:
    """Where the vehicle is, where it points, what it has left and what still works."""

    cell: Cell
    heading: int
    battery_wh: float
    capacity_wh: float
    capabilities: dict[str, bool] = field(
        default_factory=lambda: dict.fromkeys(DEFAULT_CAPABILITIES, True)
    )
    mode: Mode = Mode.OFF
    thruster_health: tuple[float, ...] | None = None
    """The fraction of its thrust each thruster gives, as the vehicle believes it (None:
    all whole); a ``thruster_fails`` event sets it (mission/events/thruster_fails.py)."""
    speed_factor: float = 1.0
    """How much of the cruise speed the thrusters left still give, in [0, 1]: a forward
    move takes Δt / speed_factor (continuous mode), and the planner charges its hotel
    load over that longer time (adapter/pipeline.py ``move_energy``)."""
    camera_range_factor: float = 1.0
    """The water's visibility as the camera measures it: its range is this times the
    nominal one (``visibility_changes``)."""
    failure_notes: dict[str, str] = field(default_factory=dict)
    """Why a capability failed, where an event knows more than its name."""
    sensor_pose_m: tuple[float, float, float, float] | None = None
    """Continuous mode: the pose (x, y, z m, yaw rad) the sensors looked from at the end
    of the last step, the true one (a sensor measures what lies around the vehicle,
    whatever its navigation believes); None on the grid, where the sensors work on
    cells."""

    @property
    def heading_name(self) -> str:
        return HEADING_NAMES[self.heading]

    def has(self, capability: str) -> bool:
        return self.capabilities.get(capability, False)

    def failed_capabilities(self) -> list[str]:
        return sorted(k for k, ok in self.capabilities.items() if not ok)

    def failed_text(self, names: list[str]) -> str:
        """ "a, b failed", with the notes of those that have one in brackets."""
        notes = [f"{n}: {self.failure_notes[n]}" for n in names if n in self.failure_notes]
        return f"{', '.join(names)} failed" + (f" ({'; '.join(notes)})" if notes else "")
