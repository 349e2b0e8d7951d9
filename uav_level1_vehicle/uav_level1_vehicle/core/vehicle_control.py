"""Vehicle control core: orders and guidance commands -> autopilot setpoints.

Pure Python. The node calls `VehicleController.update` at the setpoint rate
(20 Hz default) with the latest vehicle state and guidance command; the
controller returns the setpoint for the baseline autopilot.

Turn-rate guidance (the bearing-only law of seed 002 outputs a heading rate
omega) is flown as a heading reference psi_ref integrated from omega, plus omega
as feed-forward: the autopilot banks to atan(V*omega/g) and corrects the
integrated heading error. psi_ref is re-seeded from the measured heading when it
has run more than `max_heading_lead` ahead (saturation, wind), so it never winds
up.

Hold (no order, or guidance lost) is a loiter orbit about the point where the
hold began, flown with the orbit-following vector field of Beard & McLain,
"Small Unmanned Aircraft" (2012), section 10.3: chi_c = phi + lambda*(pi/2 +
atan(k_orbit*(d - R)/R)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

G = 9.80665  # m/s^2


def wrap_pi(a: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    return math.pi - (math.pi - a) % (2.0 * math.pi)


class Order(StrEnum):
    HOLD = "hold"
    FOLLOW_GUIDANCE = "follow_guidance"
    ORBIT = "orbit"


@dataclass(frozen=True)
class Envelope:
    """The vehicle's flight envelope, used to refuse infeasible orders."""

    min_airspeed: float = 10.0  # m/s
    max_airspeed: float = 22.0  # m/s
    max_bank_deg: float = 30.0  # deg
    min_altitude: float = 20.0  # m, ENU z
    max_altitude: float = 400.0  # m, ENU z

    def max_turn_rate(self, airspeed: float) -> float:
        """rad/s at the bank limit for a coordinated turn."""
        return G * math.tan(math.radians(self.max_bank_deg)) / max(airspeed, 0.1)

    def min_turn_radius(self, airspeed: float) -> float:
        """m at the bank limit."""
        return airspeed**2 / (G * math.tan(math.radians(self.max_bank_deg)))


@dataclass(frozen=True)
class VehicleSnapshot:
    t: float  # s
    position: np.ndarray  # (3,) m, ENU
    yaw: float  # rad, ENU
    course: float  # rad, ENU course over ground
    airspeed: float  # m/s
    velocity: np.ndarray | None = None  # (3,) m/s, ENU ground velocity (needed for acceleration guidance)


@dataclass(frozen=True)
class Guidance:
    """The part of a GuidanceCommand vehicle control acts on.

    Heading-rate guidance (bearing-only law) sets `heading_rate`; acceleration
    guidance (differential-game pursuit, consensus) sets `acceleration` instead
    and is turned into a turn rate and an airspeed by `acceleration_to_turn`.
    NaN altitude / airspeed mean "hold the current one".
    """

    t: float  # s, stamp
    heading_rate: float  # rad/s, CCW positive
    altitude: float  # m
    airspeed: float  # m/s
    acceleration: tuple[float, float, float] | None = None  # m/s^2, ENU


def acceleration_to_turn(velocity: np.ndarray, accel: tuple[float, float, float], lead: float) -> tuple[float, float]:
    """(turn rate, along-track speed change) that realise a horizontal acceleration on a fixed wing.

    A fixed wing can only turn (normal acceleration = V * omega) and speed up or
    slow down along its path: omega = (v x a)_z / |v_h|^2, and the along-track
    component a_t = v.a / |v_h| changes the airspeed by a_t * lead over `lead` seconds.
    """
    vx, vy = float(velocity[0]), float(velocity[1])
    v2 = vx * vx + vy * vy
    if v2 < 1.0:
        return 0.0, 0.0
    ax, ay = float(accel[0]), float(accel[1])
    return (vx * ay - vy * ax) / v2, (vx * ax + vy * ay) / math.sqrt(v2) * lead


@dataclass(frozen=True)
class Setpoint:
    """HEADING_ALT_SPEED setpoint: what the fixed-wing autopilot flies."""

    yaw: float  # rad, ENU
    yaw_rate: float  # rad/s feed-forward
    altitude: float  # m
    airspeed: float  # m/s
    source: str  # "guidance", "hold", "orbit"


@dataclass(frozen=True)
class ControllerConfig:
    envelope: Envelope = Envelope()
    guidance_timeout: float = 1.0  # s without a fresh guidance command -> hold
    max_heading_lead: float = math.radians(30.0)  # rad, psi_ref - psi before re-seeding
    orbit_gain: float = 2.0  # k_orbit of the orbit vector field
    hold_radius: float = 0.0  # m, 0 = 1.5 x minimum turn radius
    hold_altitude: float = float("nan")  # m, NaN = altitude at hold entry
    hold_airspeed: float = float("nan")  # m/s, NaN = airspeed at hold entry
    speed_lead: float = 2.0  # s, acceleration guidance: airspeed target = V + a_t * speed_lead


@dataclass(frozen=True)
class OrbitOrder:
    center: tuple[float, float]  # m, ENU
    radius: float  # m
    clockwise: bool
    altitude: float  # m
    airspeed: float  # m/s


