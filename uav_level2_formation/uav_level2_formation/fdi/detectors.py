"""Fault detection and identification from residuals (pure Python, no rclpy).

Residuals between expected and observed behaviour, each with a threshold and a
confirmation time so that sensor noise does not raise alarms:

- engine out: with the commanded throttle at or above `engine_throttle` (about trim) a
  working engine keeps the specific energy e = V^2/2 + g h from falling; the
  residual is the filtered energy rate de/dt = V dV/dt + g v_z (W/kg), and a
  rate below `engine_energy_rate` for `engine_confirm` seconds is an engine
  failure (the Zagi MAV at full throttle has about +20 W/kg of excess power;
  a windmilling propeller about -50 W/kg);
- autopilot heartbeat loss: no autopilot/status for `heartbeat_timeout` seconds;
- GPS loss: no state estimate for `gps_timeout` seconds, or the estimate says
  its position is dead-reckoned (gps_valid false).

Each fault is reported once when detected and once when it clears.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

ENGINE_OUT, GPS_LOSS, HEARTBEAT_LOSS = 1, 3, 7  # FaultReport.FAULT_* codes
G = 9.80665


@dataclass(frozen=True)
class FdiConfig:
    engine_throttle: float = 0.5  # commanded throttle above which the engine must deliver (Zagi trim: 0.57)
    engine_energy_rate: float = -5.0  # W/kg, threshold of the energy-rate residual
    engine_confirm: float = 0.5  # s the residual must persist
    energy_tau: float = 0.3  # s, low-pass time constant of the energy rate
    heartbeat_timeout: float = 2.0  # s without autopilot status
    gps_timeout: float = 0.6  # s without a state estimate

    def validate(self) -> None:
        for name in ("engine_confirm", "energy_tau", "heartbeat_timeout", "gps_timeout"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0 s, got {v}")
        if not 0.0 < self.engine_throttle <= 1.0:
            raise ValueError(f"engine_throttle must be in (0, 1], got {self.engine_throttle}")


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
        self._prev = (t, airspeed)
        self._state_t = t
        self._gps_valid = gps_valid

    def on_status(self, t: float, throttle: float) -> None:
        self._status_t = t
        if math.isfinite(throttle):
            self._throttle = throttle

    @property
    def energy_rate(self) -> float:
        return self._edot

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
        if self._state_t is not None:
            bad = self._throttle >= c.engine_throttle and self._edot < c.engine_energy_rate
            if bad and self._engine_since is None:
                self._engine_since = self._state_t
            elif not bad:
                self._engine_since = None
            confirmed = self._engine_since is not None and now - self._engine_since >= c.engine_confirm
            recovered = not bad and self._edot > 0.0
            if confirmed or (ENGINE_OUT in self.active and recovered):
                out += self._set(
                    ENGINE_OUT, confirmed, now, self._engine_since or now, self._edot, c.engine_energy_rate,
                    f"energy rate {self._edot:.1f} W/kg < {c.engine_energy_rate:g} W/kg at throttle {self._throttle:.2f}",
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
