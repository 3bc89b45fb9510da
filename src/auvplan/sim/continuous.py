"""One step of the continuous world: the planned simple action flown as a manoeuvre in
metres and seconds by the controllers, on a 4-DOF vehicle in a current field.

The same interface as the grid's :class:`~auvplan.sim.stepper.WorldStepper` (the
:class:`~auvplan.sim.stepper.Stepper` protocol): the simulator and the executive do not
know which one runs. The mission adapter still plans on the grid, which is now the map of
its world model (cells of side s = ``world.cell_size_m``, cell c centred at c·s:
world/frames.py); the truth is continuous.

The truth
---------
* the vehicle: a :class:`~auvplan.dynamics.VehicleModel` (``vehicle.dynamics``), started at
  the centre of the start cell, facing the start heading's yaw, at rest;
* the ocean: every box current of the file (and every one a ``current_appears`` event
  adds) as a :class:`~auvplan.ocean.BoxCurrent` with edges smoothed over one cell
  (:func:`~auvplan.ocean.box_current`: speed ``speed_mps``, else strength · s / Δt), plus
  ``world.ocean``'s fields, superposed;
* obstacles: the truth's blocked cells (each cell the cube of side s around its centre),
  the map's edges, and the whale's cell, as in the grid world.

One step (``move``)
-------------------
The planned simple action runs for Δt = ``vehicle.energy.step_seconds`` (10 s) at the
controllers' period T (``vehicle.controllers.control_period_s``, 0.1 s: 10 Hz); each
period the autopilot reads the vehicle's navigation state and the model integrates T with
the thrust commands and the local current held. The manoeuvre of each action, towards the
target point p* (the centre of the cell the plan expects, ``expected``, else of the
nominal next cell) and the target yaw ψ* (the expected heading's, else the heading's):

* forward: LOS goto (control/los.py) from where the vehicle is to p* (horizontal), the
  depth loop at p*'s depth; once within the LOS acceptance radius, station keeping on p*
  with ψ*;
* backward, up, down, turn, hover: station keeping on p* (x, y), the depth loop on p*'s
  depth and the heading loop on ψ* (a turn holds its position; up and down hold x, y;
  backward moves astern with the heading held). The way up of surface and
  emergencySurface is the surfacing guidance's one cell a step, flown the same way: full
  up-thrust (``Autopilot.surface``) was tried and is worse here: it climbs the 5 m cell
  no sooner within the step (the guidance asks one cell a step; a step that climbs two
  cells leaves the guidance's path), costs 5.0 Wh a step against the depth loop's 3.85 Wh,
  and drifts sideways without station keeping.

A manoeuvre that reaches its target early holds station there for the rest of the step,
so every step lasts Δt of simulated time and the run log's ``duration_s`` is steps · Δt;
but for a slowed vehicle. After a ``thruster_fails`` event the vehicle's speed factor
f = min(1, v_surge(h) / v_cruise) (mission/events/thruster_fails.py) is below 1 when the
thrusters left cannot give the cruise speed the manoeuvres fly a cell with: a forward step
then lasts Δt / f (rounded up to whole control periods; f = 0, the thrusters lost, keeps
Δt: the capability check surfaces the vehicle) with the LOS speed capped at
f · v_cruise, so the move still reaches its cell, later and at more energy.

Faults. The truth's thruster health goes into the model, the vehicle's believed health
into the autopilot (which reallocates), as events set them; the camera sees within its
range times the water's visibility factor k(t).

The loop over the control periods is ``advance(vehicle, law, periods, step)``: any control
law (the navigation state in, five thrust commands out) for any whole number of periods,
with the contact rule below, then the vehicle's cell, heading and battery and the current
observer's fix. ``move`` is ``advance`` with the action's manoeuvre for Δt; the Gymnasium
environment ``auvplan/PipelineTrackingContinuous-v0`` calls it with its agent's thrusts or
setpoints (one stepper for the simulator and the environments).

Contact. Before a period's new state is accepted, the cell containing the new position is
checked: a position in a blocked cell, off the map or in the whale's cell is refused; the
vehicle is put back where it was, at rest (its thrusters' energy for the period is still
paid), and the step reports ``blocked`` (the executive marks the cell aimed at as blocked,
as in the grid world). So no state of the trajectory lies inside an obstacle.

Navigation. At the end of every step the vehicle's navigation (auvplan.sensors.Navigation,
``vehicle.navigation``: σ of the east/north fix, of the depth fix and of the heading, and a
seed, by default the mission's seed + 7919) fixes the pose, the truth plus seeded Gaussian
noise (none by default: the fix is then the true pose, bit for bit). Everything the
executive and the adapter see comes from the fixes: the vehicle's cell is the map cell
containing the fixed position, its heading the compass heading nearest the fixed yaw
(``heading_of_yaw``), the status monitor's along- and cross-track and yaw error are those
of the fixes at the step's start and end, and the current observer takes the fixes. The
truth stays exact: the model, the contact rule (with its own true cell, ``true_cell``),
the sensors' geometry and the run log's trajectory samples. The controllers fly on the
true state, as on a navigation filter's smoothed estimate. The battery pays the electrical
energy the model integrated over the step, E = ∫P dt (never below 0).

What the status monitor gets (``StepOutcome``)
---------------------------------------------
Along the segment from the step's start point p0 to p*: the along-track progress a and the
cross-track error e of the end point. The plan's expectation is reached when

    |e| <= CROSS_TRACK_TOLERANCE · s,  a >= |p* - p0| - STALL_TOLERANCE · s,
    |wrap(ψ - ψ*)| <= HEADING_TOLERANCE_RAD,

i.e. the vehicle ended within half a cell of the line, its progress did not stall more
than half a cell short of the target, and it faces the planned heading; otherwise the
step is a deviation.

The current felt. The navigation fixes the position at the end of each step; its
through-water velocity over the step is what its
dynamics model predicts (here the truth's velocity relative to the water, as a DVL's water
track would measure it). The current observer (world/current_observer.py) takes each fix
with the mean through-water velocity, and its raw sample of the step, the current c (m/s)
over the step, is fused into the per-cell :class:`BelievedCurrentField` at the step's
midpoint and turned into the world model's grid belief (the one the adapter plans with):
along the dominant axis a of c,

    strength = min(1, |c_a| · Δt / s),   pushed = sign(c_a) · e_a,

the grid's push probability whose mean drift, strength · s / Δt, is the speed felt
(ocean.strength_to_speed's rule inverted); below FELT_STRENGTH (0.2: 0.1 m/s at the
defaults, above the observer's noise) the water counts as still, and so it does when |c_a|
is within FELT_SIGMAS (3) standard deviations of the sample's navigation noise on that
axis, σ_c = √2 σ_a / Δt (two fixes of σ_a over Δt; 0 with exact fixes). The sample is credited
to the cell the step started from, as the grid credits a push.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from auvplan.control.autopilot import Autopilot
from auvplan.control.los import LosGuidance
from auvplan.control.spec import ControllersSpec
from auvplan.dynamics import DynamicsSpec, Nav, VehicleModel, wrap_angle
from auvplan.mission.events import EventWorld, apply_event, due_events, sense_conditions
from auvplan.mission.mission import Mission
from auvplan.mission.primitives import PlannedStep
from auvplan.mission.schema import CurrentSpec
from auvplan.ocean import BoxCurrent, FieldSum, box_current
from auvplan.sensors import NavFix, Navigation
from auvplan.sim.stepper import FiredEvent, StepOutcome
from auvplan.vehicle import EnergyModel, VehicleState
from auvplan.world.current_observer import BelievedCurrentField, CurrentObserver
from auvplan.world.frames import MapFrame, heading_of_yaw, yaw_of_heading
from auvplan.world.grid import Cell, SimpleAction, action_effect
from auvplan.world.perception import Camera, ImagingSonar
from auvplan.world.truth import MoveOutcome, WorldTruth

__all__ = [
    "CROSS_TRACK_TOLERANCE",
    "FELT_STRENGTH",
    "HEADING_TOLERANCE_RAD",
    "STALL_TOLERANCE",
    "ContinuousStepper",
    "Flight",
    "felt_push",
]

CROSS_TRACK_TOLERANCE = 0.5  # cells: |e| beyond half a cell is a deviation
STALL_TOLERANCE = 0.5  # cells: ending more than half a cell short of the target is a stall
HEADING_TOLERANCE_RAD = math.pi / 4  # the nearest compass heading is the planned one
FELT_STRENGTH = 0.2  # below this grid strength (0.1 m/s at 5 m / 10 s) the water is still
SAMPLE_EVERY_S = 1.0  # the run log's trajectory: one sample a second
NAVIGATION_SEED_OFFSET = 7919  # the navigation noise's seed: the mission's seed + this
FELT_SIGMAS = 3.0  # a current sample within 3 σ of the navigation noise is not felt
OBSERVER_SIGMA_M = 0.05  # the current observer's least σ of a fix (m), exact fixes too


def felt_push(
    current_mps: tuple[float, float, float],
    cell_size_m: float,
    step_seconds: float,
    fix_sigma_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> tuple[Cell | None, float]:
    """The grid belief of a current felt over a step (module docstring): (pushed, strength)
    with strength = min(1, |c_a| · Δt / s) along the dominant axis a and pushed the unit
    vector sign(c_a) e_a; (None, 0) below FELT_STRENGTH, or when |c_a| is within
    FELT_SIGMAS standard deviations of the sample's navigation noise on that axis,
    σ_c = √2 · σ_a / Δt (the difference of two fixes of σ_a, `fix_sigma_m`, over Δt)."""
    a = max(range(3), key=lambda i: abs(current_mps[i]))
    strength = min(1.0, abs(current_mps[a]) * step_seconds / cell_size_m)
    noise_mps = math.sqrt(2.0) * fix_sigma_m[a] / step_seconds
    if strength < FELT_STRENGTH or abs(current_mps[a]) <= FELT_SIGMAS * noise_mps:
        return None, 0.0
    d = [0, 0, 0]
    d[a] = 1 if current_mps[a] > 0 else -1
    return (d[0], d[1], d[2]), strength


def current_field(spec: CurrentSpec, frame: MapFrame, step_seconds: float) -> BoxCurrent:
    """A mission file's box current in the continuous ocean (module docstring)."""
    return box_current(
        spec.lo,
        spec.hi,
        spec.direction,
        cell_size_m=frame.cell_size_m,
        step_seconds=step_seconds,
        strength=None if spec.speed_mps is not None else spec.strength,
        speed_mps=spec.speed_mps,
    )


