"""PX4's simulator MAVLink interface (HIL / SITL physics): sensors, messages, lockstep (pure core, no ROS, no I/O).

The simulator is the physics of an autopilot that flies it: PX4 SITL's ``simulator_mavlink``
module (or a flight controller in HITL) sends its actuator outputs in HIL_ACTUATOR_CONTROLS,
the simulator answers with what the vehicle's sensors measure. References: PX4 user guide,
"Simulation" (section "Simulator MAVLink API", "Lockstep Simulation"), and PX4-Autopilot
``src/modules/simulation/simulator_mavlink/SimulatorMavlink.cpp`` (what PX4 reads of each field).

Messages (MAVLink common dialect, pymavlink ``dialects.v20.common``):

====================  ======  ==================================================================
HIL_SENSOR (107)      out     every physics step: accelerometer (specific force, FRD, m/s^2) and
                              gyro (FRD, rad/s); magnetometer (FRD, gauss), barometer (hPa, m, degC)
                              and differential pressure (hPa, fixed wing only) at their own rates,
                              flagged in ``fields_updated``; ``id`` 0 (PX4's lockstep IMU)
HIL_GPS (113)         out     at ``gps_rate``: lat / lon 1e7 deg, alt mm, NED velocity cm/s, ground
                              speed, course (cdeg, 65535 below 0.1 m/s), eph / epv cm, fix 3
HIL_STATE_QUATERNION  out     ground truth at ``state_rate``, or the interval PX4 asks for with
(115)                         COMMAND_LONG MAV_CMD_SET_MESSAGE_INTERVAL
HIL_ACTUATOR_CONTROLS in      ``controls[16]`` (motors in [0, 1], servos in [-1, 1]); ``mode`` bit
(93)                          128 = armed; ``flags`` bit 0 = lockstep
====================  ======  ==================================================================

Time is the simulator's: the state after ``k`` physics steps of ``dt_us`` microseconds is stamped
``time_usec = (k + 1) * dt_us`` (the clock starts one step in, so that no PX4 timestamp is 0 and its
first IMU interval is the nominal one); PX4 sets its own clock from HIL_SENSOR.time_usec.

Lockstep (``HilSession``): until the autopilot's first actuator message the simulator free-runs
(PX4 boots on the sensor time it receives); from an actuator message with the lockstep flag on,
the physics steps exactly once per actuator message received, in order, and the sensor messages of
the new state go out. An autopilot that does not set the flag (a PX4 built without the lockstep
scheduler), or any autopilot with ``HilConfig.lockstep_flag`` off (HITL: a flight controller runs on
its own clock), gets a free-running simulator that applies its newest controls. The node
(``nodes/px4_hil.py``) decides the wall-clock pacing.

Sensor models: ground truth plus white Gaussian noise (``SensorNoise``); no bias, scale-factor,
vibration, latency or quantisation; the gyro measures body rates relative to the Earth (the Earth's
rate, 7.3e-5 rad/s, is left out). The magnetometer reads a fixed Earth field (``MagneticField``,
NED) rotated into the body; the barometer the ISA pressure at the vehicle's height
(``isa_pressure``); the GPS antenna is at the centre of gravity.

Frames: MAVLink's NED / FRD, converted from the project's ENU / FLU with ``uav_sim_bridge.frames``.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from uav_sim_bridge import frames
from uav_sim_bridge.models.gps import offset_geodetic
from uav_sim_bridge.models.types import AircraftState, SurfaceCommand

DEFAULT_PORT = 4560
"""PX4 SITL's simulator_mavlink connects as a TCP client to 4560 + px4_instance (px4-rc.simulator)."""

DEFAULT_DT_US = 4000
"""Physics step, us: 250 Hz, the IMU rate PX4's SITL start-up expects (IMU_INTEG_RATE 250)."""

