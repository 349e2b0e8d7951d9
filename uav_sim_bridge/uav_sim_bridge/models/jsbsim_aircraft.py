"""JSBSim fixed-wing flight model wrapper and a vehicle that flies it with the
baseline autopilot.

* :class:`JSBSimAircraft` owns one ``jsbsim.FGFDMExec`` running an aircraft
  from ``<models_dir>/aircraft/<model>/<model>.xml`` (default: the Zagi MAV of
  Beard & McLain 2012, App. E, Table E.1, shipped in this package).  It starts
  the aircraft *in flight*, trimmed for wings-level constant-altitude flight,
  at an ENU pose given relative to a geodetic origin, and exposes the state
  in REP 103/105 frames (:class:`~uav_sim_bridge.models.types.AircraftState`).
  All frame conversions live in :mod:`uav_sim_bridge.frames`.
* :class:`FixedWingVehicle` couples a :class:`JSBSimAircraft` (physics at
  120 Hz by default) with the :class:`FixedWingAutopilot` (50 Hz, seed paper
  Fig. 4) through a sim-time accumulator.

Coordinates: the map frame is the ENU tangent plane at the origin; JSBSim's
NED frame is the tangent plane at the aircraft.  Velocities and headings are
rotated with the fixed ENU<->NED axis swap, i.e. meridian convergence between
the origin and the aircraft is neglected (about 0.01 deg per km east at 47 deg
latitude).  Positions go through pymap3d and are exact.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import jsbsim
import numpy as np

from uav_sim_bridge import frames
from uav_sim_bridge.models import jsbsim_io
from uav_sim_bridge.models.fixed_wing_autopilot import FixedWingAutopilot
from uav_sim_bridge.models.types import (
    AircraftState,
    Envelope,
    HeadingAltSpeedCommand,
    SurfaceCommand,
)

PathLike = str | Path

DEFAULT_ORIGIN: frames.Origin = (47.397742, 8.545594, 488.0)
"""Default geodetic origin (lat deg, lon deg, h m): the PX4 SITL home."""

DEFAULT_PHYSICS_DT: float = 1.0 / 120.0
"""Default physics step, s (120 Hz)."""


def default_models_dir() -> Path:
    """JSBSim root shipped with this package (``uav_sim_bridge/models``).

    Layout: ``aircraft/<name>/<name>.xml``, ``engine/``, ``systems/``.  Uses
    the source tree when run from it, else ``<share>/uav_sim_bridge/models``
    of an installed package (found with ``ament_index_python`` if present).
    """
    src = Path(__file__).resolve().parents[2] / "models"
    if (src / "aircraft").is_dir():
        return src
    try:
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )
    except ImportError:
        return src
    try:
        return Path(get_package_share_directory("uav_sim_bridge")) / "models"
    except PackageNotFoundError:
        return src


#: JSBSim's user gust (local NED, ft/s), added to the steady wind in ``atmosphere/total-wind-*``.
GUST_PROPERTIES = ("atmosphere/gust-north-fps", "atmosphere/gust-east-fps", "atmosphere/gust-down-fps")


def write_gust(f: jsbsim.FGFDMExec, gust_enu: Sequence[float]) -> None:
    """Write a turbulence gust (ENU, m/s) into JSBSim's gust properties.

    Not JSBSim's own turbulence (``atmosphere/turb-type`` 3/4, left off): JSBSim 1.3 computes its
    MIL-F-8785C intensities from the altitude above *sea level*, so at the scenarios' origin
    (488 m) it uses the medium/high-altitude table instead of the low-altitude model we define
    (uav_sim_bridge README, "Wind and turbulence"); `models.turbulence` makes the gusts instead.
    """
    g = frames.enu_to_ned(np.asarray(gust_enu, dtype=float))
    for name, x in zip(GUST_PROPERTIES, g, strict=True):
        f[name] = float(x) * frames.M_TO_FT


def read_gust(f: jsbsim.FGFDMExec) -> np.ndarray:
    """JSBSim's current gust properties, ENU, m/s."""
    return frames.ned_to_enu(np.array([f[name] for name in GUST_PROPERTIES]) / frames.M_TO_FT)