@dataclass(frozen=True)
class Flight:
    """What :meth:`ContinuousStepper.advance` did: the navigation state at the `start` and
    the `end`, the map `cells` the vehicle was in, in order (the first is where it started;
    one entry per cell entered), the `blocked_cell` it touched (None: no contact), the
    electrical energy [Wh] and the simulated time [s] it took, and the raw current sample
    `felt` over it [m/s] (the current observer's)."""

    start: Nav
    end: Nav
    cells: tuple[Cell, ...]
    blocked_cell: Cell | None
    energy_wh: float
    duration_s: float
    felt: tuple[float, float, float]

    @property
    def cell(self) -> Cell:
        """The map cell at the end."""
        return self.cells[-1]


@dataclass
class ContinuousStepper:
    """Advances one run's continuous truth and vehicle (module docstring); fresh for every
    run (`for_mission`). `samples` is the trajectory, one object a second (t, x, y, z, yaw,
    u, v, w, r, xte, power_w), with the start's; `leg` the step's planned leg (from its
    start point to the target point), which `xte` is measured from; `true_cell` the map
    cell the true position is in (the contact rule's), `fix` the last navigation fix (what
    the vehicle's cell, heading and the status monitor come from)."""

    mission: Mission
    truth: WorldTruth
    energy: EnergyModel
    frame: MapFrame
    model: VehicleModel
    autopilot: Autopilot
    ocean: FieldSum
    navigation: Navigation
    observer: CurrentObserver
    believed: BelievedCurrentField
    fired: set[int] = field(default_factory=set)
    samples: list[dict[str, Any]] = field(default_factory=list)
    _health: tuple[tuple[float, ...] | None, tuple[float, ...] | None] = (None, None)
    leg: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None
    true_cell: Cell = (0, 0, 0)
    fix: NavFix | None = None

    @classmethod
    def for_mission(
        cls, mission: Mission, pose: tuple[float, float, float, float] | None = None
    ) -> ContinuousStepper:
        """A stepper over a fresh truth of `mission`, the vehicle at rest at `pose`
        (x, y, z, ψ; a point of the start cell) or, by default, at the start cell's
        centre facing the start heading."""
        spec = mission.spec
        frame = mission.frame
        dyn = spec.vehicle.dynamics or DynamicsSpec()
        ctl = spec.vehicle.controllers or ControllersSpec()
        if pose is None:
            start = frame.cell_centre(spec.world.start)
            pose = (*start.tolist(), yaw_of_heading(mission.new_vehicle().heading))
        model = VehicleModel(dyn, pose)
        energy = mission.energy
        fields: list[Any] = [current_field(c, frame, energy.step_seconds) for c in spec.currents]
        if spec.world.ocean is not None:
            base = Path(mission.source).parent  # gridded files are relative to the mission
            fields.extend(
                spec.world.ocean.build(
                    frame.cell_size_m, energy.step_seconds, spec.world.units, base, "world.ocean"
                ).fields
            )
        nspec = spec.vehicle.navigation
        sig = (nspec.position_noise_m, nspec.position_noise_m, nspec.depth_noise_m)
        seed = spec.seed + NAVIGATION_SEED_OFFSET if nspec.seed is None else nspec.seed
        nav = Navigation(sig, math.radians(nspec.heading_noise_deg), rng=seed)
        observer_sigma = tuple(max(OBSERVER_SIGMA_M, float(v)) for v in sig)
        stepper = cls(
            mission,
            mission.new_truth(),
            energy,
            frame,
            model,
            Autopilot(dyn, ctl),
            FieldSum(tuple(fields)),
            nav,
            CurrentObserver(sigma_position_m=observer_sigma, sigma_model_mps=0.01),
            BelievedCurrentField(frame),
        )
        p = model.nav()
        c0 = frame.containing_cell(np.array([p.x, p.y, p.z]))
        stepper.true_cell = (int(c0[0]), int(c0[1]), int(c0[2]))
        stepper._fix(p, 0.0, (0.0, 0.0, 0.0))
        stepper._sample(p)
        return stepper

    # ------------------------------------------------------------------ events
    def fire_events(self, step: int, vehicle: VehicleState) -> list[FiredEvent]:
        """Fire the events due at `step` (WorldStepper's rule); a current that appears
        also flows in the ocean from now on."""
        events = self.mission.spec.events
        world = EventWorld(self.truth, vehicle, self.mission, step, self.duration_s)
        out = []
        for i in due_events(events, self.fired, step, vehicle.cell):
            self.fired.add(i)
            ev = events[i]
            out.append(FiredEvent(i, ev.kind, apply_event(ev, world)))
        for spec in world.new_flows:
            cur = current_field(spec, self.frame, self.energy.step_seconds)
            self.ocean = FieldSum((*self.ocean.fields, cur))
        sense_conditions(world)
        self._sync_health(vehicle)
        return out

    def _sync_health(self, vehicle: VehicleState) -> None:
        """The truth's thruster health into the model, the vehicle's belief into the
        autopilot (which reallocates over the thrusters left), when they changed."""
        true_h, believed = self.truth.thruster_health, vehicle.thruster_health
        if true_h is not None and true_h != self._health[0]:
            self.model.set_health(true_h)
        if believed is not None and believed != self._health[1]:
            self.autopilot.set_health(believed)
        self._health = (true_h, believed)

    # ------------------------------------------------------------------ sensing
    def sees_target(
        self,
        camera: Camera,
        vehicle: VehicleState,
        target: Cell | None,
        rng: np.random.Generator,
    ) -> bool:
        """One look of the camera at the target (the whale at its cell's centre, metres)
        from the vehicle's pose: ``Camera.metric(cell_size_m)`` (the same view cone), its
        range scaled by the water's visibility factor k(t) (``visibility_changes``)."""
        if target is None:
            return False
        nav = self.model.nav()
        k = self.truth.visibility.factor(self.duration_s)
        return camera.metric(self.frame.cell_size_m).perceive(
            (nav.x, nav.y, nav.z), nav.psi, self.frame.cell_centre(target), rng, visibility=k
        )

    def sonar_contacts(self, sonar: ImagingSonar, vehicle: VehicleState) -> set[Cell]:
        """The blocked cells the imaging sonar detects from the vehicle's true pose, in
        metres: ``sonar.metric(s)`` (MetricSonar: range range_cells · s, Euclidean, to the
        nearest point of each blocked cell's cube [c·s - s/2, c·s + s/2]). The candidates
        are the blocked cells within Chebyshev ⌈range⌉ + 1 of the true cell: a cell
        farther off lies more than range · s from any point of the vehicle's cell."""
        nav = self.model.nav()
        reach = math.ceil(sonar.range_cells) + 1
        near = sorted(self.truth.blocked.cells_within(self.true_cell, reach))
        if not near:
            return set()
        cells = np.array(near, dtype=np.int64)
        half = 0.5 * self.frame.cell_size_m
        centres = self.frame.cell_centre(cells)
        seen, _, _ = sonar.metric(self.frame.cell_size_m).in_range(
            (nav.x, nav.y, nav.z), nav.psi, centres - half, centres + half
        )
        return {near[i] for i in np.flatnonzero(seen)}

    @property
    def duration_s(self) -> float:
        return self.model.time_s

    # ------------------------------------------------------------------ the step
    def move(
        self,
        vehicle: VehicleState,
        action: int,
        step: int,
        rng: np.random.Generator,
        expected: PlannedStep | None = None,
    ) -> StepOutcome:
        """Fly `action` as its manoeuvre for one step (module docstring)."""
        origin = vehicle.cell
        delta, new_h = action_effect(action, vehicle.heading)
        nominal = (origin[0] + int(delta[0]), origin[1] + int(delta[1]), origin[2] + int(delta[2]))
        target_cell = expected.cell if expected is not None else nominal
        target_heading = expected.heading if expected is not None else int(new_h)
        s = self.frame.cell_size_m
        tx, ty, tz = (float(c) * s for c in target_cell)
        yaw_t = yaw_of_heading(target_heading)
        slow = action == SimpleAction.FORWARD and 0.0 < vehicle.speed_factor < 1.0
        cruise = self.autopilot.spec.los.cruise_speed_ms
        law = self._law(action, tx, ty, tz, yaw_t, cruise * vehicle.speed_factor if slow else None)

        period = self.autopilot.period_s
        nav0 = self.model.nav()
        self.leg = ((nav0.x, nav0.y, nav0.z), (tx, ty, tz))  # the samples' xte is from it
        seconds = self.energy.step_seconds / (vehicle.speed_factor if slow else 1.0)
        start = self.fix  # the status monitor judges the step on the navigation fixes
        assert start is not None
        flight = self.advance(vehicle, law, math.ceil(seconds / period - 1e-9), step)
        end = self.fix
        assert end is not None
        energy_wh, cell = flight.energy_wh, vehicle.cell
        blocked, blocked_cell = flight.blocked_cell is not None, flight.blocked_cell
        duration, felt = flight.duration_s, flight.felt
        sigma = self.navigation.sigma_xyz_m
        noise = (float(sigma[0]), float(sigma[1]), float(sigma[2]))
        pushed, strength = felt_push(felt, s, self.energy.step_seconds, noise)
        along, cross, planned = _track(start.position, (tx, ty, tz), end.position)
        yaw_err = abs(wrap_angle(end.yaw - yaw_t))
        reached = (
            abs(cross) <= CROSS_TRACK_TOLERANCE * s
            and along >= planned - STALL_TOLERANCE * s
            and yaw_err <= HEADING_TOLERANCE_RAD
            and not blocked
        )
        current = self.truth.current_at(origin)
        outcome = MoveOutcome(cell, vehicle.heading, pushed, blocked, current)
        note = (
            f"cross-track {cross:+.2f} m, along-track {along:.2f} of {planned:.2f} m, "
            f"yaw error {math.degrees(yaw_err):.0f} deg"
        )
        return StepOutcome(
            origin,
            outcome,
            energy_wh,
            duration_s=duration,
            reached=reached,
            cross_track_m=cross,
            along_track_m=along,
            push_strength=strength,
            note=note,
            blocked_cell=blocked_cell,
        )

    def advance(
        self,
        vehicle: VehicleState,
        law: Callable[[Nav], Any],
        periods: int,
        step: int,
    ) -> Flight:
        """Advance the truth by `periods` control periods: each period the control law
        `law` reads the navigation state and returns the thrust commands [N], which the
        model integrates with the local current held; a new position in a cell that is not
        free at mission step `step` is refused (module docstring, "Contact"). Then the
        vehicle's cell, heading and battery follow the model, and the navigation fix feeds
        the current observer. The one loop that moves the continuous vehicle: ``move``
        flies a simple action's manoeuvre through it, the Gymnasium environment
        (gym/pipeline_continuous_env.py) its agent's thrusts or setpoints."""
        m = self.model
        period = self.autopilot.period_s
        every = max(1, round(SAMPLE_EVERY_S / period))
        start = m.nav()
        e0 = m.energy_wh
        t0 = m.time_s
        through = [0.0, 0.0, 0.0]
        blocked_cell: Cell | None = None
        cell = self.true_cell
        cells = [cell]
        for k in range(periods):
            nav = m.nav()
            cmd = law(nav)
            vc = self.ocean.velocity_at(nav.x, nav.y, nav.z, m.time_s)
            c, sn = math.cos(nav.psi), math.sin(nav.psi)
            through[0] += (nav.u * c - nav.v * sn - vc[0]) * period
            through[1] += (nav.u * sn + nav.v * c - vc[1]) * period
            through[2] += (nav.w - vc[2]) * period
            saved = m.state()
            m.step(cmd, vc, period)
            y = m.y
            nxt = self.frame.containing_cell(y[0:3])
            new_cell = (int(nxt[0]), int(nxt[1]), int(nxt[2]))
            if new_cell != cell:
                if self.truth.free(new_cell, step):
                    cell = new_cell
                    cells.append(cell)
                else:  # refused: back where it was, at rest; the energy is spent
                    energy = float(y[-1])
                    saved[4:8] = 0.0
                    saved[-1] = energy
                    m.set_state(saved)
                    grid = self.truth.grid
                    if grid.contains(new_cell) and new_cell in self.truth.blocked:
                        blocked_cell = new_cell  # contact with an obstacle
            if (k + 1) % every == 0:
                self._sample(m.nav())
        if periods % every:  # a slowed or short step: its end is sampled too
            self._sample(m.nav())
        end = m.nav()
        duration = m.time_s - t0
        energy_wh = max(0.0, m.energy_wh - e0)
        self.true_cell = cell
        felt = self._fix(end, m.time_s, tuple(v / duration for v in through))
        assert self.fix is not None
        fixed = self.frame.containing_cell(np.asarray(self.fix.position))
        vehicle.cell = (int(fixed[0]), int(fixed[1]), int(fixed[2]))
        vehicle.heading = int(heading_of_yaw(self.fix.yaw))
        vehicle.sensor_pose_m = (end.x, end.y, end.z, end.psi)
        vehicle.battery_wh = max(0.0, vehicle.battery_wh - energy_wh)
        return Flight(start, end, tuple(cells), blocked_cell, energy_wh, duration, felt)

    def _law(
        self,
        action: int,
        tx: float,
        ty: float,
        tz: float,
        yaw_t: float,
        speed_ms: float | None = None,
    ) -> Callable[[Nav], Any]:
        """The control law of the action's manoeuvre (module docstring)."""
        ap = self.autopilot
        if action == SimpleAction.FORWARD:
            nav0 = self.model.nav()
            los_spec = ap.spec.los
            if math.hypot(tx - nav0.x, ty - nav0.y) > los_spec.acceptance_radius_m:
                guidance = LosGuidance.goto((nav0.x, nav0.y), (tx, ty), los_spec)
                arrived = [False]

                def forward(nav: Nav) -> Any:
                    if not arrived[0]:
                        thrust, st = ap.follow(nav, guidance, depth_m=tz, speed_ms=speed_ms)
                        if not st.finished:
                            return thrust
                        arrived[0] = True
                    return ap.hover(nav, tx, ty, tz, yaw_t)

                return forward

        def hold(nav: Nav) -> Any:
            return ap.hover(nav, tx, ty, tz, yaw_t)

        return hold

    # ------------------------------------------------------------------ records
    def _fix(
        self, nav: Nav, t: float, through_water: tuple[float, ...]
    ) -> tuple[float, float, float]:
        """A navigation fix into the current observer and the per-cell belief; the step's
        raw current sample (m/s), zero for the first fix."""
        fix = self.navigation.measure((nav.x, nav.y, nav.z), nav.psi, t)
        self.fix = fix
        est = self.observer.update(fix.position, through_water, t)
        if est.sample is None:
            return (0.0, 0.0, 0.0)
        self.believed.add_estimate(est)
        return est.sample

    def _sample(self, nav: Nav) -> None:
        """One trajectory sample (log.py ``SAMPLE_KEYS``): the pose and velocity, `xte`
        the cross-track error (m) from the step's planned leg (0 before the first step),
        `power_w` each thruster's electrical power now, P_max,i (|T_i| / T_max,i)^k (W;
        the hotel load is not in it)."""
        t = self.model.time_s
        xte = 0.0
        if self.leg is not None:
            xte = _cross_track(self.leg[0], self.leg[1], (nav.x, nav.y, nav.z))
        m = self.model
        thrust = np.abs(m.thrust)
        power = m.spec.max_power() * (thrust / m.spec.max_thrust()) ** m.spec.power_exponent
        self.samples.append(
            {
                "t": round(t, 3),
                "x": round(nav.x, 4),
                "y": round(nav.y, 4),
                "z": round(nav.z, 4),
                "yaw": round(nav.psi, 5),
                "u": round(nav.u, 4),
                "v": round(nav.v, 4),
                "w": round(nav.w, 4),
                "r": round(nav.r, 5),
                "xte": round(xte, 4),
                "power_w": [round(float(p), 2) for p in power],
            }
        )