# HIL_SENSOR.fields_updated groups, as PX4's SimulatorMavlink tests them (all bits of a group).
FIELDS_ACCEL = mavlink.HIL_SENSOR_UPDATED_XACC | mavlink.HIL_SENSOR_UPDATED_YACC | mavlink.HIL_SENSOR_UPDATED_ZACC
FIELDS_GYRO = mavlink.HIL_SENSOR_UPDATED_XGYRO | mavlink.HIL_SENSOR_UPDATED_YGYRO | mavlink.HIL_SENSOR_UPDATED_ZGYRO
FIELDS_MAG = mavlink.HIL_SENSOR_UPDATED_XMAG | mavlink.HIL_SENSOR_UPDATED_YMAG | mavlink.HIL_SENSOR_UPDATED_ZMAG
FIELDS_BARO = (
    mavlink.HIL_SENSOR_UPDATED_ABS_PRESSURE
    | mavlink.HIL_SENSOR_UPDATED_PRESSURE_ALT
    | mavlink.HIL_SENSOR_UPDATED_TEMPERATURE
)
FIELDS_DIFF_PRESSURE = mavlink.HIL_SENSOR_UPDATED_DIFF_PRESSURE

MODE_FLAG_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED  # 128, in HIL_ACTUATOR_CONTROLS.mode
FLAG_LOCKSTEP = mavlink.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP  # 1, in HIL_ACTUATOR_CONTROLS.flags
COG_UNKNOWN = 65535
GPS_FIX_3D = mavlink.GPS_FIX_TYPE_3D_FIX

# ---------------------------------------------------------------------------
# ISA (ICAO Standard Atmosphere, Doc 7488 / U.S. Standard Atmosphere 1976, up to 20 km): heights are geometric
# heights above mean sea level, converted to geopotential heights H = r0 h / (r0 + h) for the layer equations
# ---------------------------------------------------------------------------
ISA_P0 = 101325.0  # Pa, sea level
ISA_T0 = 288.15  # K, sea level
ISA_LAPSE = 0.0065  # K/m (geopotential), troposphere
ISA_R = 287.05287  # J/(kg K), dry air
ISA_G0 = 9.80665  # m/s^2
ISA_R0 = 6356766.0  # m, Earth radius of the geopotential conversion
ISA_TROPOPAUSE = 11000.0  # m, geopotential
_ISA_EXP = ISA_G0 / (ISA_R * ISA_LAPSE)  # 5.25588
_ISA_T11 = ISA_T0 - ISA_LAPSE * ISA_TROPOPAUSE
_ISA_P11 = ISA_P0 * (_ISA_T11 / ISA_T0) ** _ISA_EXP


def _geopotential(h: float) -> float:
    return ISA_R0 * h / (ISA_R0 + h)


def isa_temperature(h: float) -> float:
    """ISA temperature at height ``h`` (m), K (isothermal in the lower stratosphere)."""
    return ISA_T0 - ISA_LAPSE * min(_geopotential(h), ISA_TROPOPAUSE)


def isa_pressure(h: float) -> float:
    """ISA static pressure at height ``h`` (m), Pa: ``p0 (T/T0)^(g0/(R L))`` in the troposphere, exponential above."""
    hp = _geopotential(h)
    if hp <= ISA_TROPOPAUSE:
        return ISA_P0 * (1.0 - ISA_LAPSE * hp / ISA_T0) ** _ISA_EXP
    return _ISA_P11 * math.exp(-ISA_G0 * (hp - ISA_TROPOPAUSE) / (ISA_R * _ISA_T11))


def isa_density(h: float) -> float:
    """ISA air density at height ``h`` (m), kg/m^3."""
    return isa_pressure(h) / (ISA_R * isa_temperature(h))


def pressure_altitude(p: float) -> float:
    """Inverse of :func:`isa_pressure`: the ISA height (m) of static pressure ``p`` (Pa)."""
    if p >= _ISA_P11:
        hp = (ISA_T0 / ISA_LAPSE) * (1.0 - (p / ISA_P0) ** (1.0 / _ISA_EXP))
    else:
        hp = ISA_TROPOPAUSE - math.log(p / _ISA_P11) * ISA_R * _ISA_T11 / ISA_G0
    return ISA_R0 * hp / (ISA_R0 - hp)


