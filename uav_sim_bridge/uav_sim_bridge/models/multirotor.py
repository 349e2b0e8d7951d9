"""JSBSim multirotor (the F450 quadcopter shipped with JSBSim) and its
baseline position / velocity / attitude controller.

* :class:`JSBSimMultirotor` owns one ``jsbsim.FGFDMExec`` running
  ``aircraft/F450`` from JSBSim's own data root
  (``jsbsim.get_default_root_dir()``; the model is used unmodified).  It
  starts the vehicle either hovering (rotors already spun up to the hover
  speed) or resting on its gear, at an ENU position / yaw relative to a
  geodetic origin, and exposes the state in REP 103/105 frames
  (:class:`~uav_sim_bridge.models.types.AircraftState`), like
  :class:`~uav_sim_bridge.models.jsbsim_aircraft.JSBSimAircraft`.
* :class:`MultirotorController` is the baseline autopilot (pure Python, no
  JSBSim), a cascade in the style of the PX4 multicopter stack
  (``mc_pos_control`` / ``mc_att_control`` / ``mc_rate_control``):

  1. position -> velocity set-point: ArduPilot's "sqrt controller"
     (``AC_PosControl::sqrt_controller``: linear P near the target, a
     constant-deceleration ``sqrt(2 a e)`` profile far from it), clipped to
     the horizontal-speed and climb/descent-rate envelope, then shaped by a
     rate-limited first-order lag (velocity steps become ramps that ease
     out);
  2. velocity -> acceleration: feed-forward (set-point rate, model drag) +
     PI with conditional-integration anti-windup;
     the horizontal acceleration is clipped so that the tilt never exceeds
     ``max_tilt`` (vertical priority, as PX4);
  3. acceleration -> thrust vector ``F = m (a + g e_z)``; the desired thrust
     axis is ``F/|F|``, the collective thrust is ``F . b3`` (projection on
     the *current* body z axis; Mellinger & Kumar, "Minimum snap trajectory
     generation and control for quadrotors", ICRA 2011);
  4. attitude -> body-rate set-point: tilt-prioritised ("reduced attitude")
     P control — the thrust-axis error is corrected first, yaw separately
     and with a lower gain — after Brescianini, Hehn & D'Andrea, "Nonlinear
     quadrocopter attitude control", ETH Zurich tech. report, 2013 (the law
     PX4's ``AttitudeControl`` uses).  Unlike the full SO(3) error of Lee,
     Leok & McClamroch (CDC 2010) it has no spurious equilibrium at 180 deg
     of yaw error;
  5. body rates -> body torques: PID per axis scaled by the inertia, D on the
     measured angular acceleration, plus the gyroscopic term ``w x J w``;
  6. mixing: the 4x4 allocation matrix of the X layout is inverted; on
     saturation roll/pitch win over collective thrust, and yaw is scaled
     down to fit; per-rotor thrust -> throttle through the static thrust
     curve of the model (identified with JSBSim, hold-down, near 500 m MSL).

  Steps 1-3 run at the autopilot rate (50 Hz), steps 4-6 at every physics
  step (120 Hz): the F450's motor + propeller lag (time constant about
  65 ms) and the one-JSBSim-step actuator delay of its files (the
  ``Effectors`` system runs before the FCS that feeds it) already limit the
  rate-loop bandwidth, so running the inner loops at 50 Hz would cost phase
  for nothing.  JSBSim itself integrates at 240 Hz (two sub-steps per
  120 Hz step, see :class:`JSBSimMultirotor`) because the F450's stiff gear
  chatters at 120 Hz.

* :class:`MultirotorVehicle` couples them with the same duck-typed interface
  as :class:`~uav_sim_bridge.models.jsbsim_aircraft.FixedWingVehicle`
  (``set_command``, ``step``, ``run_for``, ``state``, ``sim_time``,
  ``aircraft.set_wind``).  ``set_command`` accepts a :class:`MultirotorCommand`
  or a :class:`~uav_sim_bridge.models.types.HeadingAltSpeedCommand` (converted
  by :func:`from_heading_alt_speed`).

F450 model facts (``aircraft/F450/*.xml``): 1.4 kg, ``I = diag(0.019, 0.019,
0.0252)`` kg m^2, X layout with the rotors at ``(+/-0.1651, +/-0.1651)`` m,
four DJI E305 brushless motors (``engine/DJI_E305.xml``) with 9.4 in
propellers (``engine/DJI_9450.xml``); front-right / aft-left spin so that
their reaction torque yaws the body clockwise seen from above, front-left /
aft-right the other way; static thrust 15.3 N per rotor at full throttle
(thrust/weight 4.4), hover throttle about 0.42.  The motors are driven
through the FCS's external inputs ``fcs/cmd{FR,AL,FL,AR}_ext_nd`` with the
built-in SCAS disengaged (``fcs/ScasEngage`` = 0, as shipped) and the pilot
throttle ``fcs/throttle-cmd-norm`` held at 0.  Aerodynamics: drag only,
``CD = 1`` on 0.016 m^2, no moments.  Gear: three spring contacts 0.1524 m
below the CG, so the vehicle rests with its CG (the reported position) at
z of about 0.15 m.

Frames: everything in the controller is ENU (world) / FLU (body); motor
positions and torques are FLU.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import jsbsim
import numpy as np

from uav_sim_bridge import frames
from uav_sim_bridge.models import jsbsim_io
from uav_sim_bridge.models.jsbsim_aircraft import DEFAULT_ORIGIN, DEFAULT_PHYSICS_DT, read_gust, write_gust
from uav_sim_bridge.models.types import AircraftState, Envelope, HeadingAltSpeedCommand

PathLike = str | Path

_LBS_TO_N = 4.4482216152605
_SLUG_TO_KG = 14.59390293720636
_IN_TO_M = 0.0254

MODE_POSITION = "position"
MODE_VELOCITY = "velocity"
MODE_TAKEOFF = "takeoff"
MODE_LAND = "land"
MODE_HOLD = "hold"
MODES: tuple[str, ...] = (MODE_POSITION, MODE_VELOCITY, MODE_TAKEOFF, MODE_LAND, MODE_HOLD)
"""Controller modes accepted by :class:`MultirotorCommand`."""

_ARMING_MODES = frozenset({MODE_POSITION, MODE_VELOCITY, MODE_TAKEOFF})

MOTOR_NAMES: tuple[str, ...] = ("FR", "AL", "FL", "AR")
"""Rotor order = JSBSim engine order of the F450 (front-right, aft-left,
front-left, aft-right)."""


# ---------------------------------------------------------------------------
# Command
# ---------------------------------------------------------------------------
def _opt_vec3(value: object | None) -> np.ndarray | None:
    if value is None:
        return None
    arr = np.array(value, dtype=float).reshape(3)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class MultirotorCommand:
    """Set-point of :class:`MultirotorController`.

    Attributes:
        mode: One of :data:`MODES`:

            * ``"position"``: fly to and hold ``position`` (ENU, m) with
              ``yaw``.
            * ``"velocity"``: track the ENU ground ``velocity`` (m/s).  If
              ``altitude`` is finite the vertical channel holds that altitude
              instead of tracking ``velocity[2]``.
            * ``"takeoff"``: climb (or descend) to ``altitude`` at the
              horizontal position latched when the mode was entered.
            * ``"land"``: descend at the limited landing rate at the
              horizontal position latched when the mode was entered; disarm
              (motors off) after ground contact.
            * ``"hold"``: hold the position (and, unless ``yaw`` is given,
              the yaw) latched when the mode was entered.

            The latched position is the stopping point: the position plus
            the braking distance ``v |v| / (2 a_brake)`` at the current
            velocity.

            ``position``, ``velocity`` and ``takeoff`` arm a disarmed
            vehicle; ``hold`` and ``land`` leave it disarmed.
        position: (3,) ENU target, m (required for ``"position"``).
        velocity: (3,) ENU velocity, m/s (required for ``"velocity"``).
        yaw: ENU yaw set-point, rad (CCW from east).  NaN (default): keep the
            yaw the vehicle had when the mode was entered.
        altitude: Target altitude (ENU z), m: required for ``"takeoff"``,
            optional altitude hold in ``"velocity"``; NaN otherwise.
        yaw_rate: Yaw-rate feed-forward, rad/s (ENU sense, > 0 turns left).
        speed: Horizontal speed limit of ``"position"``, m/s; NaN (default):
            the envelope's ``max_horizontal_speed`` (it also caps a finite one).

    Latched values (position, yaw) are taken only when the mode *changes*,
    so re-sending an equal command every tick is harmless.
    """

    mode: str
    position: np.ndarray | None = None
    velocity: np.ndarray | None = None
    yaw: float = math.nan
    altitude: float = math.nan
    yaw_rate: float = 0.0
    speed: float = math.nan

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"unknown mode {self.mode!r}; expected one of {MODES}")
        object.__setattr__(self, "position", _opt_vec3(self.position))
        object.__setattr__(self, "velocity", _opt_vec3(self.velocity))
        object.__setattr__(self, "yaw", float(self.yaw))
        object.__setattr__(self, "altitude", float(self.altitude))
        object.__setattr__(self, "yaw_rate", float(self.yaw_rate))
        object.__setattr__(self, "speed", float(self.speed))
        if self.mode == MODE_POSITION and self.position is None:
            raise ValueError("mode 'position' needs a position")
        if self.mode == MODE_VELOCITY and self.velocity is None:
            raise ValueError("mode 'velocity' needs a velocity")
        if self.mode == MODE_TAKEOFF and not math.isfinite(self.altitude):
            raise ValueError("mode 'takeoff' needs a finite altitude")

    @classmethod
    def goto(cls, position: Sequence[float], yaw: float = math.nan, speed: float = math.nan) -> MultirotorCommand:
        """Position hold at ``position`` (ENU, m), flying there at most at ``speed`` (m/s)."""
        return cls(MODE_POSITION, position=np.asarray(position, dtype=float), yaw=yaw, speed=speed)

    @classmethod
    def fly(
        cls, velocity: Sequence[float], yaw: float = math.nan, altitude: float = math.nan, yaw_rate: float = 0.0
    ) -> MultirotorCommand:
        """Velocity mode (ENU, m/s), optionally holding ``altitude``."""
        return cls(
            MODE_VELOCITY, velocity=np.asarray(velocity, dtype=float), yaw=yaw, altitude=altitude, yaw_rate=yaw_rate
        )

    @classmethod
    def takeoff(cls, altitude: float, yaw: float = math.nan) -> MultirotorCommand:
        """Take off / climb to ``altitude`` (ENU z, m) at the current xy."""
        return cls(MODE_TAKEOFF, yaw=yaw, altitude=altitude)

    @classmethod
    def land(cls) -> MultirotorCommand:
        """Land at the current xy and disarm."""
        return cls(MODE_LAND)

    @classmethod
    def hold(cls, yaw: float = math.nan) -> MultirotorCommand:
        """Hold the current position (and yaw unless given)."""
        return cls(MODE_HOLD, yaw=yaw)


def from_heading_alt_speed(cmd: HeadingAltSpeedCommand) -> MultirotorCommand:
    """Fly a fixed-wing style set-point with a multirotor: velocity mode at
    ``airspeed`` along ``yaw``, nose along the track, holding ``altitude``,
    with ``yaw_rate`` as yaw feed-forward (or climbing at ``climb_rate`` if that is finite).

    A multirotor has no airspeed loop: the speed is tracked as horizontal
    *ground* speed (steady wind is rejected rather than drifted with), and it
    is clipped to the controller's ``max_horizontal_speed``.
    """
    v = float(cmd.airspeed)
    climb = float(cmd.climb_rate)
    return MultirotorCommand(
        MODE_VELOCITY,
        velocity=np.array([v * math.cos(cmd.yaw), v * math.sin(cmd.yaw), climb if math.isfinite(climb) else 0.0]),
        yaw=float(cmd.yaw),
        altitude=math.nan if math.isfinite(climb) else float(cmd.altitude),
        yaw_rate=float(cmd.yaw_rate),
    )


# ---------------------------------------------------------------------------
# Parameters, limits, gains
# ---------------------------------------------------------------------------
_F450_ARM = 0.1651

# Static thrust per rotor, N, vs throttle: JSBSim F450 with forces/hold-down,
# zero airspeed, rho = 1.1675 kg/m^3 (ISA ~500 m MSL).  Thrust scales with
# air density and drops with axial inflow (climb): the velocity integrator
# absorbs both.
_F450_THROTTLE = tuple(round(0.05 * i, 2) for i in range(21))
_F450_THRUST = (
    0.0,
    0.0555,
    0.2304,
    0.5122,
    0.8902,
    1.3554,
    1.9001,
    2.5176,
    3.2022,
    3.9488,
    4.753,
    5.6109,
    6.519,
    7.4742,
    8.4735,
    9.5146,
    10.5949,
    11.7125,
    12.8654,
    14.0519,
    15.2703,
)


@dataclass(frozen=True)
class MultirotorParams:
    """Physical model the controller assumes (defaults: JSBSim F450).

    Attributes:
        mass: kg.
        inertia: Principal moments of inertia ``(Ixx, Iyy, Izz)``, kg m^2.
        rotor_xy: FLU ``(x, y)`` of each rotor, m, in :data:`MOTOR_NAMES` order.
        rotor_yaw_sign: FLU yaw torque per rotor thrust, as a sign: ``+1`` if
            the rotor's reaction torque turns the body counter-clockwise seen
            from above (the F450's FL and AR rotors).
        yaw_moment_per_thrust: Reaction torque / thrust of a rotor, m
            (``C_P D / (2 pi C_T)`` = 0.0666 * 0.2388 / (2 pi 0.1288) for the
            DJI 9450 propeller).
        thrust_table_throttle: Throttle break points of the static thrust curve.
        thrust_table: Static thrust per rotor at those throttles, N
            (monotonic).
        min_throttle: Armed idle throttle (rotors keep spinning).
        drag_per_mass: Quadratic drag ``rho CD S / (2 m)``, 1/m, for the drag
            feed-forward (F450: CD = 1 on 0.016129 m^2, rho = 1.1675).
        gravity: m/s^2.
    """

    mass: float = 1.4
    inertia: tuple[float, float, float] = (0.019, 0.019, 0.0252)
    rotor_xy: tuple[tuple[float, float], ...] = (
        (_F450_ARM, -_F450_ARM),
        (-_F450_ARM, _F450_ARM),
        (_F450_ARM, _F450_ARM),
        (-_F450_ARM, -_F450_ARM),
    )
    rotor_yaw_sign: tuple[float, ...] = (-1.0, -1.0, 1.0, 1.0)
    yaw_moment_per_thrust: float = 0.01965
    thrust_table_throttle: tuple[float, ...] = _F450_THROTTLE
    thrust_table: tuple[float, ...] = _F450_THRUST
    min_throttle: float = 0.05
    drag_per_mass: float = 0.5 * 1.1675 * 1.0 * 0.016129 / 1.4
    gravity: float = 9.80665


@dataclass(frozen=True)
class MultirotorLimits:
    """Flight envelope.

    Attributes:
        max_tilt: Largest commanded tilt of the thrust axis from vertical, rad.
        max_horizontal_speed: Largest commanded horizontal ground speed, m/s.
        max_climb_rate: Largest commanded climb rate, m/s.
        max_descent_rate: Largest commanded descent rate, m/s (positive).
        horizontal_brake_accel: Deceleration of the horizontal sqrt-controller
            profile (the braking the position loop plans with), m/s^2.
        vertical_brake_accel: Same, vertical, m/s^2.
        max_horizontal_accel: Rate limit of the horizontal velocity
            set-point, m/s^2.
        max_vertical_accel: Rate limit of the vertical velocity set-point,
            m/s^2.
        max_up_accel: Largest commanded upward acceleration, m/s^2.
        max_down_accel: Largest commanded downward acceleration, m/s^2
            (keeps ``g - max_down_accel`` of thrust for attitude control).
        max_roll_pitch_rate: Body roll/pitch rate set-point limit, rad/s.
        max_yaw_rate: Body yaw rate set-point limit, rad/s.
        land_speed: Final landing descent rate, m/s.
        land_speed_fast: Landing descent rate above ``land_slow_height``, m/s.
        land_slow_height: Height (ENU z) below which ``land_speed`` applies, m.
        touchdown_time: Accumulated ground-contact time (since entering
            ``land``) after which ``land`` disarms, s.
    """

    max_tilt: float = math.radians(30.0)
    max_horizontal_speed: float = 10.0
    max_climb_rate: float = 3.0
    max_descent_rate: float = 2.0
    horizontal_brake_accel: float = 3.0
    vertical_brake_accel: float = 2.5
    max_horizontal_accel: float = 4.5
    max_vertical_accel: float = 4.0
    max_up_accel: float = 6.0
    max_down_accel: float = 5.0
    max_roll_pitch_rate: float = math.radians(220.0)
    max_yaw_rate: float = math.radians(120.0)
    land_speed: float = 0.5
    land_speed_fast: float = 1.5
    land_slow_height: float = 3.0
    touchdown_time: float = 0.3


@dataclass(frozen=True)
class MultirotorGains:
    """Loop gains (all in SI units, loops normalised by mass / inertia).

    Attributes:
        pos_kp_xy: Horizontal velocity set-point per position error, 1/s.
        pos_kp_z: Vertical velocity set-point per altitude error, 1/s.
        vel_sp_time_constant: Time constant of the velocity set-point lag
            (set-point shaping), s.
        accel_ff: Fraction of the set-point rate fed forward as acceleration.
        vel_kp_xy: Horizontal acceleration per velocity error, 1/s.
        vel_ki_xy: Horizontal acceleration per integrated velocity error, 1/s^2.
        vel_kp_z: Vertical acceleration per climb-rate error, 1/s.
        vel_ki_z: Vertical acceleration per integrated climb-rate error, 1/s^2.
        vel_i_limit_xy: Clamp of the horizontal integrator, m/s^2.
        vel_i_limit_z: Clamp of the vertical integrator, m/s^2.
        vel_i_freeze_accel: The velocity integrators hold while the set-point
            rate exceeds this, m/s^2.
        att_kp_rp: Roll/pitch rate set-point per tilt error, 1/s.
        att_kp_yaw: Yaw rate set-point per yaw error, 1/s.
        rate_kp: Angular acceleration per body-rate error ``(x, y, z)``, 1/s.
        rate_ki: Angular acceleration per integrated rate error, 1/s^2.
        rate_kd: Angular acceleration per measured angular acceleration
            (D on measurement), dimensionless.
        rate_i_limit: Clamp of the rate integrators, rad/s^2.
    """

    pos_kp_xy: float = 1.0
    pos_kp_z: float = 1.2
    vel_sp_time_constant: float = 0.3
    accel_ff: float = 0.7
    vel_kp_xy: float = 2.0
    vel_ki_xy: float = 0.4
    vel_kp_z: float = 4.0
    vel_ki_z: float = 2.0
    vel_i_limit_xy: float = 2.0
    vel_i_limit_z: float = 4.0
    vel_i_freeze_accel: float = 0.5
    att_kp_rp: float = 5.5
    att_kp_yaw: float = 2.5
    rate_kp: tuple[float, float, float] = (25.0, 25.0, 8.0)
    rate_ki: tuple[float, float, float] = (5.0, 5.0, 2.0)
    rate_kd: tuple[float, float, float] = (0.7, 0.7, 0.0)
    rate_i_limit: float = 10.0


# ---------------------------------------------------------------------------
# Controller
# ---------------------------------------------------------------------------
def sqrt_controller(error: float, kp: float, accel: float) -> float:
    """ArduPilot's ``sqrt_controller``: ``kp * error`` near zero, and
    ``sqrt(2 accel (|error| - accel / (2 kp^2)))`` beyond ``accel / kp^2``
    (continuous in value and slope), so that the set-point can be followed
    with a deceleration of at most ``accel``."""
    if kp <= 0.0:
        return math.copysign(math.sqrt(2.0 * accel * abs(error)), error)
    if accel <= 0.0:
        return kp * error
    linear = accel / (kp * kp)
    if error > linear:
        return math.sqrt(2.0 * accel * (error - 0.5 * linear))
    if error < -linear:
        return -math.sqrt(2.0 * accel * (-error - 0.5 * linear))
    return kp * error


def clip_norm(v: np.ndarray, limit: float) -> tuple[np.ndarray, bool]:
    """``v`` scaled back to length ``limit`` if longer; and whether it was."""
    n = float(np.linalg.norm(v))
    if n > limit:
        return v * (limit / n), True
    return v, False


@dataclass(frozen=True, eq=False)
class AttitudeSetpoint:
    """Output of the outer loops, input of the inner loops.

    Attributes:
        thrust: (3,) desired thrust vector, ENU, N.
        yaw: Yaw set-point, rad (ENU).
        yaw_rate: Yaw-rate feed-forward, rad/s (ENU z).
    """

    thrust: np.ndarray
    yaw: float
    yaw_rate: float = 0.0


@dataclass
class _ControllerState:
    armed: bool = False
    mode: str | None = None
    latched_position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    latched_yaw: float = 0.0
    vel_int: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rate_int: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    prev_rates: tuple[float, ...] | None = None
    vel_sp_prev: np.ndarray | None = None
    touchdown_timer: float = 0.0


class MultirotorController:
    """Baseline cascaded multirotor autopilot (see the module docstring).

    Call :meth:`update` at the autopilot rate (position/velocity loops; it
    stores an :class:`AttitudeSetpoint`) and :meth:`motor_commands` at the
    physics rate (attitude/rate loops and mixing).

    Args:
        params: Vehicle model; default the JSBSim F450.
        limits: Envelope.
        gains: Gains.
    """

    def __init__(
        self,
        params: MultirotorParams | None = None,
        limits: MultirotorLimits | None = None,
        gains: MultirotorGains | None = None,
    ) -> None:
        self._p = params if params is not None else MultirotorParams()
        self._lim = limits if limits is not None else MultirotorLimits()
        self._g = gains if gains is not None else MultirotorGains()
        p = self._p
        if len(p.rotor_xy) != 4 or len(p.rotor_yaw_sign) != 4:
            raise ValueError("the mixer supports exactly four rotors")
        tab_u = np.asarray(p.thrust_table_throttle, dtype=float)
        tab_t = np.asarray(p.thrust_table, dtype=float)
        if tab_u.shape != tab_t.shape or np.any(np.diff(tab_t) <= 0.0) or np.any(np.diff(tab_u) <= 0.0):
            raise ValueError("thrust table must be two strictly increasing sequences of equal length")
        self._t_min = float(np.interp(p.min_throttle, tab_u, tab_t))
        self._t_max = float(tab_t[-1])
        # Allocation: [T, tau_x, tau_y, tau_z] = M @ rotor thrusts (FLU).
        xy = np.asarray(p.rotor_xy, dtype=float)
        alloc = np.vstack(
            [
                np.ones(4),
                xy[:, 1],
                -xy[:, 0],
                p.yaw_moment_per_thrust * np.asarray(p.rotor_yaw_sign, dtype=float),
            ]
        )
        mix = np.linalg.inv(alloc)
        self._mix_rows: tuple[tuple[float, float, float, float], ...] = tuple(
            (float(r[0]), float(r[1]), float(r[2]), float(r[3])) for r in mix
        )
        self._tab_u_list: list[float] = [float(v) for v in tab_u]
        self._tab_t_list: list[float] = [float(v) for v in tab_t]
        self._s = _ControllerState()
        self._setpoint = self._idle_setpoint(0.0)
        self._vel_sp = np.zeros(3)
        self._acc_sp = np.zeros(3)

    # ------------------------------------------------------------------
    @property
    def params(self) -> MultirotorParams:
        """Vehicle model."""
        return self._p

    @property
    def limits(self) -> MultirotorLimits:
        """Envelope."""
        return self._lim

    @property
    def gains(self) -> MultirotorGains:
        """Gains."""
        return self._g

    @property
    def armed(self) -> bool:
        """Whether the motors are armed (disarmed: all throttles 0)."""
        return self._s.armed

    @property
    def mode(self) -> str | None:
        """Active mode (``None`` before the first :meth:`update`)."""
        return self._s.mode

    @property
    def setpoint(self) -> AttitudeSetpoint:
        """Last attitude/thrust set-point of the outer loops."""
        return self._setpoint

    @property
    def velocity_setpoint(self) -> np.ndarray:
        """Last ENU velocity set-point, m/s (after the envelope)."""
        return self._vel_sp.copy()

    @property
    def acceleration_setpoint(self) -> np.ndarray:
        """Last ENU acceleration set-point, m/s^2 (after the tilt limit)."""
        return self._acc_sp.copy()

    @property
    def hover_throttle(self) -> float:
        """Throttle at which the four rotors together carry the weight."""
        return self.throttle_from_thrust(self._p.mass * self._p.gravity / 4.0)

    def throttle_from_thrust(self, thrust: float) -> float:
        """Throttle giving ``thrust`` (N) on one rotor (static curve)."""
        xs, ys = self._tab_t_list, self._tab_u_list
        if thrust <= xs[0]:
            return ys[0]
        if thrust >= xs[-1]:
            return ys[-1]
        j = bisect.bisect_right(xs, thrust)
        return ys[j - 1] + (ys[j] - ys[j - 1]) * (thrust - xs[j - 1]) / (xs[j] - xs[j - 1])

    def reset(self, armed: bool = False) -> None:
        """Clear the integrators and the mode; set the arming state."""
        self._s = _ControllerState(armed=armed)
        self._setpoint = self._idle_setpoint(0.0)
        self._vel_sp = np.zeros(3)
        self._acc_sp = np.zeros(3)

    def _idle_setpoint(self, yaw: float) -> AttitudeSetpoint:
        return AttitudeSetpoint(
            thrust=np.array([0.0, 0.0, self._p.mass * self._p.gravity]), yaw=float(yaw), yaw_rate=0.0
        )

    # ------------------------------------------------------------------
    # Outer loops (autopilot rate)
    # ------------------------------------------------------------------
    def _stopping_point(self, state: AircraftState) -> np.ndarray:
        """Where the vehicle stops braking at the planned decelerations."""
        lim = self._lim
        v = np.asarray(state.velocity, dtype=float)
        stop = np.array(state.position, dtype=float)
        stop[:2] += v[:2] * float(np.linalg.norm(v[:2])) / (2.0 * lim.horizontal_brake_accel)
        stop[2] += v[2] * abs(float(v[2])) / (2.0 * lim.vertical_brake_accel)
        return stop

    def _enter_mode(self, mode: str, state: AircraftState) -> None:
        s = self._s
        s.mode = mode
        s.latched_position = self._stopping_point(state) if s.armed else np.array(state.position, dtype=float)
        s.latched_yaw = float(state.rpy[2])
        s.touchdown_timer = 0.0

    def _arm(self, state: AircraftState) -> None:
        s = self._s
        s.armed = True
        s.vel_sp_prev = None
        s.vel_int = np.zeros(3)
        s.rate_int = [0.0, 0.0, 0.0]
        s.prev_rates = None
        s.latched_position = np.array(state.position, dtype=float)
        s.latched_yaw = float(state.rpy[2])
        s.touchdown_timer = 0.0

    def _disarm(self) -> None:
        s = self._s
        s.armed = False
        s.vel_sp_prev = None
        s.vel_int = np.zeros(3)
        s.rate_int = [0.0, 0.0, 0.0]
        s.prev_rates = None

    def update(self, state: AircraftState, cmd: MultirotorCommand, dt: float, on_ground: bool = False) -> None:
        """Run the position and velocity loops; store the attitude set-point.

        Args:
            state: Current state.
            cmd: Set-point.
            dt: Time since the previous call, s.
            on_ground: Ground contact (weight on any gear contact): freezes
                the horizontal and rate integrators, and triggers the disarm
                in ``land`` mode.
        """
        s, lim, g, p = self._s, self._lim, self._g, self._p
        if cmd.mode != s.mode:
            self._enter_mode(cmd.mode, state)
        if not s.armed and cmd.mode in _ARMING_MODES:
            self._arm(state)
        if not s.armed:
            self._setpoint = self._idle_setpoint(float(state.rpy[2]))
            self._vel_sp = np.zeros(3)
            self._acc_sp = np.zeros(3)
            return

        pos = state.position
        vel = state.velocity
        yaw_sp = cmd.yaw if math.isfinite(cmd.yaw) else s.latched_yaw
        target_xy: np.ndarray | None = None
        target_z: float | None = None
        vel_xy_ff = np.zeros(2)
        vel_z: float | None = None
        if cmd.mode == MODE_POSITION:
            assert cmd.position is not None
            target_xy = cmd.position[:2]
            target_z = float(cmd.position[2])
        elif cmd.mode == MODE_VELOCITY:
            assert cmd.velocity is not None
            vel_xy_ff = np.array(cmd.velocity[:2], dtype=float)
            if math.isfinite(cmd.altitude):
                target_z = cmd.altitude
            else:
                vel_z = float(cmd.velocity[2])
        elif cmd.mode == MODE_TAKEOFF:
            target_xy = s.latched_position[:2]
            target_z = cmd.altitude
        elif cmd.mode == MODE_LAND:
            target_xy = s.latched_position[:2]
            vel_z = -(lim.land_speed_fast if pos[2] > lim.land_slow_height else lim.land_speed)
            # Ground-contact time accumulates over gear bounces.
            if on_ground:
                s.touchdown_timer += dt
                if s.touchdown_timer >= lim.touchdown_time:
                    self._disarm()
                    self._setpoint = self._idle_setpoint(float(state.rpy[2]))
                    self._vel_sp = np.zeros(3)
                    self._acc_sp = np.zeros(3)
                    return
        else:  # hold
            target_xy = s.latched_position[:2]
            target_z = float(s.latched_position[2])

        # 1. Position -> velocity set-point (sqrt controller), envelope.
        v_sp = np.zeros(3)
        if target_xy is not None:
            err = np.asarray(target_xy, dtype=float) - pos[:2]
            dist = float(np.linalg.norm(err))
            if dist > 1e-9:
                v_sp[:2] = err / dist * sqrt_controller(dist, g.pos_kp_xy, lim.horizontal_brake_accel)
        else:
            v_sp[:2] = vel_xy_ff
        v_max = lim.max_horizontal_speed
        if cmd.mode == MODE_POSITION and math.isfinite(cmd.speed):
            v_max = min(v_max, max(cmd.speed, 0.0))
        v_sp[:2], _ = clip_norm(v_sp[:2], v_max)
        if target_z is not None:
            v_sp[2] = sqrt_controller(target_z - float(pos[2]), g.pos_kp_z, lim.vertical_brake_accel)
        elif vel_z is not None:
            v_sp[2] = vel_z
        v_sp[2] = min(lim.max_climb_rate, max(-lim.max_descent_rate, float(v_sp[2])))
        # Set-point shaping: the velocity set-point follows its target through
        # a first-order lag (``vel_sp_time_constant``) whose rate is capped at
        # ``max_horizontal_accel`` / ``max_vertical_accel``, so a commanded
        # step becomes a ramp that eases out.
        first = s.vel_sp_prev is None
        v_prev = np.array(vel, dtype=float) if s.vel_sp_prev is None else s.vel_sp_prev
        if dt > 0.0:
            k = min(1.0, dt / g.vel_sp_time_constant) if g.vel_sp_time_constant > 0.0 else 1.0
            dv_xy, _ = clip_norm((v_sp[:2] - v_prev[:2]) * k, lim.max_horizontal_accel * dt)
            dz_max = lim.max_vertical_accel * dt
            dv_z = min(dz_max, max(-dz_max, float(v_sp[2] - v_prev[2]) * k))
            v_sp = v_prev + np.array([dv_xy[0], dv_xy[1], dv_z])
            sp_rate = np.zeros(3) if first else (v_sp - v_prev) / dt
        else:
            v_sp = v_prev.copy()
            sp_rate = np.zeros(3)
        s.vel_sp_prev = v_sp.copy()
        self._vel_sp = v_sp

        # 2. Velocity -> acceleration: feed-forward + PI, tilt-limited.  The
        # feed-forward is the set-point rate (scaled by ``accel_ff`` < 1: with
        # the attitude loop's lag a full feed-forward overshoots) plus the
        # drag of the set-point ground velocity (the wind is unknown here;
        # the integrator takes the rest).
        a_ff = g.accel_ff * sp_rate + p.drag_per_mass * float(np.linalg.norm(v_sp)) * v_sp
        ev = v_sp - vel
        a_z_raw = a_ff[2] + g.vel_kp_z * ev[2] + s.vel_int[2]
        a_z = min(lim.max_up_accel, max(-lim.max_down_accel, a_z_raw))
        a_xy_raw = a_ff[:2] + g.vel_kp_xy * ev[:2] + s.vel_int[:2]
        a_xy_max = (p.gravity + a_z) * math.tan(lim.max_tilt)
        a_xy, sat_xy = clip_norm(a_xy_raw, a_xy_max)
        # Integrators: frozen while the set-point is manoeuvring (they are for
        # steady disturbances: thrust-curve error, wind) and, per channel,
        # while the output is saturated in the direction the error pushes it
        # (conditional integration); the horizontal one also on the ground.
        if float(np.linalg.norm(sp_rate)) <= g.vel_i_freeze_accel:
            inc_z = g.vel_ki_z * ev[2] * dt
            if not ((a_z_raw >= lim.max_up_accel and inc_z > 0.0) or (a_z_raw <= -lim.max_down_accel and inc_z < 0.0)):
                s.vel_int[2] = min(g.vel_i_limit_z, max(-g.vel_i_limit_z, s.vel_int[2] + inc_z))
            if not on_ground:
                inc_xy = g.vel_ki_xy * ev[:2] * dt
                if not (sat_xy and float(np.dot(inc_xy, a_xy_raw)) > 0.0):
                    s.vel_int[:2], _ = clip_norm(s.vel_int[:2] + inc_xy, g.vel_i_limit_xy)
        acc = np.array([a_xy[0], a_xy[1], a_z])
        self._acc_sp = acc

        # 3. Thrust vector.
        thrust = p.mass * (acc + np.array([0.0, 0.0, p.gravity]))
        self._setpoint = AttitudeSetpoint(thrust=thrust, yaw=float(yaw_sp), yaw_rate=float(cmd.yaw_rate))

    # ------------------------------------------------------------------
    # Inner loops (physics rate)
    # ------------------------------------------------------------------
    def motor_commands(
        self,
        rpy: Sequence[float] | np.ndarray,
        body_rates: Sequence[float] | np.ndarray,
        dt: float,
        on_ground: bool = False,
    ) -> np.ndarray:
        """Attitude and rate loops plus mixing (scalar code: this runs at
        every physics step).

        Args:
            rpy: REP 103 ``[roll, pitch, yaw]`` of the FLU body in ENU, rad.
            body_rates: FLU body rates, rad/s.
            dt: Time since the previous call, s.
            on_ground: Ground contact (freezes the rate integrators).

        Returns:
            (4,) throttles in [0, 1] in :data:`MOTOR_NAMES` order; zeros when
            disarmed.
        """
        s, g, lim = self._s, self._g, self._lim
        if not s.armed:
            s.prev_rates = None
            return np.zeros(4)
        sp = self._setpoint
        roll, pitch, yaw = (float(v) for v in rpy)
        w = tuple(float(v) for v in body_rates)
        # Body (FLU) -> world (ENU) rotation R = Rz(yaw) Ry(pitch) Rx(roll).
        cr, sr = math.cos(roll), math.sin(roll)
        cp, sp_ = math.cos(pitch), math.sin(pitch)
        cy, sy = math.cos(yaw), math.sin(yaw)
        r00, r10, r20 = cy * cp, sy * cp, -sp_
        r01, r11, r21 = cy * sp_ * sr - sy * cr, sy * sp_ * sr + cy * cr, cp * sr
        r02, r12, r22 = cy * sp_ * cr + sy * sr, sy * sp_ * cr - cy * sr, cp * cr
        fx, fy, fz = (float(v) for v in sp.thrust)
        f_norm = math.sqrt(fx * fx + fy * fy + fz * fz)
        if f_norm > 1e-9:
            dx, dy, dz = fx / f_norm, fy / f_norm, fz / f_norm
        else:
            dx, dy, dz = 0.0, 0.0, 1.0

        # 4. Tilt-prioritised attitude control -> body-rate set-point.  The
        # desired thrust axis in body axes is b = R^T d; the tilt error is the
        # rotation e_z -> b, about the horizontal body axis e_z x b.
        bx = r00 * dx + r10 * dy + r20 * dz
        by = r01 * dx + r11 * dy + r21 * dz
        bz = r02 * dx + r12 * dy + r22 * dz
        sin_tilt = math.hypot(bx, by)
        tilt_err = math.atan2(sin_tilt, bz)
        if sin_tilt > 1e-9:
            ex, ey = -by * tilt_err / sin_tilt, bx * tilt_err / sin_tilt
        elif bz < 0.0:  # upside down: any horizontal axis
            ex, ey = math.pi, 0.0
        else:
            ex, ey = 0.0, 0.0
        # Yaw: about the world z axis, whose body components are R's last row.
        yaw_err = frames.wrap_pi(sp.yaw - math.atan2(r10, r00))
        k_yaw = g.att_kp_yaw * yaw_err + sp.yaw_rate
        rp_max, yaw_max = lim.max_roll_pitch_rate, lim.max_yaw_rate
        w_sp = (
            min(rp_max, max(-rp_max, g.att_kp_rp * ex + k_yaw * r20)),
            min(rp_max, max(-rp_max, g.att_kp_rp * ey + k_yaw * r21)),
            min(yaw_max, max(-yaw_max, k_yaw * r22)),
        )

        # 5. Rate PID (D on measurement) -> angular acceleration -> torque.
        prev = s.prev_rates
        use_d = prev is not None and dt > 0.0
        i_lim = g.rate_i_limit
        integ = s.rate_int
        alpha = [0.0, 0.0, 0.0]
        for i in range(3):
            err = w_sp[i] - w[i]
            if not on_ground:
                integ[i] = min(i_lim, max(-i_lim, integ[i] + g.rate_ki[i] * err * dt))
            w_dot = (w[i] - prev[i]) / dt if use_d else 0.0  # type: ignore[index]
            alpha[i] = g.rate_kp[i] * err + integ[i] - g.rate_kd[i] * w_dot
        s.prev_rates = w
        jx, jy, jz = self._p.inertia
        wx, wy, wz = w
        tx = jx * alpha[0] + (jz - jy) * wy * wz
        ty = jy * alpha[1] + (jx - jz) * wz * wx
        tz = jz * alpha[2] + (jy - jx) * wx * wy

        # Collective thrust: projection on the current body z axis.
        collective = max(fx * r02 + fy * r12 + fz * r22, 4.0 * self._t_min)
        return self._allocate(collective, tx, ty, tz)

    def _allocate(self, collective: float, tx: float, ty: float, tz: float) -> np.ndarray:
        """Rotor thrusts for collective + torque with roll/pitch priority,
        then throttles through the static thrust curve."""
        t_min, t_max = self._t_min, self._t_max
        rows = self._mix_rows
        t_rp = [r[1] * tx + r[2] * ty for r in rows]
        t_yaw = [r[3] * tz for r in rows]
        spread = max(t_rp) - min(t_rp)
        if spread > t_max - t_min:
            k = (t_max - t_min) / spread
            t_rp = [v * k for v in t_rp]
        t = [r[0] * collective + v for r, v in zip(rows, t_rp, strict=True)]
        over = max(t) - t_max
        if over > 0.0:
            t = [v - over for v in t]
        under = t_min - min(t)
        if under > 0.0:
            t = [v + under for v in t]
        scale = 1.0
        for ti, yi in zip(t, t_yaw, strict=True):
            if yi > 1e-12:
                scale = min(scale, (t_max - ti) / yi)
            elif yi < -1e-12:
                scale = min(scale, (t_min - ti) / yi)
        scale = max(0.0, scale)
        return np.array([self.throttle_from_thrust(ti + scale * yi) for ti, yi in zip(t, t_yaw, strict=True)])


# ---------------------------------------------------------------------------
# JSBSim model
# ---------------------------------------------------------------------------

#: What JSBSim 1.3's stock F450 prints at every load, and why it is harmless (said once per process).
_F450_KNOWN = ("INCOMPATIBLE CFG FILE", "Current version needed", "You have version", "Failed to tie property")
_F450_EXPLAINED = False


def load_model_explained(fdm: jsbsim.FGFDMExec, model: str) -> bool:
    """fdm.load_model(model), with the F450's known load-time warnings explained once instead of printed.

    The F450 of the jsbsim wheel declares ``version="3.0"`` where JSBSim 1.3 expects 2.0 ("INCOMPATIBLE
    CFG FILE ... RESULTS WILL BE UNPREDICTABLE"; the file uses nothing newer), and its stock
    systems/SensorImu.xml names two components each AccelX, AccelY, AccelZ and temp_C, so their 16
    malfunction/randomseed properties cannot be tied twice ("Failed to tie property"). Neither touches
    the flight model: the project reads no JSBSim sensor property (its sensors are its own). Any other
    output passes through unchanged; UAV_JSBSIM_VERBOSE=1 shows everything.
    """
    import os
    import sys
    import tempfile

    global _F450_EXPLAINED
    if os.environ.get("UAV_JSBSIM_VERBOSE") or model.lower() != "f450":
        return fdm.load_model(model)
    sys.stdout.flush()
    sys.stderr.flush()
    saved = (os.dup(1), os.dup(2))
    with tempfile.TemporaryFile() as held:
        os.dup2(held.fileno(), 1)
        os.dup2(held.fileno(), 2)
        try:
            ok = fdm.load_model(model)
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
        held.seek(0)
        lines = held.read().decode(errors="replace").splitlines()
    known = [ln for ln in lines if any(k in ln for k in _F450_KNOWN)]
    other = [ln for ln in lines if ln.strip() and ln not in known]
    if other:
        print("\n".join(other), file=sys.stderr, flush=True)
    if known and not _F450_EXPLAINED:
        _F450_EXPLAINED = True
        print(
            f"JSBSim F450: {len(known)} known load-time warnings hidden (its files say version 3.0, JSBSim 1.3 "
            "expects 2.0; its SensorImu.xml ties 16 sensor properties twice); harmless: no JSBSim sensor "
            "property is used. UAV_JSBSIM_VERBOSE=1 shows them.",
            file=sys.stderr,
            flush=True,
        )
    return ok


class JSBSimMultirotor:
    """The JSBSim F450 quadcopter started hovering or on the ground at an ENU
    pose.

    Args:
        model: Aircraft name (``aircraft/<model>/<model>.xml``); default the
            F450 of JSBSim's own data root.
        models_dir: JSBSim root directory; default
            ``jsbsim.get_default_root_dir()``.
        dt: Physics time step, s.
        origin: Geodetic origin ``(lat0 deg, lon0 deg, h0 m)`` of the ENU map
            frame; the (flat) terrain is at ``h0``.
        x, y, z: Initial ENU position of the CG, m (``z`` is ignored when
            ``on_ground``: the CG then sits :attr:`gear_height` above the
            terrain).
        yaw: Initial ENU yaw, rad.
        on_ground: Start at rest on the gear, motors off (the controller
            starts disarmed); otherwise hover at ``z`` with the rotors spun up
            to the hover speed.
        wind_enu: Optional initial steady wind (air-mass velocity, ENU, m/s);
            the vehicle starts at zero *ground* speed.
        substeps: JSBSim integration steps per :meth:`step` (JSBSim runs at
            ``dt / substeps``).  Default 2, i.e. 240 Hz under the 120 Hz
            interface: the F450's stiff gear springs (3 x 3000 N/m under
            1.4 kg, natural frequency ~80 rad/s) make JSBSim's ground contact
            chatter at 120 Hz — the vehicle resting on its gear walks about
            2.5 cm/s — and are quiet from 240 Hz up.
        quiet: Lower JSBSim's debug level (process-wide).  The known
            load-time warnings of the F450 files are replaced by one
            explanation per process (see `load_model_explained`).

    Raises:
        RuntimeError: if JSBSim cannot load the model.
        ValueError: on a bad argument (e.g. a hover start below the gear).
    """

    def __init__(
        self,
        model: str = "F450",
        models_dir: PathLike | None = None,
        dt: float = DEFAULT_PHYSICS_DT,
        origin: Sequence[float] = DEFAULT_ORIGIN,
        x: float = 0.0,
        y: float = 0.0,
        z: float = 10.0,
        yaw: float = 0.0,
        on_ground: bool = False,
        wind_enu: Sequence[float] | None = None,
        substeps: int = 2,
        quiet: bool = True,
    ) -> None:
        if dt <= 0.0:
            raise ValueError(f"dt must be > 0, got {dt}")
        if substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps}")
        self._substeps = int(substeps)
        if len(origin) != 3:
            raise ValueError("origin must be (lat0 deg, lon0 deg, h0 m)")
        self._origin: tuple[float, float, float] = (float(origin[0]), float(origin[1]), float(origin[2]))
        self._dt = float(dt)
        root = Path(models_dir) if models_dir is not None else Path(jsbsim.get_default_root_dir())
        if quiet:
            jsbsim.FGJSBBase().debug_lvl = 0
        self._fdm = jsbsim.FGFDMExec(str(root), None)
        self._state: AircraftState | None = None  # cached state() of the current JSBSim time
        if quiet:
            self._fdm.set_debug_level(0)
        self._fdm.set_aircraft_path("aircraft")
        self._fdm.set_engine_path("engine")
        self._fdm.set_systems_path("systems")
        if not load_model_explained(self._fdm, model):
            raise RuntimeError(f"JSBSim could not load model {model!r} from {root}")
        self._fdm.set_dt(self._dt / self._substeps)
        self._model = model
        n_eng = self._fdm.get_propulsion().get_num_engines()
        if n_eng != len(MOTOR_NAMES):
            raise RuntimeError(f"model {model!r} has {n_eng} engines, expected {len(MOTOR_NAMES)}")
        self._motor_props = tuple(f"fcs/cmd{n}_ext_nd" for n in MOTOR_NAMES)
        self._n_gear = int(self._fdm.get_ground_reactions().get_num_gear_units())
        f = self._fdm
        f["fcs/throttle-cmd-norm"] = 0.0
        self._mass = float(f["inertia/mass-slugs"]) * _SLUG_TO_KG
        gear_z = min(float(f[f"gear/unit[{i}]/z-position"]) for i in range(self._n_gear))
        self._gear_height = (float(f["inertia/cg-z-in"]) - gear_z) * _IN_TO_M
        self._last_motors = np.zeros(4)
        self._hover_throttle = 0.0
        self.reinitialize(x=x, y=y, z=z, yaw=yaw, on_ground=on_ground, wind_enu=wind_enu)

    # ------------------------------------------------------------------
    @property
    def fdm(self) -> jsbsim.FGFDMExec:
        """The underlying JSBSim executive."""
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
    def substeps(self) -> int:
        """JSBSim integration steps per :meth:`step`."""
        return self._substeps

    @property
    def sim_time(self) -> float:
        """Simulation time, s."""
        return float(self._fdm.get_sim_time())

    @property
    def mass(self) -> float:
        """Vehicle mass from the model, kg."""
        return self._mass

    @property
    def gear_height(self) -> float:
        """Height of the CG above the lowest gear contact point, m."""
        return self._gear_height

    @property
    def hover_throttle(self) -> float:
        """Throttle found for hover at the last airborne (re)initialisation
        (0 after a ground start)."""
        return self._hover_throttle

    @property
    def last_motor_command(self) -> np.ndarray:
        """Last throttles passed to :meth:`set_motors` (after clipping)."""
        return self._last_motors.copy()

    # ------------------------------------------------------------------
    def reinitialize(
        self,
        x: float = 0.0,
        y: float = 0.0,
        z: float = 10.0,
        yaw: float = 0.0,
        on_ground: bool = False,
        wind_enu: Sequence[float] | None = None,
    ) -> None:
        """(Re)start hovering or on the ground; see the class doc.  The
        simulation time is left unchanged."""
        if not on_ground and z < self._gear_height + 0.05:
            raise ValueError(f"hover start at z={z} m is at or below the gear ({self._gear_height:.3f} m)")
        z_cg = self._gear_height if on_ground else float(z)
        lat, lon, alt = frames.enu_to_geodetic(x, y, z_cg, self._origin)
        wind_ned = frames.enu_to_ned(np.zeros(3) if wind_enu is None else wind_enu)
        f = self._fdm
        t0 = f.get_sim_time()

        def set_ic() -> None:
            f["ic/terrain-elevation-ft"] = self._origin[2] * frames.M_TO_FT
            f["ic/lat-geod-deg"] = lat
            f["ic/long-gc-deg"] = lon
            f["ic/h-sl-ft"] = alt * frames.M_TO_FT
            f["ic/phi-rad"] = 0.0
            f["ic/theta-rad"] = 0.0
            f["ic/psi-true-rad"] = frames.yaw_enu_to_heading_ned(yaw)
            for name in ("p", "q", "r"):
                f[f"ic/{name}-rad_sec"] = 0.0
            wn, we = float(wind_ned[0]), float(wind_ned[1])
            f["ic/vw-mag-fps"] = math.hypot(wn, we) * frames.M_TO_FT
            f["ic/vw-dir-deg"] = math.degrees(math.atan2(we, wn)) if (wn or we) else 0.0
            for name in ("u", "v", "w"):
                f[f"ic/{name}-fps"] = 0.0  # ground-relative: at rest over the ground
            if not f.run_ic():
                raise RuntimeError("JSBSim run_ic failed")
            self._write_wind_ned(wind_ned)

        f["forces/hold-down"] = 0
        if on_ground:
            self.set_motors(np.zeros(4))
            set_ic()
            # Let the gear springs settle (about 2 mm) and the rotors stop.
            for _ in range(max(1, round(1.0 / self._dt))):
                self.step()
            self._hover_throttle = 0.0
        else:
            # Spin the rotors up with the vehicle held in place, adjusting the
            # throttle until the rotors carry the weight, then restart from
            # the exact initial condition (run_ic keeps the rotor speeds).
            set_ic()
            f["forces/hold-down"] = 1
            weight = self._mass * float(f["accelerations/gravity-ft_sec2"]) * frames.FT_TO_M
            throttle = 0.42
            n_spin = max(1, round(0.6 / self._dt))
            for _ in range(4):
                self.set_motors(np.full(4, throttle))
                for _ in range(n_spin):
                    self.step()
                thrust = float(np.sum(self.motor_thrusts()))
                if thrust <= 0.0:
                    break
                # Static thrust ~ throttle^1.7 near hover.
                throttle = min(1.0, throttle * (weight / thrust) ** (1.0 / 1.7))
            self.set_motors(np.full(4, throttle))
            for _ in range(n_spin):
                self.step()
            f["forces/hold-down"] = 0
            self._hover_throttle = throttle
            set_ic()
        f.set_sim_time(t0)
        self._state = None

    # ------------------------------------------------------------------
    def set_motors(self, throttles: Sequence[float] | np.ndarray) -> None:
        """Set the four ESC throttles in [0, 1] (:data:`MOTOR_NAMES` order)."""
        u = np.clip(np.asarray(throttles, dtype=float).reshape(4), 0.0, 1.0)
        f = self._fdm
        for prop, val in zip(self._motor_props, u, strict=True):
            f[prop] = float(val)
        self._last_motors = u

    def step(self) -> None:
        """Advance the physics by one time step ``dt`` (``substeps`` JSBSim
        integration steps with the motor commands held).

        Raises:
            RuntimeError: if JSBSim reports a failure.
        """
        for _ in range(self._substeps):
            if not self._fdm.run():
                raise RuntimeError("JSBSim FGFDMExec.run() failed")

    def motor_thrusts(self) -> np.ndarray:
        """(4,) current rotor thrusts, N."""
        f = self._fdm
        return np.array([f[f"propulsion/engine[{i}]/thrust-lbs"] * _LBS_TO_N for i in range(4)])

    def motor_rpm(self) -> np.ndarray:
        """(4,) current propeller speeds, rpm."""
        f = self._fdm
        return np.array([f[f"propulsion/engine[{i}]/propeller-rpm"] for i in range(4)])

    def on_ground(self) -> bool:
        """Weight on any gear contact."""
        f = self._fdm
        return any(f[f"gear/unit[{i}]/WOW"] > 0.5 for i in range(self._n_gear))

    def _write_wind_ned(self, wind_ned: np.ndarray) -> None:
        self._state = None  # the air data change
        jsbsim_io.write_wind(self._fdm, frames.ned_to_enu(wind_ned))

    def set_wind(self, wind_enu: Sequence[float]) -> None:
        """Set a steady wind: velocity of the air mass in ENU, m/s."""
        self._write_wind_ned(frames.enu_to_ned(wind_enu))

    def wind(self) -> np.ndarray:
        """Current steady wind (air-mass velocity), ENU, m/s."""
        return jsbsim_io.read_wind(self._fdm)

    def set_gust(self, gust_enu: Sequence[float]) -> None:
        """Turbulence gust on top of the steady wind, ENU, m/s (JSBSim's ``atmosphere/gust-*-fps``)."""
        write_gust(self._fdm, gust_enu)

    def gust(self) -> np.ndarray:
        """Current gust (``atmosphere/gust-*-fps``), ENU, m/s."""
        return read_gust(self._fdm)

    def attitude(self) -> tuple[np.ndarray, np.ndarray]:
        """Fast path for the inner loops: REP 103 ``rpy`` and FLU body rates."""
        f = self._fdm
        rpy = frames.euler_ned_frd_to_enu_flu(f["attitude/phi-rad"], f["attitude/theta-rad"], f["attitude/psi-rad"])
        rates = np.array([f["velocities/p-rad_sec"], -f["velocities/q-rad_sec"], -f["velocities/r-rad_sec"]])
        return rpy, rates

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


# ---------------------------------------------------------------------------
# Vehicle
# ---------------------------------------------------------------------------
class MultirotorVehicle:
    """A :class:`JSBSimMultirotor` flown by a :class:`MultirotorController`.

    The outer (position/velocity) loops run on the physics step at which the
    simulation time has reached their next due time (period
    ``1/autopilot_rate_hz``), exactly like
    :class:`~uav_sim_bridge.models.jsbsim_aircraft.FixedWingVehicle`; the
    attitude/rate loops and the mixer run on every physics step.

    Args:
        aircraft: The flight model (already initialised).
        controller: Controller; default :class:`MultirotorController` with the
            F450 parameters (mass taken from the model).
        autopilot_rate_hz: Outer-loop rate, Hz.
        command: Initial command; default ``hold`` (armed when airborne,
            disarmed on the ground).
    """

    def __init__(
        self,
        aircraft: JSBSimMultirotor,
        controller: MultirotorController | None = None,
        autopilot_rate_hz: float = 50.0,
        command: MultirotorCommand | HeadingAltSpeedCommand | None = None,
    ) -> None:
        if autopilot_rate_hz <= 0.0:
            raise ValueError("autopilot_rate_hz must be > 0")
        self._aircraft = aircraft
        self._controller = (
            controller if controller is not None else MultirotorController(MultirotorParams(mass=aircraft.mass))
        )
        self._period = 1.0 / autopilot_rate_hz
        self._command = MultirotorCommand.hold()
        if command is not None:
            self.set_command(command)
        self.reset_autopilot()

    @classmethod
    def create(
        cls,
        controller: MultirotorController | None = None,
        autopilot_rate_hz: float = 50.0,
        **aircraft_kwargs: object,
    ) -> MultirotorVehicle:
        """Build the vehicle from ``JSBSimMultirotor(**aircraft_kwargs)``."""
        return cls(
            JSBSimMultirotor(**aircraft_kwargs),  # type: ignore[arg-type]
            controller=controller,
            autopilot_rate_hz=autopilot_rate_hz,
        )

    @property
    def aircraft(self) -> JSBSimMultirotor:
        """The flight model."""
        return self._aircraft

    @property
    def controller(self) -> MultirotorController:
        """The controller."""
        return self._controller

    @property
    def autopilot(self) -> MultirotorController:
        """Alias of :attr:`controller` (FixedWingVehicle naming)."""
        return self._controller

    @property
    def command(self) -> MultirotorCommand:
        """Current set-point."""
        return self._command

    @property
    def sim_time(self) -> float:
        """Simulation time, s."""
        return self._aircraft.sim_time

    @property
    def armed(self) -> bool:
        """Motors armed (see :class:`MultirotorController`)."""
        return self._controller.armed

    @property
    def envelope(self) -> Envelope:
        """The envelope the controller enforces (horizontal ground speed, tilt, climb / descent rate)."""
        lim = self._controller.limits
        return Envelope(
            min_speed=0.0,
            max_speed=lim.max_horizontal_speed,
            cruise_speed=lim.max_horizontal_speed,  # ArduCopter WPNAV_SPEED default 10 m/s
            max_bank=lim.max_tilt,
            max_climb_rate=lim.max_climb_rate,
            max_sink_rate=lim.max_descent_rate,
            can_hover=True,
        )

    def reset_autopilot(self) -> None:
        """Reset the controller (armed iff airborne) and re-arm the outer-loop
        schedule at the current ``sim_time``.  Call after
        ``aircraft.reinitialize(...)``."""
        self._controller.reset(armed=not self._aircraft.on_ground())
        self._t0 = self._aircraft.sim_time
        self._count = 0
        self._last_run: float | None = None

    def set_wind(self, wind_enu: Sequence[float]) -> None:
        """Steady wind (air-mass velocity, ENU, m/s)."""
        self._aircraft.set_wind(wind_enu)

    def set_gust(self, gust_enu: Sequence[float]) -> None:
        """Turbulence gust on top of the steady wind (ENU, m/s; `models.turbulence`)."""
        self._aircraft.set_gust(gust_enu)

    @property
    def throttle(self) -> float:
        """Mean motor throttle, [0, 1]."""
        motors = getattr(self, "_last_motors", None)
        return float(np.mean(motors)) if motors is not None else 0.0

    def set_command(self, cmd: MultirotorCommand | HeadingAltSpeedCommand) -> None:
        """Set the set-point (held until changed).  A
        :class:`HeadingAltSpeedCommand` is converted with
        :func:`from_heading_alt_speed`."""
        if isinstance(cmd, HeadingAltSpeedCommand):
            cmd = from_heading_alt_speed(cmd)
        if not isinstance(cmd, MultirotorCommand):
            raise TypeError(f"unsupported command type {type(cmd).__name__}")
        self._command = cmd

    def step(self) -> None:
        """Run the outer loops if due, the inner loops, then one physics step."""
        ac = self._aircraft
        t = ac.sim_time
        on_ground = ac.on_ground()
        if t >= self._t0 + self._count * self._period - 1e-9:
            dt = self._period if self._last_run is None else t - self._last_run
            self._controller.update(ac.state(), self._command, dt, on_ground=on_ground)
            self._last_run = t
            self._count = max(self._count + 1, math.floor((t - self._t0) / self._period + 1e-9) + 1)
        rpy, rates = ac.attitude()
        self._last_motors = self._controller.motor_commands(rpy, rates, ac.dt, on_ground=on_ground)
        ac.set_motors(self._last_motors)
        ac.step()

    def run_for(self, duration: float) -> None:
        """Step until ``duration`` seconds of simulation time have elapsed."""
        for _ in range(round(duration / self._aircraft.dt)):
            self.step()

    def state(self) -> AircraftState:
        """Current state (see :meth:`JSBSimMultirotor.state`)."""
        return self._aircraft.state()
