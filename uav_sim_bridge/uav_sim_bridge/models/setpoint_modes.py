"""The setpoint modes of the simulated baseline autopilots (uav_team_msgs/AutopilotSetpoint).

`ModeAutopilot` sits on top of one vehicle's own baseline autopilot - the
heading / altitude / airspeed loops of a fixed wing (`FixedWingVehicle`,
`UnicycleVehicle`) or the position / velocity cascade of a hovering vehicle
(`MultirotorVehicle`, and the kinematic `PointMassVehicle`, `Chain4Vehicle`
behind the same `MultirotorCommand` interface) - and turns the mode being flown
into that autopilot's command, at the autopilot rate. The envelope (speeds, bank, climb and sink
rate) is the model's own (`vehicle.envelope`) and the baseline loops enforce it.

| mode | multirotor (f450, point_mass, chain4) | fixed wing (zagi_mav, unicycle) |
|---|---|---|
| HOLD | hover at the stopping point | loiter about the point where the hold began, at that altitude |
| HEADING_ALT_SPEED | fly `yaw` at `airspeed` (as ground speed), hold `altitude` | the autopilot's own set-point |
| POSITION | fly to `position` at `airspeed` (NaN: cruise), hover there | fly to `position`, loiter about it at position.z |
| VELOCITY | track `velocity` | course atan2(vy, vx), airspeed abs(v_xy) in the envelope, climb rate vz |
| TAKEOFF | arm if disarmed, climb vertically to position.z, hover | airborne: climb to position.z holding the heading; landed: refused |
| LAND | descend vertically, disarm on touchdown | descending loiter about the point where landing began; parked at touchdown |
| RETURN | fly to home at position.z (NaN: the altitude the return began), land there | loiter about home, same altitude |

Common rules: `yaw` NaN = face the direction of travel (multirotor POSITION,
RETURN and VELOCITY; hold the current yaw when not travelling); `yaw_rate` NaN
= no feed-forward; `airspeed` NaN = the model's cruise speed; home = the
vehicle's start position (x, y), or `position` (x, y) of a RETURN setpoint if
finite; VELOCITY with `velocity.z` NaN holds `altitude` instead. A disarmed
multirotor (on the ground) accepts HOLD, LAND and TAKEOFF only, a landed fixed
wing HOLD and LAND only (either also the mode it landed in, re-sent). Re-sending
the mode being flown (20 Hz) updates its targets but never its latched points
(hold centre, landing point, takeoff heading; the return altitude unless
position.z is given).

Loiter: the orbit-following vector field of R. W. Beard and T. W. McLain,
"Small Unmanned Aircraft" (2012), section 10.3, eq. (10.13),
chi_c = phi + lambda (pi/2 + atan(k (d - R) / R)), counter-clockwise
(lambda = +1 in ENU), with the coordinated-turn feed-forward V_g / R near the
circle. Far from the centre the field points at it, so "fly to a point, then
loiter about it" is that one law. A course is flown through the heading loop
as psi_c = psi + (chi_c - chi), which takes out the wind's crab angle without
knowing the wind. R = max(`loiter_radius`, 1.25 x the minimum turn radius at
the loiter speed and the bank limit).

Fixed-wing landing (a simplification): the air-start models have no landing
gear and no flare, so the descending loiter (at the sink-rate limit) ends at
`TOUCHDOWN_HEIGHT` above the ground, where the vehicle is parked: its physics
stop, it reports that point at ground level (z = 0) with zero velocity,
disarmed, and it cannot take off again.

Pure Python: no rclpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from uav_sim_bridge.frames import wrap_pi
from uav_sim_bridge.models import multirotor as mr
from uav_sim_bridge.models.multirotor import MultirotorCommand
from uav_sim_bridge.models.types import AircraftState, Envelope, HeadingAltSpeedCommand

# AutopilotSetpoint.MODE_* (the values of uav_team_msgs/msg/AutopilotSetpoint.msg).
MODE_HOLD = 0
MODE_HEADING_ALT_SPEED = 1
MODE_POSITION = 2
MODE_VELOCITY = 3
MODE_TAKEOFF = 4
MODE_LAND = 5
MODE_RETURN = 6
MODE_NAMES = {
    MODE_HOLD: "HOLD",
    MODE_HEADING_ALT_SPEED: "HEADING_ALT_SPEED",
    MODE_POSITION: "POSITION",
    MODE_VELOCITY: "VELOCITY",
    MODE_TAKEOFF: "TAKEOFF",
    MODE_LAND: "LAND",
    MODE_RETURN: "RETURN",
}

LOITER_RADIUS = 80.0  # m, default loiter radius (raised to RADIUS_MARGIN x the minimum turn radius)
RADIUS_MARGIN = 1.25  # loiter radius >= this x minimum turn radius at the bank limit
ORBIT_GAIN = 1.0  # k of the orbit vector field (2 makes the soft Zagi heading loop weave +-10 m, 1 holds +-0.5 m)
TOUCHDOWN_HEIGHT = 1.0  # m, a landing fixed wing is parked at this height above the ground
HOME_RADIUS = 2.0  # m, a returning multirotor starts landing this close to home (horizontally)
TRAVEL_MIN_DISTANCE = 2.0  # m, closer than this a multirotor keeps its yaw instead of facing the target
TRAVEL_MIN_SPEED = 0.3  # m/s, slower than this a velocity setpoint keeps the yaw
TAKEOFF_MIN_ALTITUDE = 1.0  # m, a takeoff altitude must be above this

#: MultirotorCommand mode -> the AutopilotSetpoint mode it flies (for commands set directly).
_MR_MODE = {
    mr.MODE_POSITION: MODE_POSITION,
    mr.MODE_VELOCITY: MODE_VELOCITY,
    mr.MODE_TAKEOFF: MODE_TAKEOFF,
    mr.MODE_LAND: MODE_LAND,
    mr.MODE_HOLD: MODE_HOLD,
}


@dataclass(frozen=True)
class Setpoint:
    """One AutopilotSetpoint (ENU, SI; fields a mode does not use are NaN)."""

    mode: int
    yaw: float = math.nan  # rad, ENU
    yaw_rate: float = math.nan  # rad/s, feed-forward, > 0 CCW
    altitude: float = math.nan  # m, ENU z
    airspeed: float = math.nan  # m/s
    position: tuple[float, float, float] = (math.nan, math.nan, math.nan)  # m, ENU
    velocity: tuple[float, float, float] = (math.nan, math.nan, math.nan)  # m/s, ENU


def check_setpoint(sp: Setpoint) -> str:
    """'' if the setpoint's fields make sense for its mode (whatever the vehicle), else why not."""
    if sp.mode not in MODE_NAMES:
        known = ", ".join(f"{k}={v}" for k, v in MODE_NAMES.items())
        return f"unknown mode {sp.mode} (known: {known})"
    p, v = sp.position, sp.velocity
    required = {
        MODE_HEADING_ALT_SPEED: {"yaw": sp.yaw, "altitude": sp.altitude, "airspeed": sp.airspeed},
        MODE_POSITION: {"position.x": p[0], "position.y": p[1], "position.z": p[2]},
        MODE_VELOCITY: {"velocity.x": v[0], "velocity.y": v[1]},
        MODE_TAKEOFF: {"position.z": p[2]},
    }.get(sp.mode, {})
    if sp.mode == MODE_VELOCITY and not math.isfinite(v[2]):
        required["velocity.z (or altitude)"] = sp.altitude
    bad = [k for k, x in required.items() if not math.isfinite(x)]
    if bad:
        return f"{MODE_NAMES[sp.mode]}: non-finite {', '.join(bad)}"
    if sp.airspeed < 0:  # NaN compares False
        return f"airspeed {sp.airspeed:g} m/s is negative"
    if sp.airspeed == 0 and sp.mode in (MODE_POSITION, MODE_RETURN):
        return f"{MODE_NAMES[sp.mode]}: airspeed 0 m/s never gets there (give a speed > 0, or NaN for the cruise speed)"
    if sp.mode == MODE_TAKEOFF and p[2] <= TAKEOFF_MIN_ALTITUDE:
        return f"TAKEOFF: altitude position.z = {p[2]:g} m is not above the ground (> {TAKEOFF_MIN_ALTITUDE:g} m)"
    return ""