# ---------------------------------------------------------------------------
# Configuration
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class MagneticField:
    """A fixed Earth magnetic field.

    Defaults: about the World Magnetic Model values near PX4's default SITL home (Zurich, 47.40 N
    8.55 E): declination 3 deg east, inclination 63.5 deg down, 0.48 gauss. PX4's EKF2 checks the
    measured strength and inclination against its own WMM tables at the GPS position (tolerances
    EKF2_MAG_CHK_STR, EKF2_MAG_CHK_INC), so set them for another origin.
    """

    declination_deg: float = 3.0  # east of true north
    inclination_deg: float = 63.5  # below the horizontal
    intensity: float = 0.48  # gauss

    def ned(self) -> np.ndarray:
        """The field in NED, gauss."""
        d, i = math.radians(self.declination_deg), math.radians(self.inclination_deg)
        h = self.intensity * math.cos(i)
        return np.array([h * math.cos(d), h * math.sin(d), self.intensity * math.sin(i)])


@dataclass(frozen=True)
class SensorNoise:
    """1-sigma white Gaussian noise of each sensor, per axis, per sample (0 = exact)."""

    accel: float = 0.05  # m/s^2
    gyro: float = 0.003  # rad/s
    mag: float = 0.002  # gauss
    baro: float = 0.02  # hPa (about 17 cm near sea level)
    gps_horizontal: float = 0.3  # m, per axis
    gps_vertical: float = 0.5  # m
    gps_velocity: float = 0.05  # m/s, per axis

    def validate(self) -> SensorNoise:
        for name, value in self.__dict__.items():
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"sensor noise {name} must be a finite number >= 0, got {value}")
        return self