@dataclass(frozen=True)
class TrimPoint:
    """Wings-level, constant-altitude trim found by :meth:`JSBSimAircraft.trim`.

    Attributes:
        airspeed: True airspeed, m/s.
        alpha: Angle of attack = pitch angle theta, rad.
        elevator: Normalised elevator command (JSBSim sign: + = nose down).
        throttle: Throttle in [0, 1].
        residual: Norm of the remaining (udot [m/s^2], wdot [m/s^2],
            qdot [rad/s^2]) at the solution.
    """

    airspeed: float
    alpha: float
    elevator: float
    throttle: float
    residual: float

    def surface_command(self) -> SurfaceCommand:
        """Trim as a :class:`SurfaceCommand` (no aileron or rudder)."""
        return SurfaceCommand(aileron=0.0, elevator=self.elevator, rudder=0.0, throttle=self.throttle)


class JSBSimAircraft:
    """A JSBSim aircraft started in trimmed flight at an ENU pose.

    Args:
        model: Aircraft name (``aircraft/<model>/<model>.xml``).
        models_dir: JSBSim root directory; default :func:`default_models_dir`.
        dt: Physics time step, s.
        origin: Geodetic origin ``(lat0 deg, lon0 deg, h0 m)`` of the ENU map
            frame.  The terrain is placed at ``h0`` so that ENU ``z`` is also
            height above ground.
        x, y, z: Initial ENU position, m (``z`` = altitude above the origin).
        yaw: Initial ENU yaw, rad (CCW from east).
        airspeed: Initial true airspeed, m/s.
        wind_enu: Optional initial steady wind (velocity of the air mass, ENU,
            m/s); the aircraft starts with the requested *airspeed* in it.
        trim: Solve for the level-flight trim (alpha, elevator, throttle) at
            the initial airspeed/altitude; otherwise start at alpha = 0 with
            neutral controls.
        quiet: Silence JSBSim's console output.  JSBSim's verbosity is a
            process-wide library setting, so this affects other instances.

    Raises:
        RuntimeError: if JSBSim cannot load the model.
    """

    def __init__(
        self,
        model: str = "zagi_mav",
        models_dir: PathLike | None = None,
        dt: float = DEFAULT_PHYSICS_DT,
        origin: Sequence[float] = DEFAULT_ORIGIN,
        x: float = 0.0,
        y: float = 0.0,
        z: float = 100.0,
        yaw: float = 0.0,
        airspeed: float = 15.0,
        wind_enu: Sequence[float] | None = None,
        trim: bool = True,
        quiet: bool = True,
    ) -> None:
        if dt <= 0.0:
            raise ValueError(f"dt must be > 0, got {dt}")
        if len(origin) != 3:
            raise ValueError("origin must be (lat0 deg, lon0 deg, h0 m)")
        self._origin: tuple[float, float, float] = (float(origin[0]), float(origin[1]), float(origin[2]))
        self._dt = float(dt)
        root = Path(models_dir) if models_dir is not None else default_models_dir()
        if quiet:
            jsbsim.FGJSBBase().debug_lvl = 0
        self._fdm = jsbsim.FGFDMExec(str(root), None)
        self._state: AircraftState | None = None  # cached state() of the current JSBSim time
        if quiet:
            self._fdm.set_debug_level(0)
        self._fdm.set_aircraft_path("aircraft")
        self._fdm.set_engine_path("engine")
        self._fdm.set_systems_path("systems")
        if not self._fdm.load_model(model):
            raise RuntimeError(f"JSBSim could not load model {model!r} from {root}")
        self._fdm.set_dt(self._dt)
        self._model = model
        self._trim: TrimPoint | None = None
        self._last_command = SurfaceCommand(0.0, 0.0, 0.0, 0.0)
        self.reinitialize(x=x, y=y, z=z, yaw=yaw, airspeed=airspeed, wind_enu=wind_enu, trim=trim)

    # ------------------------------------------------------------------
    # Properties
    # ------------------------------------------------------------------
    @property
    def fdm(self) -> jsbsim.FGFDMExec:
        """The underlying JSBSim executive (for advanced property access)."""
        return self._fdm

    @property
    def origin(self) -> tuple[float, float, float]:
        """Geodetic origin ``(lat0 deg, lon0 deg, h0 m)`` of the map frame."""
        return self._origin

    @property
    def dt(self) -> float:
        """Physics time step, s."""
        return self._dt

    @property
    def sim_time(self) -> float:
        """Simulation time, s."""
        return float(self._fdm.get_sim_time())

    @property
    def trim_point(self) -> TrimPoint | None:
        """Trim used at the last (re)initialisation, or ``None``."""
        return self._trim

    @property
    def last_command(self) -> SurfaceCommand:
        """Last command passed to :meth:`apply` (after clipping)."""
        return self._last_command

    # ------------------------------------------------------------------
    # Initialisation and trim
    # ------------------------------------------------------------------
    def _set_ic(
        self,
        lat: float,
        lon: float,
        alt: float,
        psi: float,
        airspeed: float,
        alpha: float,
        elevator: float,
        throttle: float,
        wind_ned: np.ndarray,
    ) -> bool:
        """Wings-level IC with body air velocity ``(V cos a, 0, V sin a)`` and
        theta = alpha (level flight path), then ``run_ic``."""
        f = self._fdm
        f["ic/terrain-elevation-ft"] = self._origin[2] * frames.M_TO_FT
        f["ic/lat-geod-deg"] = lat
        f["ic/long-gc-deg"] = lon
        f["ic/h-sl-ft"] = alt * frames.M_TO_FT
        f["ic/phi-rad"] = 0.0
        f["ic/theta-rad"] = alpha
        f["ic/psi-true-rad"] = psi
        f["ic/p-rad_sec"] = 0.0
        f["ic/q-rad_sec"] = 0.0
        f["ic/r-rad_sec"] = 0.0
        # Horizontal wind through the IC so that JSBSim's initial air data are
        # consistent (ic/vw-dir-deg is the direction the air moves towards).
        wn, we = float(wind_ned[0]), float(wind_ned[1])
        f["ic/vw-mag-fps"] = math.hypot(wn, we) * frames.M_TO_FT
        f["ic/vw-dir-deg"] = math.degrees(math.atan2(we, wn)) if (wn or we) else 0.0
        # ic/u,v,w are ground-relative body velocities: air velocity + wind.
        rot_nb = frames.rotation_matrix_from_euler(0.0, alpha, psi)  # FRD -> NED
        v_air_body = np.array([airspeed * math.cos(alpha), 0.0, airspeed * math.sin(alpha)])
        v_ground_body = v_air_body + rot_nb.T @ np.asarray(wind_ned, dtype=float)
        f["ic/u-fps"] = v_ground_body[0] * frames.M_TO_FT
        f["ic/v-fps"] = v_ground_body[1] * frames.M_TO_FT
        f["ic/w-fps"] = v_ground_body[2] * frames.M_TO_FT
        self._write_controls(SurfaceCommand(0.0, elevator, 0.0, throttle))
        ok = bool(f.run_ic())
        # Set the atmosphere wind exactly (run_ic installs the IC wind).
        self._write_wind_ned(wind_ned)
        return ok

    def trim(
        self,
        airspeed: float,
        altitude_msl: float,
        lat: float | None = None,
        lon: float | None = None,
        tol: float = 1e-7,
        max_iter: int = 60,
    ) -> TrimPoint:
        """Wings-level, constant-altitude trim in calm air.

        Newton iteration on ``(alpha, elevator, throttle)`` driving JSBSim's
        own body accelerations ``(udot, wdot, qdot)`` to zero, evaluated with
        ``run_ic`` (no time integration), so it trims whatever aircraft file
        is loaded.  Leaves the FDM initialised at the trim (calm air, north).

        Raises:
            RuntimeError: if no trim is found (e.g. airspeed out of envelope).
        """
        lat = self._origin[0] if lat is None else lat
        lon = self._origin[1] if lon is None else lon
        calm = np.zeros(3)
        f = self._fdm

        def residual(xv: np.ndarray) -> np.ndarray:
            self._set_ic(lat, lon, altitude_msl, 0.0, airspeed, xv[0], xv[1], xv[2], calm)
            return np.array(
                [
                    f["accelerations/udot-ft_sec2"] * frames.FT_TO_M,
                    f["accelerations/wdot-ft_sec2"] * frames.FT_TO_M,
                    f["accelerations/qdot-rad_sec2"],
                ]
            )

        xv = np.array([0.08, -0.5, 0.6])
        steps = np.array([1e-4, 1e-4, 1e-4])
        res = residual(xv)
        for _ in range(max_iter):
            if np.linalg.norm(res) < tol:
                break
            jac = np.empty((3, 3))
            for j in range(3):
                dx = np.zeros(3)
                dx[j] = steps[j]
                jac[:, j] = (residual(xv + dx) - residual(xv - dx)) / (2.0 * steps[j])
            delta = np.linalg.lstsq(jac, -res, rcond=None)[0]
            # Damped step; keep controls inside their physical ranges.
            scale = min(1.0, 0.2 / max(1e-12, float(np.max(np.abs(delta)))))
            xv = xv + scale * delta
            res = residual(xv)
        norm = float(np.linalg.norm(res))
        if norm > 1e-4 or not -1.0 <= xv[1] <= 1.0 or not 0.0 <= xv[2] <= 1.0 or not -0.5 < xv[0] < 0.5:
            raise RuntimeError(
                f"no level trim at {airspeed} m/s (alpha={xv[0]:.3f}, elevator="
                f"{xv[1]:.3f}, throttle={xv[2]:.3f}, residual={norm:.2e})"
            )
        return TrimPoint(
            airspeed=float(airspeed), alpha=float(xv[0]), elevator=float(xv[1]), throttle=float(xv[2]), residual=norm
        )

    def reinitialize(
        self,
        x: float = 0.0,
        y: float = 0.0,
        z: float = 100.0,
        yaw: float = 0.0,
        airspeed: float = 15.0,
        wind_enu: Sequence[float] | None = None,
        trim: bool = True,
    ) -> None:
        """(Re)start the aircraft in flight at an ENU pose; see the class doc."""
        if airspeed <= 0.0:
            raise ValueError(f"airspeed must be > 0, got {airspeed}")
        lat, lon, alt = frames.enu_to_geodetic(x, y, z, self._origin)
        psi = frames.yaw_enu_to_heading_ned(yaw)
        wind_ned = frames.enu_to_ned(np.zeros(3) if wind_enu is None else wind_enu)
        if trim:
            self._trim = self.trim(airspeed, alt, lat, lon)
            alpha, elev, thr = self._trim.alpha, self._trim.elevator, self._trim.throttle
        else:
            self._trim = None
            alpha, elev, thr = 0.0, 0.0, 0.0
        if not self._set_ic(lat, lon, alt, psi, airspeed, alpha, elev, thr, wind_ned):
            raise RuntimeError("JSBSim run_ic failed")
        self._last_command = SurfaceCommand(0.0, elev, 0.0, thr)

    # ------------------------------------------------------------------
    # Stepping
    # ------------------------------------------------------------------
    def _write_controls(self, cmd: SurfaceCommand) -> None:
        f = self._fdm
        f["fcs/aileron-cmd-norm"] = cmd.aileron
        f["fcs/elevator-cmd-norm"] = cmd.elevator
        f["fcs/rudder-cmd-norm"] = cmd.rudder
        f["fcs/throttle-cmd-norm"] = cmd.throttle

    def _write_wind_ned(self, wind_ned: np.ndarray) -> None:
        self._state = None  # the air data change
        jsbsim_io.write_wind(self._fdm, frames.ned_to_enu(wind_ned))

    def apply(self, cmd: SurfaceCommand) -> None:
        """Set the (clipped) surface and throttle commands for the next steps."""
        clipped = cmd.clipped()
        self._write_controls(clipped)
        self._last_command = clipped

    def step(self) -> None:
        """Advance the physics by one time step ``dt``.

        Raises:
            RuntimeError: if JSBSim reports a failure.
        """
        if not self._fdm.run():
            raise RuntimeError("JSBSim FGFDMExec.run() failed")

    def set_wind(self, wind_enu: Sequence[float]) -> None:
        """Set a steady wind: velocity of the air mass in ENU, m/s
        (``[4, 0, 0]`` is air moving east, i.e. a westerly wind)."""
        self._write_wind_ned(frames.enu_to_ned(wind_enu))

    def wind(self) -> np.ndarray:
        """Current steady wind (air-mass velocity), ENU, m/s."""
        return jsbsim_io.read_wind(self._fdm)

    def set_gust(self, gust_enu: Sequence[float]) -> None:
        """Turbulence gust on top of the steady wind, ENU, m/s (JSBSim's ``atmosphere/gust-*-fps``).

        JSBSim adds it to the steady wind (``atmosphere/total-wind-*``) from the next step
        on; the cached state stays valid (JSBSim's air data change only when it steps).
        """
        write_gust(self._fdm, gust_enu)

    def gust(self) -> np.ndarray:
        """Current gust (``atmosphere/gust-*-fps``), ENU, m/s."""
        return read_gust(self._fdm)

    def state(self) -> AircraftState:
        """Current state in REP 103/105 frames (see :class:`AircraftState`).

        Read once per JSBSim time: the autopilot, the setpoint modes and the
        simulator's outputs of one step share it (an AircraftState is immutable).
        `reinitialize` and `set_wind` drop it; code that writes the state through
        `fdm` without stepping must call `invalidate_state`.
        """
        t = self._fdm.get_sim_time()
        s = self._state
        if s is None or s.t != t:
            s = self._state = jsbsim_io.read_state(self._fdm, self._origin)
        return s

    def invalidate_state(self) -> None:
        """Forget the cached state (see `state`)."""
        self._state = None


