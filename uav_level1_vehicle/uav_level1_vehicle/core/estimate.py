"""Sensing core: raw vehicle data -> the vehicle's state estimate.

Pure numpy (+ pymap3d for the geodetic conversion). The raw data is simulator
ground truth or autopilot telemetry (``RawState``, ENU); the estimate adds
GPS/INS-like errors so that the rest of the stack never flies on perfect data.

Two modes, chosen by what arrives (`StateEstimator`):

* **No GPS receiver** (nothing ever on ``sim/gps``): the estimate is the raw
  state plus white Gaussian noise plus a constant bias on position, velocity
  and yaw (`estimate`), ``gps_valid`` true. This is the behaviour of the stack
  before the simulator had a GPS model.
* **GPS + INS** (a ``GpsFix`` has been received): velocity and attitude are
  the raw (INS) ones with their noise and bias; the position is the latest GPS
  fix - which carries the receiver's own noise and bias, nothing is added here
  - propagated to the sample time with the INS velocity (trapezoidal
  integration). When the receiver reports no fix, or no GPS message has come
  for ``gps_timeout`` seconds, the position is dead-reckoned from the INS
  velocity from the last fix on, ``gps_valid`` is false and the reported
  position variance grows as ``(dead_reckoning_drift * age)^2``. On the first
  fix after a loss the position jumps back to the fix.

Airspeed: the autopilot's measured true airspeed (AutopilotStatus.airspeed, a
pitot or the model's, at the status rate, 5 Hz) gets the configured white noise
``airspeed_sigma`` and feeds a wind estimator (`WindEstimator`: an extended
Kalman filter of the horizontal wind w from V_a = |v_ground - w| with a
random-walk wind). Each estimate's airspeed is then |v_ins - w| at the estimate's
own rate (50 Hz), so it is as smooth as the INS velocity and right in wind, where
the ground speed is off by up to |w|. Without a measurement for
``airspeed_timeout`` seconds (or never) the airspeed is NaN (unknown).

Dropouts: each estimate is withheld with ``dropout_probability`` (the internal
state still advances, as a receiver losing messages would).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import pymap3d

Origin = tuple[float, float, float]  # geodetic anchor of the ENU map frame: lat deg, lon deg, h m (WGS-84)


@dataclass(frozen=True)
class RawState:
    t: float  # s
    position: np.ndarray  # (3,) m, ENU
    velocity: np.ndarray  # (3,) m/s, ENU
    quaternion: np.ndarray  # (4,) x, y, z, w: map <- base_link (FLU)
    body_rates: np.ndarray  # (3,) rad/s, FLU
    airspeed: float  # m/s (NaN if unknown)


def _vec3(v: tuple[float, float, float] | np.ndarray) -> tuple[float, float, float]:
    a = tuple(float(x) for x in v)
    if len(a) != 3:
        raise ValueError(f"expected 3 components (x, y, z), got {len(a)}")
    return a  # type: ignore[return-value]


@dataclass(frozen=True)
class NoiseModel:
    """GPS/INS-like errors of the estimate: white Gaussian noise plus a constant bias."""

    position_sigma: float = 0.5  # m, per axis (no-GPS mode only: a GPS fix carries its own noise)
    velocity_sigma: float = 0.1  # m/s, per axis
    yaw_sigma: float = math.radians(0.5)  # rad
    position_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m, ENU (no-GPS mode only)
    velocity_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m/s, ENU: what dead reckoning drifts with
    yaw_bias: float = 0.0  # rad
    airspeed_sigma: float = 0.3  # m/s, white noise of the measured airspeed (pitot)

    def validate(self) -> None:
        for name in ("position_sigma", "velocity_sigma", "yaw_sigma", "airspeed_sigma"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v}")
        for name in ("position_bias", "velocity_bias"):
            v = _vec3(getattr(self, name))
            if not all(math.isfinite(x) for x in v):
                raise ValueError(f"{name} must be three finite numbers, got {v}")
        if not math.isfinite(self.yaw_bias):
            raise ValueError(f"yaw_bias must be a finite number of rad, got {self.yaw_bias}")


@dataclass(frozen=True)
class Estimate:
    t: float
    position: np.ndarray  # (3,) m, ENU
    velocity: np.ndarray  # (3,) m/s, ENU
    quaternion: np.ndarray  # (4,) x, y, z, w
    body_rates: np.ndarray  # (3,)
    yaw: float  # rad, ENU
    course: float  # rad, ENU
    groundspeed: float  # m/s
    airspeed: float  # m/s
    position_variance: float  # m^2, mean over the axes
    gps_valid: bool = True  # false while the position is dead-reckoned
    position_variances: np.ndarray | None = None  # (3,) m^2 per ENU axis (None: position_variance on each)


def yaw_of(q: np.ndarray) -> float:
    """ENU yaw of a quaternion (x, y, z, w) map <- base_link."""
    x, y, z, w = (float(v) for v in q)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vector v by the unit quaternion q = (x, y, z, w): q v q*."""
    u = np.asarray(q[:3], dtype=float)
    w = float(q[3])
    v = np.asarray(v, dtype=float)
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def is_finite_raw(r: RawState) -> bool:
    """False if any field carries NaN/inf (such a sample is rejected, not used)."""
    arrays = (r.position, r.velocity, r.quaternion, r.body_rates)
    return all(bool(np.all(np.isfinite(a))) for a in arrays) and math.isfinite(r.t)