class BaselineVehicle(Protocol):
    """A vehicle with its baseline autopilot (FixedWingVehicle, UnicycleVehicle, MultirotorVehicle)."""

    @property
    def envelope(self) -> Envelope: ...

    @property
    def throttle(self) -> float: ...

    def set_command(self, cmd) -> None: ...

    def step(self) -> None: ...

    def state(self) -> AircraftState: ...


def course_heading(state: AircraftState, course: float) -> float:
    """Heading that flies `course` (rad, ENU): psi + (chi_c - chi), chi the course over ground."""
    vx, vy = float(state.velocity[0]), float(state.velocity[1])
    if math.hypot(vx, vy) < 1.0:
        return wrap_pi(course)
    return wrap_pi(float(state.rpy[2]) + wrap_pi(course - math.atan2(vy, vx)))


def loiter_command(
    state: AircraftState,
    center: tuple[float, float],
    radius: float,
    altitude: float,
    airspeed: float,
    climb_rate: float = math.nan,
) -> HeadingAltSpeedCommand:
    """Fly to and along the CCW circle (centre, radius) - Beard & McLain 2012, eq. (10.13)."""
    dx, dy = float(state.position[0]) - center[0], float(state.position[1]) - center[1]
    d = math.hypot(dx, dy)
    course = math.atan2(dy, dx) + math.pi / 2.0 + math.atan(ORBIT_GAIN * (d - radius) / radius)
    v_ground = math.hypot(float(state.velocity[0]), float(state.velocity[1]))
    feed_forward = v_ground / radius * max(0.0, 1.0 - abs(d - radius) / radius)
    return HeadingAltSpeedCommand(course_heading(state, course), feed_forward, altitude, airspeed, climb_rate)


