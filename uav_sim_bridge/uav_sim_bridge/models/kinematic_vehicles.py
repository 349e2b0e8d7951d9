"""Kinematic vehicles for fast studies, flown through the same setpoints as the 6-DOF ones.

Fixed-wing-like: `UnicycleVehicle` (seed 002). Hovering, behind the multirotor
interface (`MultirotorCommand`): `PointMassVehicle` (seed 000) and `Chain4Vehicle`
(seed 001), both flown by the ideal hover autopilot of `HoverKinematicVehicle`.

`UnicycleVehicle` is seed 002's unicycle (constant speed, bounded turn rate,
exact arc integration from `models.unicycle`) behind the baseline-autopilot
interface the simulator uses for every vehicle: `set_command(HeadingAltSpeedCommand)`,
`step()`, `state()`, `set_wind()`, `throttle`. Its "autopilot" is the ideal one
the seed assumes: turn rate = feed-forward + k_psi * heading error, clipped to
the bank-limited rate g*tan(bank)/V; airspeed follows the command at once;
altitude follows it (or the commanded climb rate) at a bounded climb rate.

Wind: the air mass moves at the steady wind plus the turbulence gust
(`set_wind`, `set_gust`; the simulator draws the gusts from `models.turbulence`).
The unicycle drifts with it (ground velocity = air velocity + wind + gust, its
airspeed is the commanded one); the point mass feels it through the drag of the
air-relative velocity. The chain has neither.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uav_sim_bridge import frames
from uav_sim_bridge.models.chain4 import Chain4Model, attitude_from_chain
from uav_sim_bridge.models.multirotor import (
    MODE_LAND,
    MODE_POSITION,
    MODE_TAKEOFF,
    MODE_VELOCITY,
    MultirotorCommand,
    clip_norm,
    from_heading_alt_speed,
    sqrt_controller,
)
from uav_sim_bridge.models.point_mass import clip_unit, exact_step
from uav_sim_bridge.models.types import AircraftState, Envelope, HeadingAltSpeedCommand
from uav_sim_bridge.models.unicycle import arc_step

G = 9.80665


class _KinematicVehicle:
    """What every kinematic vehicle shares: origin, step, position, wind, clock; no engine."""

    def __init__(
        self,
        origin: frames.Origin,
        position: tuple[float, float, float],
        dt: float,
        wind_enu: tuple[float, float, float],
    ) -> None:
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt must be > 0 s, got {dt}")
        self.origin = origin
        self.dt = float(dt)
        self._pos = np.array(position, dtype=float)
        self._steady = np.array(wind_enu, dtype=float)
        self._gust = np.zeros(3)
        self._wind = self._steady + self._gust  # the air-mass velocity the models fly in
        self._t = 0.0

    @property
    def sim_time(self) -> float:
        return self._t

    @property
    def throttle(self) -> float:
        return float("nan")  # no engine in a kinematic model

    def set_wind(self, wind_enu: tuple[float, float, float]) -> None:
        """Steady wind (air-mass velocity, ENU, m/s)."""
        self._steady = np.array(wind_enu, dtype=float)
        self._wind = self._steady + self._gust

    def set_gust(self, gust_enu: tuple[float, float, float]) -> None:
        """Turbulence gust added to the steady wind (ENU, m/s; `models.turbulence`), held until changed."""
        self._gust = np.array(gust_enu, dtype=float)
        self._wind = self._steady + self._gust

    def _geodetic(self) -> tuple[float, float, float]:
        return frames.enu_to_geodetic(*(float(x) for x in self._pos), self.origin)


@dataclass(frozen=True)
class UnicycleLimits:
    max_bank_deg: float = 30.0  # sets omega_max = g tan(bank) / V
    heading_gain: float = 1.0  # 1/s, k_psi
    max_climb_rate: float = 2.5  # m/s
    min_airspeed: float = 1.0  # m/s
    max_airspeed: float = 40.0  # m/s
    cruise_airspeed: float = 15.0  # m/s, flown when a setpoint leaves the speed open


class UnicycleVehicle(_KinematicVehicle):
    """One unicycle (seed 002) with an ideal heading / altitude / speed autopilot."""

    def __init__(
        self,
        origin: frames.Origin,
        position: tuple[float, float, float],
        yaw: float,
        airspeed: float,
        dt: float,
        wind_enu: tuple[float, float, float] = (0.0, 0.0, 0.0),
        limits: UnicycleLimits = UnicycleLimits(),
    ) -> None:
        super().__init__(origin, position, dt, wind_enu)
        if not airspeed > 0:
            raise ValueError(f"airspeed must be > 0 m/s, got {airspeed}")
        self.limits = limits
        self._yaw = float(yaw)
        self._speed = float(airspeed)
        self._omega = 0.0
        self._climb = 0.0
        self._command = HeadingAltSpeedCommand(yaw=yaw, yaw_rate=0.0, altitude=float(position[2]), airspeed=airspeed)

    @property
    def command(self) -> HeadingAltSpeedCommand:
        return self._command

    @property
    def envelope(self) -> Envelope:
        lim = self.limits
        return Envelope(
            min_speed=lim.min_airspeed,
            max_speed=lim.max_airspeed,
            cruise_speed=min(max(lim.cruise_airspeed, lim.min_airspeed), lim.max_airspeed),
            max_bank=math.radians(lim.max_bank_deg),
            max_climb_rate=lim.max_climb_rate,
            max_sink_rate=lim.max_climb_rate,
        )

    def set_command(self, cmd: HeadingAltSpeedCommand) -> None:
        self._command = cmd

    def step(self) -> None:
        c, lim = self._command, self.limits
        self._speed = min(max(c.airspeed, lim.min_airspeed), lim.max_airspeed)
        w_max = G * math.tan(math.radians(lim.max_bank_deg)) / self._speed
        err = frames.wrap_pi(c.yaw - self._yaw)
        self._omega = min(max(c.yaw_rate + lim.heading_gain * err, -w_max), w_max)
        p, th = arc_step(self._pos[None, :2], np.array([self._yaw]), self._omega, self._speed, self.dt, self._wind[:2])
        climb = c.climb_rate if math.isfinite(c.climb_rate) else (c.altitude - self._pos[2]) / self.dt
        self._climb = min(max(climb, -lim.max_climb_rate), lim.max_climb_rate)
        self._pos = np.array([p[0, 0], p[0, 1], self._pos[2] + (self._climb + self._wind[2]) * self.dt])
        self._yaw = float(th[0])
        self._t += self.dt

    def state(self) -> AircraftState:
        v_air = self._speed * np.array([math.cos(self._yaw), math.sin(self._yaw), 0.0])
        vel = v_air + self._wind + np.array([0.0, 0.0, self._climb])
        bank = math.atan(self._speed * self._omega / G)  # the coordinated turn that flies omega
        lat, lon, alt = self._geodetic()
        return AircraftState(
            t=self._t,
            position=self._pos.copy(),
            velocity=vel,
            rpy=np.array([bank, 0.0, self._yaw]),
            body_rates=np.array([0.0, 0.0, self._omega]),
            airspeed=self._speed,
            lat=lat,
            lon=lon,
            alt_msl=alt,
        )


# ---------------------------------------------------------------------------
# Hovering kinematic vehicles: seed 000's point mass, seed 001's 4th-order chain
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class HoverLimits:
    """Envelope and gains of the ideal hover autopilot of the point-mass and chain models."""

    max_speed: float = 10.0  # m/s, horizontal (also the cruise speed, like the F450's)
    max_climb_rate: float = 3.0  # m/s
    max_descent_rate: float = 2.0  # m/s
    max_accel: float = 4.0  # m/s^2, rate limit of the velocity reference
    brake_accel: float = 2.5  # m/s^2, deceleration the position loop plans with (below max_accel: loop lag)
    max_tilt_deg: float = 30.0  # deg, the envelope's bank / tilt (chain: r'' = g tan(tilt) at the limit)
    position_gain: float = 0.6  # 1/s, linear part of the sqrt controller (1 overshoots on the chain)
    reference_time_constant: float = 0.3  # s, first-order lag of the velocity reference (eases steps out)
    yaw_gain: float = 4.0  # 1/s
    max_yaw_rate: float = math.radians(90.0)  # rad/s
    land_speed: float = 0.5  # m/s, final descent (below land_slow_height)
    land_speed_fast: float = 1.5  # m/s
    land_slow_height: float = 3.0  # m


class HoverKinematicVehicle(_KinematicVehicle):
    """A hovering kinematic vehicle behind the multirotor interface (`MultirotorCommand` modes).

    The baseline autopilot is the F450's outer loop made ideal: position -> velocity
    reference with ArduPilot's sqrt controller (`models.multirotor.sqrt_controller`),
    clipped to the speed / climb envelope, then shaped by a first-order lag
    rate-limited to `max_accel` (as the F450's set-point shaping); the
    model (a subclass's `_advance`) tracks that reference. Yaw is kinematic
    (bounded rate). Arming and landing follow the multirotor: position, velocity and
    takeoff arm; land descends at the landing speed and disarms at ground contact
    (z = 0), where the vehicle rests. Latched points (hold, takeoff, land) are taken
    when the mode changes.
    """

    def __init__(
        self,
        origin: frames.Origin,
        position: tuple[float, float, float],
        yaw: float,
        dt: float,
        wind_enu: tuple[float, float, float] = (0.0, 0.0, 0.0),
        limits: HoverLimits = HoverLimits(),
    ) -> None:
        super().__init__(origin, position, dt, wind_enu)
        self.limits = limits
        self._pos[2] = max(self._pos[2], 0.0)
        self._vel = np.zeros(3)
        self._yaw = float(yaw)
        self._yaw_rate = 0.0
        self._armed = self._pos[2] > 0.5  # airborne: hovering and armed; on the ground: disarmed
        self._command = MultirotorCommand.hold()
        self._mode: str | None = None
        self._latch = self._pos.copy()
        self._latch_yaw = self._yaw
        self._v_ref = np.zeros(3)

    # -- the interface the simulator uses ------------------------------------------
    @property
    def command(self) -> MultirotorCommand:
        return self._command

    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def envelope(self) -> Envelope:
        lim = self.limits
        return Envelope(
            min_speed=0.0,
            max_speed=lim.max_speed,
            cruise_speed=lim.max_speed,
            max_bank=math.radians(lim.max_tilt_deg),
            max_climb_rate=lim.max_climb_rate,
            max_sink_rate=lim.max_descent_rate,
            can_hover=True,
        )

    def set_command(self, cmd: MultirotorCommand | HeadingAltSpeedCommand) -> None:
        self._command = from_heading_alt_speed(cmd) if isinstance(cmd, HeadingAltSpeedCommand) else cmd

    def step(self) -> None:
        v_prev = self._v_ref.copy()
        v_ref = self._reference()
        a_ff = (v_ref - v_prev) / self.dt
        self._steer_yaw()
        if self._armed:
            self._advance(v_ref, a_ff)
        if self._pos[2] <= 0.0 and (not self._armed or self._vel[2] < 0.0):  # the ground
            self._pos[2] = 0.0
            self._rest()
            if self._command.mode == MODE_LAND:
                self._armed = False
        if not self._armed:
            self._rest()
        self._t += self.dt

    def state(self) -> AircraftState:
        lat, lon, alt = self._geodetic()
        return AircraftState(
            t=self._t,
            position=self._pos.copy(),
            velocity=self._vel.copy(),
            rpy=self._attitude(),
            body_rates=np.array([0.0, 0.0, self._yaw_rate]),
            airspeed=float(np.linalg.norm(self._vel - self._wind)),
            lat=lat,
            lon=lon,
            alt_msl=alt,
        )

    # -- the ideal outer loop ---------------------------------------------------------
    def _reference(self) -> np.ndarray:
        """The rate-limited velocity reference for the current command (updates the arming state)."""
        c, lim = self._command, self.limits
        if c.mode != self._mode:
            self._mode = c.mode
            self._latch = self._pos.copy()
            if self._armed:  # the stopping point
                v = self._vel
                self._latch[:2] += v[:2] * float(np.hypot(v[0], v[1])) / (2.0 * lim.brake_accel)
            self._latch_yaw = self._yaw
        if not self._armed and c.mode in (MODE_POSITION, MODE_VELOCITY, MODE_TAKEOFF):
            self._armed = True
            self._latch = self._pos.copy()
        if not self._armed:
            self._v_ref = np.zeros(3)
            return self._v_ref
        target_xy, target_z, v_xy, v_z = self._latch[:2], float(self._latch[2]), None, None
        v_max = lim.max_speed
        if c.mode == MODE_POSITION:
            target_xy, target_z = c.position[:2], float(c.position[2])
            if math.isfinite(c.speed):
                v_max = min(v_max, max(c.speed, 0.0))
        elif c.mode == MODE_VELOCITY:
            v_xy = np.array(c.velocity[:2], dtype=float)
            if not math.isfinite(c.altitude):
                v_z = float(c.velocity[2])
            target_z = c.altitude
        elif c.mode == MODE_TAKEOFF:
            target_z = c.altitude
        elif c.mode == MODE_LAND:
            v_z = -(lim.land_speed_fast if self._pos[2] > lim.land_slow_height else lim.land_speed)
        v = np.zeros(3)
        if v_xy is None:
            err = np.asarray(target_xy, dtype=float) - self._pos[:2]
            dist = float(np.hypot(err[0], err[1]))
            if dist > 1e-9:
                v[:2] = err / dist * sqrt_controller(dist, lim.position_gain, lim.brake_accel)
        else:
            v[:2] = v_xy
        v[:2], _ = clip_norm(v[:2], v_max)
        if v_z is None:
            v_z = sqrt_controller(target_z - float(self._pos[2]), lim.position_gain, lim.brake_accel)
        v[2] = min(max(v_z, -lim.max_descent_rate), lim.max_climb_rate)
        dv = (v - self._v_ref) * min(1.0, self.dt / max(lim.reference_time_constant, 1e-9))
        dv[:2], _ = clip_norm(dv[:2], lim.max_accel * self.dt)
        dv[2] = min(max(dv[2], -lim.max_accel * self.dt), lim.max_accel * self.dt)
        self._v_ref = self._v_ref + dv
        return self._v_ref

    def _steer_yaw(self) -> None:
        c, lim = self._command, self.limits
        yaw_sp = c.yaw if math.isfinite(c.yaw) else self._latch_yaw
        rate = lim.yaw_gain * frames.wrap_pi(yaw_sp - self._yaw) + c.yaw_rate if self._armed else 0.0
        self._yaw_rate = min(max(rate, -lim.max_yaw_rate), lim.max_yaw_rate)
        self._yaw = frames.wrap_pi(self._yaw + self._yaw_rate * self.dt)

    # -- what the models do -----------------------------------------------------------
    def _advance(self, v_ref: np.ndarray, a_ff: np.ndarray) -> None:
        raise NotImplementedError

    def _rest(self) -> None:
        self._vel = np.zeros(3)
        self._v_ref = np.zeros(3)

    def _attitude(self) -> np.ndarray:
        return np.array([0.0, 0.0, self._yaw])


@dataclass(frozen=True)
class PointMassModel:
    """Seed 000's point mass: ``v' = F u - k (v - w)``, ``|u| <= 1`` (drag on the air-relative velocity)."""

    thrust: float = 6.0  # m/s^2, F (terminal speed F / k = 15 m/s in still air)
    drag: float = 0.4  # 1/s, k
    velocity_gain: float = 2.0  # 1/s, P of the velocity loop
    velocity_integral: float = 0.5  # 1/s^2, I of the velocity loop (takes out the wind's drag)


class PointMassVehicle(HoverKinematicVehicle):
    """The seed-000 point mass (`models.point_mass`, exact step) with the ideal hover autopilot.

    Velocity loop: ``a = a_ff + Kp (v_ref - v) + Ki int(v_ref - v)``, thrust
    ``u = (a + k v) / F`` scaled back to ``|u| <= 1``, integrator frozen while
    saturated. No gravity (the seed's model has none): the vertical axis is one
    more axis of the same thrust. Wind acts through the drag of the air-relative velocity.
    """

    def __init__(self, *args, model: PointMassModel = PointMassModel(), **kwargs) -> None:
        super().__init__(*args, **kwargs)
        if not (model.thrust > 0 and model.drag >= 0):
            raise ValueError(f"point mass needs thrust F > 0 and drag k >= 0, got {model}")
        self.model = model
        self._integral = np.zeros(3)

    def _advance(self, v_ref: np.ndarray, a_ff: np.ndarray) -> None:
        m = self.model
        err = v_ref - self._vel
        a = a_ff + m.velocity_gain * err + self._integral
        u_raw = (a + m.drag * self._vel) / m.thrust
        u = clip_unit(u_raw)
        if float(np.linalg.norm(u_raw)) <= 1.0:  # conditional integration
            self._integral = self._integral + m.velocity_integral * err * self.dt
        accel = m.thrust * u + m.drag * self._wind  # -k (v - w) = -k v + k w
        p, v = exact_step(self._pos, self._vel, accel, m.drag, self.dt)
        self._pos, self._vel = p, v

    def _rest(self) -> None:
        super()._rest()
        self._integral = np.zeros(3)


@dataclass(frozen=True)
class Chain4Gains:
    pole: float = 8.0  # rad/s, the triple pole of the horizontal velocity loop (lag 3/p)


class Chain4Vehicle(HoverKinematicVehicle):
    """Seed 001's 4th-order chain per horizontal axis (`models.chain4`, exact ZOH step) with the ideal hover autopilot.

    Each horizontal axis is ``X = [r, r', r'', r''']`` with input ``u = r''''``,
    stepped exactly at the physics step. The velocity loop places a triple pole at
    ``-p``: ``u = p^3 (v_ref - v) - 3 p^2 r'' - 3 p r'''``, so ``v / v_ref = p^3 / (s + p)^3``
    and a monotone reference is followed without overshoot (an acceleration
    feed-forward would add a zero at ``-p/3``, and overshoot). The vertical axis
    is not part of the seed's model: it follows the climb reference ideally
    (``z' = vz_ref``). Wind is not modelled (the seed's linearised hover model has no
    aerodynamics). The reported attitude is the tilt that makes ``r''``
    (``r'' = g tan(theta)``, `chain4.attitude_from_chain`).
    """

    def __init__(self, *args, gains: Chain4Gains = Chain4Gains(), **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.gains = gains
        self._chain = Chain4Model(dt=self.dt)
        self._x = np.zeros((2, 4))  # x and y axes: [r, r', r'', r''']
        self._x[:, 0] = self._pos[:2]

    def set_wind(self, wind_enu: tuple[float, float, float]) -> None:
        """Ignored: the chain has no aerodynamics (see the class doc)."""

    def set_gust(self, gust_enu: tuple[float, float, float]) -> None:
        """Ignored, as the wind: no turbulence on the chain."""

    def _advance(self, v_ref: np.ndarray, a_ff: np.ndarray) -> None:
        p, x = self.gains.pole, self._x
        u = p**3 * (v_ref[:2] - x[:, 1]) - 3.0 * p * p * x[:, 2] - 3.0 * p * x[:, 3]
        self._x = self._chain.step(x, u)
        self._pos = np.array([self._x[0, 0], self._x[1, 0], self._pos[2] + v_ref[2] * self.dt])
        self._vel = np.array([self._x[0, 1], self._x[1, 1], v_ref[2]])

    def _rest(self) -> None:
        super()._rest()
        self._x[:, 1:] = 0.0
        self._x[:, 0] = self._pos[:2]

    def _attitude(self) -> np.ndarray:
        c, s = math.cos(self._yaw), math.sin(self._yaw)
        ax, ay = float(self._x[0, 2]), float(self._x[1, 2])
        a_fwd, a_left = c * ax + s * ay, -s * ax + c * ay
        pitch, _ = attitude_from_chain(np.array([0.0, 0.0, a_fwd, 0.0]))
        roll, _ = attitude_from_chain(np.array([0.0, 0.0, -a_left, 0.0]))
        return np.array([float(roll), float(pitch), self._yaw])  # REP 103: pitch > 0 nose down (accelerating)