def estimate(raw: RawState, noise: NoiseModel, rng: np.random.Generator) -> Estimate:
    """One noisy estimate from one raw sample (the no-GPS mode): truth + white noise + bias."""
    pos = raw.position + rng.normal(0.0, noise.position_sigma, 3) if noise.position_sigma else raw.position.copy()
    pos = pos + np.asarray(noise.position_bias, dtype=float)
    vel, q, yaw = _ins(raw, noise, rng)
    return _assemble(raw, pos, vel, q, yaw, noise.position_sigma**2, True)


def _ins(raw: RawState, noise: NoiseModel, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, float]:
    """INS-like velocity, attitude quaternion and yaw: raw + white noise + bias."""
    vel = raw.velocity + rng.normal(0.0, noise.velocity_sigma, 3) if noise.velocity_sigma else raw.velocity.copy()
    vel = vel + np.asarray(noise.velocity_bias, dtype=float)
    yaw = yaw_of(raw.quaternion)
    dyaw = (float(rng.normal(0.0, noise.yaw_sigma)) if noise.yaw_sigma else 0.0) + noise.yaw_bias
    if dyaw:
        yaw = math.pi - (math.pi - (yaw + dyaw)) % (2 * math.pi)
        half = dyaw / 2.0
        dq = np.array([0.0, 0.0, math.sin(half), math.cos(half)])
        q = _qmul(dq, raw.quaternion)
    else:
        q = raw.quaternion.copy()
    return vel, q, yaw


def _assemble(
    raw: RawState,
    pos: np.ndarray,
    vel: np.ndarray,
    q: np.ndarray,
    yaw: float,
    var: float | np.ndarray,
    gps_valid: bool,
) -> Estimate:
    gs = float(math.hypot(vel[0], vel[1]))
    course = math.atan2(vel[1], vel[0]) if gs > 0.1 else yaw
    v3 = np.broadcast_to(np.asarray(var, dtype=float), (3,)).copy()
    return Estimate(
        raw.t, pos, vel, q, raw.body_rates.copy(), yaw, course, gs, raw.airspeed, float(v3.mean()), gps_valid, v3
    )


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


# --- GPS ---------------------------------------------------------------------------


