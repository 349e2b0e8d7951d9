"""Fault detection and identification from residuals (pure Python, no rclpy).

Residuals between expected and observed behaviour, each with a threshold and a
confirmation time so that sensor noise does not raise alarms:

- engine out: the specific energy e = V^2/2 + g h changes at the specific excess
  power (T - D) V / m. With the propeller model T = 1/2 rho S_prop (k^2 u^2 - V^2)
  and the drag polar D = q S CD0 + K (n W)^2 / (q S), that is
      de/dt = a u^2 V + b V^3 + c n^2 / V        (n = 1 / cos(roll), u = throttle)
  with three airframe coefficients (the Zagi MAV's, identified by least squares
  over a 600-s manoeuvring flight: scripts/experiments/fdi_identify.py). The
  residual is the observed energy rate minus that model, low-passed; an engine
  out removes the thrust term at once, r ~ -a u^2 V (-22 W/kg at cruise
  throttle, -70 at full throttle, where the autopilot goes within two seconds).
  Below `engine_residual` for `engine_confirm` seconds it is an engine failure.
  Abrupt manoeuvres (a yaw-rate, altitude and speed step at once) dip the
  filtered residual to -35 W/kg for well under the confirmation time;
- autopilot heartbeat loss: no autopilot/status for `heartbeat_timeout` seconds;
- GPS loss: the estimate says its position is dead-reckoned (gps_valid false),
  flagged at the next check; or no state estimate at all for `gps_timeout`
  seconds (kept long: under a loaded lockstep run estimates can lag the clock
  by most of a second, which must not read as a fault);
- stuck control surface (lateral: an aileron / elevon that no longer answers):
  the bank residual between the roll the vehicle flies and a reference model of
  the baseline autopilot's heading loop driven by the setpoint being flown
  (HEADING_ALT_SPEED: heading psi_sp and yaw-rate feed-forward w_ff),
      phi_cmd = clip(atan(V w_ff / g) + heading_gain * wrap(psi_sp - psi), +-max_bank)
  (the coordinated-turn feed-forward plus the proportional heading term of
  uav_sim_bridge's fixed-wing autopilot, models/fixed_wing_autopilot.py), lagged
  by `surface_lag` (the roll loop), residual = roll - model low-passed over
  `surface_tau`. A turn rate cannot serve here: the Zagi's adverse yaw makes
  the yaw rate lag the bank by a second and more in roll reversals. Above
  `surface_residual` (or a bank beyond max_bank + `surface_bank_margin`,
  which the autopilot never commands) for `surface_confirm` seconds it is a
  stuck surface. Only evaluated for a fixed wing, while HEADING_ALT_SPEED
  setpoints arrive (other modes - hold, return, land - are flown by the
  autopilot's own guidance) and within `surface_altitude_band` of the commanded
  altitude (a climb or descent busies the elevons, which then roll slower);
  latched until the loop is seen following its commands again;
- GPS bias (a jump of the receiver's error): the GPS-based position estimate
  minus the position dead-reckoned from the estimate's own velocity since the
  first sample, d = p - integral(v dt), is the receiver's error (plus a slow
  INS drift); its short-term mean (`gps_bias_tau`) minus its long-term mean
  (`gps_bias_baseline_tau`, frozen while a bias is flagged) is the residual,
  horizontal, m. Above `gps_bias_threshold` for `gps_bias_confirm` s it is a bias;
- comm loss: nothing heard from any neighbour (the newest entry of the
  communication agent's NeighborTable, by its age) for `comm_timeout` seconds,
  once at least one neighbour had been heard (a lone vehicle has no link to lose).

Isolation: the energy model holds inside the bank envelope only, so engine out
is not evaluated while the bank is beyond max_bank + surface_bank_margin or a
stuck surface is active (a stuck aileron rolling the aircraft into a descending
spiral would otherwise read as an engine failure).
Inputs with NaN or inf are rejected with a reason (and counted), never used.
Each fault is reported once when detected and once when it clears.

Trust in the evidence (a starved process must not read as a failed vehicle: on a
loaded machine, engine-out blips of 0.2-0.6 s removed three of five healthy
vehicles for good). Evidence for engine out, stuck surface and GPS bias is only
accumulated while the detector's inputs are fresh and its own loop is on time:
- the newest state is at most `input_max_age` old and the newest autopilot status
  at most `status_max_age` (at the check's time);
- consecutive states are at most `max_input_gap` apart (a gap restarts the
  filters: the energy rate across a gap is not a measurement);
- the check runs within `loop_late_factor` x its period of the previous one in
  the node's clock, and within `loop_wall_late` s of wall time (`check(now, wall)`).
Any violation makes the detector *degraded* for `settle` s: the persistence
count pauses (what is seen then is neither evidence nor its absence), and a late
loop also defers the timeouts (GPS, heartbeat, comm) - silence seen by a late
loop is the loop's, not the link's. A fault needs `*_confirm` s of symptom in
*trusted* time, with at least `min_state_rate` states per trusted second
(confirmation of a sticky fault such as engine out). An engine-out alarm whose energy balance has been
normal again for `engine_retract_time` s (fresh inputs, airspeed above 5 m/s,
throttle above 0.2) is *retracted*: a Detection with ``retracted`` set, which
FDI reports as a clearing that requests a re-plan (level 3 re-admits the vehicle
even though engine out is sticky). `degraded_reason` says why, for /diagnostics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# FaultReport.FAULT_* codes
ENGINE_OUT, SURFACE_STUCK, GPS_LOSS, GPS_BIAS, COMM_LOSS, HEARTBEAT_LOSS = 1, 2, 3, 4, 6, 7
#: detector names (parameter suffixes, diagnostics names), in report order
FAULT_NAMES = {
    ENGINE_OUT: "engine_out",
    SURFACE_STUCK: "surface_stuck",
    GPS_LOSS: "gps_loss",
    GPS_BIAS: "gps_bias",
    COMM_LOSS: "comm_loss",
    HEARTBEAT_LOSS: "heartbeat_loss",
}
HEADING_ALT_SPEED = 1  # AutopilotSetpoint.MODE_HEADING_ALT_SPEED
OVER_BANK_HOLD = 2.0  # s an excursion beyond the bank envelope counts as evidence of a stuck surface
G = 9.80665


def wrap_pi(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def _finite(*xs: float) -> bool:
    return all(math.isfinite(x) for x in xs)


@dataclass(frozen=True)
class FdiConfig:
    thrust_power: float = 4.51  # a, W/kg per (throttle^2 m/s): 1/2 rho S_prop k_motor^2 / m
    speed_power: float = -0.0094  # b, W/kg per (m/s)^3: parasitic drag and windmilling propeller
    load_power: float = 144.0  # c, W/kg per (load factor^2 / (m/s)): induced-drag term as identified
    engine_residual: float = -15.0  # W/kg, threshold of the energy residual
    engine_confirm: float = 0.8  # s the residual must persist (manoeuvre transients last < 0.8 s)
    energy_tau: float = 0.15  # s, low-pass time constant of the energy rate and residual
    heartbeat_timeout: float = 2.5  # s without autopilot status
    gps_timeout: float = 2.0  # s without any state estimate (gps_valid false is flagged at once)
    # stuck surface
    max_bank: float = math.radians(30.0)  # rad, the baseline autopilot's bank limit
    heading_gain: float = 0.6  # rad of bank per rad of heading error of the autopilot's heading loop
    surface_lag: float = 0.6  # s, lag of the bank behind the heading loop's command
    surface_tau: float = 1.0  # s, low-pass of the bank residual
    surface_residual: float = math.radians(15.0)  # rad, threshold of the filtered bank residual
    surface_bank_margin: float = math.radians(20.0)  # rad beyond max_bank that no autopilot command explains
    surface_confirm: float = 3.0  # s the residual must persist (a roll reversal at low speed lags up to ~2 s)
    surface_altitude_band: float = 10.0  # m: evaluated only this close to the commanded altitude (elevons free)
    # GPS bias
    gps_bias_threshold: float = 8.0  # m, horizontal step of the GPS error
    gps_bias_tau: float = 0.3  # s, short-term mean of the GPS-minus-dead-reckoning difference
    gps_bias_baseline_tau: float = 30.0  # s, long-term mean (the receiver's usual error)
    gps_bias_confirm: float = 0.3  # s the step must persist
    # comm
    comm_timeout: float = 3.0  # s without hearing any neighbour
    # trust in the evidence (module docstring)
    input_max_age: float = 1.0  # s, newest state at most this old at a check
    status_max_age: float = 1.5  # s, newest autopilot status at most this old (5 Hz nominal)
    max_input_gap: float = 0.5  # s between consecutive states
    loop_period: float = 0.1  # s, the check period (the node's rate)
    loop_late_factor: float = 5.0  # a check later than this many periods (ROS time) after the last one: degraded
    loop_wall_late: float = 1.0  # s of wall time between checks that is a stalled process (lockstep: sim time waits)
    settle: float = 0.5  # s degraded after any violation
    min_state_rate: float = 5.0  # Hz of states within a persistence window
    engine_retract_time: float = 5.0  # s of a normal energy balance that retract an engine-out alarm

    def validate(self) -> None:
        for name in (
            "engine_confirm", "energy_tau", "heartbeat_timeout", "gps_timeout", "surface_lag", "surface_tau",
            "surface_confirm", "gps_bias_tau", "gps_bias_baseline_tau", "gps_bias_confirm", "comm_timeout",
            "input_max_age", "status_max_age", "max_input_gap", "loop_period", "settle", "engine_retract_time",
            "loop_wall_late",
        ):  # fmt: skip
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0 s, got {v}")
        for name, unit in (
            ("heading_gain", "rad/rad"), ("surface_residual", "rad"), ("gps_bias_threshold", "m"),
            ("surface_bank_margin", "rad"), ("surface_altitude_band", "m"),
        ):  # fmt: skip
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0 {unit}, got {v}")
        if not (math.isfinite(self.max_bank) and 0 < self.max_bank < math.pi / 2):
            raise ValueError(f"max_bank must be in (0, pi/2) rad, got {self.max_bank}")
        if self.gps_bias_baseline_tau <= 3 * self.gps_bias_tau:
            raise ValueError(
                f"gps_bias_baseline_tau ({self.gps_bias_baseline_tau} s) must be well above gps_bias_tau "
                f"({self.gps_bias_tau} s): more than 3 times"
            )
        for name in ("thrust_power", "speed_power", "load_power"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be a finite number, got {getattr(self, name)}")
        if self.thrust_power <= 0:
            raise ValueError(
                f"thrust_power must be > 0 W/kg (no thrust, no engine to monitor), got {self.thrust_power}"
            )
        if not (math.isfinite(self.engine_residual) and self.engine_residual < 0):
            raise ValueError(f"engine_residual must be a negative number of W/kg, got {self.engine_residual}")
        if not (math.isfinite(self.loop_late_factor) and self.loop_late_factor > 1.0):
            raise ValueError(f"loop_late_factor must be a finite number > 1, got {self.loop_late_factor}")
        if not (math.isfinite(self.min_state_rate) and self.min_state_rate >= 0.0):
            raise ValueError(f"min_state_rate must be a finite number >= 0 Hz, got {self.min_state_rate}")


@dataclass(frozen=True)
class Detection:
    fault: int  # FaultReport.FAULT_*
    active: bool  # False: the fault cleared
    t: float  # s, detection (or clearing) time
    onset: float  # s, estimated onset
    residual: float
    threshold: float
    description: str
    retracted: bool = False  # a clearing that withdraws a false alarm (re-admit the vehicle, even for a sticky fault)


class SurfaceResidual:
    """Bank residual of the lateral control loop (module docstring: stuck control surface)."""

    def __init__(self, cfg: FdiConfig) -> None:
        self.cfg = cfg
        self.setpoint: tuple[float, float, float, float] | None = (
            None  # (t, yaw, yaw_rate, altitude), HEADING_ALT_SPEED
        )
        self._t: float | None = None
        self._model = 0.0  # rad, the bank the autopilot would have reached (right wing down positive)
        self.residual = 0.0  # rad, bank flown minus model, filtered
        self.roll = 0.0
        self.evaluated = False  # the last state was in a monitored mode
        self.enabled = False  # a fixed wing (AutopilotStatus.vehicle_model): set by FaultDetector.on_status
        self._over_bank_t = -math.inf  # last time the bank was beyond the envelope

    def on_setpoint(self, t: float, mode: int, yaw: float, yaw_rate: float, altitude: float = math.nan) -> None:
        if mode == HEADING_ALT_SPEED and _finite(t, yaw):
            self.setpoint = (t, yaw, yaw_rate if math.isfinite(yaw_rate) else 0.0, altitude)
        else:
            self.setpoint = None  # not a mode the reference model describes

    def bank_command(self, yaw: float, v: float) -> float:
        """The heading loop's bank command for the current setpoint, rad, right wing down positive (REP 103 roll)."""
        c, sp = self.cfg, self.setpoint
        assert sp is not None
        ccw = math.atan(v * sp[2] / G) + c.heading_gain * wrap_pi(sp[1] - yaw)  # a CCW turn banks left
        return -min(max(ccw, -c.max_bank), c.max_bank)

    def on_state(self, t: float, yaw: float, roll: float, v: float, z: float = math.nan) -> None:
        c = self.cfg
        self.roll = roll
        if abs(roll) > c.max_bank + c.surface_bank_margin:
            self._over_bank_t = t
        dt = t - self._t if self._t is not None else 0.0
        self._t = t if self._t is None else max(self._t, t)
        sp = self.setpoint
        climbing = (
            math.isfinite(sp[3]) and math.isfinite(z) and abs(sp[3] - z) > c.surface_altitude_band if sp else False
        )
        if not self.enabled or sp is None or t - sp[0] > 1.0 or not v > 3.0 or dt <= 0.0 or climbing:
            self.evaluated = False
            return
        if not self.evaluated:  # (re-)entering the monitored mode: start from what is flown
            self._model, self.residual = roll, 0.0
            self.evaluated = True
            return
        self._model += (1.0 - math.exp(-dt / c.surface_lag)) * (self.bank_command(yaw, v) - self._model)
        self.residual += (1.0 - math.exp(-dt / c.surface_tau)) * (roll - self._model - self.residual)

    @property
    def over_bank(self) -> bool:
        """Beyond the bank envelope now or within the last OVER_BANK_HOLD s (an aircraft rolling over and over
        passes through the envelope on every turn: that must not restart the confirmation)."""
        return self._t is not None and self._t - self._over_bank_t <= OVER_BANK_HOLD

    @property
    def bad(self) -> bool:
        return (self.evaluated and abs(self.residual) > self.cfg.surface_residual) or self.over_bank


