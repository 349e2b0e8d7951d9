"""Vehicle control core: orders and guidance commands -> autopilot setpoints.

Pure Python. The node hands orders (VehicleCommand) to `VehicleController.command`,
which checks them against the vehicle's envelope and the geofence (an infeasible
order is refused with the reason), and calls `VehicleController.update` at the
setpoint rate (20 Hz default) with the latest vehicle state and guidance
command; the controller returns the setpoint for the baseline autopilot.

What each order becomes (AutopilotSetpoint modes; ENU, SI):

| order | multirotor | fixed wing (HEADING_ALT_SPEED guidance flown here) |
|---|---|---|
| takeoff(alt) | TAKEOFF to (x0, y0, alt) | airborne: a climb, loitering about where it was ordered; on the ground: the autopilot's TAKEOFF (ArduPilot / PX4), refused where it has none (the simulator's) |
| goto(p, v) | POSITION p at v | straight to p, then orbit p at the loiter radius |
| orbit(c, r, dir) | VELOCITY along the orbit vector field | the orbit vector field |
| follow_guidance | level-2 guidance (heading rate / acceleration / velocity / heading) | the same |
| hold | HOLD (the autopilot hovers where the hold began) | loiter about a centre left of the course |
| land | LAND | LAND (the autopilot's landing) |
| rtl | RETURN (the autopilot goes home and lands) | goto home, then loiter there |

Turn-rate guidance (the bearing-only law of seed 002 outputs a heading rate
omega) is flown as a heading reference psi_ref integrated from omega, plus omega
as feed-forward: the autopilot banks to atan(V*omega/g) and corrects the
integrated heading error. psi_ref is re-seeded from the measured heading when it
has run more than `max_heading_lead` ahead (saturation, wind), so it never winds
up.

Loiters and orbits are flown with the orbit-following vector field of Beard &
McLain, "Small Unmanned Aircraft" (2012), section 10.3, eq. 10.13:
chi_c = phi + lambda*(pi/2 + atan(k_orbit*(d - R)/R)), with the circle's turn
rate lambda*V/R as feed-forward, faded out with the distance from the circle
(|d - R| >= R: none) so that it does not bias the run-in. k_orbit = 1 for a fixed wing: with 2
the soft heading loop of the 6-DOF Zagi weaves about the circle (measured here
and in uav_sim_bridge's loiter); 3 for a multirotor, whose velocity loop lags
less (the steady offset from the circle is about R tan(lag angle) / k). Far from a goto point (more than
`goto_orbit_switch` loiter radii) the fixed wing flies the straight course to
it. A commanded course chi_c is sent as the heading psi + (chi_c - chi), which
takes out the crab angle (wind, sideslip) without knowing the wind.

Loss of guidance while following guidance: after `guidance_timeout` without a
fresh command the vehicle holds; after `guidance_loss_return` s of hold it
returns (0 disables the return). The return timer runs only once guidance has
been received under the current follow order: waiting for level 2 to start is
not a loss.

Link: while the autopilot's link is down (`set_link(False, ...)`, from
autopilot/status link_ok) every order is refused with that reason: it could not
reach the autopilot, and the state it would act on is stale. A fixed wing takes
off from the ground only where the autopilot can (`set_ground_takeoff`: ArduPilot
and PX4 have a TAKEOFF; the simulator's fixed wings need a launch).

Progress: `phase` (what the vehicle is doing), `complete` (the order has done
what it was for: arrived, on the orbit, at altitude, landed) and `progress`
(e.g. the distance to go); every phase change is queued as an event the node logs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from uav_level1_vehicle.core.envelope import (
    FIXED_WING,
    MULTIROTOR,
    Envelope,
    Geofence,
    VehicleType,
    fmt_point,
    model_envelope,
    vehicle_type_for_model,
)
from uav_team_common.geometry import wrap_pi_f as wrap_pi
from uav_team_common.vocabulary import Order, SetpointMode

NAN = float("nan")


def refusal_passes(why: str) -> bool:
    """A refusal of `VehicleController.check` that names a state which passes - the vehicle type not known
    yet, no state estimate yet, the autopilot link down (each worded so, the last two with "retry"): an
    order refused so may be given again; any other refusal will not change by waiting."""
    return "type is not known" in why or "no state" in why or "retry" in why


@dataclass(frozen=True)
class VehicleSnapshot:
    t: float  # s
    position: np.ndarray  # (3,) m, ENU
    yaw: float  # rad, ENU
    course: float  # rad, ENU course over ground
    airspeed: float  # m/s
    velocity: np.ndarray | None = None  # (3,) m/s, ENU ground velocity (needed for acceleration guidance)
    armed: bool | None = None  # from the autopilot status; None = unknown

    def speed(self) -> float:
        """m/s: ground speed if the velocity is known, else airspeed."""
        if self.velocity is not None:
            return float(np.linalg.norm(self.velocity))
        return self.airspeed


@dataclass(frozen=True)
class Guidance:
    """The part of a GuidanceCommand vehicle control acts on.

    Exactly one way of steering is set: `velocity` (velocity guidance),
    `acceleration` (differential-game pursuit, consensus: turned into a turn
    rate and an airspeed by `acceleration_to_turn` on a fixed wing), a finite
    `heading` (heading hold), else `heading_rate` (bearing-only law). NaN
    altitude / airspeed mean "hold the current one".
    """

    t: float  # s, stamp
    heading_rate: float  # rad/s, CCW positive
    altitude: float  # m
    airspeed: float  # m/s
    acceleration: tuple[float, float, float] | None = None  # m/s^2, ENU
    heading: float = NAN  # rad, ENU
    velocity: tuple[float, float, float] | None = None  # m/s, ENU (z NaN = hold altitude)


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
    """One autopilot setpoint; fields the mode does not use are NaN / None."""

    yaw: float  # rad, ENU
    yaw_rate: float  # rad/s feed-forward
    altitude: float  # m
    airspeed: float  # m/s
    source: str  # the order or guidance that produced it: "guidance", "hold", "orbit", "goto", ...
    mode: SetpointMode = SetpointMode.HEADING_ALT_SPEED
    position: tuple[float, float, float] | None = None  # m, ENU (POSITION target, TAKEOFF: z = altitude)
    velocity: tuple[float, float, float] | None = None  # m/s, ENU (VELOCITY)


def _autopilot_mode(mode: SetpointMode, source: str, position=None) -> Setpoint:
    return Setpoint(NAN, NAN, NAN, NAN, source, mode, position)


@dataclass(frozen=True)
class OrderRequest:
    """An order as VehicleCommand carries it. NaN (or 0 for speed) = not given.

    goto: `position` (z = altitude; NaN z = the current altitude), `speed`;
    orbit: `position` = centre (z = altitude), `radius`, `clockwise`, `speed`;
    takeoff: `altitude`; hold, land, rtl, follow_guidance: nothing.
    """

    order: Order
    position: tuple[float, float, float] = (NAN, NAN, NAN)  # m, ENU
    altitude: float = NAN  # m, ENU z
    speed: float = NAN  # m/s; NaN or 0 = the cruise speed
    radius: float = NAN  # m
    clockwise: bool = False


@dataclass(frozen=True)
class OrbitOrder:
    center: tuple[float, float]  # m, ENU
    radius: float  # m
    clockwise: bool
    altitude: float  # m
    airspeed: float  # m/s


@dataclass(frozen=True)
class ControllerConfig:
    fixed_wing: Envelope = FIXED_WING
    multirotor: Envelope = MULTIROTOR
    geofence: Geofence = field(default_factory=lambda: Geofence.box(-5000.0, -5000.0, 5000.0, 5000.0, 20.0, 400.0))
    guidance_timeout: float = 1.0  # s without a fresh guidance command -> hold
    guidance_loss_return: float = 30.0  # s of hold after a guidance loss -> return; 0 = never
    max_heading_lead: float = math.radians(30.0)  # rad, psi_ref - psi before re-seeding
    orbit_gain: float = 1.0  # k_orbit of the orbit vector field (fixed wing)
    multirotor_orbit_gain: float = 3.0  # k_orbit for a multirotor: its velocity loop lags less than a heading loop
    loiter_radius: float = 0.0  # m, fixed-wing hold / goto / rtl loiter; 0 = 1.5 x minimum turn radius
    goto_orbit_switch: float = 3.0  # loiter radii from a goto point where the straight run-in becomes the orbit
    hold_altitude: float = NAN  # m, NaN = altitude at hold entry
    hold_airspeed: float = NAN  # m/s, NaN = airspeed at hold entry
    return_altitude: float = NAN  # m, fixed-wing rtl altitude; NaN = the altitude when the return began
    speed_lead: float = 2.0  # s, acceleration guidance: speed target = V + a * speed_lead
    climb_gain: float = 0.5  # 1/s, multirotor orbit / velocity guidance: climb rate per altitude error
    ground_altitude: float = 0.0  # m, ENU z of the ground
    landed_height: float = 1.0  # m above the ground ...
    landed_speed: float = 0.5  # m/s ... and slower than this = on the ground


def orbit_course(pos: np.ndarray, center: tuple[float, float], radius: float, clockwise: bool, k_orbit: float) -> float:
    """Commanded course for orbit following (Beard & McLain 2012, eq. 10.13, ENU form)."""
    dx, dy = float(pos[0] - center[0]), float(pos[1] - center[1])
    d = math.hypot(dx, dy)
    phi = math.atan2(dy, dx)  # angle of the vehicle about the centre, ENU
    lam = -1.0 if clockwise else 1.0  # CCW = +1 in ENU
    return wrap_pi(phi + lam * (math.pi / 2.0 + math.atan(k_orbit * (d - radius) / radius)))


def course_to_heading(s: VehicleSnapshot, course: float) -> float:
    """Heading that flies `course` with the current crab angle: psi + (chi_c - chi) (course = heading when slow)."""
    if s.velocity is None or math.hypot(float(s.velocity[0]), float(s.velocity[1])) < 1.0:
        return wrap_pi(course)
    return wrap_pi(s.yaw + wrap_pi(course - s.course))


def _given(x: float) -> bool:
    return math.isfinite(x)


class VehicleController:
    """Turns the current order (and guidance) into autopilot setpoints."""

    def __init__(self, config: ControllerConfig = ControllerConfig(), vehicle_type: VehicleType | None = None) -> None:
        self.config = config
        self.vehicle_type = vehicle_type
        self.home: np.ndarray | None = None  # m, ENU
        self._home_explicit = False
        self.order = Order.HOLD
        self.phase = "holding"
        self.complete = True
        self.progress = ""
        self._events: list[str] = []
        self._circle: OrbitOrder | None = None  # loiter / orbit circle of the current order
        self._target: tuple[float, float, float] | None = None  # goto / takeoff / rtl target
        self._speed = NAN
        self._psi_ref: float | None = None
        self._last_t: float | None = None
        self._guidance_seen = False
        self._lost_since: float | None = None
        self.link_ok: bool | None = None  # None: no autopilot/status yet (not refused for that)
        self.link_detail = ""
        self.ground_takeoff = False  # the autopilot can take a fixed wing off the ground (TAKEOFF)
        self._ground_takeoff_active = False
        self._model_envelope: Envelope | None = None  # the vehicle model's (set_vehicle_model), else the type's

    # -- context --------------------------------------------------------------------
    @property
    def envelope(self) -> Envelope:
        """The vehicle model's envelope if one was set, else its type's (fixed wing while the type is unknown)."""
        if self._model_envelope is not None:
            return self._model_envelope
        return self.config.multirotor if self.vehicle_type is VehicleType.MULTIROTOR else self.config.fixed_wing

    def set_vehicle_model(self, model: str) -> VehicleType | None:
        """Fly as the vehicle model says (autopilot/status vehicle_model): its type and envelope.

        A model of the vehicle catalog flies its entry's envelope, with every limit configured
        other than its type's default on top (`envelope.model_envelope`); returns the type, None
        (nothing changed) if the model flies no orders or is not known. ValueError if the
        configured limits contradict the model's (the type's configured envelope is flown then).
        """
        vt = vehicle_type_for_model(model)
        if vt is None:
            return None
        mr = vt is VehicleType.MULTIROTOR
        configured = self.config.multirotor if mr else self.config.fixed_wing
        try:
            env = model_envelope(model, configured, MULTIROTOR if mr else FIXED_WING)
        except ValueError as e:
            self.set_vehicle_type(vt)
            raise ValueError(f"vehicle model {model!r}: the configured envelope contradicts the model's: {e}") from None
        self.set_vehicle_type(vt, env)
        return vt

    def set_vehicle_type(self, vtype: VehicleType, envelope: Envelope | None = None) -> None:
        """The vehicle's type, and the envelope it flies (None: the type's configured one)."""
        self._model_envelope = envelope
        if vtype is self.vehicle_type:
            return
        old, self.vehicle_type = self.vehicle_type, vtype
        if old is not None:  # a different vehicle answers now: start over from a hold
            self._events.append(f"vehicle type changed from {old} to {vtype}: holding")
            self._apply_hold()

    def set_link(self, ok: bool, detail: str = "") -> None:
        """The autopilot link state (autopilot/status link_ok); a change is an event."""
        if ok != self.link_ok and self.link_ok is not None:
            self._events.append("autopilot link " + ("back" if ok else "lost") + (f" ({detail})" if detail else ""))
        self.link_ok, self.link_detail = ok, detail

    def set_ground_takeoff(self, capable: bool) -> None:
        """Whether the autopilot takes a fixed wing off the ground itself (ArduPlane / PX4 TAKEOFF)."""
        self.ground_takeoff = capable

    def set_home(self, position, explicit: bool = False) -> None:
        """Home (m, ENU). `explicit`: set by the user, so a multirotor's RETURN is sent there too
        (otherwise the autopilot's own home, its arming point, is the better one)."""
        self.home = np.array(position, dtype=float)
        self._home_explicit = explicit

    def loiter_radius(self, speed: float) -> float:
        r = self.config.loiter_radius
        return r if r > 0 else 1.5 * self.config.fixed_wing.min_turn_radius(speed)

    def on_ground(self, s: VehicleSnapshot) -> bool:
        """Disarmed multirotor, or near the ground and (almost) still."""
        c = self.config
        if self.vehicle_type is VehicleType.MULTIROTOR and s.armed is False:
            return True
        return float(s.position[2]) - c.ground_altitude < c.landed_height and s.speed() < c.landed_speed

    def drain_events(self) -> list[str]:
        ev, self._events = self._events, []
        return ev

    # -- orders -----------------------------------------------------------------------
    def _speed_of(self, req: OrderRequest) -> float:
        return req.speed if _given(req.speed) and req.speed > 0 else self.envelope.cruise_speed

    def check(self, req: OrderRequest, s: VehicleSnapshot | None) -> str:
        """'' if the order is feasible now, else the reason it is refused."""
        o = req.order
        if self.link_ok is False:
            return (
                "the autopilot link is down (autopilot/status link_ok false"
                + (f": {self.link_detail}" if self.link_detail else "")
                + "): the order cannot reach the autopilot and the vehicle state is stale; retry when the link is back"
            )
        if o is Order.HOLD:
            return ""
        if o is Order.FOLLOW_GUIDANCE:
            return "the vehicle is on the ground: take off first" if s is not None and self.on_ground(s) else ""
        vt = self.vehicle_type
        if vt is None:
            return (
                "the vehicle type is not known yet (no autopilot/status with a known vehicle_model): "
                "retry, or set the vehicle_type parameter"
            )
        if s is None:
            return "no state estimate yet"
        ground = self.on_ground(s)
        fence, env = self.config.geofence, self.envelope
        if o is Order.LAND:
            return ""
        if o is Order.RTL:
            if ground:
                return "the vehicle is on the ground"
            return "" if vt is VehicleType.MULTIROTOR or self.home is not None else "no home position yet"
        if o is Order.TAKEOFF:
            if not _given(req.altitude):
                return "takeoff needs a finite altitude"
            if vt is VehicleType.FIXED_WING and ground and not self.ground_takeoff:
                return (
                    "a fixed wing on the ground cannot take off with this autopilot (it has no runway or "
                    "catapult take-off: the simulator's fixed wings need a launch); launch it, or fly it with "
                    "an ArduPilot / PX4 autopilot"
                )
            return fence.altitude_violation(req.altitude) or fence.point_violation(
                float(s.position[0]), float(s.position[1]), "the take-off position"
            )
        if ground:
            return "the vehicle is on the ground: take off first"
        if _given(req.speed) and req.speed < 0:
            return f"speed {req.speed:g} m/s is negative"
        v = self._speed_of(req)
        if not env.min_speed <= v <= env.max_speed:
            return f"speed {v:g} m/s outside the {vt.replace('_', '-')} envelope [{env.min_speed:g}, {env.max_speed:g}] m/s"
        x, y, z = (float(c) for c in req.position)
        if not (_given(x) and _given(y)):
            return f"{o} needs a finite position (got x={x}, y={y})"
        alt = z if _given(z) else float(s.position[2])
        if o is Order.ORBIT:
            if not (_given(req.radius) and req.radius > 0):
                return f"orbit needs a radius > 0 m (got {req.radius:g})"
            r_min = env.min_turn_radius(v)
            if req.radius < r_min:
                return (
                    f"radius {req.radius:g} m is below the minimum turn radius {r_min:.1f} m "
                    f"(V^2/(g tan(bank)) at {v:g} m/s and {env.max_bank_deg:g} deg bank)"
                )
            return fence.altitude_violation(alt) or fence.circle_violation(x, y, req.radius, "the orbit")
        # goto
        why = fence.altitude_violation(alt) or fence.point_violation(x, y, "the goto point")
        if why:
            return why
        if vt is VehicleType.FIXED_WING:
            r, r_min = self.loiter_radius(v), env.min_turn_radius(v)
            if r < r_min:
                return (
                    f"the loiter radius {r:g} m is below the minimum turn radius {r_min:.1f} m "
                    f"(V^2/(g tan(bank)) at {v:g} m/s and {env.max_bank_deg:g} deg bank)"
                )
            why = fence.circle_violation(x, y, r, "the loiter circle at the goto point")
            if why:
                return why
            dz = alt - float(s.position[2])
            run = max(math.hypot(x - s.position[0], y - s.position[1]) - r, 0.0)
            rate_max = env.max_climb_rate if dz > 0 else env.max_sink_rate
            if abs(dz) > env.altitude_tolerance and (run == 0.0 or abs(dz) * v / run > rate_max):
                need = math.inf if run == 0.0 else abs(dz) * v / run
                return (
                    f"{'climbing' if dz > 0 else 'descending'} {abs(dz):.0f} m over the {run:.0f} m to the loiter "
                    f"circle at {v:g} m/s needs {need:.1f} m/s, above the maximum "
                    f"{'climb' if dz > 0 else 'sink'} rate {rate_max:g} m/s (change altitude with takeoff or orbit first)"
                )
        return fence.path_violation((float(s.position[0]), float(s.position[1])), (x, y))

    def command(self, req: OrderRequest, s: VehicleSnapshot | None) -> tuple[bool, str]:
        """Check and (if feasible) start an order: (accepted, message)."""
        why = self.check(req, s)
        if why:
            return False, why
        o = req.order
        if o is Order.HOLD:
            self._apply_hold()
            msg = "holding" + (
                " (loiter about the current position)" if self.vehicle_type is not VehicleType.MULTIROTOR else ""
            )
        elif o is Order.FOLLOW_GUIDANCE:
            self.command_follow_guidance()
            msg = "following level-2 guidance"
        elif o is Order.LAND:
            self._start(Order.LAND, "landing")
            msg = "landing"
        elif o is Order.RTL:
            assert s is not None
            msg = self._begin_rtl(s, "")
        elif o is Order.TAKEOFF:
            assert s is not None
            msg = self._begin_takeoff(s, req.altitude)
        else:
            assert s is not None
            v = self._speed_of(req)
            x, y, z = (float(c) for c in req.position)
            alt = z if _given(z) else float(s.position[2])
            if o is Order.ORBIT:
                self._start(Order.ORBIT, "joining the orbit")
                self._circle = OrbitOrder((x, y), req.radius, req.clockwise, alt, v)
                msg = (
                    f"orbiting {fmt_point(x, y)} m at {req.radius:g} m {'clockwise' if req.clockwise else 'counter-clockwise'}, "
                    f"{alt:.0f} m, {v:g} m/s"
                )
            else:
                self._start(Order.GOTO, "en route")
                self._target, self._speed = (x, y, alt), v
                if self.vehicle_type is VehicleType.FIXED_WING:
                    self._circle = OrbitOrder((x, y), self.loiter_radius(v), req.clockwise, alt, v)
                msg = f"going to {fmt_point(x, y, alt)} m at {v:g} m/s"
        return True, msg

    def _start(self, order: Order, phase: str) -> None:
        self.order = order
        self._circle = None
        self._target = None
        self._psi_ref = None
        self.phase, self.complete, self.progress = phase, False, ""
        self._events.append(f"{order}: {phase}")

    def _set_phase(self, phase: str, complete: bool = False) -> None:
        if phase != self.phase or complete != self.complete:
            self._events.append(f"{self.order}: {phase}" + (" (complete)" if complete else ""))
        self.phase, self.complete = phase, complete

    def _apply_hold(self) -> None:
        self._start(Order.HOLD, "holding")
        self.complete = True

    def command_hold(self) -> None:
        self._apply_hold()

    def command_follow_guidance(self) -> None:
        self._start(Order.FOLLOW_GUIDANCE, "waiting for guidance")
        self._guidance_seen = False
        self._lost_since = None

    def command_orbit(self, order: OrbitOrder) -> None:
        """Start an orbit without the checks (they are `check`'s job)."""
        self._start(Order.ORBIT, "joining the orbit")
        self._circle = order

    def _begin_takeoff(self, s: VehicleSnapshot, altitude: float) -> str:
        self._start(Order.TAKEOFF, f"climbing to {altitude:g} m")
        x, y = float(s.position[0]), float(s.position[1])
        self._target = (x, y, altitude)
        self._ground_takeoff_active = False
        if self.vehicle_type is VehicleType.FIXED_WING and self.on_ground(s):
            self._ground_takeoff_active = True  # check() allowed it: the autopilot's own take-off
            return f"fixed wing on the ground: the autopilot's take-off to {altitude:g} m, then it loiters there"
        if self.vehicle_type is VehicleType.FIXED_WING:
            self._circle = self._circle_left_of(s, altitude)
            return f"airborne fixed wing: climbing to {altitude:g} m in a loiter"
        return f"taking off to {altitude:g} m at {fmt_point(x, y)} m"

    def _begin_rtl(self, s: VehicleSnapshot, reason: str) -> str:
        self._start(Order.RTL, "returning home")
        if reason:
            self._events.append(f"{reason}: returning home")
        fence = self.config.geofence
        if self.vehicle_type is VehicleType.MULTIROTOR:
            # RETURN's position: home (x, y) if the user gave one, else the autopilot's; z = the return altitude
            # if configured, else NaN (the altitude the return began).
            ret = self.config.return_altitude
            alt = min(max(ret, fence.min_altitude), fence.max_altitude) if _given(ret) else NAN
            hx, hy = (
                (float(self.home[0]), float(self.home[1]))
                if self._home_explicit and self.home is not None
                else (NAN, NAN)
            )
            self._target = (hx, hy, alt)
            where = fmt_point(hx, hy) + " m" if _given(hx) else "the autopilot's home"
            return f"returning to {where}" + (f" at {alt:.0f} m" if _given(alt) else "") + ", then landing"
        home = self.home if self.home is not None else np.asarray(s.position, dtype=float)
        alt = self.config.return_altitude if _given(self.config.return_altitude) else float(s.position[2])
        alt = min(max(alt, fence.min_altitude), fence.max_altitude)
        v = self.envelope.cruise_speed
        self._target, self._speed = (float(home[0]), float(home[1]), alt), v
        self._circle = OrbitOrder((float(home[0]), float(home[1])), self.loiter_radius(v), False, alt, v)
        return f"returning home {fmt_point(home[0], home[1])} m at {alt:.0f} m, then loitering"

    # -- loop ---------------------------------------------------------------------
    def _circle_left_of(self, s: VehicleSnapshot, altitude: float) -> OrbitOrder:
        """A loiter circle whose centre is left of the current course, so the turn starts smoothly (CCW)."""
        c = self.config
        env = c.fixed_wing
        airspeed = c.hold_airspeed if _given(c.hold_airspeed) else s.airspeed
        airspeed = env.clip_speed(airspeed if _given(airspeed) else env.cruise_speed)
        radius = self.loiter_radius(airspeed)
        cx = float(s.position[0]) - radius * math.sin(s.course)
        cy = float(s.position[1]) + radius * math.cos(s.course)
        return OrbitOrder((cx, cy), radius, False, altitude, airspeed)

    def _hold(self, s: VehicleSnapshot, source: str) -> Setpoint:
        if self.vehicle_type is not VehicleType.FIXED_WING:  # multirotor, or not known yet: the autopilot holds
            return _autopilot_mode(SetpointMode.HOLD, source)
        if self._circle is None:
            c, fence = self.config, self.config.geofence
            alt = c.hold_altitude if _given(c.hold_altitude) else float(s.position[2])
            self._circle = self._circle_left_of(s, min(max(alt, fence.min_altitude), fence.max_altitude))
        return self._fly_circle(s, self._circle, source)

    def _fly_circle(self, s: VehicleSnapshot, o: OrbitOrder, source: str) -> Setpoint:
        mr = self.vehicle_type is VehicleType.MULTIROTOR
        k = self.config.multirotor_orbit_gain if mr else self.config.orbit_gain
        chi = orbit_course(s.position, o.center, o.radius, o.clockwise, k)
        d = math.hypot(float(s.position[0]) - o.center[0], float(s.position[1]) - o.center[1])
        fade = max(0.0, 1.0 - abs(d - o.radius) / o.radius)
        ff = (-1.0 if o.clockwise else 1.0) * o.airspeed / o.radius * fade
        if mr:
            vz = self._climb_rate(s, o.altitude)
            v = (o.airspeed * math.cos(chi), o.airspeed * math.sin(chi), vz)
            return Setpoint(chi, ff, NAN, NAN, source, SetpointMode.VELOCITY, velocity=v)
        return Setpoint(course_to_heading(s, chi), ff, o.altitude, o.airspeed, source)

    def _climb_rate(self, s: VehicleSnapshot, altitude: float) -> float:
        env = self.envelope
        return min(
            max(self.config.climb_gain * (altitude - float(s.position[2])), -env.max_sink_rate), env.max_climb_rate
        )

    def _fw_goto(self, s: VehicleSnapshot, o: OrbitOrder, source: str) -> tuple[Setpoint, float]:
        """Straight at the point, then its loiter circle; (setpoint, horizontal distance to the centre)."""
        dx, dy = o.center[0] - float(s.position[0]), o.center[1] - float(s.position[1])
        d = math.hypot(dx, dy)
        if d > self.config.goto_orbit_switch * o.radius:
            return Setpoint(course_to_heading(s, math.atan2(dy, dx)), 0.0, o.altitude, o.airspeed, source), d
        return self._fly_circle(s, o, source), d

    def _at_altitude(self, s: VehicleSnapshot, altitude: float) -> bool:
        return abs(float(s.position[2]) - altitude) <= self.envelope.altitude_tolerance

    def update(self, s: VehicleSnapshot, guidance: Guidance | None) -> Setpoint:
        """One control tick."""
        dt = 0.0 if self._last_t is None else max(0.0, s.t - self._last_t)
        self._last_t = s.t
        o = self.order
        if o is Order.FOLLOW_GUIDANCE:
            return self._follow(s, guidance, dt)
        self._psi_ref = None
        mr = self.vehicle_type is VehicleType.MULTIROTOR
        env = self.envelope
        if o is Order.HOLD:
            return self._hold(s, "hold")
        if o is Order.LAND or (o is Order.RTL and mr):
            landed = self.on_ground(s)
            if landed:
                self._set_phase("landed" if o is Order.LAND else "landed (home)", complete=True)
            self.progress = f"{float(s.position[2]) - self.config.ground_altitude:.1f} m above the ground"
            if o is Order.LAND:
                return _autopilot_mode(SetpointMode.LAND, "land")
            pos = self._target if self._target is not None and any(_given(c) for c in self._target) else None
            return _autopilot_mode(SetpointMode.RETURN, "rtl", pos)
        if o is Order.TAKEOFF:
            assert self._target is not None
            alt = self._target[2]
            if self._at_altitude(s, alt):
                self._set_phase(f"at {alt:g} m" + ("" if mr else ", loitering"), complete=True)
            self.progress = f"{alt - float(s.position[2]):.1f} m to climb"
            if mr or self._ground_takeoff_active:
                return _autopilot_mode(SetpointMode.TAKEOFF, "takeoff", self._target)
            assert self._circle is not None
            return self._fly_circle(s, self._circle, "takeoff")
        if o is Order.ORBIT:
            c = self._circle
            assert c is not None
            d = math.hypot(float(s.position[0]) - c.center[0], float(s.position[1]) - c.center[1])
            if abs(d - c.radius) <= env.arrival_tolerance and self._at_altitude(s, c.altitude):
                self._set_phase("on the orbit", complete=True)
            self.progress = f"{d - c.radius:+.0f} m from the circle"
            return self._fly_circle(s, c, "orbit")
        # goto, and the fixed wing's rtl (a goto home)
        assert self._target is not None
        x, y, alt = self._target
        if mr:
            dist = float(np.linalg.norm(np.array([x, y, alt]) - s.position))
            if dist <= env.arrival_tolerance:
                self._set_phase("arrived, hovering", complete=True)
            self.progress = f"{dist:.0f} m to go"
            return Setpoint(NAN, NAN, NAN, self._speed, "goto", SetpointMode.POSITION, (x, y, alt))
        assert self._circle is not None
        sp, d = self._fw_goto(s, self._circle, str(o))
        if d <= self._circle.radius + env.arrival_tolerance and self._at_altitude(s, alt):
            where = "home" if o is Order.RTL else "arrived"
            self._set_phase(f"{where}, loitering at {self._circle.radius:.0f} m", complete=True)
        self.progress = f"{max(d - self._circle.radius, 0.0):.0f} m to the loiter circle"
        return sp

    def _follow(self, s: VehicleSnapshot, guidance: Guidance | None, dt: float) -> Setpoint:
        c = self.config
        fresh = guidance is not None and (s.t - guidance.t) <= c.guidance_timeout
        if fresh:
            assert guidance is not None
            if self._lost_since is not None:
                self._events.append(f"guidance back after {s.t - self._lost_since:.1f} s of hold")
            self._guidance_seen, self._lost_since = True, None
            self._circle = None  # a later hold starts from where the vehicle is then
            self._set_phase("following guidance")
            self.progress = ""
            return self._guidance_setpoint(s, guidance, dt)
        self._psi_ref = None
        if self._guidance_seen:
            if self._lost_since is None:
                self._lost_since = s.t
                self._set_phase("guidance lost: holding")
                self._events.append(f"no guidance/command for more than {c.guidance_timeout:g} s: holding")
            held = s.t - self._lost_since
            if c.guidance_loss_return > 0 and held >= c.guidance_loss_return:
                self._begin_rtl(s, f"guidance lost for {held:.1f} s")
                return self.update(s, None)
            self.progress = f"held {held:.0f} s" + (
                f" of {c.guidance_loss_return:g} s before returning" if c.guidance_loss_return > 0 else ""
            )
        else:
            self._set_phase("waiting for guidance")
        return self._hold(s, "hold")

    def _guidance_setpoint(self, s: VehicleSnapshot, g: Guidance, dt: float) -> Setpoint:
        env, fence = self.envelope, self.config.geofence
        mr = self.vehicle_type is VehicleType.MULTIROTOR
        alt_cmd = g.altitude if _given(g.altitude) else float(s.position[2])
        alt = min(max(alt_cmd, fence.min_altitude), fence.max_altitude)
        v_now = s.velocity if s.velocity is not None else np.zeros(3)
        if mr and (g.velocity is not None or g.acceleration is not None):
            if g.velocity is not None:
                v = np.array(g.velocity, dtype=float)
            else:
                v = v_now + self.config.speed_lead * np.array(g.acceleration, dtype=float)
            vh = math.hypot(v[0], v[1])
            k = min(1.0, env.max_speed / vh) if vh > 0 else 1.0
            vz = float(v[2]) if g.velocity is not None and _given(float(v[2])) else self._climb_rate(s, alt)
            vz = min(max(vz, -env.max_sink_rate), env.max_climb_rate)
            return Setpoint(NAN, NAN, NAN, NAN, "guidance", SetpointMode.VELOCITY, velocity=(v[0] * k, v[1] * k, vz))
        if g.velocity is not None:  # fixed wing: the velocity's course at its speed
            vx, vy = float(g.velocity[0]), float(g.velocity[1])
            return Setpoint(math.atan2(vy, vx), 0.0, alt, env.clip_speed(math.hypot(vx, vy)), "guidance")
        airspeed_cmd = g.airspeed
        if not _given(airspeed_cmd):
            airspeed_cmd = s.airspeed if _given(s.airspeed) else env.cruise_speed
        if _given(g.heading):
            return Setpoint(wrap_pi(g.heading), 0.0, alt, env.clip_speed(airspeed_cmd), "guidance")
        omega_cmd = g.heading_rate
        if g.acceleration is not None and s.velocity is not None:
            omega_cmd, dv = acceleration_to_turn(s.velocity, g.acceleration, self.config.speed_lead)
            airspeed_cmd = s.airspeed + dv
        airspeed = env.clip_speed(airspeed_cmd)
        w_max = env.max_turn_rate(airspeed)
        omega = min(max(omega_cmd, -w_max), w_max)
        if self._psi_ref is None or abs(wrap_pi(self._psi_ref - s.yaw)) > self.config.max_heading_lead:
            self._psi_ref = s.yaw
        self._psi_ref = wrap_pi(self._psi_ref + omega * dt)
        return Setpoint(self._psi_ref, omega, alt, airspeed, "guidance")