@dataclass(frozen=True)
class GpsFix:
    """One GPS receiver message in the map frame."""

    t: float  # s, measurement time
    position: np.ndarray  # (3,) m, ENU about the origin (NaN when there is no fix)
    has_fix: bool  # false: the receiver reports no fix (NavSatFix status NO_FIX) or no finite position
    variance: np.ndarray | float  # m^2 per ENU axis, (3,) (the reported diagonal, or the assumed sigma^2)


def enu_from_geodetic(lat: float, lon: float, alt: float, origin: Origin) -> np.ndarray:
    """WGS-84 geodetic (deg, deg, m above the ellipsoid) -> ENU metres about `origin` (pymap3d)."""
    e, n, u = pymap3d.geodetic2enu(lat, lon, alt, *origin)
    return np.array([float(e), float(n), float(u)])


def gps_fix(
    t: float,
    lat: float,
    lon: float,
    alt: float,
    status_has_fix: bool,
    origin: Origin,
    covariance_diagonal: tuple[float, float, float] | None,
    assumed_sigma: float,
) -> GpsFix:
    """A receiver message (as sensor_msgs/NavSatFix gives it) as a `GpsFix`.

    ``covariance_diagonal`` is the reported ENU variance (m^2) or None when the
    receiver does not report one (COVARIANCE_TYPE_UNKNOWN): then ``assumed_sigma``^2.
    """
    finite = all(math.isfinite(x) for x in (lat, lon, alt))
    ok = bool(status_has_fix) and finite
    pos = enu_from_geodetic(lat, lon, alt, origin) if ok else np.full(3, np.nan)
    var = np.full(3, assumed_sigma**2)
    if covariance_diagonal is not None:
        d = np.array([float(x) for x in covariance_diagonal])
        if np.all(np.isfinite(d) & (d > 0)):
            var = d
    return GpsFix(float(t), pos, ok, var)


@dataclass(frozen=True)
class EstimatorConfig:
    noise: NoiseModel = field(default_factory=NoiseModel)
    dropout_probability: float = 0.0  # probability that an estimate is withheld
    gps_timeout: float = 2.0  # s without any GPS message (after one was seen): a loss (kept long: a loaded node lags)
    dead_reckoning_drift: float = 0.5  # m/s, assumed 1-sigma velocity error: variance growth since the fix
    airspeed_timeout: float = 3.0  # s without an airspeed measurement: the airspeed is unknown (NaN)

    def validate(self) -> None:
        self.noise.validate()
        if not (math.isfinite(self.airspeed_timeout) and self.airspeed_timeout > 0):
            raise ValueError(f"airspeed_timeout must be a finite number > 0 s, got {self.airspeed_timeout}")
        if not (0.0 <= self.dropout_probability < 1.0):
            raise ValueError(f"dropout_probability must be in [0, 1), got {self.dropout_probability}")
        if not (math.isfinite(self.gps_timeout) and self.gps_timeout > 0):
            raise ValueError(f"gps_timeout must be a finite number > 0 s, got {self.gps_timeout}")
        if not (math.isfinite(self.dead_reckoning_drift) and self.dead_reckoning_drift >= 0):
            raise ValueError(f"dead_reckoning_drift must be a finite number >= 0 m/s, got {self.dead_reckoning_drift}")