def _cross_track(
    a: tuple[float, float, float], b: tuple[float, float, float], p: tuple[float, float, float]
) -> float:
    """The distance (m) of `p` from the segment a-b's line (from `a` where a = b): the
    status monitor's cross-track error (`_track`) of a point along the way."""
    pa = np.subtract(p, a)
    seg = np.subtract(b, a)
    length = float(np.linalg.norm(seg))
    if length < 1e-9:
        return float(np.linalg.norm(pa))
    u = seg / length
    return float(np.linalg.norm(pa - float(pa @ u) * u))


def _track(
    start: tuple[float, float, float],
    target: tuple[float, float, float],
    end: tuple[float, float, float],
) -> tuple[float, float, float]:
    """(along-track progress, cross-track error, planned length) of the end point on the
    segment from the start point to the target, in metres (3D; on a zero-length segment
    the progress is 0 and the error the distance from the start)."""
    p0 = np.asarray(start, dtype=np.float64)
    p1 = np.asarray(target, dtype=np.float64)
    p = np.asarray(end, dtype=np.float64)
    seg = p1 - p0
    length = float(np.linalg.norm(seg))
    if length < 1e-9:
        return 0.0, float(np.linalg.norm(p - p0)), 0.0
    u = seg / length
    along = float((p - p0) @ u)
    cross = float(np.linalg.norm((p - p0) - along * u))
    return along, cross, length