def _mode_of(cmd: MultirotorCommand | HeadingAltSpeedCommand) -> int:
    return _MR_MODE[cmd.mode] if isinstance(cmd, MultirotorCommand) else MODE_HEADING_ALT_SPEED


class ModeAutopilot:
    """Flies the AutopilotSetpoint modes with one vehicle's baseline autopilot (see the module doc).

    Args:
        vehicle: The vehicle (it keeps its own autopilot and physics).
        home: Home (x, y), m ENU: where RETURN goes without a position.
        loiter_radius: Loiter radius of HOLD / POSITION / RETURN / LAND for fixed wings, m.
    """

    def __init__(self, vehicle: BaselineVehicle, home: tuple[float, float], loiter_radius: float = LOITER_RADIUS):
        if not (loiter_radius > 0 and math.isfinite(loiter_radius)):
            raise ValueError(f"loiter_radius must be a finite number > 0 m, got {loiter_radius}")
        self.vehicle = vehicle
        self.envelope = vehicle.envelope
        self.home = (float(home[0]), float(home[1]))
        self.loiter_radius = float(loiter_radius)
        self.phase = ""  # "landing" (a returning multirotor over home), "landed" (a parked fixed wing)
        self._direct = False  # flying a command set directly (MAVLink endpoint, tests), not a setpoint
        self._parked: AircraftState | None = None
        self._center = (0.0, 0.0)  # latched loiter centre (HOLD, LAND)
        self._altitude = math.nan  # latched altitude (HOLD, RETURN)
        self._yaw = math.nan  # latched / last travel yaw
        self._speed = math.nan  # latched speed (HOLD, LAND, TAKEOFF)
        c = vehicle.command if not self.envelope.can_hover else None
        if isinstance(c, HeadingAltSpeedCommand):  # a fixed wing starts flying its initial set-point
            self.setpoint = Setpoint(MODE_HEADING_ALT_SPEED, c.yaw, c.yaw_rate, c.altitude, c.airspeed)
        else:
            self.setpoint = Setpoint(MODE_HOLD)

    # -- what is flown ------------------------------------------------------------
    @property
    def mode(self) -> int:
        """The AutopilotSetpoint mode being flown."""
        return self.setpoint.mode

    @property
    def armed(self) -> bool:
        if self.envelope.can_hover:
            return bool(self.vehicle.armed)
        return self._parked is None

    @property
    def landed(self) -> bool:
        """On the ground: a disarmed multirotor or a parked fixed wing."""
        return not self.armed

    @property
    def mode_name(self) -> str:
        """Readable mode for AutopilotStatus.mode."""
        if self.landed:
            return "LANDED"
        if self.phase == "landing":
            return "RETURN_LAND"
        return MODE_NAMES[self.mode]

    @property
    def throttle(self) -> float:
        return 0.0 if self._parked is not None else self.vehicle.throttle

    def loiter_radius_for(self, speed: float) -> float:
        """The loiter radius flown at `speed`, m."""
        return max(self.loiter_radius, RADIUS_MARGIN * self.envelope.min_turn_radius(speed))

    def state(self) -> AircraftState:
        return self._parked if self._parked is not None else self.vehicle.state()

    # -- inputs -------------------------------------------------------------------
    def set_direct(self, cmd: MultirotorCommand | HeadingAltSpeedCommand) -> None:
        """Fly a baseline-autopilot command as it is (the modes stay out of the way until the next setpoint)."""
        self._direct = True
        self.setpoint = Setpoint(_mode_of(cmd))
        self.phase = "landed" if self._parked is not None else ""
        if self._parked is None:
            self.vehicle.set_command(cmd)

    def set_setpoint(self, sp: Setpoint) -> str:
        """Fly `sp` from now on; '' if accepted, else why not (the previous mode goes on)."""
        why = check_setpoint(sp)
        if why:
            return why
        name = MODE_NAMES[sp.mode]
        again = sp.mode == self.setpoint.mode and not self._direct  # re-sent: stays as it is
        if self.landed and not again:
            if self.envelope.can_hover and sp.mode not in (MODE_HOLD, MODE_TAKEOFF, MODE_LAND):
                return f"{name} refused: the multirotor is disarmed on the ground (send TAKEOFF first: it arms)"
            if not self.envelope.can_hover and sp.mode not in (MODE_HOLD, MODE_LAND):
                return (
                    f"{name} refused: a fixed wing on the ground cannot take off (air-start model: spawn it in flight)"
                )
        state = self.state()
        if not again:
            self._enter(sp, state)
        self._direct = False
        self.setpoint = sp
        self.guide(state)
        return ""

    def _enter(self, sp: Setpoint, state: AircraftState) -> None:
        """Latch what the new mode keeps for as long as it is flown."""
        self.phase = "landed" if self._parked is not None else ""
        self._center = (float(state.position[0]), float(state.position[1]))
        self._altitude = float(state.position[2])
        self._yaw = float(state.rpy[2])
        self._speed = self.envelope.clip_speed(sp.airspeed if math.isfinite(sp.airspeed) else state.airspeed)

    # -- the loop -----------------------------------------------------------------
    @property
    def closed_loop(self) -> bool:
        """Whether the mode needs guidance at the autopilot rate (else its command is set once)."""
        if self._direct or self._parked is not None:
            return False
        if self.envelope.can_hover:
            return self.mode in (MODE_POSITION, MODE_RETURN)
        return self.mode != MODE_HEADING_ALT_SPEED

    def guide(self, state: AircraftState) -> None:
        """Set the baseline autopilot's command for the mode being flown and the current state."""
        if self._direct or self._parked is not None:
            return
        if self.envelope.can_hover:
            self.vehicle.set_command(self._multirotor(self.setpoint, state))
        else:
            cmd = self._fixed_wing(self.setpoint, state)
            if cmd is not None:
                self.vehicle.set_command(cmd)

    def step(self, guide: bool) -> None:
        """One physics step; guidance first if `guide` (autopilot tick) and the mode needs it."""
        if self._parked is not None:
            return
        if guide and self.closed_loop:
            self.guide(self.vehicle.state())
        self.vehicle.step()

    def _travel_yaw(self, state: AircraftState, target: np.ndarray) -> float:
        d = target[:2] - state.position[:2]
        if float(np.hypot(d[0], d[1])) > TRAVEL_MIN_DISTANCE:
            self._yaw = math.atan2(float(d[1]), float(d[0]))
        return self._yaw

    def _multirotor(self, sp: Setpoint, state: AircraftState) -> MultirotorCommand | HeadingAltSpeedCommand:
        ff = sp.yaw_rate if math.isfinite(sp.yaw_rate) else 0.0
        m = sp.mode
        if m == MODE_HEADING_ALT_SPEED:
            return HeadingAltSpeedCommand(sp.yaw, ff, sp.altitude, sp.airspeed)
        if m == MODE_POSITION:
            target = np.array(sp.position, dtype=float)
            yaw = sp.yaw if math.isfinite(sp.yaw) else self._travel_yaw(state, target)
            return MultirotorCommand.goto(target, yaw, speed=sp.airspeed)
        if m == MODE_VELOCITY:
            v = np.array(sp.velocity, dtype=float)
            yaw = sp.yaw
            if not math.isfinite(yaw) and math.hypot(v[0], v[1]) > TRAVEL_MIN_SPEED:
                yaw = math.atan2(v[1], v[0])
            if math.isfinite(v[2]):
                return MultirotorCommand.fly(v, yaw, math.nan, ff)
            return MultirotorCommand.fly((v[0], v[1], 0.0), yaw, sp.altitude, ff)
        if m == MODE_TAKEOFF:
            return MultirotorCommand.takeoff(sp.position[2], sp.yaw)
        if m == MODE_LAND:
            return MultirotorCommand.land()
        if m == MODE_RETURN:
            home = self._home(sp)
            if self.phase != "landing" and math.hypot(*(home - state.position[:2])) <= HOME_RADIUS:
                self.phase = "landing"
            if self.phase == "landing":
                return MultirotorCommand.land()
            target = np.array([home[0], home[1], self._return_altitude(sp)])
            yaw = sp.yaw if math.isfinite(sp.yaw) else self._travel_yaw(state, target)
            return MultirotorCommand.goto(target, yaw, speed=sp.airspeed)
        return MultirotorCommand.hold(sp.yaw)

    def _return_altitude(self, sp: Setpoint) -> float:
        return float(sp.position[2]) if math.isfinite(sp.position[2]) else self._altitude

    def _home(self, sp: Setpoint) -> np.ndarray:
        finite = math.isfinite(sp.position[0]) and math.isfinite(sp.position[1])
        return np.array(sp.position[:2] if finite else self.home, dtype=float)

    def _fixed_wing(self, sp: Setpoint, state: AircraftState) -> HeadingAltSpeedCommand | None:
        env, m = self.envelope, sp.mode
        ff = sp.yaw_rate if math.isfinite(sp.yaw_rate) else 0.0
        if m == MODE_HEADING_ALT_SPEED:
            return HeadingAltSpeedCommand(sp.yaw, ff, sp.altitude, sp.airspeed)
        if m == MODE_POSITION:
            speed = env.clip_speed(sp.airspeed)
            xy = (float(sp.position[0]), float(sp.position[1]))
            return loiter_command(state, xy, self.loiter_radius_for(speed), float(sp.position[2]), speed)
        if m == MODE_VELOCITY:
            vx, vy, vz = sp.velocity
            v_xy = math.hypot(vx, vy)
            course = math.atan2(vy, vx) if v_xy > 1e-6 else math.atan2(state.velocity[1], state.velocity[0])
            climb = vz if math.isfinite(vz) else math.nan
            return HeadingAltSpeedCommand(course_heading(state, course), ff, sp.altitude, env.clip_speed(v_xy), climb)
        if m == MODE_TAKEOFF:
            return HeadingAltSpeedCommand(self._yaw, 0.0, float(sp.position[2]), self._speed)
        if m == MODE_LAND:
            if float(state.position[2]) <= TOUCHDOWN_HEIGHT:
                self._park(state)
                return None
            radius = self.loiter_radius_for(self._speed)
            return loiter_command(state, self._center, radius, math.nan, self._speed, -env.max_sink_rate)
        if m == MODE_RETURN:
            speed = env.clip_speed(sp.airspeed)
            home = self._home(sp)
            radius = self.loiter_radius_for(speed)
            return loiter_command(state, (home[0], home[1]), radius, self._return_altitude(sp), speed)
        return loiter_command(state, self._center, self.loiter_radius_for(self._speed), self._altitude, self._speed)

    def _park(self, state: AircraftState) -> None:
        z = float(state.position[2])
        self._parked = AircraftState(
            t=state.t,
            position=(float(state.position[0]), float(state.position[1]), 0.0),
            velocity=(0.0, 0.0, 0.0),
            rpy=(0.0, 0.0, float(state.rpy[2])),
            body_rates=(0.0, 0.0, 0.0),
            airspeed=0.0,
            lat=state.lat,
            lon=state.lon,
            alt_msl=state.alt_msl - z,  # the ground below (the tangent plane: exact to mm within km)
        )
        self.phase = "landed"