class FixedWingVehicle:
    """A :class:`JSBSimAircraft` flown by a :class:`FixedWingAutopilot`.

    The physics runs every :meth:`step` (``aircraft.dt``, 1/120 s by
    default); the autopilot runs on the physics step at which the simulation
    time has reached its next due time (period ``1/autopilot_rate_hz``, due
    times ``k/50`` s), *before* that step is integrated, and the resulting
    command is held until the next autopilot run.  With 120 Hz physics and a
    50 Hz autopilot the actual autopilot intervals alternate between 2 and 3
    physics steps (16.7 ms / 25 ms, mean exactly 20 ms): the jitter is at most
    one physics step (8.3 ms).  The autopilot receives the actual elapsed
    time as its ``dt``.

    Args:
        aircraft: The flight model (already initialised).
        autopilot: Autopilot; default :class:`FixedWingAutopilot` with default
            limits and gains.
        autopilot_rate_hz: Autopilot rate, Hz (seed paper: 50 Hz).
        command: Initial command; default: hold the initial yaw, altitude and
            airspeed.
    """

    def __init__(
        self,
        aircraft: JSBSimAircraft,
        autopilot: FixedWingAutopilot | None = None,
        autopilot_rate_hz: float = 50.0,
        command: HeadingAltSpeedCommand | None = None,
    ) -> None:
        if autopilot_rate_hz <= 0.0:
            raise ValueError("autopilot_rate_hz must be > 0")
        self._aircraft = aircraft
        self._autopilot = autopilot if autopilot is not None else FixedWingAutopilot()
        self._period = 1.0 / autopilot_rate_hz
        s = aircraft.state()
        self._command = (
            command
            if command is not None
            else HeadingAltSpeedCommand(
                yaw=float(s.rpy[2]), yaw_rate=0.0, altitude=float(s.position[2]), airspeed=float(s.airspeed)
            )
        )
        self.reset_autopilot()

    @classmethod
    def create(
        cls, autopilot: FixedWingAutopilot | None = None, autopilot_rate_hz: float = 50.0, **aircraft_kwargs: object
    ) -> FixedWingVehicle:
        """Build the aircraft from ``JSBSimAircraft(**aircraft_kwargs)`` and fly it."""
        return cls(
            JSBSimAircraft(**aircraft_kwargs),
            autopilot=autopilot,  # type: ignore[arg-type]
            autopilot_rate_hz=autopilot_rate_hz,
        )

    @property
    def aircraft(self) -> JSBSimAircraft:
        """The flight model."""
        return self._aircraft

    @property
    def autopilot(self) -> FixedWingAutopilot:
        """The autopilot."""
        return self._autopilot

    @property
    def command(self) -> HeadingAltSpeedCommand:
        """Current autopilot set-point."""
        return self._command

    @property
    def sim_time(self) -> float:
        """Simulation time, s."""
        return self._aircraft.sim_time

    @property
    def envelope(self) -> Envelope:
        """The envelope the autopilot enforces (its limits)."""
        lim = self._autopilot.limits
        return Envelope(
            min_speed=lim.min_airspeed_cmd,
            max_speed=lim.max_airspeed_cmd,
            cruise_speed=min(max(lim.cruise_airspeed, lim.min_airspeed_cmd), lim.max_airspeed_cmd),
            max_bank=lim.max_bank,
            max_climb_rate=lim.max_climb_rate,
            max_sink_rate=lim.max_sink_rate,
        )

    def reset_autopilot(self) -> None:
        """Reset the autopilot, preloading its integrators with the aircraft's
        trim (if it was trimmed), and re-arm the autopilot schedule at the
        current ``sim_time``.  Call after ``aircraft.reinitialize(...)``."""
        trim = self._aircraft.trim_point
        if trim is not None:
            self._autopilot.reset(trim=trim.surface_command(), pitch_trim=trim.alpha)
        else:
            self._autopilot.reset()
        self._t0 = self._aircraft.sim_time
        self._count = 0  # autopilot runs since _t0; next due at _t0 + count/rate
        self._last_run: float | None = None

    def set_command(self, cmd: HeadingAltSpeedCommand) -> None:
        """Set the heading / altitude / airspeed set-point (held until changed)."""
        self._command = cmd

    def set_wind(self, wind_enu: Sequence[float]) -> None:
        """Steady wind (air-mass velocity, ENU, m/s)."""
        self._aircraft.set_wind(wind_enu)

    def set_gust(self, gust_enu: Sequence[float]) -> None:
        """Turbulence gust on top of the steady wind (ENU, m/s; `models.turbulence`)."""
        self._aircraft.set_gust(gust_enu)

    @property
    def throttle(self) -> float:
        """Throttle the autopilot commands, [0, 1] (an engine-out fault zeroes what reaches the engine)."""
        return float(getattr(self, "_commanded_throttle", self._aircraft.last_command.throttle))

    def step(self) -> None:
        """Run the autopilot if it is due, then advance the physics one step."""
        t = self._aircraft.sim_time
        if t >= self._t0 + self._count * self._period - 1e-9:
            dt = self._period if self._last_run is None else t - self._last_run
            surface = self._autopilot.update(self._aircraft.state(), self._command, dt)
            self._commanded_throttle = surface.throttle  # what the autopilot asks, before any fault
            self._aircraft.apply(self._with_faults(surface))
            self._last_run = t
            # Next due time; skip due times already passed (physics slower
            # than the autopilot).
            self._count = max(self._count + 1, math.floor((t - self._t0) / self._period + 1e-9) + 1)
        self._aircraft.step()

    def set_faults(self, engine_out: bool = False, stuck_aileron: float | None = None) -> None:
        """Injected actuator faults: engine out (no thrust), aileron stuck at a normalised position.

        Applied to the surface command of every autopilot run from now on, and
        to the current command at once (visible at the next physics step).
        """
        self._engine_out = engine_out
        self._stuck_aileron = stuck_aileron
        self._aircraft.apply(self._with_faults(self._aircraft.last_command))

    def _with_faults(self, c: SurfaceCommand) -> SurfaceCommand:
        if getattr(self, "_engine_out", False):
            c = SurfaceCommand(c.aileron, c.elevator, c.rudder, 0.0)
        stuck = getattr(self, "_stuck_aileron", None)
        if stuck is not None:
            c = SurfaceCommand(stuck, c.elevator, c.rudder, c.throttle)
        return c

    def run_for(self, duration: float) -> None:
        """Step until ``duration`` seconds of simulation time have elapsed."""
        n = round(duration / self._aircraft.dt)
        for _ in range(n):
            self.step()

    def state(self) -> AircraftState:
        """Current aircraft state (see :meth:`JSBSimAircraft.state`)."""
        return self._aircraft.state()