def orbit_course(pos: np.ndarray, center: tuple[float, float], radius: float, clockwise: bool, k_orbit: float) -> float:
    """Commanded course for orbit following (Beard & McLain 2012, eq. 10.13, ENU form)."""
    dx, dy = float(pos[0] - center[0]), float(pos[1] - center[1])
    d = math.hypot(dx, dy)
    phi = math.atan2(dy, dx)  # angle of the vehicle about the centre, ENU
    lam = -1.0 if clockwise else 1.0  # CCW = +1 in ENU
    return wrap_pi(phi + lam * (math.pi / 2.0 + math.atan(k_orbit * (d - radius) / radius)))


class VehicleController:
    """Turns the current order (and guidance) into autopilot setpoints."""

    def __init__(self, config: ControllerConfig = ControllerConfig()) -> None:
        self.config = config
        self.order = Order.HOLD
        self._orbit: OrbitOrder | None = None
        self._psi_ref: float | None = None
        self._last_t: float | None = None

    # -- orders ---------------------------------------------------------------
    def check_orbit(self, order: OrbitOrder) -> str:
        """'' if the orbit is feasible for the envelope, else the reason it is not."""
        env = self.config.envelope
        if not all(math.isfinite(v) for v in (*order.center, order.radius, order.altitude, order.airspeed)):
            return "orbit has non-finite fields"
        if not env.min_airspeed <= order.airspeed <= env.max_airspeed:
            return f"airspeed {order.airspeed:g} m/s outside [{env.min_airspeed:g}, {env.max_airspeed:g}] m/s"
        r_min = env.min_turn_radius(order.airspeed)
        if order.radius < r_min:
            return (
                f"radius {order.radius:g} m below the minimum turn radius {r_min:.1f} m "
                f"at {env.max_bank_deg:g} deg bank and {order.airspeed:g} m/s"
            )
        if not env.min_altitude <= order.altitude <= env.max_altitude:
            return f"altitude {order.altitude:g} m outside [{env.min_altitude:g}, {env.max_altitude:g}] m"
        return ""

    def command_follow_guidance(self) -> None:
        self.order = Order.FOLLOW_GUIDANCE
        self._psi_ref = None

    def command_hold(self) -> None:
        self.order = Order.HOLD
        self._orbit = None

    def command_orbit(self, order: OrbitOrder) -> None:
        self.order = Order.ORBIT
        self._orbit = order

    # -- loop ---------------------------------------------------------------------
    def _hold_orbit(self, s: VehicleSnapshot) -> OrbitOrder:
        if self._orbit is None:
            c = self.config
            env = c.envelope
            airspeed = c.hold_airspeed if math.isfinite(c.hold_airspeed) else s.airspeed
            airspeed = min(max(airspeed, env.min_airspeed), env.max_airspeed)
            radius = c.hold_radius if c.hold_radius > 0 else 1.5 * env.min_turn_radius(airspeed)
            alt = c.hold_altitude if math.isfinite(c.hold_altitude) else float(s.position[2])
            alt = min(max(alt, env.min_altitude), env.max_altitude)
            # Centre to the left of the current course, so the turn starts smoothly (CCW).
            cx = float(s.position[0]) - radius * math.sin(s.course)
            cy = float(s.position[1]) + radius * math.cos(s.course)
            self._orbit = OrbitOrder((cx, cy), radius, False, alt, airspeed)
        return self._orbit

    def _fly_orbit(self, s: VehicleSnapshot, o: OrbitOrder, source: str) -> Setpoint:
        chi = orbit_course(s.position, o.center, o.radius, o.clockwise, self.config.orbit_gain)
        ff = (-1.0 if o.clockwise else 1.0) * o.airspeed / o.radius
        return Setpoint(chi, ff, o.altitude, o.airspeed, source)

    def update(self, s: VehicleSnapshot, guidance: Guidance | None) -> Setpoint:
        """One control tick. Falls back to hold when guidance is missing or stale."""
        dt = 0.0 if self._last_t is None else max(0.0, s.t - self._last_t)
        self._last_t = s.t
        if self.order is Order.ORBIT and self._orbit is not None:
            return self._fly_orbit(s, self._orbit, "orbit")
        fresh = guidance is not None and (s.t - guidance.t) <= self.config.guidance_timeout
        if self.order is Order.FOLLOW_GUIDANCE and fresh:
            assert guidance is not None
            self._orbit = None  # a later hold starts from where the vehicle is then
            env = self.config.envelope
            omega_cmd, airspeed_cmd = guidance.heading_rate, guidance.airspeed
            if guidance.acceleration is not None and s.velocity is not None:
                omega_cmd, dv = acceleration_to_turn(s.velocity, guidance.acceleration, self.config.speed_lead)
                airspeed_cmd = s.airspeed + dv
            if not math.isfinite(airspeed_cmd):
                airspeed_cmd = s.airspeed
            airspeed = min(max(airspeed_cmd, env.min_airspeed), env.max_airspeed)
            w_max = env.max_turn_rate(airspeed)
            omega = min(max(omega_cmd, -w_max), w_max)
            if self._psi_ref is None or abs(wrap_pi(self._psi_ref - s.yaw)) > self.config.max_heading_lead:
                self._psi_ref = s.yaw
            self._psi_ref = wrap_pi(self._psi_ref + omega * dt)
            alt_cmd = guidance.altitude if math.isfinite(guidance.altitude) else float(s.position[2])
            alt = min(max(alt_cmd, env.min_altitude), env.max_altitude)
            return Setpoint(self._psi_ref, omega, alt, airspeed, "guidance")
        self._psi_ref = None
        return self._fly_orbit(s, self._hold_orbit(s), "hold")