class WindEstimator:
    """Horizontal wind from measured airspeed and ground velocity: an EKF on w (2 states, ENU m/s).

    Model: V_a^2 = |v_h - w|^2 + v_z^2 (no vertical wind, the air velocity's direction free: no
    heading or sideslip needed, so it serves fixed wings and multirotors alike); w a random walk of
    ``walk`` m/s per sqrt(s). A straight flight observes the along-track wind only, which is exactly
    what the airspeed along that track needs; the rest comes with the first turn.
    """

    def __init__(self, measurement_sigma: float, walk: float = 0.1, initial_sigma: float = 8.0) -> None:
        self.w = np.zeros(2)
        self.P = np.eye(2) * initial_sigma**2
        self.R = measurement_sigma**2
        self.walk = walk
        self.t: float | None = None
        self.updates = 0

    def airspeed(self, v_ground: np.ndarray) -> float:
        """|v - w| for a ground velocity v (ENU, m/s)."""
        ax, ay = float(v_ground[0]) - self.w[0], float(v_ground[1]) - self.w[1]
        return math.sqrt(ax * ax + ay * ay + float(v_ground[2]) ** 2)

    def update(self, t: float, airspeed: float, v_ground: np.ndarray) -> None:
        if self.t is not None and t > self.t:
            self.P = self.P + np.eye(2) * (self.walk**2 * (t - self.t))
        self.t = t if self.t is None else max(self.t, t)
        a = np.array([float(v_ground[0]) - self.w[0], float(v_ground[1]) - self.w[1]])
        h = self.airspeed(v_ground)
        ah = float(np.hypot(*a))
        if ah < 1.0:  # (nearly) still in the air mass: the wind's direction is not observable here
            return
        H = -a / h  # d h / d w
        S = float(H @ self.P @ H) + self.R
        K = self.P @ H / S
        self.w = self.w + K * (airspeed - h)
        self.P = (np.eye(2) - np.outer(K, H)) @ self.P
        self.P = 0.5 * (self.P + self.P.T)
        self.updates += 1