EXACT = SensorNoise(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
"""No noise: every sensor reads the ground truth."""


@dataclass(frozen=True)
class HilConfig:
    """What the simulator serves: physics step, message rates, sensor models.

    Attributes:
        dt_us: Physics step, us (one step per actuator message in lockstep).
        gps_rate: HIL_GPS rate, Hz of simulated time.
        mag_rate: Magnetometer fields in HIL_SENSOR, Hz.
        baro_rate: Barometer (and differential pressure) fields in HIL_SENSOR, Hz.
        state_rate: HIL_STATE_QUATERNION rate, Hz; 0 = only once the autopilot asks for it.
        noise: Sensor noise.
        magnetic_field: The Earth field the magnetometer reads.
        airspeed_sensor: Send differential pressure (a pitot: fixed wing).
        satellites: HIL_GPS.satellites_visible.
        system_id, component_id: Source of the simulator's messages.
        lockstep_flag: Honour the lockstep bit of HIL_ACTUATOR_CONTROLS.flags (PX4 SITL sets it when
            built with the lockstep scheduler). False: free-running whatever the flags say - PX4's
            own HIL_ACTUATOR_CONTROLS stream (a flight controller in HITL) fills ``flags`` with a
            bitmask of its motor outputs, so bit 0 only says MAIN1 is a motor.
    """

    dt_us: int = DEFAULT_DT_US
    gps_rate: float = 10.0
    mag_rate: float = 100.0
    baro_rate: float = 50.0
    state_rate: float = 50.0
    noise: SensorNoise = field(default_factory=SensorNoise)
    magnetic_field: MagneticField = field(default_factory=MagneticField)
    airspeed_sensor: bool = False
    satellites: int = 10
    system_id: int = 1
    component_id: int = mavlink.MAV_COMP_ID_USER1
    lockstep_flag: bool = True

    def validate(self) -> HilConfig:
        if not (isinstance(self.dt_us, int) and 100 <= self.dt_us <= 100_000):
            raise ValueError(f"dt_us must be an integer number of microseconds in [100, 100000], got {self.dt_us!r}")
        rate = 1e6 / self.dt_us
        for name in ("gps_rate", "mag_rate", "baro_rate"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 < v <= rate + 1e-9):
                raise ValueError(f"{name} must be in (0, {rate:g}] Hz (the physics rate), got {v}")
        if not (math.isfinite(self.state_rate) and 0.0 <= self.state_rate <= rate + 1e-9):
            raise ValueError(f"state_rate must be in [0, {rate:g}] Hz, got {self.state_rate}")
        if not 0 <= self.satellites <= 255:
            raise ValueError(f"satellites must be in [0, 255], got {self.satellites}")
        self.noise.validate()
        return self

    @property
    def dt(self) -> float:
        """Physics step, s."""
        return self.dt_us * 1e-6


# ---------------------------------------------------------------------------
# Ground truth in MAVLink's frames
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class HilTruth:
    """The vehicle's true state in MAVLink's frames (NED world, FRD body), SI units.

    Attributes:
        lat, lon: deg (WGS-84).
        alt: m; the simulator's height (JSBSim: above the ellipsoid; sent as MAVLink's "MSL").
        velocity_ned: (3,) ground velocity, m/s.
        euler: (3,) phi, theta, psi of the FRD body in NED, rad.
        rates_frd: (3,) body rates p, q, r, rad/s.
        specific_force_frd: (3,) what an accelerometer at the CG measures (all forces but gravity,
            over the mass), m/s^2: (0, 0, -9.81) at rest.
        airspeed: true airspeed, m/s.
    """

    lat: float
    lon: float
    alt: float
    velocity_ned: np.ndarray
    euler: np.ndarray
    rates_frd: np.ndarray
    specific_force_frd: np.ndarray
    airspeed: float

    def rotation(self) -> np.ndarray:
        """Body (FRD) -> NED rotation matrix."""
        return frames.rotation_matrix_from_euler(*(float(a) for a in self.euler))

    def quaternion(self) -> np.ndarray:
        """Attitude quaternion of the FRD body in NED, MAVLink order ``[w, x, y, z]``."""
        x, y, z, w = frames.quaternion_from_euler(*(float(a) for a in self.euler))
        return np.array([w, x, y, z])


def truth_from_state(s: AircraftState, specific_force_flu: Sequence[float]) -> HilTruth:
    """MAVLink-frame truth from the project's state (ENU map, FLU body) and the FLU specific force."""
    return HilTruth(
        lat=float(s.lat),
        lon=float(s.lon),
        alt=float(s.alt_msl),
        velocity_ned=frames.enu_to_ned(s.velocity),
        euler=frames.euler_enu_flu_to_ned_frd(*(float(a) for a in s.rpy)),
        rates_frd=frames.flu_to_frd(s.body_rates),
        specific_force_frd=frames.flu_to_frd(np.asarray(specific_force_flu, dtype=float)),
        airspeed=float(s.airspeed),
    )


# ---------------------------------------------------------------------------
# Sensor synthesis
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Baro:
    abs_pressure: float  # hPa
    pressure_alt: float  # m
    temperature: float  # degC
    diff_pressure: float  # hPa (dynamic pressure of the airspeed)


@dataclass(frozen=True)
class GpsSample:
    lat_e7: int
    lon_e7: int
    alt_mm: int
    vn: int  # cm/s
    ve: int
    vd: int
    vel: int  # cm/s, horizontal ground speed
    cog: int  # cdeg in [0, 36000), COG_UNKNOWN below 0.1 m/s
    eph: int  # cm
    epv: int  # cm


def _i16(v: float) -> int:
    return int(max(-32767, min(32767, round(v))))


class SensorSynth:
    """Sensor readings from ground truth plus seeded white noise.

    Every reading draws the same number of normals whatever the noise level, so a run's noise
    stream depends only on the seed and on how many readings were taken.
    """

    def __init__(self, config: HilConfig, seed: int | Sequence[int] = 0) -> None:
        self.cfg = config
        self.noise = config.noise
        self.field_ned = config.magnetic_field.ned()
        self.rng = np.random.default_rng(seed)

    def accel(self, t: HilTruth) -> np.ndarray:
        return t.specific_force_frd + self.noise.accel * self.rng.standard_normal(3)

    def gyro(self, t: HilTruth) -> np.ndarray:
        return t.rates_frd + self.noise.gyro * self.rng.standard_normal(3)

    def mag(self, t: HilTruth) -> np.ndarray:
        """The Earth field in the body (FRD), gauss."""
        return t.rotation().T @ self.field_ned + self.noise.mag * self.rng.standard_normal(3)

    def baro(self, t: HilTruth) -> Baro:
        p = isa_pressure(t.alt) / 100.0 + self.noise.baro * float(self.rng.standard_normal())
        q = 0.5 * isa_density(t.alt) * t.airspeed**2 / 100.0
        return Baro(p, pressure_altitude(p * 100.0), isa_temperature(t.alt) - 273.15, q)

    def gps(self, t: HilTruth) -> GpsSample:
        n = self.rng.standard_normal(6)
        nz = self.noise
        lat, lon, alt = offset_geodetic(
            t.lat, t.lon, t.alt, nz.gps_horizontal * n[1], nz.gps_horizontal * n[0], nz.gps_vertical * n[2]
        )
        v = t.velocity_ned + nz.gps_velocity * n[3:]
        ground_speed = math.hypot(v[0], v[1])
        cog = COG_UNKNOWN
        if ground_speed >= 0.1:
            cog = round(math.degrees(frames.wrap_2pi(math.atan2(v[1], v[0]))) * 100.0) % 36000
        return GpsSample(
            lat_e7=frames.degrees_to_e7(lat),
            lon_e7=frames.degrees_to_e7(lon),
            alt_mm=round(alt * 1000.0),
            vn=_i16(v[0] * 100.0),
            ve=_i16(v[1] * 100.0),
            vd=_i16(v[2] * 100.0),
            vel=min(65534, round(ground_speed * 100.0)),
            cog=cog,
            eph=max(1, min(65534, round(nz.gps_horizontal * 100.0))),
            epv=max(1, min(65534, round(nz.gps_vertical * 100.0))),
        )


# ---------------------------------------------------------------------------
# Actuator controls
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class ActuatorControls:
    """One HIL_ACTUATOR_CONTROLS: what the autopilot's outputs are now.

    Attributes:
        time_usec: The autopilot's timestamp, us (its clock is the simulator's in lockstep).
        controls: 16 outputs, PX4's output channels 1..16 (PWM_MAIN_FUNC1.. decide what each is);
            motors in [0, 1], servos in [-1, 1]. PX4 sends zeros while disarmed.
        armed: ``mode`` has MAV_MODE_FLAG_SAFETY_ARMED.
        lockstep: ``flags`` has HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP.
    """

    time_usec: int
    controls: tuple[float, ...]
    armed: bool
    lockstep: bool

    @classmethod
    def from_message(cls, m: mavlink.MAVLink_hil_actuator_controls_message) -> ActuatorControls:
        return cls(
            time_usec=int(m.time_usec),
            controls=tuple(float(c) for c in m.controls),
            armed=bool(int(m.mode) & MODE_FLAG_ARMED),
            lockstep=bool(int(m.flags) & FLAG_LOCKSTEP),
        )

    def channel(self, i: int, lo: float, hi: float) -> float:
        """Output ``i`` clipped to ``[lo, hi]``; NaN (PX4's "disarmed" value) reads 0."""
        v = self.controls[i] if 0 <= i < len(self.controls) else 0.0
        return 0.0 if not math.isfinite(v) else min(hi, max(lo, v))


NO_CONTROLS = ActuatorControls(0, (0.0,) * 16, armed=False, lockstep=False)
"""What a vehicle gets before the autopilot's first actuator message: everything off."""

QUAD_X_MOTOR_CHANNELS = (0, 1, 2, 3)
"""PX4 quad-x motor order (MAIN1..4 = front right, rear left, front left, rear right; airframes
4001 / 1001 HIL / 10016 none_iris) = the JSBSim F450's engine order (FR, AL, FL, AR)."""


def quad_motors(ac: ActuatorControls, channels: Sequence[int] = QUAD_X_MOTOR_CHANNELS) -> np.ndarray:
    """The four motor throttles in [0, 1] (F450 engine order); all 0 while disarmed."""
    if not ac.armed:
        return np.zeros(len(channels))
    return np.array([ac.channel(i, 0.0, 1.0) for i in channels])


@dataclass(frozen=True)
class FlyingWingChannels:
    """Output channels of a flying wing, PX4's generic flying wing layout (airframe 3000: MAIN1 left
    elevon, MAIN2 right elevon, MAIN4 throttle; control allocation CA_SV_CS0_TYPE 5 / CS1_TYPE 6)."""

    left_elevon: int = 0
    right_elevon: int = 1
    throttle: int = 3


PX4_GENERIC_WING = FlyingWingChannels()
"""The default channels (PX4 airframe 3000, generic flying wing)."""


def flying_wing_surfaces(ac: ActuatorControls, ch: FlyingWingChannels = PX4_GENERIC_WING) -> SurfaceCommand:
    """Elevon outputs -> the virtual aileron / elevator of the JSBSim model (JSBSim signs).

    PX4 drives each surface with "positive = trailing edge up" (its default torques: left elevon
    roll -0.5 / pitch +0.5, right elevon roll +0.5 / pitch +0.5, FRD). Hence a roll-right command
    raises the right elevon and lowers the left one: ``aileron = (right - left) / 2`` (JSBSim:
    + rolls right); a nose-up command raises both: ``elevator = -(left + right) / 2`` (JSBSim:
    + trailing edge down, nose down). Throttle in [0, 1], 0 while disarmed.
    """
    left = ac.channel(ch.left_elevon, -1.0, 1.0)
    right = ac.channel(ch.right_elevon, -1.0, 1.0)
    throttle = ac.channel(ch.throttle, 0.0, 1.0) if ac.armed else 0.0
    return SurfaceCommand(aileron=0.5 * (right - left), elevator=-0.5 * (left + right), rudder=0.0, throttle=throttle)


class HilVehicle(Protocol):
    """A vehicle flown by an autopilot's actuator outputs (``models.hil_vehicles``)."""

    airspeed_sensor: bool

    def apply(self, controls: ActuatorControls) -> None: ...

    def step(self) -> None: ...

    def truth(self) -> HilTruth: ...

    def state(self) -> AircraftState: ...


# ---------------------------------------------------------------------------
# Lockstep session
# ---------------------------------------------------------------------------
class RateSchedule:
    """Fires at simulated times ``t >= n * period`` (integer microseconds); mean rate exact."""

    def __init__(self, rate_hz: float) -> None:
        self.set_rate(rate_hz)

    def set_rate(self, rate_hz: float) -> None:
        self.period_us = round(1e6 / rate_hz) if rate_hz > 0 else 0
        self.next_us = 0

    def set_interval(self, interval_us: int) -> None:
        """Interval in us; <= 0 switches the output off."""
        self.period_us = max(0, int(interval_us))
        self.next_us = 0

    def due(self, t_us: int) -> bool:
        if self.period_us <= 0 or t_us < self.next_us:
            return False
        self.next_us += self.period_us
        if self.next_us <= t_us:  # far behind (rate changed, long gap): realign, do not burst
            self.next_us = (t_us // self.period_us + 1) * self.period_us
        return True


class HilSession:
    """The simulator's side of PX4's simulator MAVLink interface, for one vehicle (see the module doc).

    Bytes in (:meth:`receive`), bytes out (:meth:`sensors`, :meth:`advance`); the caller owns the
    socket and the wall clock. ``advance`` is allowed when :meth:`ready`.
    """

    def __init__(self, vehicle: HilVehicle, config: HilConfig | None = None, seed: int | Sequence[int] = 0) -> None:
        self.vehicle = vehicle
        self.cfg = (config or HilConfig(airspeed_sensor=vehicle.airspeed_sensor)).validate()
        self.synth = SensorSynth(self.cfg, seed)
        self.k = 0  # physics steps done
        self.controls = NO_CONTROLS  # applied to the vehicle now
        self.lockstep = False
        self.queue: deque[ActuatorControls] = deque()
        self.sent = {"HIL_SENSOR": 0, "HIL_GPS": 0, "HIL_STATE_QUATERNION": 0}
        self.received = {"HIL_ACTUATOR_CONTROLS": 0, "HEARTBEAT": 0, "bad": 0}
        self.bad_reason = ""  # why the last unreadable frame was (pymavlink's BAD_DATA reason)
        self._mag = RateSchedule(self.cfg.mag_rate)
        self._baro = RateSchedule(self.cfg.baro_rate)
        self._gps = RateSchedule(self.cfg.gps_rate)
        self._state = RateSchedule(self.cfg.state_rate)
        self._log: list[str] = []
        self._last_mag = np.zeros(3)  # sent (not flagged) between magnetometer samples
        self._last_baro = Baro(0.0, 0.0, 0.0, 0.0)
        self.reset_link()
        vehicle.apply(NO_CONTROLS)

    # -- link ---------------------------------------------------------------------
    def reset_link(self) -> None:
        """A new autopilot connection: fresh parser, free-running until its first actuator message.
        The vehicle and the simulated time go on from where they are."""
        self.mav = mavlink.MAVLink(None, srcSystem=self.cfg.system_id, srcComponent=self.cfg.component_id)
        self.mav.robust_parsing = True
        self.lockstep = False
        self.queue.clear()

    def drain_log(self) -> list[str]:
        """Events worth a log line since the last call (lockstep engaged, rate requests)."""
        out, self._log = self._log, []
        return out

    @property
    def time_usec(self) -> int:
        """Simulated time of the current state, us (HIL_SENSOR.time_usec)."""
        return (self.k + 1) * self.cfg.dt_us

    def receive(self, data: bytes) -> list[bytes]:
        """Take in bytes from the autopilot; returns replies to send (COMMAND_ACKs)."""
        replies: list[bytes] = []
        for m in self.mav.parse_buffer(data) or []:
            kind = m.get_type()
            if kind == "HIL_ACTUATOR_CONTROLS":
                self.received[kind] += 1
                ac = ActuatorControls.from_message(m)
                lockstep = ac.lockstep and self.cfg.lockstep_flag
                if lockstep != self.lockstep:
                    self._log.append(
                        f"lockstep {'on' if lockstep else 'off'} (autopilot time {ac.time_usec} us, "
                        f"simulator time {self.time_usec} us)"
                    )
                self.lockstep = lockstep
                self.queue.append(ac)
            elif kind == "HEARTBEAT":
                self.received[kind] += 1
            elif kind == "COMMAND_LONG":
                replies.append(self._command_long(m))
            elif kind == "BAD_DATA":
                self.received["bad"] += 1
                self.bad_reason = str(getattr(m, "reason", "") or "unreadable bytes")
        return replies

    def _command_long(self, m) -> bytes:
        result = mavlink.MAV_RESULT_UNSUPPORTED
        if m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            sched = {
                mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION: self._state,
                mavlink.MAVLINK_MSG_ID_HIL_GPS: self._gps,
            }
            s = sched.get(int(m.param1))
            if s is not None:
                interval = int(m.param2)
                if interval == 0:  # the default rate
                    rate = self.cfg.state_rate if s is self._state else self.cfg.gps_rate
                    interval = round(1e6 / rate) if rate > 0 else -1
                s.set_interval(max(interval, self.cfg.dt_us) if interval > 0 else -1)
                self._log.append(f"message {int(m.param1)} interval set to {s.period_us} us (0 = off)")
                result = mavlink.MAV_RESULT_ACCEPTED
        return self._pack(self.mav.command_ack_encode(m.command, result))

    # -- stepping -------------------------------------------------------------------
    def ready(self) -> bool:
        """May the physics step now? In lockstep only with an actuator message waiting."""
        return bool(self.queue) or not self.lockstep

    def advance(self) -> bytes:
        """Apply the next actuator message (lockstep: the oldest; free-running: the newest), step the
        physics once and return the sensor messages of the new state."""
        if self.lockstep:
            if not self.queue:
                raise RuntimeError("lockstep: no actuator message to step on")
            self.controls = self.queue.popleft()
        elif self.queue:
            self.controls = self.queue[-1]
            self.queue.clear()
        self.vehicle.apply(self.controls)
        self.vehicle.step()
        self.k += 1
        return self.sensors()

    def sensors(self) -> bytes:
        """HIL_SENSOR of the current state, and HIL_GPS / HIL_STATE_QUATERNION if they are due."""
        truth = self.vehicle.truth()
        t = self.time_usec
        out = [self._pack(self.hil_sensor(truth, t))]
        self.sent["HIL_SENSOR"] += 1
        if self._gps.due(t):
            out.append(self._pack(self.hil_gps(truth, t)))
            self.sent["HIL_GPS"] += 1
        if self._state.due(t):
            out.append(self._pack(self.hil_state_quaternion(truth, t)))
            self.sent["HIL_STATE_QUATERNION"] += 1
        return b"".join(out)

    # -- messages -------------------------------------------------------------------
    def hil_sensor(self, truth: HilTruth, t_us: int) -> mavlink.MAVLink_hil_sensor_message:
        acc, gyro = self.synth.accel(truth), self.synth.gyro(truth)
        fields = FIELDS_ACCEL | FIELDS_GYRO
        if self._mag.due(t_us):
            self._last_mag = self.synth.mag(truth)
            fields |= FIELDS_MAG
        if self._baro.due(t_us):
            self._last_baro = self.synth.baro(truth)
            fields |= FIELDS_BARO | (FIELDS_DIFF_PRESSURE if self.cfg.airspeed_sensor else 0)
        mag, baro = self._last_mag, self._last_baro  # fields not flagged repeat the last sample
        return self.mav.hil_sensor_encode(
            t_us, *(float(v) for v in acc), *(float(v) for v in gyro), *(float(v) for v in mag),
            baro.abs_pressure, baro.diff_pressure if self.cfg.airspeed_sensor else 0.0,
            baro.pressure_alt, baro.temperature, fields, 0,
        )  # fmt: skip

    def hil_gps(self, truth: HilTruth, t_us: int) -> mavlink.MAVLink_hil_gps_message:
        g = self.synth.gps(truth)
        return self.mav.hil_gps_encode(
            t_us, GPS_FIX_3D, g.lat_e7, g.lon_e7, g.alt_mm, g.eph, g.epv, g.vel, g.vn, g.ve, g.vd, g.cog,
            self.cfg.satellites, 0, 0,
        )  # fmt: skip

    def hil_state_quaternion(self, truth: HilTruth, t_us: int) -> mavlink.MAVLink_hil_state_quaternion_message:
        """Ground truth (no noise); accelerations are the specific force in the body, mG."""
        v = truth.velocity_ned * 100.0
        acc_mg = truth.specific_force_frd / ISA_G0 * 1000.0
        tas = truth.airspeed * 100.0
        ias = tas * math.sqrt(isa_density(truth.alt) / isa_density(0.0))
        return self.mav.hil_state_quaternion_encode(
            t_us, [float(q) for q in truth.quaternion()], *(float(r) for r in truth.rates_frd),
            frames.degrees_to_e7(truth.lat), frames.degrees_to_e7(truth.lon), round(truth.alt * 1000.0),
            *(_i16(c) for c in v), min(65535, round(ias)), min(65535, round(tas)), *(_i16(a) for a in acc_mg),
        )  # fmt: skip

    def _pack(self, msg) -> bytes:
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        return buf
