"""Predictive separation filter for a turn-rate command (obstacle avoidance core).

Sits between the formation law and vehicle control (ARCHITECTURE.md §5,
obstacle_avoidance_agent): it passes the formation's turn-rate command through
unchanged while the predicted airspace is clear and otherwise replaces it by
the constant turn rate closest to it that keeps every predicted distance
clear.  It is a one-step model-predictive choice among a few manoeuvres, the
way a fixed wing has to be handled: a vehicle at constant speed with a bounded
turn rate cannot stop, and its turn rate answers a command only after a delay
(the JSBSim Zagi through vehicle control: about 1 s to half a turn-rate step
and 3-4 s to reverse a turn at the limit).  A filter that reacts to the
straight-line closest approach of the current velocities, like
``separation.py``, misjudges such vehicles as soon as they turn: in the
ten-vehicle head-on crossing it let two of them close to 0.7 m.

Prediction over the horizon ``T`` (``horizon``) at steps ``dt`` (``step``):

* **own vehicle**, for each candidate command ``c`` held over the horizon:
  course ``chi(t) = chi0 + int_0^t w(s) ds`` with ``w = w0`` for ``t < delay``
  and ``w = c + (w0 - c) exp(-(t - delay) / tau)`` after it (``w0`` its
  current turn rate), at its current ground speed; altitude at its current
  climb rate;
* **each threat** (another vehicle or an obstacle) at its current ground
  speed, climb rate and *current turn rate* (0 for an obstacle of unknown
  turn rate).  The turn rate matters: a team mate in an avoidance turn is
  circling, and predicting it straight is what breaks straight-line filters.

Candidates: ``n_candidates`` turn rates evenly over ``[-w_max, w_max]`` plus
the nominal command itself (clipped).  For each, the **clearance** is the
smallest, over the horizon and the threats, of ``d_j(t) - required_j`` (3-D
distance minus the threat's required distance: the safety radius for a
vehicle, the obstacle's radius plus a clearance for an obstacle).  Then:

1. the nominal command is returned **unchanged** (the very same object) with
   ``None`` when its clearance is at least ``margin`` (the allowance for the
   prediction's errors);
2. otherwise the candidate with clearance >= ``margin`` closest to the
   nominal command, a left turn counted ``right_bias * w_max`` farther (so
   that two vehicles meeting head-on both prefer to turn right, the rules of
   the air, instead of mirroring each other);
3. if no candidate reaches ``margin``: the candidate with the largest
   clearance (a left turn counted ``right_bias * required`` smaller; among
   those within 0.5 m of the best, the one closest to the nominal command) --
   the best escape the model knows, reported as ``"no_clear_manoeuvre"``.

Wind (issue 13).  In wind the ground track of a vehicle at constant
airspeed and heading rate is a trochoid, not a circle: predicting it as a
ground circle at its current ground speed and turn rate is wrong by tens of
metres over 15 s at 4 m/s, and a ring of circling team mates looks like a
conflict that is not there (radii 45-214 m instead of 110-130 m on the
JSBSim MAV at 4 m/s).  With ``wind`` the prediction runs in the air mass,
where that motion *is* a circle and a common wind drops out of every
distance; a fixed obstacle then moves at -wind.  ``trigger`` (below
``margin``) makes the filter act only on a predicted intrusion, and
:class:`InterventionCounter` counts what it did.

What it does not guarantee: the prediction assumes every threat keeps its
current turn rate for the horizon; a team mate that changes its manoeuvre
(they all run this filter) or an obstacle that turns makes the prediction
wrong, and the filter only corrects at its next call.  ``margin`` covers part
of that; the tests and ``scripts/experiments/avoidance.py`` measure the rest
(separation minima of the ten-vehicle crossing on the 6-DOF Zagi, with
jittered starts).

Rows with NaN are ignored.  Pure numpy: no rclpy, no global state, no I/O.

:class:`PredictiveFilter` is this filter behind the safety-filter protocol
(avoidance/base.py, registered as ``"predictive"``): every neighbour and
obstacle is a threat, a neighbour at ``safety_radius`` with its reported (else
estimated) turn rate, an obstacle at its radius + ``obstacle_clearance`` with
turn rate 0.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .base import FilterInput, FilterOutput

__all__ = [
    "PredictiveConfig",
    "PredictiveFilter",
    "Intervention",
    "InterventionCounter",
    "TurnRateEstimator",
    "filter_turn_rate",
    "REASON_CONFLICT",
    "REASON_NO_CLEAR",
]

REASON_CONFLICT = "predicted_conflict"
REASON_NO_CLEAR = "no_clear_manoeuvre"
TIE = 0.5  # m: escape manoeuvres this close in clearance are taken as equal


@dataclass(frozen=True)
class PredictiveConfig:
    """Parameters of :func:`filter_turn_rate` (the agent's parameters, same names).

    Attributes:
        horizon: prediction horizon T, s (> 0).
        step: prediction step, s (> 0, <= horizon).
        margin: clearance above the required distance that the chosen
            manoeuvre must keep over the horizon, m (>= 0): the allowance for
            prediction error.
        delay: own turn-rate dead time, s (>= 0).
        tau: own turn-rate time constant after the delay, s (> 0).
        n_candidates: turn rates evenly over [-w_max, w_max] (odd, >= 3, so
            that 0 is one of them).
        right_bias: preference for right turns, fraction of w_max (>= 0).
        trigger: the nominal command is changed only when its predicted
            clearance is below this, m (None = ``margin``, the behaviour
            before issue 13).  ``trigger < margin`` makes the filter a
            hysteresis: it acts on a real predicted intrusion (0: into the
            required distance itself) and then resolves it with ``margin``.
    """

    horizon: float = 15.0
    step: float = 0.2
    margin: float = 15.0
    delay: float = 0.8
    tau: float = 1.2
    n_candidates: int = 9
    right_bias: float = 0.05
    trigger: float | None = None

    @property
    def trigger_margin(self) -> float:
        """Clearance below which the filter intervenes, m (``trigger``, or ``margin`` when None)."""
        return self.margin if self.trigger is None else float(self.trigger)

    def validate(self) -> PredictiveConfig:
        for name in ("horizon", "step", "tau"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
        for name in ("margin", "delay", "right_bias"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
        if self.trigger is not None and not (math.isfinite(self.trigger) and 0.0 <= self.trigger <= self.margin):
            raise ValueError(f"trigger must be finite and in [0, margin = {self.margin}] m, got {self.trigger!r}")
        if self.step > self.horizon:
            raise ValueError(f"step ({self.step} s) must not exceed horizon ({self.horizon} s)")
        if self.horizon / self.step > 2000:
            raise ValueError(f"horizon / step = {self.horizon / self.step:.0f} prediction steps; at most 2000")
        if not (isinstance(self.n_candidates, int) and self.n_candidates >= 3 and self.n_candidates % 2 == 1):
            raise ValueError(f"n_candidates must be an odd integer >= 3, got {self.n_candidates!r}")
        return self


@dataclass(frozen=True)
class Intervention:
    """Why and how the filter changed the command.

    Attributes:
        threat_index: row of the threat that limits the chosen manoeuvre's clearance.
        distance: its current 3-D distance, m.
        nominal_clearance: clearance of the nominal command over the horizon, m
            (predicted distance minus required distance; negative = intrusion).
        nominal_time: when the nominal command's clearance is smallest, s from now.
        clearance: clearance of the chosen manoeuvre, m.
        omega_cmd: the incoming command, rad/s.  omega_safe: the returned one.
        reason: ``"predicted_conflict"`` or ``"no_clear_manoeuvre"``.
    """

    threat_index: int
    distance: float
    nominal_clearance: float
    nominal_time: float
    clearance: float
    omega_cmd: float
    omega_safe: float
    reason: str


def filter_turn_rate(
    own_position: ArrayLike,
    own_velocity: ArrayLike,
    own_turn_rate: float,
    omega_cmd: float,
    omega_max: float,
    threat_positions: ArrayLike,
    threat_velocities: ArrayLike,
    threat_turn_rates: ArrayLike,
    required: ArrayLike,
    config: PredictiveConfig = PredictiveConfig(),
    wind: ArrayLike | None = None,
) -> tuple[float, Intervention | None]:
    """Return ``(omega_safe, intervention)`` for one vehicle (see the module docstring).

    Args:
        own_position: (3,) m ENU.  own_velocity: (3,) m/s ENU ground velocity.
        own_turn_rate: current course rate, rad/s CCW (NaN: taken as 0).
        omega_cmd: nominal (formation) turn-rate command, rad/s CCW.
        omega_max: turn-rate limit, rad/s (> 0, finite).
        threat_positions: (M, 3) m.  threat_velocities: (M, 3) m/s.
        threat_turn_rates: (M,) rad/s CCW (NaN: taken as 0).
        required: (M,) m, the distance each threat must be kept at (> 0).
        config: prediction parameters (validated by the caller once; see
            :meth:`PredictiveConfig.validate`).
        wind: (2|3,) m/s ENU, the wind estimate, or None (0).  With a wind
            the prediction runs in the air mass ("Wind" in the module
            docstring): every velocity minus the wind, so a fixed wing at
            constant airspeed and heading rate flies an exact circle there;
            the turn rates must then be heading rates (the coordinated-turn
            rate g tan(bank) / V, as the stack's vehicles report it).

    Returns:
        ``(omega_cmd, None)`` -- the same object -- when the nominal command
        keeps ``margin`` of clearance; otherwise the chosen command and an
        :class:`Intervention`.
    """
    if not (math.isfinite(omega_max) and omega_max > 0.0):
        raise ValueError(f"omega_max must be finite and > 0 rad/s, got {omega_max!r}")
    p0 = np.asarray(own_position, dtype=float).reshape(3)
    v0 = np.asarray(own_velocity, dtype=float).reshape(3)
    pj = np.asarray(threat_positions, dtype=float).reshape(-1, 3)
    vj = np.asarray(threat_velocities, dtype=float).reshape(-1, 3)
    wj = np.asarray(threat_turn_rates, dtype=float).reshape(-1)
    req = np.asarray(required, dtype=float).reshape(-1)
    if not (len(pj) == len(vj) == len(wj) == len(req)):
        raise ValueError(
            f"threat arrays disagree: {len(pj)} positions, {len(vj)} velocities, {len(wj)} turn rates, {len(req)} required"
        )
    if not (np.all(np.isfinite(p0)) and np.all(np.isfinite(v0)) and math.isfinite(omega_cmd)):
        return omega_cmd, None  # nothing to predict from; the caller reports it
    valid = np.all(np.isfinite(pj), axis=1) & np.all(np.isfinite(vj), axis=1) & np.isfinite(req) & (req > 0.0)
    if not np.any(valid):
        return omega_cmd, None
    idx = np.flatnonzero(valid)
    pj, vj, req = pj[idx], vj[idx], req[idx]
    wj = np.where(np.isfinite(wj[idx]), wj[idx], 0.0)
    if wind is not None:
        w3 = np.zeros(3)
        wv = np.asarray(wind, dtype=float).reshape(-1)[:3]
        w3[: wv.size] = np.where(np.isfinite(wv), wv, 0.0)
        w3[2] = 0.0  # a horizontal wind: climb rates stay as they are
        v0, vj = v0 - w3, vj - w3[None, :]

    c = config
    k = max(1, int(round(c.horizon / c.step)))
    dt = c.horizon / k
    t = np.arange(1, k + 1) * dt  # (K,)

    # Threats: constant speed, turn rate and climb rate.
    spd_j = np.hypot(vj[:, 0], vj[:, 1])
    chi_j = np.arctan2(vj[:, 1], vj[:, 0])[None, :] + wj[None, :] * (t[:, None] - 0.5 * dt)
    xj = pj[None, :, 0] + np.cumsum(np.cos(chi_j) * spd_j[None, :] * dt, axis=0)  # (K, M)
    yj = pj[None, :, 1] + np.cumsum(np.sin(chi_j) * spd_j[None, :] * dt, axis=0)
    zj = pj[None, :, 2] + vj[None, :, 2] * t[:, None]

    # Own vehicle: candidate commands, turn rate through the delay and the lag.
    w_nom = min(max(float(omega_cmd), -omega_max), omega_max)
    cands = np.append(np.linspace(-omega_max, omega_max, c.n_candidates), w_nom)  # (C,), nominal last
    w0 = float(own_turn_rate) if math.isfinite(own_turn_rate) else 0.0
    tm = t - 0.5 * dt
    after = np.maximum(tm - c.delay, 0.0)
    w = np.where(tm[None, :] < c.delay, w0, cands[:, None] + (w0 - cands[:, None]) * np.exp(-after[None, :] / c.tau))
    spd = math.hypot(v0[0], v0[1])
    chi = math.atan2(v0[1], v0[0]) + np.cumsum(w * dt, axis=1)  # (C, K)
    x = p0[0] + np.cumsum(np.cos(chi) * spd * dt, axis=1)
    y = p0[1] + np.cumsum(np.sin(chi) * spd * dt, axis=1)
    z = p0[2] + v0[2] * t  # (K,)

    d = np.sqrt(
        (xj[None] - x[:, :, None]) ** 2 + (yj[None] - y[:, :, None]) ** 2 + (zj - z[:, None])[None] ** 2
    )  # (C, K, M)
    now = np.linalg.norm(pj - p0, axis=1)
    slack = d - req[None, None, :]
    clear = slack.min(axis=(1, 2))  # (C,)
    nominal_clear = float(clear[-1])
    if nominal_clear >= c.trigger_margin:
        return omega_cmd, None

    left = cands > 1e-9
    cost = np.abs(cands - w_nom) + c.right_bias * omega_max * left
    ok = clear >= c.margin
    if np.any(ok):
        reason = REASON_CONFLICT
    else:  # the best escape; manoeuvres within TIE m of it count as equal (the nearest moment limits them all)
        score = clear - c.right_bias * float(req.max()) * left
        ok = score >= score.max() - TIE
        reason = REASON_NO_CLEAR
    i = int(np.argmin(np.where(ok, cost, np.inf)))
    kk, jj = np.unravel_index(int(np.argmin(slack[-1])), slack[-1].shape)
    j_lim = int(np.unravel_index(int(np.argmin(slack[i])), slack[i].shape)[1])
    return float(cands[i]), Intervention(
        threat_index=int(idx[j_lim]),
        distance=float(now[j_lim]),
        nominal_clearance=nominal_clear,
        nominal_time=float(t[kk]),
        clearance=float(clear[i]),
        omega_cmd=float(omega_cmd),
        omega_safe=float(cands[i]),
        reason=reason,
    )


@dataclass
class InterventionCounter:
    """Counts the filter's interventions (commands it changed), in total and by reason.

    ``record(why)`` takes the second value :func:`filter_turn_rate` returned
    (None = passed unchanged) and returns whether it was an intervention.
    """

    calls: int = 0
    interventions: int = 0
    by_reason: dict[str, int] | None = None

    def record(self, why: Intervention | None) -> bool:
        self.calls += 1
        if why is None:
            return False
        self.interventions += 1
        if self.by_reason is None:
            self.by_reason = {}
        self.by_reason[why.reason] = self.by_reason.get(why.reason, 0) + 1
        return True

    def as_dict(self) -> dict[str, object]:
        return {"calls": self.calls, "interventions": self.interventions, "by_reason": dict(self.by_reason or {})}


class TurnRateEstimator:
    """Course rate of several objects from their successive ground velocities (keyed by id).

    ``update(key, t, vx, vy)`` takes a velocity sample stamped ``t`` (s);
    samples not newer than the last one (a re-published table), closer than
    ``min_dt`` to it, or slower than ``min_speed`` leave the estimate alone.
    The raw rate ``wrap(chi - chi_last) / dt`` is low-pass filtered with time
    constant ``time_constant`` and clipped to ``+/- limit``.  A gap over
    ``max_gap`` restarts the object (rate NaN until the next sample).
    ``rate(key)`` is NaN for an unknown object.
    """

    def __init__(
        self,
        time_constant: float = 0.15,
        min_dt: float = 0.02,
        max_gap: float = 1.0,
        min_speed: float = 1.0,
        limit: float = 2.0,
    ) -> None:
        self.time_constant, self.min_dt, self.max_gap = time_constant, min_dt, max_gap
        self.min_speed, self.limit = min_speed, limit
        self._last: dict[str, tuple[float, float, float]] = {}  # key -> (t, course, rate)

    def update(self, key: str, t: float, vx: float, vy: float) -> None:
        if not (math.isfinite(t) and math.isfinite(vx) and math.isfinite(vy)):
            return
        if math.hypot(vx, vy) < self.min_speed:
            return
        chi = math.atan2(vy, vx)
        last = self._last.get(key)
        if last is None or t - last[0] > self.max_gap or t < last[0] - self.max_gap:
            self._last[key] = (t, chi, math.nan)
            return
        dt = t - last[0]
        if dt < self.min_dt:
            return
        raw = (chi - last[1] + math.pi) % (2.0 * math.pi) - math.pi
        raw = min(max(raw / dt, -self.limit), self.limit)
        prev = last[2]
        rate = raw if not math.isfinite(prev) else prev + (1.0 - math.exp(-dt / self.time_constant)) * (raw - prev)
        self._last[key] = (t, chi, rate)

    def rate(self, key: str) -> float:
        last = self._last.get(key)
        return last[2] if last is not None else math.nan

    def forget(self, keep: set[str]) -> None:
        """Drop every object not in `keep` (bounded memory)."""
        for k in [k for k in self._last if k not in keep]:
            del self._last[k]


class PredictiveFilter:
    """:func:`filter_turn_rate` as a :class:`~uav_level2_formation.avoidance.base.SafetyFilter`.

    The threats are the neighbours, then the obstacles (rows in that order);
    the :class:`PredictiveConfig` comes from the agent parameters named in
    ``parameters`` (``turn_delay`` / ``turn_tau`` are ``delay`` / ``tau``;
    a missing one keeps the default).
    """

    name = "predictive"
    #: agent parameter -> PredictiveConfig field
    CONFIG_FIELDS: Mapping[str, str] = {
        "horizon": "horizon",
        "margin": "margin",
        "turn_delay": "delay",
        "turn_tau": "tau",
        "n_candidates": "n_candidates",
        "right_bias": "right_bias",
    }
    parameters: tuple[str, ...] = tuple(CONFIG_FIELDS)

    def __init__(self) -> None:
        self._key: tuple[Any, ...] | None = None
        self._config = PredictiveConfig()

    def config(self, params: Mapping[str, Any]) -> PredictiveConfig:
        """The (validated) prediction parameters of ``params``; rebuilt only when they change."""
        key = tuple(params.get(k) for k in self.CONFIG_FIELDS)
        if key != self._key:
            given = {f: params[k] for k, f in self.CONFIG_FIELDS.items() if k in params}
            self._config, self._key = PredictiveConfig(**given).validate(), key
        return self._config

    def filter(self, inp: FilterInput) -> FilterOutput:
        n, k = len(inp.neighbor_ids), len(inp.obstacle_ids)
        omega, why = filter_turn_rate(
            inp.position,
            inp.velocity,
            inp.turn_rate,
            inp.omega_cmd,
            inp.omega_max,
            np.vstack([inp.neighbor_positions, inp.obstacle_positions]),
            np.vstack([inp.neighbor_velocities, inp.obstacle_velocities]),
            np.concatenate([inp.neighbor_turn_rates, np.zeros(k)]),
            np.concatenate([np.full(n, inp.safety_radius), inp.obstacle_radii + inp.obstacle_clearance]),
            self.config(inp.params),
        )
        if why is None:
            return FilterOutput(inp.omega_cmd)
        ids = inp.neighbor_ids + inp.obstacle_ids
        reason = (
            f"{why.reason}: {ids[why.threat_index]} at {why.distance:.1f} m; formation command's clearance "
            f"{why.nominal_clearance:+.1f} m in {why.nominal_time:.1f} s, the safe command's {why.clearance:+.1f} m"
        )
        return FilterOutput(float(omega), True, reason, why)
