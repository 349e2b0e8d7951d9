"""The team simulator core: N vehicles, targets, one clock (no ROS).

`TeamSimulator` steps every vehicle's physics at `physics_rate` (each vehicle
runs its own 50 Hz baseline autopilot inside its model, and the setpoint
modes of `models.setpoint_modes` on top of it at the same rate); time is the
integer step count divided by the physics rate, so it never drifts.
`Periodic` schedules the multirate outputs (odometry, status, ground truth,
GPS, /clock, lockstep ticks) on physics steps. Each vehicle also carries a GPS
receiver (`models.gps`) whose faults (loss, bias, noise) are injected here.

Determinism: a run is a pure function of the scenario (its seed included), the
parameters and the sequence of calls (setpoints, commands, faults, wind) made
at each step. Nothing reads a wall clock; every random stream is seeded from the
scenario seed and the vehicle id (crc32, not the per-process hash()) - the GPS
noise, the turbulence gusts (`models.turbulence`) and JSBSim's own generator
(``simulation/randomseed``: noisy sensors of an aircraft file); the
vehicles are stepped in the order they were added (dicts keep insertion order).

Wind: the steady wind (`set_wind`, the scenario's ``wind``) plus, when the
turbulence intensity (sigma_w, m/s; the scenario's ``turbulence``) is non-zero,
a Dryden gust per vehicle drawn at every physics step from the vehicle's
airspeed, height and heading at the start of the step, and held over it
(`SimVehicle.set_gust`: JSBSim's gust properties for the 6-DOF models, added to
the wind of the kinematic ones; the chain has no wind).
The scenario's scheduled events start at the exact step of their time
(`start_due_events`). Two simulators built and driven alike give bit-identical
states (tests/unit/uav_sim_bridge/test_lockstep_determinism.py).
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from uav_sim_bridge.buildings import collisions
from uav_sim_bridge.mavlink_endpoint import VehicleIntent
from uav_sim_bridge.models import setpoint_modes as sm
from uav_sim_bridge.models.gps import GpsFix, GpsParams, GpsReceiver
from uav_sim_bridge.models.multirotor import MultirotorCommand
from uav_sim_bridge.models.setpoint_modes import LOITER_RADIUS, ModeAutopilot, Setpoint
from uav_sim_bridge.models.turbulence import DrydenGusts, check_intensity
from uav_sim_bridge.models.types import AircraftState, Envelope, HeadingAltSpeedCommand
from uav_sim_bridge.scenario import SCHEDULED_FAULTS, Scenario, VehicleSpec
from uav_sim_bridge.vehicle_factories import Spawn, resolve_factory
from uav_team_common.vehicle_catalog import vehicle_model


class SimVehicle(Protocol):
    """What the simulator needs of a vehicle with its baseline autopilot."""

    @property
    def command(self) -> HeadingAltSpeedCommand | MultirotorCommand: ...

    @property
    def throttle(self) -> float: ...

    @property
    def envelope(self) -> Envelope: ...

    def set_command(self, cmd: HeadingAltSpeedCommand) -> None: ...

    def set_wind(self, wind_enu: tuple[float, float, float]) -> None: ...

    def set_gust(self, gust_enu: tuple[float, float, float]) -> None: ...

    def step(self) -> None: ...

    def state(self) -> AircraftState: ...


class Periodic:
    """Fires on the physics steps k where k >= n * physics_rate / rate (n = 0, 1, ...).

    Mean rate is exact; each firing is late by less than one physics step.
    """

    def __init__(self, rate: float, physics_rate: float) -> None:
        if not (rate > 0 and math.isfinite(rate)):
            raise ValueError(f"rate must be a finite number > 0 Hz, got {rate}")
        if rate > physics_rate:
            raise ValueError(f"rate {rate} Hz exceeds the physics rate {physics_rate} Hz")
        self.every = physics_rate / rate
        self.n = 0

    def due(self, k: int) -> bool:
        if k + 1e-9 >= self.n * self.every:
            while k + 1e-9 >= self.n * self.every:
                self.n += 1
            return True
        return False


#: Faults the simulator injects (FaultReport names, lowercase). engine_out and
#: surface_stuck act on the 6-DOF fixed wing's actuators; heartbeat_loss silences
#: the vehicle's autopilot link (no status out, no setpoints in); gps_loss,
#: gps_bias (magnitude: metres towards the north-east) and sensor_noise
#: (magnitude: factor on the GPS noise) act on the vehicle's GPS receiver;
#: comm_loss is carried out by the network emulator (it drops the vehicle's
#: radio traffic while the fault is active on /sim/faults).
FAULTS = SCHEDULED_FAULTS


@dataclass
class InjectedFault:
    vehicle_id: str
    fault: str
    magnitude: float
    onset: float  # s, sim time it took effect
    end: float  # s, inf = permanent
    cleared: bool = False


@dataclass(frozen=True)
class TargetState:
    id: str
    position: np.ndarray  # (3,) m, ENU
    velocity: np.ndarray  # (3,) m/s, ENU


GROUND_TOLERANCE = 1.0  # m below the ground before a vehicle counts as in it


@dataclass(frozen=True)
class ObstacleState:
    id: str
    position: np.ndarray  # (3,) m, ENU
    velocity: np.ndarray  # (3,) m/s, ENU
    radius: float  # m


class TeamSimulator:
    """All simulated vehicles, targets and obstacles of one scenario."""

    def __init__(
        self,
        scenario: Scenario,
        physics_rate: float = 120.0,
        autopilot_rate: float = 50.0,
        models_dir: Path | None = None,
        loiter_radius: float = LOITER_RADIUS,
        gps: GpsParams | None = None,
    ) -> None:
        if not (physics_rate > 0 and math.isfinite(physics_rate)):
            raise ValueError(f"physics_rate must be > 0 Hz, got {physics_rate}")
        self.scenario = scenario
        self.physics_rate = float(physics_rate)
        self.autopilot_rate = float(autopilot_rate)
        self.models_dir = models_dir
        self.loiter_radius = float(loiter_radius)
        self.gps_params = (gps or GpsParams()).validate()
        self.k = 0
        self.wind = np.array(scenario.wind, dtype=float)
        self.turbulence = check_intensity(scenario.turbulence)  # sigma_w, m/s
        self.gusts: dict[str, DrydenGusts] = {}  # one generator per vehicle that has wind
        self._gusting = False  # gusts were applied at the last step (to zero them when turbulence stops)
        self.vehicles: dict[str, SimVehicle] = {}
        self.autopilots: dict[str, ModeAutopilot] = {}  # the setpoint modes flown on each vehicle
        self.gps: dict[str, GpsReceiver] = {}
        self.faults: list[InjectedFault] = []
        self.models: dict[str, str] = {}
        self._guidance = Periodic(min(self.autopilot_rate, self.physics_rate), self.physics_rate)
        self._events = sorted(scenario.events, key=lambda e: e.t)  # scheduled faults not started yet (stable sort)
        for v in scenario.vehicles:
            self.add_vehicle(v)
        self._targets0 = {t.id: t.motion_model() for t in scenario.targets}
        self._obstacles0 = [(o.id, o.motion_model(), o.radius) for o in scenario.obstacles]
        self.buildings = scenario.buildings
        self._in_collision: dict[str, str] = {}  # vehicle -> what it is in, as last checked
        self.failed: dict[str, str] = {}  # vehicle -> why its model raised (it is frozen, the others fly on)

    def add_vehicle(self, v: VehicleSpec) -> None:
        """Put a vehicle into the running simulation (trimmed, in the current wind)."""
        if v.id in self.vehicles:
            raise ValueError(f"vehicle {v.id!r} already exists")
        entry = vehicle_model(v.model)  # the vehicle catalog's entry (ValueError: unknown model, the known ones)
        bad = [
            name
            for name, x in (("position", v.position), ("yaw", (v.yaw,)), ("airspeed", (v.airspeed,)))
            if not all(math.isfinite(c) for c in x)
        ]
        if bad:
            raise ValueError(f"vehicle {v.id!r}: non-finite {', '.join(bad)}")
        o = self.scenario.origin
        wind = (float(self.wind[0]), float(self.wind[1]), float(self.wind[2]))
        spawn = Spawn(v, (o.lat, o.lon, o.alt), 1.0 / self.physics_rate, wind, self.autopilot_rate, self.models_dir)
        vehicle: SimVehicle = resolve_factory(entry)(spawn)  # the model's simulator factory (vehicle_factories)
        fdm = getattr(getattr(vehicle, "aircraft", None), "fdm", None)
        if fdm is not None:  # JSBSim's random generator (turbulence, sensor noise): from the seed, not its default
            fdm["simulation/randomseed"] = self.vehicle_seed(v.id) % 2**31
        self.autopilots[v.id] = ModeAutopilot(vehicle, home=v.position[:2], loiter_radius=self.loiter_radius)
        self.vehicles[v.id] = vehicle
        self.models[v.id] = v.model
        # One noise stream per vehicle, from the scenario seed and the id: the same run gives the same fixes.
        self.gps[v.id] = GpsReceiver(self.gps_params, seed=(self.scenario.seed, zlib.crc32(v.id.encode())))
        if entry.wind:  # its own gust stream, from (seed, crc32(id), models.turbulence.STREAM)
            self.gusts[v.id] = DrydenGusts(self.scenario.seed, v.id, self.turbulence)

    def vehicle_seed(self, vehicle_id: str) -> int:
        """The seed of a vehicle's random streams: scenario seed and id (crc32: stable across processes, unlike hash())."""
        return zlib.crc32(f"{self.scenario.seed}:{vehicle_id}".encode())

    def remove_vehicle(self, vehicle_id: str) -> None:
        if vehicle_id not in self.vehicles:
            raise ValueError(f"no vehicle {vehicle_id!r} (vehicles: {', '.join(self.vehicles) or 'none'})")
        for d in (self.vehicles, self.autopilots, self.gps, self.models):
            del d[vehicle_id]
        self.failed.pop(vehicle_id, None)
        self.gusts.pop(vehicle_id, None)

    def set_wind(self, wind_enu: tuple[float, float, float], turbulence: float | None = None) -> None:
        """Steady wind (air-mass velocity, ENU m/s) for every vehicle, and the turbulence intensity.

        ``turbulence`` is sigma_w (m/s) of the low-altitude Dryden model (`models.turbulence`),
        0 = none; None keeps the current one. Raises ValueError (and changes nothing) for bad values.
        """
        w = np.array(wind_enu, dtype=float)
        if w.shape != (3,) or not np.all(np.isfinite(w)):
            raise ValueError(f"wind must be 3 finite numbers (m/s, ENU), got {wind_enu!r}")
        sigma = self.turbulence if turbulence is None else check_intensity(turbulence)
        self.wind = w
        for v in self.vehicles.values():
            v.set_wind(tuple(w))
        self.turbulence = sigma
        for g in self.gusts.values():
            g.set_intensity(sigma)

    def inject_fault(self, vehicle_id: str, fault: str, magnitude: float = 0.0, duration: float = 0.0) -> InjectedFault:
        """Start a fault now; it acts from the next physics step. Raises ValueError for bad requests."""
        if vehicle_id not in self.vehicles:
            raise ValueError(f"no vehicle {vehicle_id!r} (vehicles: {', '.join(self.vehicles) or 'none'})")
        if fault not in FAULTS:
            raise ValueError(f"unknown fault {fault!r} (simulated: {', '.join(FAULTS)})")
        if not (math.isfinite(magnitude) and math.isfinite(duration) and duration >= 0):
            raise ValueError(f"magnitude and duration must be finite, duration >= 0 (got {magnitude}, {duration})")
        v = self.vehicles[vehicle_id]
        if fault in ("engine_out", "surface_stuck") and not hasattr(v, "set_faults"):
            raise ValueError(f"{fault} is not modelled for {self.models[vehicle_id]} vehicles")
        if fault == "surface_stuck" and abs(magnitude) > 1.0:
            raise ValueError(f"surface_stuck magnitude is a normalised aileron position in [-1, 1], got {magnitude}")
        if fault == "sensor_noise" and not magnitude > 0:
            raise ValueError(f"sensor_noise magnitude is the factor on the GPS noise (e.g. 5), > 0, got {magnitude}")
        f = InjectedFault(vehicle_id, fault, magnitude, self.t, self.t + duration if duration > 0 else math.inf)
        self.faults.append(f)
        self._apply_faults(vehicle_id)
        return f

    def start_due_events(self) -> list[InjectedFault]:
        """Start the scenario's scheduled faults whose time has come (call after each `step`).

        An event at time t starts on the first step with sim time >= t (within 1e-9 s) and acts
        from the next physics step, like `inject_fault`. Events for vehicles that are not (or no
        longer) in the simulation are dropped.
        """
        started = []
        while self._events and self._events[0].t <= self.t + 1e-9:
            e = self._events.pop(0)
            if e.vehicle in self.vehicles:
                started.append(self.inject_fault(e.vehicle, e.fault, e.magnitude, e.duration))
        return started

    @property
    def pending_events(self) -> int:
        """Scheduled faults still to start."""
        return len(self._events)

    def active_faults(self, vehicle_id: str) -> list[InjectedFault]:
        return [f for f in self.faults if f.vehicle_id == vehicle_id and f.onset <= self.t < f.end]

    def _apply_faults(self, vehicle_id: str) -> None:
        v = self.vehicles.get(vehicle_id)
        if v is None or not hasattr(v, "set_faults"):
            return
        active = {f.fault: f for f in self.active_faults(vehicle_id)}
        stuck = active["surface_stuck"].magnitude if "surface_stuck" in active else None
        v.set_faults(engine_out="engine_out" in active, stuck_aileron=stuck)

    def _expire_faults(self) -> list[InjectedFault]:
        ended = [f for f in self.faults if f.end <= self.t and not f.cleared]
        for f in ended:
            f.cleared = True
            self._apply_faults(f.vehicle_id)
        return ended

    @property
    def t(self) -> float:
        """Simulation time, s (exact multiple of the physics step)."""
        return self.k / self.physics_rate

    def set_command(self, vehicle_id: str, cmd: HeadingAltSpeedCommand | MultirotorCommand) -> None:
        """Fly a baseline-autopilot command directly (MAVLink endpoint, studies), bypassing the setpoint modes."""
        self.autopilots[vehicle_id].set_direct(cmd)

    def set_setpoint(self, vehicle_id: str, sp: Setpoint) -> str:
        """Fly an AutopilotSetpoint from now on: '' if accepted, else why not (the previous mode goes on)."""
        return self.autopilots[vehicle_id].set_setpoint(sp)

    def step(self) -> list[InjectedFault]:
        """Advance one physics step; returns the faults that ended at this step."""
        guide = self._guidance.due(self.k)
        if self.turbulence > 0.0 or self._gusting:
            self._apply_gusts()
        for vid, ap in self.autopilots.items():
            if vid in self.failed:
                continue  # frozen where its model failed
            try:
                ap.step(guide)
            except Exception as exc:  # a model outside its tables must not end the team's simulation
                self.failed[vid] = f"{type(exc).__name__}: {str(exc)[:200]}"
        self.k += 1
        return self._expire_faults() if self.faults else []

    def _apply_gusts(self) -> None:
        """Draw this step's gust of every vehicle with wind from its state now; zero them once turbulence stops."""
        dt = 1.0 / self.physics_rate
        for vid, g in self.gusts.items():
            s = self.autopilots[vid].state()
            gust = g.step(s.airspeed, float(s.position[2]), float(s.rpy[2]), dt)
            self.vehicles[vid].set_gust(tuple(gust))
        self._gusting = self.turbulence > 0.0

    def states(self) -> dict[str, AircraftState]:
        return {vid: ap.state() for vid, ap in self.autopilots.items()}

    def gps_fix(self, vehicle_id: str, state: AircraftState | None = None) -> GpsFix:
        """One fix of the vehicle's GPS receiver now, with its active GPS faults."""
        lost, bias, factor = False, 0.0, 1.0
        for f in self.active_faults(vehicle_id):
            if f.fault == "gps_loss":
                lost = True
            elif f.fault == "gps_bias":
                bias += f.magnitude
            elif f.fault == "sensor_noise":
                factor *= f.magnitude
        s = state if state is not None else self.autopilots[vehicle_id].state()
        return self.gps[vehicle_id].measure(s, lost=lost, bias=bias, noise_factor=factor)

    def targets(self) -> list[TargetState]:
        t = self.t
        return [TargetState(tid, *m.at(t)) for tid, m in self._targets0.items()]

    def obstacles(self) -> list[ObstacleState]:
        """The scenario's obstacles now (spheres on their motions)."""
        t = self.t
        out = []
        for oid, m, r in self._obstacles0:
            p, v = m.at(t)
            out.append(ObstacleState(oid, p, v, r))
        return out

    def check_collisions(self, states: dict[str, AircraftState] | None = None) -> list[tuple[str, str]]:
        """(vehicle, what) for every vehicle that has entered a building or gone below the ground since the last call.

        The ground is the map frame's z = 0 less GROUND_TOLERANCE (a vehicle standing or landed on it is not in it).
        """
        st = states if states is not None else self.states()
        ids = list(st)
        now = collisions(ids, [st[v].position for v in ids], self.buildings, ground=-GROUND_TOLERANCE) if ids else {}
        new = [(v, what) for v, what in now.items() if self._in_collision.get(v) != what]
        self._in_collision = now
        return new


