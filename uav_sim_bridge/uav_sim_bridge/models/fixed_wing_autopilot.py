"""Baseline fixed-wing autopilot: decoupled heading, altitude and airspeed loops.

Structure of the baseline autopilot of the seed paper "Fail-safe
bearing-only circular formation", Figure 4 (decoupled heading, altitude and
speed loops run at 50 Hz, no rudder), with the successive-loop-closure
design of R. W. Beard and T. W. McLain, "Small Unmanned Aircraft: Theory and
Practice", Princeton Univ. Press 2012, Chapter 6:

* Lateral: heading error -> bank command (PI) plus the coordinated-turn
  feed-forward ``phi_ff = atan(Va * psi_dot / g)`` from the commanded yaw
  rate, limited to +/- ``max_bank``; bank error -> aileron (PD on roll rate,
  optional I).
* Longitudinal: altitude error -> climb-rate command (P, limited to the
  climb/sink-rate envelope; or a commanded climb rate, same limits) -> pitch command (flight-path feed-forward
  ``asin(h_dot_c / Va)`` + PI on climb-rate error, limited to the pitch
  envelope) -> elevator (PID; derivative on the Euler pitch rate
  ``theta_dot`` so that the steady body pitch rate of a banked turn is not
  damped out).
* Speed: airspeed error -> throttle (PI) plus a climb-rate feed-forward;
  the airspeed set-point is clipped to the flyable envelope.

Every integrator uses conditional integration (it is frozen while its loop
output is saturated in the direction the error would push it) and is also
clamped.  The rudder output is always 0 (the Zagi has none).

Angles inside the laws use the aerospace NED/FRD sense (heading clockwise from
north, theta nose-up, q nose-up); the interface is REP 103 ENU/FLU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uav_sim_bridge.frames import wrap_pi
from uav_sim_bridge.models.types import (
    AircraftState,
    HeadingAltSpeedCommand,
    SurfaceCommand,
)

_G0 = 9.80665


@dataclass(frozen=True)
class AutopilotLimits:
    """Envelope and output limits.

    Attributes:
        max_bank: Bank-angle limit, rad (default 30 deg).
        max_pitch: Nose-up pitch limit, rad.
        min_pitch: Nose-down pitch limit, rad (negative).
        max_climb_rate: Commanded climb-rate limit, m/s.
        max_sink_rate: Commanded sink-rate limit, m/s (positive number).
        aileron_limit: |aileron| output limit, normalised.
        elevator_limit: |elevator| output limit, normalised.
        throttle_min: Throttle lower limit.
        throttle_max: Throttle upper limit.
        min_airspeed_cmd: Lowest airspeed set-point accepted, m/s (commands
            are clipped).  Default 14 m/s: with the Zagi model's +/-0.35 rad
            elevator the level-flight envelope is about 13.8-21 m/s near
            500 m MSL (elevator-limited below, throttle-limited above).
        max_airspeed_cmd: Highest airspeed set-point accepted, m/s.
        min_airspeed: Airspeed floor used in divisions/feed-forwards, m/s.
        cruise_airspeed: Airspeed flown when a setpoint leaves it open, m/s
            (the Zagi's trim speed in Beard & McLain 2012, App. E).
    """

    max_bank: float = math.radians(30.0)
    max_pitch: float = math.radians(25.0)
    min_pitch: float = math.radians(-20.0)
    max_climb_rate: float = 2.5
    max_sink_rate: float = 2.5
    aileron_limit: float = 1.0
    elevator_limit: float = 1.0
    throttle_min: float = 0.0
    throttle_max: float = 1.0
    min_airspeed_cmd: float = 14.0
    max_airspeed_cmd: float = 20.0
    min_airspeed: float = 5.0
    cruise_airspeed: float = 15.0


@dataclass(frozen=True)
class AutopilotGains:
    """Loop gains (outputs normalised: aileron/elevator in [-1, 1], throttle in
    [0, 1]; with the Zagi's +/-0.35 rad surfaces one normalised unit is 0.35 rad).

    The defaults are tuned for the ``zagi_mav`` JSBSim model (Beard & McLain
    2012, Table E.1) at 14-20 m/s.  The roll loop is deliberately soft
    (``roll_kp`` 0.4, i.e. 0.14 rad of aileron per rad of bank error): the
    Zagi's adverse yaw (Cn_p, Cn_da) and weak yaw damping make a stiff
    bank/heading loop destabilise the Dutch roll.  Linearised about 15 m/s
    level flight the closed lateral loop has poles at about -5.2,
    -0.47 +/- 1.18j (Dutch roll, zeta 0.37) and -0.55 +/- 0.57j (heading);
    with Beard's design-by-bandwidth roll gains (about 1.9 / 0.22) the Dutch
    roll is unstable.

    Attributes:
        heading_kp: Bank command per heading error, rad/rad.
        heading_ki: Bank command per integrated heading error, rad/(rad s).
        heading_i_limit: Clamp of the heading integrator's bank contribution, rad.
        roll_kp: Aileron per bank error, 1/rad.
        roll_kd: Aileron per roll rate, 1/(rad/s).
        roll_ki: Aileron per integrated bank error, 1/(rad s).
        altitude_kp: Climb-rate command per altitude error, 1/s.
        climb_kp: Pitch command per climb-rate error, rad/(m/s).
        climb_ki: Pitch command per integrated climb-rate error, rad/m.
        climb_i_limit: Clamp of the climb integrator (pitch trim), rad.
        pitch_kp: Elevator per pitch error, 1/rad.
        pitch_kd: Elevator per Euler pitch rate, 1/(rad/s).
        pitch_ki: Elevator per integrated pitch error, 1/(rad s).
        speed_kp: Throttle per airspeed error, 1/(m/s).
        speed_ki: Throttle per integrated airspeed error, 1/m.
        throttle_climb_ff: Throttle feed-forward per commanded climb rate,
            1/(m/s) (the extra thrust W h_dot/Va needed to climb).
    """

    heading_kp: float = 0.6
    heading_ki: float = 0.02
    heading_i_limit: float = math.radians(10.0)
    roll_kp: float = 0.4
    roll_kd: float = 0.02
    roll_ki: float = 0.0
    altitude_kp: float = 0.3
    climb_kp: float = 0.05
    climb_ki: float = 0.02
    climb_i_limit: float = math.radians(20.0)
    pitch_kp: float = 3.0
    pitch_kd: float = 0.6
    pitch_ki: float = 3.0
    speed_kp: float = 0.15
    speed_ki: float = 0.06
    throttle_climb_ff: float = 0.1


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else min(x, hi)


def _integrate(
    integ: float,
    increment: float,
    unsat: float,
    lo: float,
    hi: float,
    i_lo: float,
    i_hi: float,
) -> float:
    """Conditional integration: skip the increment when the loop output
    ``unsat`` is beyond ``[lo, hi]`` and the increment pushes it further out;
    clamp the integrator to ``[i_lo, i_hi]``."""
    if (unsat >= hi and increment > 0.0) or (unsat <= lo and increment < 0.0):
        return integ
    return _clip(integ + increment, i_lo, i_hi)


class FixedWingAutopilot:
    """Decoupled heading / altitude / airspeed autopilot (seed paper Fig. 4).

    Usage::

        ap = FixedWingAutopilot(AutopilotLimits(), AutopilotGains())
        surf = ap.update(state, HeadingAltSpeedCommand(...), dt=0.02)

    The object only holds the controller memory (integrators); it has no I/O
    and no global state.
    """

    def __init__(
        self,
        limits: AutopilotLimits | None = None,
        gains: AutopilotGains | None = None,
    ) -> None:
        self._limits = limits if limits is not None else AutopilotLimits()
        self._gains = gains if gains is not None else AutopilotGains()
        self._i_heading = 0.0
        self._i_roll = 0.0
        self._i_climb = 0.0
        self._i_pitch = 0.0
        self._i_speed = 0.0
        self._last_bank_cmd = 0.0
        self._last_pitch_cmd = 0.0
        self.reset()

    @property
    def limits(self) -> AutopilotLimits:
        """Envelope/output limits."""
        return self._limits

    @property
    def gains(self) -> AutopilotGains:
        """Loop gains."""
        return self._gains

    @property
    def bank_command(self) -> float:
        """Bank angle commanded at the last update, rad (> 0 right wing down)."""
        return self._last_bank_cmd

    @property
    def pitch_command(self) -> float:
        """Aerospace pitch (nose-up) commanded at the last update, rad."""
        return self._last_pitch_cmd

    def reset(self, trim: SurfaceCommand | None = None, pitch_trim: float = 0.0) -> None:
        """Clear the controller memory.

        Args:
            trim: Optional trim surfaces; the elevator and throttle integrators
                are preloaded with them so that the loops start at trim.
            pitch_trim: Preload of the climb-rate integrator (the level-flight
                pitch angle, i.e. the trim angle of attack), rad.
        """
        lim = self._limits
        self._i_heading = 0.0
        self._i_roll = 0.0
        self._i_climb = _clip(pitch_trim, -self._gains.climb_i_limit, self._gains.climb_i_limit)
        if trim is not None:
            self._i_pitch = _clip(trim.elevator, -lim.elevator_limit, lim.elevator_limit)
            self._i_speed = _clip(trim.throttle, lim.throttle_min, lim.throttle_max)
        else:
            self._i_pitch = 0.0
            self._i_speed = 0.5 * (lim.throttle_min + lim.throttle_max)
        self._last_bank_cmd = 0.0
        self._last_pitch_cmd = pitch_trim

    def update(self, state: AircraftState, cmd: HeadingAltSpeedCommand, dt: float) -> SurfaceCommand:
        """One autopilot step.

        Args:
            state: Current aircraft state (REP 103 frames).
            cmd: Heading / altitude / airspeed set-point.
            dt: Time since the previous update, s (> 0).

        Returns:
            Normalised surface command (rudder always 0).

        Raises:
            ValueError: if ``dt`` <= 0 or the command is not finite.
        """
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0, got {dt}")
        climb_cmd = float(cmd.climb_rate)
        vertical = climb_cmd if math.isfinite(climb_cmd) else float(cmd.altitude)
        if not all(math.isfinite(float(x)) for x in (cmd.yaw, cmd.yaw_rate, vertical, cmd.airspeed)):
            raise ValueError(f"non-finite command {cmd}")
        g, lim = self._gains, self._limits
        va = max(float(state.airspeed), lim.min_airspeed)
        phi = float(state.rpy[0])
        theta = -float(state.rpy[1])  # aerospace nose-up pitch
        p = float(state.body_rates[0])
        q = -float(state.body_rates[1])  # FRD q (nose-up)
        r = -float(state.body_rates[2])  # FRD r (nose-right)

        # ---- heading -> bank (NED sense: clockwise positive) ---------------
        e_heading = -wrap_pi(float(cmd.yaw) - float(state.rpy[2]))
        psi_dot_ff = -float(cmd.yaw_rate)
        phi_ff = math.atan(va * psi_dot_ff / _G0)
        bank_unsat = phi_ff + g.heading_kp * e_heading + self._i_heading
        bank_cmd = _clip(bank_unsat, -lim.max_bank, lim.max_bank)
        self._i_heading = _integrate(
            self._i_heading,
            g.heading_ki * e_heading * dt,
            bank_unsat,
            -lim.max_bank,
            lim.max_bank,
            -g.heading_i_limit,
            g.heading_i_limit,
        )

        # ---- bank -> aileron ---------------------------------------------
        e_bank = bank_cmd - phi
        ail_unsat = g.roll_kp * e_bank - g.roll_kd * p + self._i_roll
        aileron = _clip(ail_unsat, -lim.aileron_limit, lim.aileron_limit)
        if g.roll_ki > 0.0:
            self._i_roll = _integrate(
                self._i_roll,
                g.roll_ki * e_bank * dt,
                ail_unsat,
                -lim.aileron_limit,
                lim.aileron_limit,
                -lim.aileron_limit,
                lim.aileron_limit,
            )

        # ---- altitude -> climb rate -> pitch -------------------------------
        if not math.isfinite(climb_cmd):  # altitude hold; else the commanded climb rate
            climb_cmd = g.altitude_kp * (float(cmd.altitude) - float(state.position[2]))
        h_dot_cmd = _clip(climb_cmd, -lim.max_sink_rate, lim.max_climb_rate)
        e_climb = h_dot_cmd - float(state.velocity[2])
        gamma_ff = math.asin(_clip(h_dot_cmd / va, -1.0, 1.0))
        pitch_unsat = self._i_climb + gamma_ff + g.climb_kp * e_climb
        pitch_cmd = _clip(pitch_unsat, lim.min_pitch, lim.max_pitch)
        self._i_climb = _integrate(
            self._i_climb,
            g.climb_ki * e_climb * dt,
            pitch_unsat,
            lim.min_pitch,
            lim.max_pitch,
            -g.climb_i_limit,
            g.climb_i_limit,
        )

        # ---- pitch -> elevator (elevator > 0 is nose DOWN) ------------------
        theta_dot = q * math.cos(phi) - r * math.sin(phi)
        e_pitch = pitch_cmd - theta
        elev_unsat = self._i_pitch - g.pitch_kp * e_pitch + g.pitch_kd * theta_dot
        elevator = _clip(elev_unsat, -lim.elevator_limit, lim.elevator_limit)
        self._i_pitch = _integrate(
            self._i_pitch,
            -g.pitch_ki * e_pitch * dt,
            elev_unsat,
            -lim.elevator_limit,
            lim.elevator_limit,
            -lim.elevator_limit,
            lim.elevator_limit,
        )

        # ---- airspeed -> throttle -----------------------------------------
        va_cmd = _clip(float(cmd.airspeed), lim.min_airspeed_cmd, lim.max_airspeed_cmd)
        e_speed = va_cmd - float(state.airspeed)
        thr_unsat = self._i_speed + g.speed_kp * e_speed + g.throttle_climb_ff * h_dot_cmd
        throttle = _clip(thr_unsat, lim.throttle_min, lim.throttle_max)
        self._i_speed = _integrate(
            self._i_speed,
            g.speed_ki * e_speed * dt,
            thr_unsat,
            lim.throttle_min,
            lim.throttle_max,
            lim.throttle_min,
            lim.throttle_max,
        )

        self._last_bank_cmd = bank_cmd
        self._last_pitch_cmd = pitch_cmd
        return SurfaceCommand(aileron=aileron, elevator=elevator, rudder=0.0, throttle=throttle)