class GpsBiasResidual:
    """Step of the GPS error: position minus dead reckoning, short vs long mean (module docstring)."""

    def __init__(self, cfg: FdiConfig) -> None:
        self.cfg = cfg
        self._t: float | None = None
        self._dr: np.ndarray | None = None  # dead-reckoned position
        self._v: np.ndarray | None = None
        self._short = np.zeros(2)
        self._base = np.zeros(2)
        self.frozen = False  # the baseline is held while a bias is flagged

    def on_state(self, t: float, position: np.ndarray, velocity: np.ndarray) -> None:
        if self._t is None or self._dr is None or self._v is None:
            self._t, self._dr, self._v = t, position.copy(), velocity.copy()
            return
        dt = t - self._t
        if dt <= 0.0:
            return
        self._dr = self._dr + 0.5 * (self._v + velocity) * dt
        self._t, self._v = t, velocity.copy()
        d = (position - self._dr)[:2]
        self._short += (1.0 - math.exp(-dt / self.cfg.gps_bias_tau)) * (d - self._short)
        if not self.frozen:
            self._base += (1.0 - math.exp(-dt / self.cfg.gps_bias_baseline_tau)) * (self._short - self._base)

    @property
    def residual(self) -> float:
        """m, horizontal step of the GPS error."""
        return float(np.hypot(*(self._short - self._base)))

    @property
    def step(self) -> np.ndarray:
        return self._short - self._base