class StateEstimator:
    """The sensing agent's estimator: no-GPS, GPS + INS, or dead reckoning (module docstring)."""

    def __init__(self, config: EstimatorConfig, rng: np.random.Generator) -> None:
        config.validate()
        self.config = config
        self.rng = rng
        self._gps_seen = False
        self._last_gps_t = -math.inf  # stamp of the newest GPS message (fix or not)
        self._last_gps_has_fix = False
        self._fix: GpsFix | None = None  # newest valid fix
        self._fix_pending = False  # a valid fix not yet applied to the position
        self._p: np.ndarray | None = None  # position estimate at self._t
        self._v: np.ndarray | None = None  # INS velocity at self._t
        self._t = -math.inf
        self._var = np.full(3, config.noise.position_sigma**2)  # m^2 per axis at self._var_t
        self._var_t = -math.inf  # time the variance refers to (the fix, or the initial alignment)
        self.dropped = 0
        self.last_fix_jump = 0.0  # m, see _gps_ins
        # measurement noise plus model error (sideslip-free air-data, vertical wind): 0.3 m/s
        self.wind = WindEstimator(math.hypot(config.noise.airspeed_sigma, 0.3))
        # its own noise stream (spawned: the INS draws stay what they were without airspeed measurements)
        self._rng_airspeed = rng.spawn(1)[0]
        self._airspeed_t = -math.inf  # stamp of the newest airspeed measurement

    @property
    def mode(self) -> str:
        """'no_gps' (no receiver seen), 'gps' or 'dead_reckoning' (as of the last sample)."""
        if not self._gps_seen:
            return "no_gps"
        return "gps" if self._gps_ok(self._t) else "dead_reckoning"

    def position_at(self, t: float) -> np.ndarray | None:
        """The current position estimate extrapolated to time t with the INS velocity (None before any sample)."""
        if self._p is None or self._v is None:
            return None
        return self._p + self._v * (t - self._t)

    def position_variance_at(self, t: float) -> np.ndarray:
        """The variance (m^2 per ENU axis, (3,)) the estimate reports at time t."""
        if not self._gps_seen:
            return self._var.copy()
        return self._var + (self.config.dead_reckoning_drift * max(0.0, t - self._var_t)) ** 2

    def on_gps(self, fix: GpsFix, received_at: float = -math.inf) -> None:
        """Take in one receiver message (fix or no fix).

        ``received_at``: the raw-data time at which it arrived (the newest raw sample's stamp). The
        receiver counts as alive until ``gps_timeout`` after the later of the two, so that a node
        lagging behind its inputs does not read queued messages as a silent receiver.
        """
        self._gps_seen = True
        heard = max(fix.t, received_at)
        if heard >= self._last_gps_t:
            self._last_gps_t = heard
            self._last_gps_has_fix = fix.has_fix
        if fix.has_fix and (self._fix is None or fix.t >= self._fix.t):
            self._fix = fix
            self._fix_pending = True

    def _gps_ok(self, t: float) -> bool:
        return self._fix is not None and self._last_gps_has_fix and t - self._last_gps_t <= self.config.gps_timeout

    def on_airspeed(self, t: float, airspeed: float) -> str:
        """Take in one measured true airspeed (m/s) at time t: '' if used, else why it was rejected."""
        if not (math.isfinite(t) and math.isfinite(airspeed)):
            return f"non-finite airspeed measurement ({airspeed} m/s at t={t})"
        if not 0.0 <= airspeed <= 150.0:
            return f"implausible airspeed {airspeed:g} m/s (expected 0..150)"
        if self._v is None:
            return "no INS velocity yet to relate the airspeed to"
        s = self.config.noise.airspeed_sigma
        measured = airspeed + (float(self._rng_airspeed.normal(0.0, s)) if s else 0.0)
        self.wind.update(t, max(measured, 0.0), self._v)
        self._airspeed_t = max(self._airspeed_t, t)
        return ""

    @property
    def wind_estimate(self) -> np.ndarray:
        """Horizontal wind (ENU, m/s) the airspeed is computed with."""
        return self.wind.w.copy()

    def on_raw(self, raw: RawState) -> Estimate | None:
        """The estimate for one raw sample, or None when this sample is a dropout."""
        c = self.config
        if not self._gps_seen:
            est = estimate(raw, c.noise, self.rng)
            self._p, self._v, self._t = est.position, est.velocity, raw.t
            self._var, self._var_t = np.full(3, est.position_variance), raw.t
        else:
            est = self._gps_ins(raw)
        if raw.t - self._airspeed_t <= c.airspeed_timeout and self.wind.updates > 0:
            est = replace(est, airspeed=self.wind.airspeed(est.velocity))
        elif self._airspeed_t > -math.inf:
            est = replace(est, airspeed=math.nan)  # the measurement went stale: unknown
        if c.dropout_probability > 0.0 and self.rng.random() < c.dropout_probability:
            self.dropped += 1
            return None
        return est

    def _gps_ins(self, raw: RawState) -> Estimate:
        c = self.config
        vel, q, yaw = _ins(raw, c.noise, self.rng)
        if self._p is None or self._v is None:
            # No estimate yet: align at the first raw position (a surveyed start point).
            p0 = (
                raw.position + self.rng.normal(0.0, c.noise.position_sigma, 3)
                if c.noise.position_sigma
                else raw.position
            )
            self._p, self._v, self._t = np.asarray(p0, dtype=float).copy(), vel, raw.t
            self._var, self._var_t = np.full(3, c.noise.position_sigma**2), raw.t
        if self._fix_pending and self._fix is not None:
            f = self._fix
            pos = f.position + vel * (raw.t - f.t)
            jump = float(np.linalg.norm(pos - (self._p + 0.5 * (self._v + vel) * (raw.t - self._t))))
            self.last_fix_jump = jump  # m: how far the fix moved the estimate (a wrong origin shows here)
            self._var, self._var_t = np.broadcast_to(np.asarray(f.variance, dtype=float), (3,)).copy(), f.t
            self._fix_pending = False
        else:
            pos = self._p + 0.5 * (self._v + vel) * (raw.t - self._t)  # INS propagation / dead reckoning
        self._p, self._v, self._t = pos, vel, raw.t
        valid = self._gps_ok(raw.t)
        return _assemble(raw, pos.copy(), vel, q, yaw, self.position_variance_at(raw.t), valid)
