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
  by most of a second, which must not read as a fault).

Each fault is reported once when detected and once when it clears.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

ENGINE_OUT, GPS_LOSS, HEARTBEAT_LOSS = 1, 3, 7  # FaultReport.FAULT_* codes
G = 9.80665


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

    def validate(self) -> None:
        for name in ("engine_confirm", "energy_tau", "heartbeat_timeout", "gps_timeout"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0 s, got {v}")
        for name in ("thrust_power", "speed_power", "load_power"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be a finite number, got {getattr(self, name)}")
        if self.thrust_power <= 0:
            raise ValueError(
                f"thrust_power must be > 0 W/kg (no thrust, no engine to monitor), got {self.thrust_power}"
            )
        if not (math.isfinite(self.engine_residual) and self.engine_residual < 0):
            raise ValueError(f"engine_residual must be a negative number of W/kg, got {self.engine_residual}")


@dataclass(frozen=True)
class Detection:
    fault: int  # FaultReport.FAULT_*
    active: bool  # False: the fault cleared
    t: float  # s, detection (or clearing) time
    onset: float  # s, estimated onset
    residual: float
    threshold: float
    description: str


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
        self._prev: tuple[float, float] | None = None  # (t, airspeed)
        self._edot = 0.0  # W/kg, observed energy rate, filtered
        self._residual = 0.0  # W/kg, observed minus modelled energy rate, filtered
        self._engine_since: float | None = None

    def expected_energy_rate(self, airspeed: float, throttle: float, roll: float) -> float:
        """The energy-balance model de/dt = a u^2 V + b V^3 + c n^2 / V (u = throttle), W/kg."""
        c, v = self.cfg, max(airspeed, 1.0)
        n2 = 1.0 / max(math.cos(roll), 0.2) ** 2
        return c.thrust_power * throttle**2 * v + c.speed_power * v**3 + c.load_power * n2 / v

    def on_state(self, t: float, airspeed: float, climb_rate: float, gps_valid: bool = True, roll: float = 0.0) -> None:
        """One state estimate: airspeed (m/s), climb rate (m/s, up), roll (rad)."""
        if not all(math.isfinite(x) for x in (t, airspeed, climb_rate, roll)):
            return
        if self._prev is not None and t > self._prev[0]:
            dt = t - self._prev[0]
            edot = airspeed * (airspeed - self._prev[1]) / dt + G * climb_rate
            a = dt / (self.cfg.energy_tau + dt)
            self._edot += a * (edot - self._edot)
            if self._throttle is not None:
                r = edot - self.expected_energy_rate(airspeed, self._throttle, roll)
                self._residual += a * (r - self._residual)
        self._prev = (t, airspeed)
        self._state_t = t
        self._gps_valid = gps_valid

    def on_status(self, t: float, throttle: float) -> None:
        self._status_t = t
        if math.isfinite(throttle):
            self._throttle = min(max(throttle, 0.0), 1.0)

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

    def check(self, now: float) -> list[Detection]:
        """New detections and clearings at time `now`."""
        c, out = self.cfg, []
        # engine: energy falling at full throttle
        if self._state_t is not None and self._throttle is not None:
            r = self.energy_residual
            bad = r < c.engine_residual
            if bad and self._engine_since is None:
                self._engine_since = self._state_t
            elif not bad:
                self._engine_since = None
            confirmed = self._engine_since is not None and now - self._engine_since >= c.engine_confirm
            recovered = r > 0.5 * c.engine_residual
            if confirmed or (ENGINE_OUT in self.active and recovered):
                out += self._set(
                    ENGINE_OUT, confirmed, now, self._engine_since or now, r, c.engine_residual,
                    f"energy residual {r:.1f} W/kg < {c.engine_residual:g} W/kg (energy rate {self._edot:.1f} W/kg at throttle {self._throttle:.2f})",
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