class FaultDetector:
    """Residual-based FDI for one vehicle."""

    def __init__(self, config: FdiConfig = FdiConfig()) -> None:
        config.validate()
        self.cfg = config
        self.active: dict[int, Detection] = {}
        self._state_t: float | None = None
        self._gps_valid = True
        self._status_t: float | None = None
        self._throttle: float | None = None
        # The energy model is a fixed wing's (thrust power per throttle^2 at airspeed V): a hovering multirotor
        # violates it all the time. Off once AutopilotStatus names a model that is not a fixed wing.
        self.engine_model_applies = True
        self._prev: tuple[float, float] | None = None  # (t, airspeed)
        self._edot = 0.0  # W/kg, observed energy rate, filtered
        self._residual = 0.0  # W/kg, observed minus modelled energy rate, filtered
        self._since: dict[int, float | None] = {ENGINE_OUT: None, SURFACE_STUCK: None, GPS_BIAS: None}
        self.surface = SurfaceResidual(config)
        self.gps_bias = GpsBiasResidual(config)
        self._heard_t: float | None = None  # newest time any neighbour was heard
        self.rejected: dict[str, int] = {}
        self.last_rejection = ""
        # trust in the evidence (module docstring)
        self._degraded_until = -math.inf
        self._loop_degraded_until = -math.inf
        self.degraded_reason = ""
        self.degraded_events = 0
        self._last_check: tuple[float, float | None] | None = None  # (now, wall) of the previous check
        self._state_times: list[float] = []  # state stamps of the last persistence window (sample-rate check)
        self._retract_since: float | None = None
        self._acc: dict[int, float] = {ENGINE_OUT: 0.0, SURFACE_STUCK: 0.0, GPS_BIAS: 0.0}  # trusted s of evidence
        self._prev_evidence: dict[int, tuple[float, bool]] = {}
        self._engine_alarm = False  # an engine-out alarm was raised and not retracted

    def _reject(self, source: str, why: str) -> str:
        self.rejected[source] = self.rejected.get(source, 0) + 1
        self.last_rejection = f"{source}: {why}"
        return self.last_rejection

    def expected_energy_rate(self, airspeed: float, throttle: float, roll: float) -> float:
        """The energy-balance model de/dt = a u^2 V + b V^3 + c n^2 / V (u = throttle), W/kg."""
        c, v = self.cfg, max(airspeed, 1.0)
        n2 = 1.0 / max(math.cos(roll), 0.2) ** 2
        return c.thrust_power * throttle**2 * v + c.speed_power * v**3 + c.load_power * n2 / v

    def on_state(
        self,
        t: float,
        airspeed: float,
        climb_rate: float,
        gps_valid: bool = True,
        roll: float = 0.0,
        *,
        yaw: float = math.nan,
        position: tuple[float, float, float] | None = None,
        velocity: tuple[float, float, float] | None = None,
    ) -> str:
        """One state estimate: airspeed (m/s), climb rate (m/s, up), roll (rad, REP 103: right wing down
        positive), yaw (rad, ENU; NaN: no stuck-surface check), position (m) and velocity (m/s) ENU (None: no
        GPS-bias check). '' if used, else why it was rejected."""
        if not _finite(t, airspeed, climb_rate, roll):
            return self._reject("state", f"non-finite t/airspeed/climb/roll ({t}, {airspeed}, {climb_rate}, {roll})")
        if airspeed < 0.0:
            return self._reject("state", f"negative airspeed {airspeed} m/s")
        pv = None
        if position is not None and velocity is not None:
            pv = np.asarray(position, dtype=float), np.asarray(velocity, dtype=float)
            if not (np.all(np.isfinite(pv[0])) and np.all(np.isfinite(pv[1]))):
                return self._reject("state", "non-finite position or velocity")
        if self._prev is not None and t - self._prev[0] > self.cfg.max_input_gap:
            self._degrade(t, f"state gap of {t - self._prev[0]:.2f} s (max {self.cfg.max_input_gap:g} s)")
            self._prev = None  # the energy rate across a gap is not a measurement: restart the derivative
        if self._prev is not None and t > self._prev[0]:
            dt = t - self._prev[0]
            edot = airspeed * (airspeed - self._prev[1]) / dt + G * climb_rate
            a = dt / (self.cfg.energy_tau + dt)
            self._edot += a * (edot - self._edot)
            if self._throttle is not None:
                r = edot - self.expected_energy_rate(airspeed, self._throttle, roll)
                self._residual += a * (r - self._residual)
        self._prev = (t, airspeed)
        self._state_t = t if self._state_t is None else max(self._state_t, t)
        self._state_times.append(t)
        if len(self._state_times) > 4096:
            del self._state_times[:2048]
        self._gps_valid = gps_valid
        if math.isfinite(yaw):
            self.surface.on_state(t, yaw, roll, airspeed, float(pv[0][2]) if pv is not None else math.nan)
        if pv is not None:
            self.gps_bias.on_state(t, *pv)
        return ""

    def on_status(self, t: float, throttle: float, fixed_wing: bool | None = None) -> str:
        """Autopilot status: throttle [0, 1]; fixed_wing (from the vehicle model; None: unknown) enables the
        stuck-surface check, whose reference model is a fixed wing's heading loop, and the engine-out check, whose
        energy model is a fixed wing's."""
        if not math.isfinite(t):
            return self._reject("status", f"non-finite stamp {t}")
        if fixed_wing is not None:
            self.surface.enabled = fixed_wing
            self.engine_model_applies = fixed_wing
        self._status_t = t
        if math.isfinite(throttle):
            self._throttle = min(max(throttle, 0.0), 1.0)
        return ""

    def on_setpoint(self, t: float, mode: int, yaw: float, yaw_rate: float, altitude: float = math.nan) -> str:
        """The autopilot setpoint being sent (AutopilotSetpoint: mode, yaw rad ENU, yaw_rate rad/s, altitude m)."""
        if not math.isfinite(t):
            return self._reject("setpoint", f"non-finite stamp {t}")
        if mode == HEADING_ALT_SPEED and not math.isfinite(yaw):
            self.surface.on_setpoint(t, -1, yaw, yaw_rate)
            return self._reject("setpoint", f"HEADING_ALT_SPEED setpoint with yaw {yaw}")
        self.surface.on_setpoint(t, mode, yaw, yaw_rate, altitude)
        return ""

    def on_neighbors(self, t: float, ages: list[float]) -> str:
        """One neighbour table at time t: the age (s) of each entry's newest broadcast."""
        if not math.isfinite(t):
            return self._reject("neighbors", f"non-finite stamp {t}")
        good = [a for a in ages if math.isfinite(a) and a >= 0.0]
        if len(good) < len(ages):
            self._reject("neighbors", f"{len(ages) - len(good)} entries with a non-finite or negative age")
        if good:
            heard = t - min(good)
            self._heard_t = heard if self._heard_t is None else max(self._heard_t, heard)
        return ""

    @property
    def energy_rate(self) -> float:
        return self._edot

    @property
    def energy_residual(self) -> float:
        """Observed minus modelled energy rate, W/kg, filtered (about 0 with a working engine; 0 before any status)."""
        return self._residual

    def _set(
        self, fault: int, on: bool, now: float, onset: float, residual: float, threshold: float, text: str
    ) -> list[Detection]:
        if on and fault not in self.active:
            d = Detection(fault, True, now, onset, residual, threshold, text)
            self.active[fault] = d
            return [d]
        if not on and fault in self.active:
            del self.active[fault]
            return [Detection(fault, False, now, onset, residual, threshold, f"cleared: {text}")]
        return []

    def residuals(self, now: float) -> dict[int, tuple[float, float, bool, str]]:
        """Per detector: (residual, threshold, evaluated, unit) at time `now` (for diagnostics)."""
        c = self.cfg
        hb = now - self._status_t if self._status_t is not None else math.nan
        st = now - self._state_t if self._state_t is not None else math.nan
        cm = now - self._heard_t if self._heard_t is not None else math.nan
        return {
            ENGINE_OUT: (
                self._residual,
                c.engine_residual,
                self._throttle is not None and self.engine_model_applies,
                "W/kg",
            ),
            SURFACE_STUCK: (self.surface.residual, c.surface_residual, self.surface.evaluated, "rad"),
            GPS_LOSS: (st, c.gps_timeout, self._state_t is not None, "s"),
            GPS_BIAS: (self.gps_bias.residual, c.gps_bias_threshold, self.gps_bias._t is not None, "m"),
            COMM_LOSS: (cm, c.comm_timeout, self._heard_t is not None, "s"),
            HEARTBEAT_LOSS: (hb, c.heartbeat_timeout, self._status_t is not None, "s"),
        }

    def _degrade(self, t: float, why: str, loop: bool = False) -> None:
        """Evidence is not trusted until t + settle: persistence restarts (module docstring). A late loop
        (`loop`) also defers the timeouts; stale or gapped inputs only stop the residual detectors."""
        if t + self.cfg.settle > self._degraded_until:
            self._degraded_until = t + self.cfg.settle
        if loop and t + self.cfg.settle > self._loop_degraded_until:
            self._loop_degraded_until = t + self.cfg.settle
        self.degraded_reason = why
        self.degraded_events += 1
        self._retract_since = None

    def degraded(self, now: float) -> bool:
        return now < self._degraded_until

    def _trust(self, now: float, wall: float | None) -> bool:
        """Check inputs' freshness and the loop's timing at this check; False while degraded."""
        c = self.cfg
        late = c.loop_late_factor * c.loop_period
        if self._last_check is not None:
            t0, w0 = self._last_check
            if now - t0 > late:
                self._degrade(
                    now, f"FDI loop late: {now - t0:.2f} s since the last check (period {c.loop_period:g} s)", loop=True
                )
            elif wall is not None and w0 is not None and wall - w0 > c.loop_wall_late:
                self._degrade(now, f"FDI loop late: {wall - w0:.2f} s of wall time since the last check", loop=True)
        self._last_check = (now, wall)
        if self._state_t is not None and now - self._state_t > c.input_max_age:
            self._degrade(now, f"state {now - self._state_t:.2f} s old (max {c.input_max_age:g} s)")
        elif self._status_t is not None and now - self._status_t > c.status_max_age:
            self._degrade(now, f"autopilot status {now - self._status_t:.2f} s old (max {c.status_max_age:g} s)")
        return not self.degraded(now)

    def _evidence(
        self, fault: int, bad: bool, trusted: bool, t: float, now: float, confirm: float
    ) -> tuple[bool, float]:
        """(confirmed, onset): `bad` for `confirm` s of *trusted* time since the onset. Degraded checks pause the
        count (neither evidence nor its absence: a burst after a stall is not a measurement); a trusted check
        without the symptom ends it. The window must also hold min_state_rate states per trusted second."""
        prev = self._prev_evidence.get(fault)
        counting = False
        if trusted and bad:
            if self._since[fault] is None:
                self._since[fault], self._acc[fault] = t, 0.0
            elif prev is not None and prev[1]:
                self._acc[fault] += now - prev[0]
            counting = True
        elif trusted:
            self._since[fault], self._acc[fault] = None, 0.0
        self._prev_evidence[fault] = (now, counting)
        since = self._since[fault]
        if since is None:
            return False, now
        acc = self._acc[fault]
        n = sum(1 for x in self._state_times if since <= x <= now)
        dense = self.cfg.min_state_rate <= 0.0 or n >= self.cfg.min_state_rate * acc * 0.999
        return acc >= confirm - 1e-9 and dense, since

    def check(self, now: float, wall: float | None = None) -> list[Detection]:
        """New detections and clearings at time `now` (ROS time of the check; `wall`: monotonic wall time)."""
        c, out = self.cfg, []
        trusted = self._trust(now, wall)
        # engine: energy falling at full throttle (not evaluated outside the bank envelope: see isolation)
        if self._state_t is not None and self._throttle is not None and self.engine_model_applies:
            r = self.energy_residual
            lateral = self.surface.over_bank or SURFACE_STUCK in self.active  # outside the model's envelope
            bad = r < c.engine_residual and not lateral
            confirmed, onset = self._evidence(ENGINE_OUT, bad, trusted, self._state_t, now, c.engine_confirm)
            recovered = r > 0.5 * c.engine_residual
            if confirmed or (ENGINE_OUT in self.active and recovered and trusted):
                out += self._set(
                    ENGINE_OUT, confirmed, now, onset, r, c.engine_residual,
                    f"energy residual {r:.1f} W/kg < {c.engine_residual:g} W/kg (energy rate {self._edot:.1f} W/kg at throttle {self._throttle:.2f})",
                )  # fmt: skip
            if ENGINE_OUT in self.active:
                self._engine_alarm = True
                self._retract_since = None
            elif self._engine_alarm:  # cleared: retract the alarm once the energy balance stays normal
                normal = (
                    trusted and recovered and self._prev is not None and self._prev[1] > 5.0 and self._throttle > 0.2
                )
                if not normal:
                    self._retract_since = None
                elif self._retract_since is None:
                    self._retract_since = now
                elif now - self._retract_since >= c.engine_retract_time:
                    self._engine_alarm, self._retract_since = False, None
                    out.append(
                        Detection(
                            ENGINE_OUT, False, now, now, r, c.engine_residual,
                            f"false alarm retracted: energy balance normal for {c.engine_retract_time:g} s "
                            f"(residual {r:.1f} W/kg, throttle {self._throttle:.2f})",
                            retracted=True,
                        )
                    )  # fmt: skip
        # stuck surface: the turn rate does not follow the heading loop's reference
        if self._state_t is not None:
            sr = self.surface
            confirmed, onset = self._evidence(SURFACE_STUCK, sr.bad, trusted, self._state_t, now, c.surface_confirm)
            # latched until the loop is seen working again (not merely unmonitored)
            recovered = sr.evaluated and abs(sr.residual) < 0.5 * c.surface_residual and not sr.over_bank
            if confirmed or (SURFACE_STUCK in self.active and recovered):
                out += self._set(
                    SURFACE_STUCK, confirmed, now, onset, sr.residual, c.surface_residual,
                    f"bank residual {math.degrees(sr.residual):+.1f} deg (threshold {math.degrees(c.surface_residual):.0f} deg), "
                    f"bank {math.degrees(sr.roll):+.0f} deg (limit {math.degrees(c.max_bank):.0f} deg)",
                )  # fmt: skip
        # GPS bias: a step of the receiver's error
        if self._state_t is not None:
            gb = self.gps_bias
            r = gb.residual
            bad = r > c.gps_bias_threshold
            confirmed, onset = self._evidence(GPS_BIAS, bad, trusted, self._state_t, now, c.gps_bias_confirm)
            if confirmed or (GPS_BIAS in self.active and r < 0.5 * c.gps_bias_threshold):
                e, n = (float(x) for x in gb.step)
                out += self._set(
                    GPS_BIAS, confirmed, now, onset, r, c.gps_bias_threshold,
                    f"GPS error stepped by {r:.1f} m (east {e:+.1f}, north {n:+.1f}; threshold {c.gps_bias_threshold:g} m)",
                )  # fmt: skip
            gb.frozen = GPS_BIAS in self.active or self._since[GPS_BIAS] is not None
        if now < self._loop_degraded_until:  # silence seen by a late loop is the loop's, not the link's: defer
            return out
        # comm link: no neighbour heard
        if self._heard_t is not None:
            age = now - self._heard_t
            out += self._set(
                COMM_LOSS, age > c.comm_timeout, now, self._heard_t, age, c.comm_timeout,
                f"no neighbour heard for {age:.1f} s (timeout {c.comm_timeout:g} s)",
            )  # fmt: skip
        # autopilot heartbeat
        if self._status_t is not None:
            age = now - self._status_t
            out += self._set(
                HEARTBEAT_LOSS, age > c.heartbeat_timeout, now, self._status_t, age, c.heartbeat_timeout,
                f"no autopilot status for {age:.1f} s (timeout {c.heartbeat_timeout:g} s)",
            )  # fmt: skip
        # GPS / state estimate
        if self._state_t is not None:
            age = now - self._state_t
            lost = age > c.gps_timeout or not self._gps_valid
            why = (
                f"no state estimate for {age:.1f} s"
                if age > c.gps_timeout
                else "position dead-reckoned (gps_valid false)"
            )
            out += self._set(GPS_LOSS, lost, now, self._state_t, age, c.gps_timeout, why)
        return out