def mavlink_command(intent: VehicleIntent) -> MultirotorCommand:
    """The multirotor autopilot command that carries out a MAVLink client's intent.

    Disarmed: hold (which never arms). Otherwise the intent kinds map one to one:
    takeoff, land, position (go to), velocity (fly), rtl (go to the RTL point;
    the endpoint switches to landing there), hold.
    """
    yaw = intent.yaw if intent.yaw is not None else math.nan
    if not intent.armed:
        return MultirotorCommand.hold()
    if intent.kind == "takeoff" and intent.altitude is not None:
        return MultirotorCommand.takeoff(intent.altitude, yaw)
    if intent.kind == "land":
        return MultirotorCommand.land()
    if intent.kind in ("position", "rtl") and intent.target_enu is not None:
        return MultirotorCommand.goto(intent.target_enu, yaw, intent.speed if intent.speed is not None else math.nan)
    if intent.kind == "velocity" and intent.velocity_enu is not None:
        alt = intent.altitude if intent.altitude is not None else math.nan
        return MultirotorCommand.fly(intent.velocity_enu, yaw, alt, intent.yaw_rate or 0.0)
    return MultirotorCommand.hold(yaw)


def mavlink_setpoint(intent: VehicleIntent) -> Setpoint:
    """The fixed-wing setpoint mode that carries out a MAVLink client's intent (ArduPlane semantics).

    takeoff: TAKEOFF (climb to the altitude holding the heading); position (GUIDED, DO_REPOSITION):
    POSITION (fly there, loiter about it); rtl: RETURN about home at the RTL altitude (ArduPlane RTL
    loiters at home); land: LAND (descending loiter); velocity: VELOCITY; hold (LOITER, CIRCLE, and
    every manual mode without RC): HOLD (loiter where it began). The simulated plane starts flying:
    disarmed, it keeps loitering (a glide with the motor stopped is not modelled).
    """
    nan3 = (math.nan, math.nan, math.nan)
    speed = intent.speed if intent.speed is not None else math.nan
    target = tuple(float(v) for v in intent.target_enu) if intent.target_enu is not None else nan3
    if not intent.armed:
        return Setpoint(sm.MODE_HOLD)
    if intent.kind == "takeoff" and intent.altitude is not None:
        return Setpoint(sm.MODE_TAKEOFF, position=(math.nan, math.nan, float(intent.altitude)))
    if intent.kind == "land":
        return Setpoint(sm.MODE_LAND)
    if intent.kind == "rtl" and intent.target_enu is not None:
        return Setpoint(sm.MODE_RETURN, position=target, airspeed=speed)
    if intent.kind == "position" and intent.target_enu is not None:
        return Setpoint(sm.MODE_POSITION, position=target, airspeed=speed)
    if intent.kind == "velocity" and intent.velocity_enu is not None:
        v = tuple(float(x) for x in intent.velocity_enu)
        alt = intent.altitude if intent.altitude is not None else math.nan
        return Setpoint(sm.MODE_VELOCITY, velocity=v, altitude=alt)
    return Setpoint(sm.MODE_HOLD)
