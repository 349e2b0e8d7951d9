"""Fault detection and identification from residuals (pure Python, no rclpy).

Residuals between expected and observed behaviour, each with a threshold and a
confirmation time so that sensor noise does not raise alarms:

- engine out: the specific energy e = V^2/2 + g h changes at the excess power
  the throttle buys, de/dt ~ excess_power_gain * (throttle - throttle_trim)
  (the Zagi MAV: trim 0.57, about +20 W/kg at full throttle). The residual is the
  observed, filtered energy rate V dV/dt + g v_z minus that expectation; below
  `engine_residual` for `engine_confirm` seconds it is an engine failure (turns
  dip the residual to about -8 W/kg; an engine out gives -15 at once, -35 when
  the autopilot has opened the throttle);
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
    throttle_trim: float = 0.57  # throttle of level flight at cruise
    excess_power_gain: float = 47.0  # W/kg per unit throttle above trim
    engine_residual: float = -15.0  # W/kg, threshold of the energy residual
    engine_confirm: float = 0.4  # s the residual must persist
    energy_tau: float = 0.3  # s, low-pass time constant of the energy rate
    heartbeat_timeout: float = 2.5  # s without autopilot status
    gps_timeout: float = 2.0  # s without any state estimate (gps_valid false is flagged at once)

    def validate(self) -> None:
        for name in ("engine_confirm", "energy_tau", "heartbeat_timeout", "gps_timeout"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0 s, got {v}")
        if not 0.0 <= self.throttle_trim <= 1.0:
            raise ValueError(f"throttle_trim must be in [0, 1], got {self.throttle_trim}")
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
        self._throttle = 0.0
        self._throttle_f: float | None = None  # throttle through the same low-pass as the energy rate
        self._prev: tuple[float, float] | None = None  # (t, airspeed)
        self._edot = 0.0  # W/kg, filtered
        self._engine_since: float | None = None

    def on_state(self, t: float, airspeed: float, climb_rate: float, gps_valid: bool = True) -> None:
        if not all(math.isfinite(x) for x in (t, airspeed, climb_rate)):
            return
        if self._prev is not None and t > self._prev[0]:
            dt = t - self._prev[0]
            edot = airspeed * (airspeed - self._prev[1]) / dt + G * climb_rate
            a = dt / (self.cfg.energy_tau + dt)
            self._edot += a * (edot - self._edot)
            if self._throttle_f is not None:
                self._throttle_f += a * (self._throttle - self._throttle_f)
        self._prev = (t, airspeed)
        self._state_t = t
        self._gps_valid = gps_valid

    def on_status(self, t: float, throttle: float) -> None:
        self._status_t = t
        if math.isfinite(throttle):
            self._throttle = throttle
            if self._throttle_f is None:
                self._throttle_f = throttle

    @property
    def energy_rate(self) -> float:
        return self._edot

    @property
    def energy_residual(self) -> float:
        """Observed minus expected energy rate, W/kg (about 0 with a working engine; 0 before any status)."""
        if self._throttle_f is None:
            return 0.0
        return self._edot - self.cfg.excess_power_gain * (self._throttle_f - self.cfg.throttle_trim)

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
        if self._state_t is not None and self._throttle_f is not None:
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
                    f"energy residual {r:.1f} W/kg < {c.engine_residual:g} W/kg (rate {self._edot:.1f} at throttle {self._throttle:.2f})",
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
