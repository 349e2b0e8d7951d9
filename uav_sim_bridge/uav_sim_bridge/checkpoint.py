"""Checkpoints of the team simulator: its state at one simulated time, to resume after a crash (no ROS).

`capture(sim, wall_time)` takes a `Checkpoint` of a `TeamSimulator`; `write(path, cp)` writes it as
JSON, atomically (a temporary file in the same directory, then ``os.replace``); `read(path,
scenario)` reads one back and checks every field against physical ranges and against the scenario
it is meant to resume (a checkpoint of another scenario, seed, origin or vehicle set is refused
with the reason); `restore(sim, cp)` puts a freshly built simulator of that scenario into the
checkpoint's state. A bad file raises `CheckpointError` (a ValueError) whose one-line message
names the file and the field; nothing else escapes `read` (no crash on a hostile file).

What a checkpoint holds: the physics step (simulated time = step / physics rate, so time resumes
exactly where the checkpoint was taken), the steady wind and the turbulence intensity, every
injected fault (active or ended) and how many of the scenario's scheduled faults have started,
the targets' positions and velocities (a function of time: checked on restore), and per vehicle:
position (ENU), ground velocity, attitude, body rates, airspeed, the surfaces and throttle last
applied, the baseline autopilot's set-point and its internal state (`INTERNALS`: the fixed-wing
PID integrators; the unicycle's turn and climb rates; the F450's cascade - latched points,
velocity and rate integrators, set-points, motor commands; the point mass's references), and the
setpoint-mode autopilot above it (the mode and setpoint flown, armed/parked, home, the latched
hold centre, altitude, yaw and speed).

Resumable models: `RESUMABLE_MODELS` (the 6-DOF JSBSim fixed wing and F450, the unicycle and the
point mass). A JSBSim aircraft is restarted in flight through its ``ic/`` properties (``ic/lat-geod-deg``,
``ic/long-gc-deg``, ``ic/h-sl-ft``, ``ic/phi-rad``, ``ic/theta-rad``, ``ic/psi-true-rad``, body
ground velocity ``ic/u-fps``, ``ic/v-fps``, ``ic/w-fps``, ``ic/p-rad_sec``, ``ic/q-rad_sec``,
``ic/r-rad_sec``) and ``run_ic``; the Zagi's thrust is an external force of the throttle position
(no engine state to restore); the F450's rotors are first spun up to hover at the checkpoint's
place (`JSBSimMultirotor.reinitialize`, whose ``run_ic`` keeps the rotor speeds: the rotor speeds
are the hover ones, not the checkpoint's), a landed one is set down on its gear. What is not
kept: JSBSim's integrator history (its multi-step integrators restart), the rotor speeds, the
random streams (GPS noise, turbulence gusts start again from their seeds at the resume), and
everything between the checkpoint and the crash. The chain4 model is not resumable: `capture`
says so (`Checkpoint.unresumable`), and a checkpoint with it is refused with the reason.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uav_sim_bridge import frames
from uav_sim_bridge.models.multirotor import MODES as MR_MODES
from uav_sim_bridge.models.multirotor import MultirotorCommand
from uav_sim_bridge.models.setpoint_modes import MODE_NAMES, Setpoint
from uav_sim_bridge.models.types import AircraftState, HeadingAltSpeedCommand, SurfaceCommand
from uav_sim_bridge.scenario import SCHEDULED_FAULTS, Scenario, VehicleSpec
from uav_team_common import validate as V
from uav_team_common.vehicle_catalog import vehicle_model

FORMAT = "uav_sim_bridge checkpoint"
VERSION = 1
MAX_FILE_BYTES = 4_000_000  # a checkpoint of a full team is a few kB per vehicle
MAX_VEHICLES = 1_000
MAX_FAULTS = 10_000
MAX_TIME_S = V.MAX_DURATION_S * 10  # 1e7 s of simulated time
MAX_BODY_RATE = V.MAX_RATE_RADS  # rad/s
MAX_INTERNAL = 1.0e4  # |x| of an autopilot internal (integrators of normalised commands, rad, m/s)
#: Per model, the baseline autopilot's internal state: attribute paths from the vehicle object and their kind
#: (num: a finite number; bool; mode: None or a MultirotorCommand mode; vec3 / vec4: finite numbers; opt3: vec3 or
#: None). The fixed wing's PID integrators and last commands; the unicycle's turn, climb, speed and yaw; the F450's
#: cascade (latched points, velocity and rate integrators, set-points, motor commands, hover throttle); the point
#: mass's velocity, reference, latched points and integrator.
INTERNALS: dict[str, dict[str, str]] = {
    "zagi_mav": {
        f"autopilot.{k}": "num"
        for k in ("_i_heading", "_i_roll", "_i_climb", "_i_pitch", "_i_speed", "_last_bank_cmd", "_last_pitch_cmd")
    },
    "unicycle": {"_omega": "num", "_climb": "num", "_speed": "num", "_yaw": "num"},
    "f450": {
        "controller._s.armed": "bool",
        "controller._s.mode": "mode",
        "controller._s.latched_position": "vec3",
        "controller._s.latched_yaw": "num",
        "controller._s.vel_int": "vec3",
        "controller._s.rate_int": "vec3",
        "controller._s.prev_rates": "opt3",
        "controller._s.vel_sp_prev": "opt3",
        "controller._s.touchdown_timer": "num",
        "controller._vel_sp": "vec3",
        "controller._acc_sp": "vec3",
        "controller._setpoint.thrust": "vec3",
        "controller._setpoint.yaw": "num",
        "controller._setpoint.yaw_rate": "num",
        "_last_motors": "vec4",
        "aircraft._hover_throttle": "num",
    },
    "point_mass": {
        "_vel": "vec3",
        "_yaw": "num",
        "_yaw_rate": "num",
        "_armed": "bool",
        "_mode": "mode",
        "_latch": "vec3",
        "_latch_yaw": "num",
        "_v_ref": "vec3",
        "_integral": "vec3",
    },
}
#: The models a checkpoint resumes: those whose internal state is listed above (a model of the vehicle catalog
#: without an entry is captured as unresumable).
RESUMABLE_MODELS = tuple(INTERNALS)
#: The resumable models that hover (the catalog says which do): they fly a MultirotorCommand.
HOVER_MODELS = tuple(m for m in RESUMABLE_MODELS if vehicle_model(m).hovering)
MODE_PHASES = ("", "landing", "landed")


class CheckpointError(ValueError):
    """A checkpoint that cannot be used: the message names the file, the field and the reason (one line)."""


@dataclass(frozen=True)
class VehicleCheckpoint:
    id: str
    model: str
    spawned: bool  # not one of the scenario's vehicles (spawned at run time)
    position: tuple[float, float, float]  # m, ENU
    velocity: tuple[float, float, float]  # m/s, ENU, ground
    rpy: tuple[float, float, float]  # rad, FLU body in ENU (REP 103)
    body_rates: tuple[float, float, float]  # rad/s, FLU
    airspeed: float  # m/s
    surfaces: tuple[float, float, float, float]  # aileron, elevator, rudder, throttle last applied (fixed wing)
    commanded_throttle: float  # what the autopilot asked, before any fault
    command: (
        tuple[float, float, float, float, float] | None
    )  # fixed wing: yaw, yaw_rate, altitude, airspeed, climb_rate
    internals: Mapping[str, Any]  # the baseline autopilot's internal state (INTERNALS[model])
    setpoint: Setpoint  # the setpoint mode flown
    direct: bool  # flying a command set directly (MAVLink), not a setpoint
    phase: str
    parked: bool  # a landed fixed wing (its physics stopped)
    home: tuple[float, float]
    center: tuple[float, float]
    altitude: float  # latched, m (NaN = none yet)
    yaw: float  # latched, rad
    speed: float  # latched, m/s
    mr_command: Mapping[str, Any] | None = None  # hovering models: the MultirotorCommand flown (MR_COMMAND fields)


@dataclass(frozen=True)
class Checkpoint:
    scenario: str
    seed: int
    origin: tuple[float, float, float]
    scenario_vehicles: tuple[tuple[str, str], ...]  # (id, model) of the scenario file
    physics_rate: float
    step: int  # physics steps since 0: t = step / physics_rate
    wall_time: float  # s since the epoch when it was taken (its age at a resume)
    wind: tuple[float, float, float]
    turbulence: float
    events_started: int  # of the scenario's scheduled faults (sorted by time)
    faults: tuple[dict, ...]  # vehicle_id, fault, magnitude, onset, end (None = permanent), cleared
    targets: tuple[tuple[str, tuple[float, float, float], tuple[float, float, float]], ...]
    vehicles: tuple[VehicleCheckpoint, ...]
    unresumable: tuple[str, ...] = field(default=())  # vehicles whose model cannot be resumed (why, per vehicle)

    @property
    def t(self) -> float:
        return self.step / self.physics_rate


# -- capture ------------------------------------------------------------------------------
def _f3(v) -> tuple[float, float, float]:
    return tuple(float(x) for x in v)  # type: ignore[return-value]


def _vehicle(sim, vid: str, spawned: bool) -> VehicleCheckpoint:
    ap = sim.autopilots[vid]
    veh = sim.vehicles[vid]
    s = ap.state()
    model = sim.models[vid]
    internals = {k: _plain(_get(veh, k)) for k in INTERNALS[model]}
    surfaces = (0.0, 0.0, 0.0, 0.0)
    commanded = 0.0  # a kinematic model has no engine (its throttle is NaN)
    if model == "zagi_mav":
        c = veh.aircraft.last_command
        surfaces = (float(c.aileron), float(c.elevator), float(c.rudder), float(c.throttle))
        commanded = float(veh.throttle)
    elif model == "f450":
        commanded = float(veh.throttle)
    cmd = veh.command
    command, mr_command = None, None
    if model in HOVER_MODELS:
        mr_command = {
            "mode": cmd.mode,
            "position": None if cmd.position is None else [float(x) for x in cmd.position],
            "velocity": None if cmd.velocity is None else [float(x) for x in cmd.velocity],
            "yaw": float(cmd.yaw),
            "altitude": float(cmd.altitude),
            "yaw_rate": float(cmd.yaw_rate),
            "speed": float(cmd.speed),
        }
    else:
        command = (float(cmd.yaw), float(cmd.yaw_rate), float(cmd.altitude), float(cmd.airspeed), float(cmd.climb_rate))
    return VehicleCheckpoint(
        id=vid,
        model=model,
        spawned=spawned,
        position=_f3(s.position),
        velocity=_f3(s.velocity),
        rpy=_f3(s.rpy),
        body_rates=_f3(s.body_rates),
        airspeed=float(s.airspeed),
        surfaces=surfaces,
        commanded_throttle=commanded,
        command=command,
        internals=internals,
        setpoint=ap.setpoint,
        direct=bool(ap._direct),
        phase=ap.phase,
        parked=ap._parked is not None,
        home=(float(ap.home[0]), float(ap.home[1])),
        center=(float(ap._center[0]), float(ap._center[1])),
        altitude=float(ap._altitude),
        yaw=float(ap._yaw),
        speed=float(ap._speed),
        mr_command=mr_command,
    )


def _get(obj, path: str):
    for name in path.split("."):
        obj = getattr(obj, name)
    return obj


def _plain(x):
    """An internal value as JSON has it (NaN: null)."""
    if x is None or isinstance(x, (bool, str)):
        return x
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, (list, tuple, np.ndarray)):
        return [float(v) for v in x]
    return float(x)


def _set(obj, path: str, value) -> None:
    """Set an internal (a frozen dataclass on the way, the controller's set-point, is replaced)."""
    import dataclasses

    *parents, name = path.split(".")
    chain = [obj]
    for p in parents:
        chain.append(getattr(chain[-1], p))
    target = chain[-1]
    old = getattr(target, name, None)  # e.g. MultirotorVehicle._last_motors: set at its first step
    if isinstance(old, list):
        value = [float(v) for v in value]
    elif isinstance(old, tuple) or (old is None and name == "prev_rates"):
        value = None if value is None else tuple(float(v) for v in value)
    elif isinstance(old, np.ndarray) or (old is None and value is not None and isinstance(value, (list, tuple))):
        value = None if value is None else np.array(value, dtype=float)
    if dataclasses.is_dataclass(target) and type(target).__dataclass_params__.frozen:
        setattr(chain[-2], parents[-1], dataclasses.replace(target, **{name: value}))
    else:
        setattr(target, name, value)


def capture(sim, wall_time: float) -> Checkpoint:
    """The simulator's state now (call between physics steps)."""
    sc: Scenario = sim.scenario
    scenario_ids = {v.id for v in sc.vehicles}
    resumable = [v for v in sim.autopilots if sim.models[v] in RESUMABLE_MODELS]
    unresumable = tuple(f"{v} ({sim.models[v]})" for v in sim.autopilots if sim.models[v] not in RESUMABLE_MODELS)
    return Checkpoint(
        scenario=sc.name,
        seed=int(sc.seed),
        origin=(float(sc.origin.lat), float(sc.origin.lon), float(sc.origin.alt)),
        scenario_vehicles=tuple((v.id, v.model) for v in sc.vehicles),
        physics_rate=float(sim.physics_rate),
        step=int(sim.k),
        wall_time=float(wall_time),
        wind=_f3(sim.wind),
        turbulence=float(sim.turbulence),
        events_started=len(sc.events) - sim.pending_events,
        faults=tuple(
            {
                "vehicle_id": f.vehicle_id,
                "fault": f.fault,
                "magnitude": float(f.magnitude),
                "onset": float(f.onset),
                "end": None if math.isinf(f.end) else float(f.end),
                "cleared": bool(f.cleared),
            }
            for f in sim.faults
        ),
        targets=tuple((tg.id, _f3(tg.position), _f3(tg.velocity)) for tg in sim.targets()),
        vehicles=tuple(_vehicle(sim, v, v not in scenario_ids) for v in resumable),
        unresumable=unresumable,
    )


# -- JSON ----------------------------------------------------------------------------------
def _j(x: float) -> float | None:
    """JSON has no NaN: NaN (= not given) is written as null."""
    return None if isinstance(x, float) and math.isnan(x) else x


def _sp(sp: Setpoint) -> dict:
    return {
        "mode": sp.mode,
        "yaw": _j(sp.yaw),
        "yaw_rate": _j(sp.yaw_rate),
        "altitude": _j(sp.altitude),
        "airspeed": _j(sp.airspeed),
        "position": [_j(float(x)) for x in sp.position],
        "velocity": [_j(float(x)) for x in sp.velocity],
    }


def to_dict(cp: Checkpoint) -> dict:
    return {
        "format": FORMAT,
        "version": VERSION,
        "scenario": {
            "name": cp.scenario,
            "seed": cp.seed,
            "origin": list(cp.origin),
            "vehicles": [list(v) for v in cp.scenario_vehicles],
        },
        "physics_rate": cp.physics_rate,
        "step": cp.step,
        "t": cp.t,
        "wall_time": cp.wall_time,
        "wind": list(cp.wind),
        "turbulence": cp.turbulence,
        "events_started": cp.events_started,
        "faults": [dict(f) for f in cp.faults],
        "targets": [{"id": i, "position": list(p), "velocity": list(v)} for i, p, v in cp.targets],
        "unresumable": list(cp.unresumable),
        "vehicles": [
            {
                "id": v.id,
                "model": v.model,
                "spawned": v.spawned,
                "position": list(v.position),
                "velocity": list(v.velocity),
                "rpy": list(v.rpy),
                "body_rates": list(v.body_rates),
                "airspeed": v.airspeed,
                "surfaces": list(v.surfaces),
                "commanded_throttle": v.commanded_throttle,
                "command": None if v.command is None else [_j(x) for x in v.command],
                "mr_command": None
                if v.mr_command is None
                else {k: (_j(x) if isinstance(x, float) else x) for k, x in v.mr_command.items()},
                "internals": {k: (_j(x) if isinstance(x, float) else x) for k, x in v.internals.items()},
                "setpoint": _sp(v.setpoint),
                "direct": v.direct,
                "phase": v.phase,
                "parked": v.parked,
                "home": list(v.home),
                "center": list(v.center),
                "altitude": _j(v.altitude),
                "yaw": _j(v.yaw),
                "speed": _j(v.speed),
            }
            for v in cp.vehicles
        ],
    }


def write(path: str | Path, cp: Checkpoint, durable: bool = False) -> Path:
    """Write `cp` to `path` atomically: a reader sees the previous checkpoint or this one, never a mix.

    Atomic against a killed process (the rename is); `durable` also fsyncs the file before the
    rename, against a machine crash (about 5 ms of the 7 ms a 5-vehicle checkpoint takes here).
    """
    path = Path(path)
    text = json.dumps(to_dict(cp), allow_nan=False, separators=(",", ":"))
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
            fh.flush()
            if durable:
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return path


# -- reading: every field checked -------------------------------------------------------------
class _Obj:
    """A JSON object being checked: every key read is named in errors; unknown keys are refused."""

    def __init__(self, d: object, where: str) -> None:
        if not isinstance(d, dict):
            raise V.Rejected(where or "<top level>", f"expected an object, got {V.excerpt(d)}")
        self.d, self.where, self.used = d, where, set()

    def name(self, key: str) -> str:
        return f"{self.where}.{key}" if self.where else key

    def get(self, key: str) -> Any:
        if key not in self.d:
            raise V.Rejected(self.name(key), "missing")
        self.used.add(key)
        return self.d[key]

    def done(self) -> None:
        extra = sorted(set(self.d) - self.used)
        if extra:
            raise V.Rejected(self.name(str(extra[0])), f"unknown key (known: {', '.join(sorted(self.used))})")

    def num(self, key: str, lo: float, hi: float, unit: str = "") -> float:
        return V.number(self.name(key), self.get(key), lo, hi, unit)

    def opt(self, key: str, lo: float, hi: float, unit: str = "") -> float:
        x = self.get(key)
        return math.nan if x is None else V.number(self.name(key), x, lo, hi, unit)

    def boolean(self, key: str) -> bool:
        x = self.get(key)
        if not isinstance(x, bool):
            raise V.Rejected(self.name(key), f"expected true or false, got {V.excerpt(x)}")
        return x

    def text(self, key: str, choices: tuple[str, ...] | None = None) -> str:
        x = self.get(key)
        if not isinstance(x, str) or len(x) > 200:
            raise V.Rejected(self.name(key), f"expected a short string, got {V.excerpt(x)}")
        if choices is not None and x not in choices:
            raise V.Rejected(self.name(key), f"{V.excerpt(x)} is not one of {', '.join(map(repr, choices))}")
        return x

    def integer(self, key: str, lo: int, hi: int) -> int:
        x = self.get(key)
        if isinstance(x, bool) or not isinstance(x, int) or not lo <= x <= hi:
            raise V.Rejected(self.name(key), f"expected an integer in [{lo}, {hi}], got {V.excerpt(x)}")
        return x

    def array(self, key: str, n: int | None = None, hi: int = MAX_VEHICLES) -> list:
        x = self.get(key)
        if not isinstance(x, list):
            raise V.Rejected(self.name(key), f"expected a list, got {V.excerpt(x)}")
        if n is not None and len(x) != n:
            raise V.Rejected(self.name(key), f"expected {n} entries, got {len(x)}")
        if len(x) > hi:
            raise V.Rejected(self.name(key), f"{len(x)} entries: more than {hi}")
        return x

    def nums(self, key: str, n: int, lo: float, hi: float, unit: str = "", optional: bool = False) -> tuple:
        out = []
        for i, x in enumerate(self.array(key, n)):
            what = f"{self.name(key)}[{i}]"
            out.append(math.nan if (optional and x is None) else V.number(what, x, lo, hi, unit))
        return tuple(out)

    def ident(self, key: str) -> str:
        return V.identifier(self.name(key), self.get(key))


def _position(o: _Obj, key: str) -> tuple[float, float, float]:
    x, y = o.nums(key, 3, -V.MAX_HORIZONTAL_M, V.MAX_HORIZONTAL_M, "m")[:2]
    z = V.number(f"{o.name(key)}[2]", o.get(key)[2], V.MIN_ALTITUDE_M, V.MAX_ALTITUDE_M, "m")
    return (x, y, z)


def _velocity(o: _Obj, key: str, hi: float = V.MAX_SPEED_MS) -> tuple[float, float, float]:
    v = o.nums(key, 3, -hi, hi, "m/s")
    if math.sqrt(sum(x * x for x in v)) > hi:
        raise V.Rejected(o.name(key), f"|v| = {math.sqrt(sum(x * x for x in v)):g} m/s exceeds {hi:g} m/s")
    return v


def _setpoint(o: _Obj) -> Setpoint:
    mode = o.integer("mode", 0, 255)
    if mode not in MODE_NAMES:
        raise V.Rejected(o.name("mode"), f"unknown mode {mode} (known: {sorted(MODE_NAMES)})")
    h = V.MAX_HORIZONTAL_M
    pos = o.nums("position", 3, -h, h, "m", optional=True)
    if not math.isnan(pos[2]) and not V.MIN_ALTITUDE_M <= pos[2] <= V.MAX_ALTITUDE_M:
        raise V.Rejected(
            o.name("position[2]"), f"{pos[2]:g} m is outside [{V.MIN_ALTITUDE_M:g}, {V.MAX_ALTITUDE_M:g}] m"
        )
    sp = Setpoint(
        mode=mode,
        yaw=o.opt("yaw", -V.MAX_ANGLE_RAD, V.MAX_ANGLE_RAD, "rad"),
        yaw_rate=o.opt("yaw_rate", -V.MAX_RATE_RADS, V.MAX_RATE_RADS, "rad/s"),
        altitude=o.opt("altitude", V.MIN_ALTITUDE_M, V.MAX_ALTITUDE_M, "m"),
        airspeed=o.opt("airspeed", 0.0, V.MAX_SPEED_MS, "m/s"),
        position=pos,
        velocity=o.nums("velocity", 3, -V.MAX_SPEED_MS, V.MAX_SPEED_MS, "m/s", optional=True),
    )
    o.done()
    return sp


def _vehicle_from(o: _Obj, t: float) -> VehicleCheckpoint:
    model = o.text("model")
    if model not in RESUMABLE_MODELS:
        raise V.Rejected(o.name("model"), f"{model!r} cannot be resumed (resumable: {', '.join(RESUMABLE_MODELS)})")
    internals_o = _Obj(o.get("internals"), o.name("internals"))
    internals = {k: _internal(internals_o, k, kind) for k, kind in INTERNALS[model].items()}
    internals_o.done()
    if model in HOVER_MODELS:
        if o.get("command") is not None:
            raise V.Rejected(o.name("command"), "a hovering model flies mr_command (command must be null)")
        return _finish_vehicle(o, model, None, _mr_command(_Obj(o.get("mr_command"), o.name("mr_command"))), internals)
    if o.get("mr_command") is not None:
        raise V.Rejected(o.name("mr_command"), f"a {model} flies command (mr_command must be null)")
    cmd = o.array("command", 5)
    command = (
        V.number(o.name("command[0] (yaw)"), cmd[0], -V.MAX_ANGLE_RAD, V.MAX_ANGLE_RAD, "rad"),
        V.number(o.name("command[1] (yaw_rate)"), cmd[1], -V.MAX_RATE_RADS, V.MAX_RATE_RADS, "rad/s"),
        math.nan
        if cmd[2] is None
        else V.number(o.name("command[2] (altitude)"), cmd[2], V.MIN_ALTITUDE_M, V.MAX_ALTITUDE_M, "m"),
        V.number(o.name("command[3] (airspeed)"), cmd[3], 0.0, V.MAX_SPEED_MS, "m/s"),
        math.nan if cmd[4] is None else V.number(o.name("command[4] (climb_rate)"), cmd[4], -100.0, 100.0, "m/s"),
    )
    if math.isnan(command[2]) and math.isnan(command[4]):
        raise V.Rejected(o.name("command"), "neither an altitude nor a climb rate (one must be given)")
    return _finish_vehicle(o, model, command, None, internals)


def _internal(o: _Obj, key: str, kind: str):
    x = o.get(key)
    what = o.name(key)
    if kind == "num":
        return V.number(what, x, -MAX_INTERNAL, MAX_INTERNAL)
    if kind == "bool":
        return o.boolean(key)
    if kind == "mode":
        if x is not None and x not in MR_MODES:
            raise V.Rejected(what, f"{V.excerpt(x)} is not a multirotor mode ({', '.join(MR_MODES)}) or null")
        return x
    if kind == "opt3" and x is None:
        return None
    n = 4 if kind == "vec4" else 3
    return [float(v) for v in o.nums(key, n, -MAX_INTERNAL, MAX_INTERNAL)]


def _mr_command(o: _Obj) -> dict:
    mode = o.text("mode", MR_MODES)
    out: dict[str, Any] = {"mode": mode}
    for key in ("position", "velocity"):
        if o.get(key) is None:
            out[key] = None
        elif key == "position":
            out[key] = list(_position(o, key))
        else:
            out[key] = list(_velocity(o, key))
    if mode == "position" and out["position"] is None:
        raise V.Rejected(o.name("position"), "mode 'position' needs a position")
    if mode == "velocity" and out["velocity"] is None:
        raise V.Rejected(o.name("velocity"), "mode 'velocity' needs a velocity")
    out["yaw"] = o.opt("yaw", -V.MAX_ANGLE_RAD, V.MAX_ANGLE_RAD, "rad")
    out["altitude"] = o.opt("altitude", V.MIN_ALTITUDE_M, V.MAX_ALTITUDE_M, "m")
    if mode == "takeoff" and math.isnan(out["altitude"]):
        raise V.Rejected(o.name("altitude"), "mode 'takeoff' needs an altitude")
    out["yaw_rate"] = o.num("yaw_rate", -V.MAX_RATE_RADS, V.MAX_RATE_RADS, "rad/s")
    out["speed"] = o.opt("speed", 0.0, V.MAX_SPEED_MS, "m/s")
    o.done()
    return out


def _finish_vehicle(o: _Obj, model: str, command, mr_command, internals) -> VehicleCheckpoint:
    surf = o.array("surfaces", 4)
    aileron, elevator, rudder = (
        V.number(o.name(f"surfaces[{i}] ({n})"), surf[i], -1.0, 1.0)
        for i, n in enumerate(("aileron", "elevator", "rudder"))
    )
    throttle = V.number(o.name("surfaces[3] (throttle)"), surf[3], 0.0, 1.0)
    sp_o = _Obj(o.get("setpoint"), o.name("setpoint"))
    v = VehicleCheckpoint(
        id=o.ident("id"),
        model=model,
        spawned=o.boolean("spawned"),
        position=_position(o, "position"),
        velocity=_velocity(o, "velocity"),
        rpy=(
            V.number(o.name("rpy[0] (roll)"), o.array("rpy", 3)[0], -math.pi - 1e-6, math.pi + 1e-6, "rad"),
            V.number(o.name("rpy[1] (pitch)"), o.get("rpy")[1], -math.pi / 2 - 1e-6, math.pi / 2 + 1e-6, "rad"),
            V.number(o.name("rpy[2] (yaw)"), o.get("rpy")[2], -math.pi - 1e-6, math.pi + 1e-6, "rad"),
        ),
        body_rates=o.nums("body_rates", 3, -MAX_BODY_RATE, MAX_BODY_RATE, "rad/s"),
        airspeed=o.num("airspeed", 0.0, V.MAX_SPEED_MS, "m/s"),
        surfaces=(aileron, elevator, rudder, throttle),
        commanded_throttle=o.num("commanded_throttle", 0.0, 1.0),
        command=command,
        internals=internals,
        setpoint=_setpoint(sp_o),
        direct=o.boolean("direct"),
        phase=o.text("phase", MODE_PHASES),
        parked=o.boolean("parked"),
        home=o.nums("home", 2, -V.MAX_HORIZONTAL_M, V.MAX_HORIZONTAL_M, "m"),
        center=o.nums("center", 2, -V.MAX_HORIZONTAL_M, V.MAX_HORIZONTAL_M, "m"),
        altitude=o.opt("altitude", V.MIN_ALTITUDE_M, V.MAX_ALTITUDE_M, "m"),
        yaw=o.opt("yaw", -V.MAX_ANGLE_RAD, V.MAX_ANGLE_RAD, "rad"),
        speed=o.opt("speed", 0.0, V.MAX_SPEED_MS, "m/s"),
        mr_command=mr_command,
    )
    o.done()
    if v.parked != (v.phase == "landed") and model == "zagi_mav":
        raise V.Rejected(o.name("parked"), f"parked={v.parked} contradicts phase {v.phase!r}")
    return v


def _fault_from(o: _Obj, t: float, vehicles: set[str]) -> dict:
    vid = o.ident("vehicle_id")
    onset = o.num("onset", 0.0, t + 1e-6, "s")
    end = o.get("end")
    f = {
        "vehicle_id": vid,
        "fault": o.text("fault", tuple(SCHEDULED_FAULTS)),
        "magnitude": o.num("magnitude", -1e4, 1e4),
        "onset": onset,
        "end": None if end is None else o.num("end", onset, MAX_TIME_S + V.MAX_DURATION_S, "s"),
        "cleared": o.boolean("cleared"),
    }
    o.done()
    return f


def from_dict(d: object) -> Checkpoint:
    """A checkpoint from its JSON form; raises V.Rejected naming the first bad field."""
    o = _Obj(d, "")
    fmt = o.get("format")
    if fmt != FORMAT:
        raise V.Rejected("format", f"not a simulator checkpoint (format {V.excerpt(fmt)}, expected {FORMAT!r})")
    version = o.get("version")
    if version != VERSION:
        raise V.Rejected("version", f"version {V.excerpt(version)} is not supported (this simulator reads {VERSION})")
    sc = _Obj(o.get("scenario"), "scenario")
    name = sc.text("name")
    seed = sc.integer("seed", -(2**63), 2**64)
    lat, lon, alt = sc.nums("origin", 3, -1e4, 1e5)
    V.number("scenario.origin[0] (lat)", lat, -90.0, 90.0, "deg")
    V.number("scenario.origin[1] (lon)", lon, -180.0, 180.0, "deg")
    V.number("scenario.origin[2] (alt)", alt, -1000.0, 10000.0, "m")
    origin = (lat, lon, alt)
    sv = []
    for i, pair in enumerate(sc.array("vehicles")):
        if not (isinstance(pair, list) and len(pair) == 2 and all(isinstance(x, str) for x in pair)):
            raise V.Rejected(f"scenario.vehicles[{i}]", f"expected [id, model], got {V.excerpt(pair)}")
        sv.append((V.identifier(f"scenario.vehicles[{i}]", pair[0]), pair[1]))
    sc.done()
    physics_rate = o.num("physics_rate", 10.0, 2000.0, "Hz")
    step = o.integer("step", 0, int(MAX_TIME_S * 2000))
    t = o.num("t", 0.0, MAX_TIME_S, "s")
    if abs(step / physics_rate - t) > 1e-6 * max(1.0, t):
        raise V.Rejected("t", f"{t:g} s does not match step {step} at {physics_rate:g} Hz ({step / physics_rate:g} s)")
    wall = o.num("wall_time", 0.0, 1e11, "s")
    wind = o.nums("wind", 3, -V.MAX_WIND_MS, V.MAX_WIND_MS, "m/s")
    if math.sqrt(sum(x * x for x in wind)) > V.MAX_WIND_MS:
        raise V.Rejected("wind", f"|wind| exceeds {V.MAX_WIND_MS:g} m/s")
    turbulence = o.num("turbulence", 0.0, V.MAX_TURBULENCE_MS, "m/s")
    events_started = o.integer("events_started", 0, 10**6)
    vehicles = []
    seen: set[str] = set()
    for i, vd in enumerate(o.array("vehicles")):
        v = _vehicle_from(_Obj(vd, f"vehicles[{i}]"), t)
        if v.id in seen:
            raise V.Rejected(f"vehicles[{i}].id", f"{v.id!r} appears twice")
        seen.add(v.id)
        vehicles.append(v)
    faults = tuple(
        _fault_from(_Obj(fd, f"faults[{i}]"), t, seen) for i, fd in enumerate(o.array("faults", hi=MAX_FAULTS))
    )
    targets = []
    for i, td in enumerate(o.array("targets")):
        to = _Obj(td, f"targets[{i}]")
        targets.append((to.ident("id"), _position(to, "position"), _velocity(to, "velocity")))
        to.done()
    unresumable = tuple(V.short(str(x), 100) for x in o.array("unresumable"))
    o.done()
    return Checkpoint(
        scenario=name,
        seed=seed,
        origin=origin,
        scenario_vehicles=tuple(sv),
        physics_rate=physics_rate,
        step=step,
        wall_time=wall,
        wind=wind,
        turbulence=turbulence,
        events_started=events_started,
        faults=faults,
        targets=tuple(targets),
        vehicles=tuple(vehicles),
        unresumable=unresumable,
    )


def _no_constants(name: str) -> float:
    raise ValueError(f"{name} is not a number JSON allows")


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict:
    d: dict = {}
    for k, v in pairs:
        if k in d:
            raise ValueError(f"duplicate key {V.excerpt(k)}")
        d[k] = v
    return d


def parse(text: str, source: str = "<checkpoint>") -> Checkpoint:
    """Parse and check a checkpoint's JSON text; CheckpointError (one line) for anything wrong."""
    try:
        d = json.loads(text, parse_constant=_no_constants, object_pairs_hook=_no_duplicates)
    except RecursionError:
        raise CheckpointError(f"checkpoint {source}: nested too deeply (not a checkpoint)") from None
    except ValueError as exc:  # JSONDecodeError, NaN/Infinity, duplicate keys
        raise CheckpointError(f"checkpoint {source}: not valid JSON: {V.short(str(exc), 200)}") from None
    try:
        return from_dict(d)
    except V.Rejected as exc:
        raise CheckpointError(f"checkpoint {source}: {exc.what}: {V.short(exc.reason, 300)}") from None
    except (TypeError, IndexError, KeyError, AttributeError, OverflowError, RecursionError) as exc:
        raise CheckpointError(
            f"checkpoint {source}: malformed ({type(exc).__name__}: {V.short(str(exc), 200)})"
        ) from None


def read(path: str | Path, scenario: Scenario | None = None, physics_rate: float | None = None) -> Checkpoint:
    """Read and check the checkpoint at `path` (and, given the scenario, that it is one of it)."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if not path.is_file():
            raise CheckpointError(f"checkpoint {path}: not a regular file")
        if size > MAX_FILE_BYTES:
            raise CheckpointError(f"checkpoint {path}: {size} bytes, more than {MAX_FILE_BYTES} (not a checkpoint)")
        with path.open("rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise CheckpointError(f"checkpoint {path}: cannot read it ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise CheckpointError(f"checkpoint {path}: not UTF-8 text (byte {exc.start})") from None
    cp = parse(text, str(path))
    if scenario is not None:
        why = mismatch(cp, scenario, physics_rate)
        if why:
            raise CheckpointError(f"checkpoint {path}: refused: {why}")
    return cp


def mismatch(cp: Checkpoint, scenario: Scenario, physics_rate: float | None = None) -> str:
    """'' if `cp` is a checkpoint of `scenario` (at `physics_rate`), else the reason it is not."""
    if cp.scenario != scenario.name:
        return f"it is of scenario {cp.scenario!r}, not {scenario.name!r}"
    if cp.seed != scenario.seed:
        return f"it is of seed {cp.seed}, the scenario's is {scenario.seed}"
    o = scenario.origin
    if any(abs(a - b) > 1e-9 for a, b in zip(cp.origin, (o.lat, o.lon, o.alt), strict=True)):
        return f"its origin {cp.origin} is not the scenario's ({o.lat}, {o.lon}, {o.alt})"
    mine = tuple((v.id, v.model) for v in scenario.vehicles)
    if cp.scenario_vehicles != mine:
        return f"its vehicle set {list(cp.scenario_vehicles)} is not the scenario's {list(mine)}"
    if physics_rate is not None and abs(cp.physics_rate - physics_rate) > 1e-9:
        return f"it was taken at a physics rate of {cp.physics_rate:g} Hz, this simulator runs {physics_rate:g} Hz"
    if cp.unresumable:
        return f"vehicles {', '.join(cp.unresumable)} have models that cannot be resumed"
    scenario_models = dict(mine)
    for v in cp.vehicles:
        if not v.spawned and scenario_models.get(v.id) != v.model:
            return f"vehicle {v.id} ({v.model}) is not a vehicle of the scenario"
        if v.spawned and v.id in scenario_models:
            return f"vehicle {v.id} is marked spawned but is one of the scenario's"
    if cp.events_started > len(scenario.events):
        return f"{cp.events_started} scheduled faults started, the scenario has {len(scenario.events)}"
    ids = {v.id for v in cp.vehicles}
    bad = sorted({f["vehicle_id"] for f in cp.faults} - ids - set(scenario_models))
    if bad:
        return f"faults of vehicles {bad} that are in neither the checkpoint nor the scenario"
    return ""


# -- restore --------------------------------------------------------------------------------
def _write_ic(f, origin, c: VehicleCheckpoint, wind_enu: tuple[float, float, float]) -> None:
    """A JSBSim executive's ic/ properties for the checkpoint's state (in flight)."""
    lat, lon, alt = frames.enu_to_geodetic(*c.position, origin)
    phi, theta, psi = frames.euler_enu_flu_to_ned_frd(*c.rpy)
    rot_nb = frames.rotation_matrix_from_euler(phi, theta, psi)  # FRD -> NED
    uvw = rot_nb.T @ frames.enu_to_ned(np.array(c.velocity))  # ground velocity in the body (ic/u,v,w-fps)
    pqr = frames.flu_to_frd(np.array(c.body_rates))
    wind_ned = frames.enu_to_ned(np.array(wind_enu, dtype=float))
    f["ic/terrain-elevation-ft"] = origin[2] * frames.M_TO_FT
    f["ic/lat-geod-deg"] = lat
    f["ic/long-gc-deg"] = lon
    f["ic/h-sl-ft"] = alt * frames.M_TO_FT
    f["ic/phi-rad"] = float(phi)
    f["ic/theta-rad"] = float(theta)
    f["ic/psi-true-rad"] = float(psi)
    wn, we = float(wind_ned[0]), float(wind_ned[1])
    f["ic/vw-mag-fps"] = math.hypot(wn, we) * frames.M_TO_FT
    f["ic/vw-dir-deg"] = math.degrees(math.atan2(we, wn)) if (wn or we) else 0.0
    f["ic/u-fps"] = float(uvw[0]) * frames.M_TO_FT
    f["ic/v-fps"] = float(uvw[1]) * frames.M_TO_FT
    f["ic/w-fps"] = float(uvw[2]) * frames.M_TO_FT
    f["ic/p-rad_sec"] = float(pqr[0])
    f["ic/q-rad_sec"] = float(pqr[1])
    f["ic/r-rad_sec"] = float(pqr[2])


def _restore_fixed_wing(veh, c: VehicleCheckpoint, wind_enu: tuple[float, float, float]) -> None:
    """Restart a FixedWingVehicle's JSBSim aircraft in flight in the checkpoint's state (ic/ properties)."""
    ac = veh.aircraft
    f = ac.fdm
    _write_ic(f, ac.origin, c, wind_enu)
    ac.apply(SurfaceCommand(*c.surfaces))
    if not f.run_ic():
        raise RuntimeError(f"{c.id}: JSBSim run_ic failed at the checkpoint's state")
    ac.set_wind(wind_enu)  # exactly (run_ic installs the IC wind)
    ac.invalidate_state()
    veh.reset_autopilot()  # the schedule from the aircraft's (restarted) clock; internals below
    veh._commanded_throttle = c.commanded_throttle


def _restore_multirotor(veh, c: VehicleCheckpoint, wind_enu: tuple[float, float, float]) -> None:
    """Restart an F450: its rotors spun up to hover at the checkpoint's place (JSBSimMultirotor.reinitialize),
    then the checkpoint's attitude, velocity and rates through ic/ and run_ic (which keeps the rotor speeds);
    on the ground (disarmed, at gear height) it is set down there."""
    ac = veh.aircraft
    x, y, z = c.position
    on_ground = not c.internals["controller._s.armed"] and z < ac.gear_height + 0.1
    ac.reinitialize(x=x, y=y, z=max(z, ac.gear_height + 0.06), yaw=c.rpy[2], on_ground=on_ground, wind_enu=wind_enu)
    if not on_ground:
        f = ac.fdm
        t0 = f.get_sim_time()
        _write_ic(f, ac.origin, c, wind_enu)
        if not f.run_ic():
            raise RuntimeError(f"{c.id}: JSBSim run_ic failed at the checkpoint's state")
        f.set_sim_time(t0)
    ac.set_wind(wind_enu)
    ac.invalidate_state()
    veh.reset_autopilot()


def _restore_kinematic(veh, c: VehicleCheckpoint) -> None:
    veh._pos = np.array(c.position, dtype=float)
    veh._yaw = float(c.rpy[2])


def restore(sim, cp: Checkpoint) -> list[str]:
    """Put `sim` (freshly built from the checkpoint's scenario) into the checkpoint's state.

    Returns one line per vehicle saying what was resumed. Raises CheckpointError (nothing changed
    that matters: the caller exits) if the checkpoint is not of this simulator's scenario.
    """
    from uav_sim_bridge.sim_core import InjectedFault  # noqa: PLC0415 (sim_core imports JSBSim)

    why = mismatch(cp, sim.scenario, sim.physics_rate)
    if why:
        raise CheckpointError(f"checkpoint refused: {why}")
    for vid in [v for v in sim.vehicles if v not in {c.id for c in cp.vehicles}]:
        sim.remove_vehicle(vid)  # removed at run time before the checkpoint
    sim.set_wind(cp.wind, turbulence=cp.turbulence)
    lines = []
    for c in cp.vehicles:
        if c.id not in sim.vehicles:  # spawned at run time: spawn it again (then set its state)
            sim.add_vehicle(VehicleSpec(c.id, c.model, c.position, c.rpy[2], max(c.airspeed, 1.0)))
        veh = sim.vehicles[c.id]
        if c.model == "zagi_mav":
            _restore_fixed_wing(veh, c, cp.wind)
        elif c.model == "f450":
            _restore_multirotor(veh, c, cp.wind)
        else:
            _restore_kinematic(veh, c)
        for k, x in c.internals.items():
            _set(veh, k, x)
        if c.model == "f450":
            veh.aircraft.set_motors(c.internals["_last_motors"])
        if c.mr_command is not None:
            veh.set_command(MultirotorCommand(**c.mr_command))
        else:
            veh.set_command(HeadingAltSpeedCommand(*c.command))
        ap = sim.autopilots[c.id]
        ap.home = c.home
        ap.setpoint = c.setpoint
        ap._direct = c.direct
        ap.phase = c.phase
        ap._center = c.center
        ap._altitude = c.altitude
        ap._yaw = c.yaw
        ap._speed = c.speed
        if c.parked:
            s = veh.state()
            ap._parked = AircraftState(
                t=s.t, position=c.position, velocity=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, c.rpy[2]),
                body_rates=(0.0, 0.0, 0.0), airspeed=0.0, lat=s.lat, lon=s.lon, alt_msl=s.alt_msl,
            )  # fmt: skip
        s = ap.state()
        err = float(np.linalg.norm(s.position - np.array(c.position)))
        lines.append(
            f"{c.id} ({c.model}): at ({c.position[0]:.1f}, {c.position[1]:.1f}, {c.position[2]:.1f}) m, "
            f"{c.airspeed:.1f} m/s, {MODE_NAMES[c.setpoint.mode]}{' (parked)' if c.parked else ''}"
            f" (restored to {err:.2f} m)"
        )
    sim.k = cp.step
    sim._guidance.n = int(cp.step / sim._guidance.every) + 1
    sim._events = sim._events[cp.events_started :] if cp.events_started else sim._events
    sim.faults = [
        InjectedFault(
            f["vehicle_id"], f["fault"], f["magnitude"], f["onset"], math.inf if f["end"] is None else f["end"]
        )
        for f in cp.faults
    ]
    for f, d in zip(sim.faults, cp.faults, strict=True):
        f.cleared = d["cleared"]
    for vid in sim.vehicles:
        sim._apply_faults(vid)
    for tid, p, _v in cp.targets:  # targets move as functions of time: the resumed time puts them back
        now = {tg.id: tg for tg in sim.targets()}
        if tid in now and float(np.linalg.norm(now[tid].position - np.array(p))) > 1.0:
            lines.append(f"target {tid}: at {tuple(round(x, 1) for x in now[tid].position)} m, the checkpoint had {p}")
    return lines
