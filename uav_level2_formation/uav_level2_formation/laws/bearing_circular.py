"""Bearing-only, fail-safe circular formation law (seed 002, ARCHITECTURE.md §6.3).

Source: seed 002 ("Fail-safe bearing-only circular formation of UAVs"),
control law eq. (3), Theorem 1 and Remark 2.  Agent i flies a unicycle at
constant speed V and measures only bearings, counter-clockwise from its own
heading, in [0, 2*pi): ``alpha_i`` to the target point and ``alpha_ij`` to
each of the ``n_i`` other agents it sees.  The turn-rate command is

    omega_i = k * (rho * alpha_i + sum_j alpha_ij) / (rho + n_i)        (eq. 3)

saturated at the vehicle's turn-rate limit (seed 002, Remark 1).  Since every
bearing is in [0, 2*pi) the command is never negative: the team circulates
counter-clockwise.

Theorem 1 / Remark 2: at equilibrium the agents are evenly spaced on a circle
about the target with

    R = 2 V / (pi k)

independent of the number of agents and of rho (rho only changes the
convergence time).  Why: on a CCW circle about the target the target is at
bearing pi/2, and an agent at central angle phi ahead is at bearing phi/2;
evenly spaced agents give sum_j alpha_ij = pi (n - 1) / 2, so the weighted
mean bearing is pi/2 and omega = k pi / 2 = V / R.

Reading of the no-target case (the seed: "when the point is not
pre-specified, the pursuit gain rho is assumed to be one").  The weights of
eq. (3) are normalised over the terms actually measured: a missing target
bearing (``None``/NaN) drops both ``rho * alpha_i`` from the numerator and
``rho`` from the denominator, giving ``omega_i = k * mean_j(alpha_ij)``.
This keeps R = 2V/(pi k) without a target (centre free), consistent with the
seed's conclusion that R depends only on V and k, and with rho = 1 meaning
"the target counts like one more agent" when it is present.  The literal
alternative -- keep ``rho`` in the denominator and use ``alpha_i = 0`` -- is
available as ``missing_target="zero"``; it moves the equilibrium to
``R = 2 V (rho + n - 1) / (pi k (n - 1))`` (n-dependent).  The same
normalisation applies to agents not seen (NaN): they leave both sums.  An
agent that sees nothing flies straight (omega = 0).

Wind (deviation from the seed, which shows 2 and 4 m/s runs without analysis)
------------------------------------------------------------------------------
Why eq. (3) on heading-relative bearings loses the target.  Measured from the
heading, eq. (3) is the seed's law in the frame of the air mass, where the
target moves at -w.  Only the target term holds the ring on the target (the
agent-agent bearings do not change when the whole ring translates): a ring
centre offset c changes agent i's target bearing by (c . t_i)/R (t_i its
direction of motion), its turn rate by k_t (c . t_i)/R with
k_t = k rho / (rho + n_i), and a turn-rate change d_omega moves the centre of
the circle flown by -R d_omega t_i; averaged over a revolution
(<t t^T> = I/2), dc/dt = -(k_t / 2) c.  Chasing a target that drifts at |w|,
the ring lags by |c| = 2 |w| / k_t = 2 |w| (rho + n_i) / (k rho): 240 m for
n = 5, rho = 2, k = 0.1, |w| = 4 m/s -- more than R, so the target leaves the
ring and the team drifts off downwind (1-3 km in 800 s) -- and still
2 |w| / k = 0.84 R for rho -> infinity: no choice of rho fixes it.  The crab
angle (nose vs. track, up to asin(|w|/V)) adds a once-per-turn error.

The ground-track form (``ground_frame = 1``, default; :func:`ground_track_turn_rates`).
For the unicycle, eq. (3) is a law for the curvature of the path,
kappa = omega / V = (k / V) * (weighted mean bearing), and Theorem 1 is a
statement about that geometry; the speed only sets how fast the path is
flown.  In wind the ground path has direction chi (the GPS course) and speed
V_g, so the law is applied to it:

1. bearings measured from the course: alpha + (psi - chi);
2. eq. (3) on them -> omega_c (= V kappa, the no-wind law's turn rate);
3. the target weight raised with the wind (below): rho -> rho_eff;
4. the heading rate that gives the ground path the curvature omega_c / V at
   constant airspeed.  With v_g = V e_psi + w, chi' = psi' V cos(psi - chi) / V_g,
   hence ``psi' = omega_c V_g^2 / (V^2 cos(psi - chi))``.

Every ground path then obeys the no-wind law: one agent converges to the
circle R = 2V/(pi k) about the target in any steady wind below V.  The extra
inputs are own navigation data (heading, GPS ground velocity, airspeed) --
no range, no relative position: the law stays bearing-only.  Without wind
each step is the identity and this is eq. (3).  A ground speed below
``MIN_GROUND_SPEED_RATIO`` V (or |crab| near 90 deg) falls back to eq. (3)
on the heading.  Bearings are sampled (1 s) while the law runs at 10 Hz: the
course rotation uses the current crab angle, and the factor of step 4 -- the
part that varies around the orbit, V_g^2 / (V^2 cos) from 0.54 to 1.6 at
4 m/s and V = 15 m/s -- is always fresh.

What remains, and the rho schedule.  On a common ground circle at constant
airspeed the ground speed varies between V - |w| and V + |w|: the agents
cannot stay evenly spaced, they bunch upwind.  The uneven gaps change each
agent's sum of bearings and eq. (3) answers with a curvature change of weight
n_i / (rho + n_i): the ring distorts.  Measured on the unicycle (n = 3...7,
rho = 2...10, 2 and 4 m/s; scripts/experiments/bearing_circular.py), the peak
radius deviation is ~0.6 (|w|/V) n_i / rho of R (the 60 s mean ~0.25 of
that): 33 % for n = 5, rho = 2, 4 m/s.  Hence the schedule
``rho_eff = max(rho, c_w n_i |w_hat| / V)`` (:func:`wind_scheduled_rho`,
c_w = ``wind_rho_gain`` = 10) with the vehicle's own wind estimate
w_hat = v_g - V (cos psi, sin psi), which bounds the distortion to about
0.6 / c_w = 6 %.  rho does not change R (Theorem 1) and without wind
rho_eff = rho; the price is a smaller agents' share in wind, i.e. slower
re-spacing -- and even spacing is out of reach in wind anyway.
``ground_frame = 0`` is the seed's law on heading-relative bearings,
literally.

Held bearings (issue 13; :func:`first_order_hold`, :class:`HeldBearings`)
--------------------------------------------------------------------------
The sensor keeps the seed's 1 s period; the law runs at 10 Hz.  A held
bearing is relative to the heading and is stale by the own turn since the
sample (~9 deg at the equilibrium rate).  Remedy: a first-order hold in the
world frame -- the sample's line of sight alpha + psi_s, extrapolated at its
rate from the last two samples, seen from the current heading.  It is exact
on the equilibrium circle, where every line of sight turns at omega.  The
simpler propagation with the own heading change alone was measured worse:
it lags every line of sight by omega * age there (R +4.5 % at n = 3; 8 of 8
n = 12 starts stuck).  No range, no extra sensing: bearing-only still.

Large teams (``normalize_agents``)
----------------------------------
Eq. (3) sums n_i agent bearings against one target bearing; the target's
weight rho / (rho + n_i) is 0.02-0.2 at n = 20, and rings of the agents' own
(one vehicle inside, uneven gaps) then hold for thousands of seconds -- even
with fresh 0.1 s bearings (measured).  With ``normalize_agents = c`` (default
2) eq. (3) uses rho_eff = c rho n_i: the agents enter as their mean, weighted
1/c against rho.  The evenly spaced circle remains the equilibrium (each
agent's mean bearing is pi/2 there), R = 2V/(pi k) is unchanged, and 8 of 8
random starts converged at n = 12 and 20 for rho = 0.5 and 5 (1500 s).

Target frame and speed hold (:func:`target_frame_commands`, the default)
------------------------------------------------------------------------
The law is flown on the path relative to the target: bearings from the
course of v_rel = v_g - v_T, eq. (3) -> the relative-path curvature, the
airspeed that makes |v_rel| = V (within ``airspeed_min..airspeed_max``:
evenly spaced rings need a constant relative speed; at constant airspeed the
agents bunch upwind by ~|w - v_T| / V) and the heading rate that realises
the curvature with the airspeed's change and the target's acceleration:
psi' (V_a cos c + dV_a/dpsi sin c) = kappa |v_rel|^2 + a_T . n, evaluated
``lead`` s ahead (half the law period).  For the ideal unicycle every
relative path then obeys the no-wind law about a target moving at constant
velocity in a steady wind.  The target's velocity (and acceleration) are
inputs: from the fused track, or none (static).  Inputs beyond bearings are
own navigation data and the target track, never the others' positions.

Pure numpy: no rclpy, no global state, no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .base import GuidanceOutput, LawInput, Prepared, SpecView

__all__ = [
    "LAW_NAME",
    "BearingCircularParams",
    "BearingCircularLaw",
    "turn_rates",
    "GroundTrack",
    "GroundTrackRates",
    "ground_track",
    "course_relative",
    "wind_scheduled_rho",
    "ground_track_turn_rates",
    "team_turn_rates",
    "WIND_RHO_GAIN",
    "predicted_radius",
    "gain_for_radius",
    "min_turn_radius",
    "max_turn_rate",
    "effective_rho",
    "first_order_hold",
    "HeldBearings",
    "TargetFrameCommands",
    "target_frame_commands",
    "team_commands",
]

LAW_NAME: str = "bearing_circular"
STANDARD_GRAVITY: float = 9.80665  # m/s^2
TWO_PI: float = 2.0 * math.pi
#: Default gain of the wind schedule of rho (see "Wind" above): rho_eff >= WIND_RHO_GAIN * n_i * |w| / V.
WIND_RHO_GAIN: float = 10.0
#: Below this fraction of the airspeed the ground course is not trusted (heading form used).
MIN_GROUND_SPEED_RATIO: float = 0.2


def wrap_pi(angle: ArrayLike) -> NDArray[np.float64]:
    """Wrap angles (rad) to (-pi, pi]; NaN stays NaN."""
    a = np.asarray(angle, dtype=float)
    w = math.pi - np.mod(math.pi - a, TWO_PI)
    return np.where(w <= -math.pi, w + TWO_PI, w)


def _finite_positive(value: float, name: str, unit: str) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be finite and > 0 {unit}, got {value!r}")
    return v


def predicted_radius(V: float, k: float) -> float:
    """Equilibrium circle radius R = 2V / (pi k), m (seed 002, Theorem 1).

    Args: V airspeed, m/s (> 0); k law gain, rad/s per rad (> 0).
    """
    return 2.0 * _finite_positive(V, "speed V", "m/s") / (math.pi * _finite_positive(k, "gain k", "1/s"))


def gain_for_radius(V: float, R: float) -> float:
    """Gain k giving the equilibrium radius R: k = 2V / (pi R) (inverse of Theorem 1)."""
    return 2.0 * _finite_positive(V, "speed V", "m/s") / (math.pi * _finite_positive(R, "radius R", "m"))


def min_turn_radius(V: float, bank_deg: float, g: float = STANDARD_GRAVITY) -> float:
    """Minimum radius of a coordinated level turn: V^2 / (g tan(bank)), m.

    Args: V airspeed, m/s; bank_deg bank-angle limit in (0, 90) degrees; g m/s^2.
    """
    V = _finite_positive(V, "speed V", "m/s")
    g = _finite_positive(g, "gravity g", "m/s^2")
    if not (0.0 < float(bank_deg) < 90.0):
        raise ValueError(f"bank_deg must be in (0, 90) degrees, got {bank_deg!r}")
    return V * V / (g * math.tan(math.radians(bank_deg)))


def max_turn_rate(V: float, bank_deg: float, g: float = STANDARD_GRAVITY) -> float:
    """Turn-rate limit of a coordinated level turn: g tan(bank) / V, rad/s."""
    return _finite_positive(V, "speed V", "m/s") / min_turn_radius(V, bank_deg, g)


def turn_rates(
    alpha_target: ArrayLike | None,
    alpha_others: ArrayLike,
    k: float,
    rho: float | ArrayLike,
    omega_max: float = math.inf,
    missing_target: Literal["drop", "zero"] = "drop",
) -> NDArray[np.float64]:
    """Seed 002 eq. (3) for a whole team (vectorised, no loops over vehicles).

    omega_i = sat_{omega_max}( k (rho alpha_i + sum_j alpha_ij) / (rho + n_i) )

    Args:
        alpha_target: (N,) bearing of the target from each agent, rad in
            [0, 2*pi); NaN where not seen; ``None`` = no target at all.
        alpha_others: (N, K) bearings of the others, rad in [0, 2*pi); NaN
            where not seen (for the team matrix K = N with a NaN diagonal,
            see ``uav_level1_vehicle.core.bearings.bearing_matrix``).
            Leading batch dims are allowed: (..., N, K) with (..., N).
        k: gain, 1/s (> 0).
        rho: pursuit gain, the target's weight (>= 0); a scalar or one per
            agent, (N,) (the wind-scheduled weight of :func:`wind_scheduled_rho`).
        omega_max: turn-rate limit, rad/s (> 0; inf = none).
        missing_target: how a missing target bearing is weighted (see module
            docstring): "drop" (default) removes rho from the denominator,
            "zero" keeps it and uses alpha_i = 0 (literal reading).

    Returns:
        (N,) turn rates, rad/s, in [0, omega_max] (0 for an agent seeing nothing).
    """
    _check_gains(k, rho, omega_max)
    others = np.asarray(alpha_others, dtype=float)
    if others.ndim < 2:
        raise ValueError(f"alpha_others must be (N, K), got shape {others.shape}")
    seen = np.isfinite(others)
    num = np.where(seen, others, 0.0).sum(axis=-1)
    den = seen.sum(axis=-1).astype(float)
    rho_a = np.broadcast_to(np.asarray(rho, dtype=float), num.shape)
    if alpha_target is not None:
        at = np.broadcast_to(np.asarray(alpha_target, dtype=float), num.shape)
        t_seen = np.isfinite(at)
        num = num + rho_a * np.where(t_seen, at, 0.0)
        if missing_target == "drop":
            den = den + rho_a * t_seen
        elif missing_target == "zero":
            den = den + rho_a
        else:
            raise ValueError(f"missing_target must be 'drop' or 'zero', got {missing_target!r}")
    elif missing_target == "zero":
        den = den + rho_a
    elif missing_target != "drop":
        raise ValueError(f"missing_target must be 'drop' or 'zero', got {missing_target!r}")
    with np.errstate(invalid="ignore", divide="ignore"):
        omega = np.where(den > 0.0, k * num / np.where(den > 0.0, den, 1.0), 0.0)
    return np.clip(omega, -omega_max, omega_max)


def _check_gains(k: float, rho: float | ArrayLike, omega_max: float) -> None:
    if not (math.isfinite(k) and k > 0.0):
        raise ValueError(f"gain k must be finite and > 0 (1/s), got {k!r}")
    r = np.asarray(rho, dtype=float)
    if not np.all(np.isfinite(r) & (r >= 0.0)):
        raise ValueError(f"pursuit gain rho must be finite and >= 0, got {rho!r}")
    if not (omega_max > 0.0):  # rejects NaN; inf allowed (no limit)
        raise ValueError(f"turn-rate limit omega_max must be > 0 rad/s (inf = none), got {omega_max!r}")


# ---------------------------------------------------------------- wind: the ground-track form
@dataclass(frozen=True)
class GroundTrack:
    """Own-ship navigation terms of the ground-track form (arrays of shape (..., N)).

    Attributes:
        crab: psi - chi, heading minus ground course, rad in (-pi, pi]; 0
            where not ``valid``.
        ground_speed: |v_g|, m/s.
        wind: (..., N, 2) wind estimate v_g - V (cos psi, sin psi), m/s ENU;
            0 where not ``valid``.
        factor: heading rate per unit of course-frame turn rate,
            V_g^2 / (V^2 cos(crab)); 1 where not ``valid``.
        valid: the ground velocity is usable (finite, V_g >= ``min_ground_speed_ratio`` V,
            cos(crab) > 0.1); elsewhere the law falls back to the seed's heading form.
    """

    crab: NDArray[np.float64]
    ground_speed: NDArray[np.float64]
    wind: NDArray[np.float64]
    factor: NDArray[np.float64]
    valid: NDArray[np.bool_]


def ground_track(
    heading: ArrayLike,
    ground_velocity: ArrayLike,
    airspeed: ArrayLike,
    min_ground_speed_ratio: float = MIN_GROUND_SPEED_RATIO,
) -> GroundTrack:
    """Crab angle, wind estimate and heading-rate factor from own navigation data.

    Args:
        heading: (..., N) psi, rad ENU (the frame the bearings are measured in).
        ground_velocity: (..., N, 2|3) GPS ground velocity, m/s ENU (z ignored).
        airspeed: (..., N) or scalar V, m/s (> 0).
        min_ground_speed_ratio: below this fraction of V the course is not trusted.
    """
    psi = np.asarray(heading, dtype=float)
    vg = np.asarray(ground_velocity, dtype=float)[..., :2]
    va = np.broadcast_to(np.asarray(airspeed, dtype=float), psi.shape)
    speed = np.hypot(vg[..., 0], vg[..., 1])
    chi = np.arctan2(vg[..., 1], vg[..., 0])
    crab = wrap_pi(psi - chi)
    cos_c = np.cos(crab)
    with np.errstate(invalid="ignore"):
        valid = (
            np.isfinite(speed) & np.isfinite(psi) & (va > 0.0) & (speed >= min_ground_speed_ratio * va) & (cos_c > 0.1)
        )
    safe_va = np.where(valid, va, 1.0)
    factor = np.where(valid, (speed / safe_va) ** 2 / np.where(valid, cos_c, 1.0), 1.0)
    air = np.stack([va * np.cos(psi), va * np.sin(psi)], axis=-1)
    wind = np.where(valid[..., None], vg - air, 0.0)
    return GroundTrack(np.where(valid, crab, 0.0), speed, wind, factor, valid)


def course_relative(alpha: ArrayLike, crab: ArrayLike) -> NDArray[np.float64]:
    """Heading-relative bearings -> bearings relative to the ground course, in [0, 2*pi).

    alpha_chi = alpha_psi + (psi - chi); ``crab`` (..., N) broadcasts over the
    last axis of (..., N, K) bearing matrices when passed as ``crab[..., None]``.
    NaN (not seen) stays NaN.
    """
    a = np.mod(np.asarray(alpha, dtype=float) + np.asarray(crab, dtype=float), TWO_PI)
    return np.where(a >= TWO_PI, 0.0, a)


def wind_scheduled_rho(
    rho: float, n_seen: ArrayLike, wind_speed: ArrayLike, airspeed: ArrayLike, gain: float = WIND_RHO_GAIN
) -> NDArray[np.float64]:
    """Target weight raised with the wind: rho_eff = max(rho, gain * n_i * |w| / V).

    Keeps the agents' share of eq. (3), n_i / rho_eff, below (V / |w|) / gain,
    which bounds the wind-forced radius oscillation (module docstring, "Wind").
    ``rho = 0`` (target ignored) and ``gain = 0`` (schedule off) leave rho as is.
    """
    n = np.asarray(n_seen, dtype=float)
    va = np.asarray(airspeed, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        want = np.where(va > 0.0, gain * n * np.asarray(wind_speed, dtype=float) / np.where(va > 0.0, va, 1.0), 0.0)
    want = np.where(np.isfinite(want), want, 0.0)
    if rho <= 0.0 or gain <= 0.0:
        return np.broadcast_to(np.float64(rho), np.broadcast_shapes(n.shape, want.shape)).copy()
    return np.maximum(rho, want)


@dataclass(frozen=True)
class GroundTrackRates:
    """Result of :func:`ground_track_turn_rates` (arrays of shape (..., N)).

    Attributes:
        omega: heading-rate command, rad/s, saturated at omega_max.
        omega_unsaturated: the same before saturation.
        omega_course: eq. (3) on course-relative bearings = V times the
            commanded ground-path curvature, rad/s.
        rho_eff: the target weight used (wind-scheduled).
        track: the navigation terms (:class:`GroundTrack`).
    """

    omega: NDArray[np.float64]
    omega_unsaturated: NDArray[np.float64]
    omega_course: NDArray[np.float64]
    rho_eff: NDArray[np.float64]
    track: GroundTrack


def ground_track_turn_rates(
    alpha_target: ArrayLike | None,
    alpha_others: ArrayLike,
    k: float,
    rho: float,
    heading: ArrayLike,
    ground_velocity: ArrayLike,
    airspeed: ArrayLike,
    omega_max: float = math.inf,
    missing_target: Literal["drop", "zero"] = "drop",
    wind_rho_gain: float = WIND_RHO_GAIN,
) -> GroundTrackRates:
    """Wind-compensated seed 002 law for a team (see module docstring, "Wind").

    1. rotate the heading-relative bearings into the ground-course frame
       (alpha + psi - chi), 2. raise rho with the estimated wind
       (:func:`wind_scheduled_rho`), 3. eq. (3) gives omega_c = V kappa, the
       ground-path curvature the unicycle law would fly, 4. command the
       heading rate that gives that ground curvature at constant airspeed:
       psi' = omega_c V_g^2 / (V^2 cos(psi - chi)).  With no wind (v_g = V
       (cos psi, sin psi)) every step is the identity and this is eq. (3).

    Args:
        alpha_target, alpha_others, k, rho, omega_max, missing_target: as
            :func:`turn_rates`, bearings measured from the heading.
        heading: (..., N) psi, rad.  ground_velocity: (..., N, 2|3), m/s.
        airspeed: (..., N) or scalar, m/s.
        wind_rho_gain: gain of the rho schedule (0 = off).
    """
    if not (math.isfinite(wind_rho_gain) and wind_rho_gain >= 0.0):
        raise ValueError(f"wind_rho_gain must be finite and >= 0, got {wind_rho_gain!r}")
    _check_gains(k, rho, omega_max)
    tr = ground_track(heading, ground_velocity, airspeed)
    others = course_relative(alpha_others, tr.crab[..., None])
    target = None if alpha_target is None else course_relative(alpha_target, tr.crab)
    n_seen = np.isfinite(others).sum(axis=-1)
    wind_speed = np.hypot(tr.wind[..., 0], tr.wind[..., 1])
    rho_eff = wind_scheduled_rho(rho, n_seen, wind_speed, airspeed, wind_rho_gain)
    omega_c = turn_rates(target, others, k, rho_eff, math.inf, missing_target)
    raw = omega_c * tr.factor
    return GroundTrackRates(np.clip(raw, -omega_max, omega_max), raw, omega_c, rho_eff, tr)


@dataclass(frozen=True)
class BearingCircularParams:
    """Parameters of the bearing-only circular law (seed 002 eq. (3)).

    Attributes:
        k: gain, 1/s (> 0).  R = 2V/(pi k): see :func:`gain_for_radius`.
        rho: pursuit gain, weight of the target bearing (>= 0); 1 when there
            is no target (seed 002, Conclusions).
        omega_max: vehicle turn-rate limit, rad/s (> 0; inf = none).
        altitude: altitude to hold, m (finite).
        airspeed: airspeed to hold, V in the seed, m/s (finite, > 0).
        ground_frame: 1 (default) = the wind-compensated ground-track form
            (:func:`ground_track_turn_rates`); 0 = the seed's eq. (3) on
            heading-relative bearings, literally.  Identical without wind.
        wind_rho_gain: gain of the wind schedule of rho in the ground-track
            form, rho_eff = max(rho, wind_rho_gain * n_i * |w| / V) (>= 0; 0 = off).
            With ``speed_hold`` only the part of the relative wind the airspeed
            limits cannot absorb counts (0 for an unlimited unicycle).
        normalize_agents: c >= 0; c > 0 (default 2) = the agents' bearings
            enter eq. (3) as their mean, weighted 1/c against rho (rho_eff =
            c * rho * n_i); 0 = the seed's sum (module docstring, "Large teams").
        target_frame: 1 (default) = fly the law in the target's frame with the
            target velocity (and acceleration) given to the law; 0 = ignore it.
        speed_hold: 1 (default) = command the airspeed that makes the speed
            relative to the target V (evenly spaced rings in wind and about a
            moving target); 0 = constant airspeed V (the seed).
        airspeed_min, airspeed_max: airspeed limits of ``speed_hold``, m/s.
        lead: s (in [0, 1]); the heading-rate factor and the airspeed are
            evaluated at the heading ``lead`` s ahead: half the law period
            (0.05 s at 10 Hz) removes the once-per-orbit error of holding a
            command whose wind factor varies around the orbit.
    """

    k: float = 0.1
    rho: float = 1.0
    omega_max: float = math.inf
    altitude: float = 100.0
    airspeed: float = 15.0
    ground_frame: float = 1.0
    wind_rho_gain: float = WIND_RHO_GAIN
    normalize_agents: float = 2.0
    target_frame: float = 1.0
    speed_hold: float = 1.0
    airspeed_min: float = 0.0
    airspeed_max: float = math.inf
    lead: float = 0.05

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, float(getattr(self, f.name)))
        _check_gains(self.k, self.rho, self.omega_max)
        if not math.isfinite(self.altitude):
            raise ValueError(f"altitude must be finite (m), got {self.altitude!r}")
        if not (math.isfinite(self.airspeed) and self.airspeed > 0.0):
            raise ValueError(f"airspeed must be finite and > 0 m/s, got {self.airspeed!r}")
        if self.ground_frame not in (0.0, 1.0):
            raise ValueError(
                f"ground_frame must be 0 (heading form) or 1 (ground-track form), got {self.ground_frame!r}"
            )
        if not (math.isfinite(self.wind_rho_gain) and self.wind_rho_gain >= 0.0):
            raise ValueError(f"wind_rho_gain must be finite and >= 0 (0 = off), got {self.wind_rho_gain!r}")
        if not (math.isfinite(self.normalize_agents) and self.normalize_agents >= 0.0):
            raise ValueError(
                f"normalize_agents must be finite and >= 0 (0 = the seed's sum), got {self.normalize_agents!r}"
            )
        for name in ("target_frame", "speed_hold"):
            if getattr(self, name) not in (0.0, 1.0):
                raise ValueError(f"{name} must be 0 (off) or 1 (on), got {getattr(self, name)!r}")
        if not (math.isfinite(self.lead) and 0.0 <= self.lead <= 1.0):
            raise ValueError(f"lead must be in [0, 1] s, got {self.lead!r}")
        lo, hi = self.airspeed_min, self.airspeed_max
        if not (math.isfinite(lo) and 0.0 <= lo <= self.airspeed and hi >= self.airspeed):  # hi may be inf
            raise ValueError(
                f"airspeed limits must satisfy 0 <= airspeed_min <= airspeed <= airspeed_max (m/s), "
                f"got {lo!r} <= {self.airspeed!r} <= {hi!r}"
            )

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> BearingCircularParams:
        """Build from a FormationSpec gains mapping; unknown keys are rejected."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown bearing_circular parameter(s) {unknown}; expected a subset of {sorted(known)}")
        return cls(**{key: float(v) for key, v in values.items()})

    @property
    def predicted_radius(self) -> float:
        """R = 2 V / (pi k) at ``airspeed`` (seed 002, Theorem 1), m."""
        return predicted_radius(self.airspeed, self.k)

    @property
    def equilibrium_turn_rate(self) -> float:
        """omega at equilibrium, k pi / 2 = V / R, rad/s."""
        return self.k * math.pi / 2.0

    def check_feasible(self) -> None:
        """Raise ValueError if the equilibrium turn needs more than ``omega_max``.

        The law commands up to 2 pi k in transients (saturated there, which
        is harmless), but the equilibrium needs k pi / 2 without saturation.
        """
        w_eq = self.equilibrium_turn_rate
        if w_eq > self.omega_max:
            raise ValueError(
                f"infeasible bearing_circular spec: equilibrium turn rate k*pi/2 = {w_eq:.4f} rad/s "
                f"exceeds omega_max = {self.omega_max:.4f} rad/s (R_pred = {self.predicted_radius:.1f} m "
                f"< min turn radius V/omega_max = {self.airspeed / self.omega_max:.1f} m); "
                f"need k <= {2.0 * self.omega_max / math.pi:.4f}"
            )


def team_turn_rates(
    p: BearingCircularParams,
    alpha_target: ArrayLike | None,
    alpha_others: ArrayLike,
    heading: ArrayLike,
    ground_velocity: ArrayLike,
) -> NDArray[np.float64]:
    """Heading-rate commands of a team at constant airspeed, (..., N) rad/s (the form before issue 13).

    Kept for the wind study and its tests: it ignores ``normalize_agents``,
    ``target_frame`` and ``speed_hold`` (the default law is
    :func:`team_commands`, which also returns the airspeed command).
    ``p.ground_frame`` selects :func:`ground_track_turn_rates`
    (with V = ``p.airspeed``, the airspeed the law commands and the
    autopilot holds) or the literal :func:`turn_rates`, which ignores the
    heading and ground velocity.
    """
    if p.ground_frame:
        return ground_track_turn_rates(
            alpha_target,
            alpha_others,
            p.k,
            p.rho,
            heading,
            ground_velocity,
            p.airspeed,
            p.omega_max,
            wind_rho_gain=p.wind_rho_gain,
        ).omega
    return turn_rates(alpha_target, alpha_others, p.k, p.rho, p.omega_max)


class BearingCircularLaw:
    """Per-vehicle :class:`~.base.FormationLaw` for seed 002 eq. (3).

    Uses only ``inp.target_bearing`` and ``inp.bearings`` about the others;
    of its own state, the ground-track form (``ground_frame = 1``) also uses
    ``inp.yaw`` and ``inp.velocity`` (GPS) to rotate the bearings to the
    ground course and to realise the ground curvature, with V = the
    commanded airspeed ``airspeed`` (the seed's constant V, which the
    autopilot holds).  ``inp.speed`` is not used: the stack's state estimate
    has no airspeed and fills in the ground speed there, which in wind is
    not V.  Neighbour positions and velocities are ignored (the law is
    bearing-only).
    """

    name: str = LAW_NAME
    uses_bearings: bool = True  # the agent passes the bearings (and sends nothing without fresh ones)

    def prepare(self, spec: SpecView, vehicle_id: str) -> Prepared:
        """The spec check: gains k, rho, omega_max (optionally ground_frame, wind_rho_gain), altitude, airspeed.

        Refuses (ValueError) parameters :class:`BearingCircularParams` refuses or that are not flyable
        (``check_feasible``); ``target_id`` / ``has_center`` select the target bearing (in the agent).
        """
        p = BearingCircularParams.from_mapping({**spec.gains, "altitude": spec.altitude, "airspeed": spec.airspeed})
        p.check_feasible()
        form = (
            f"ground-track form, wind rho gain {p.wind_rho_gain:g}" if p.ground_frame else "heading form (seed literal)"
        )
        summary = f"k={p.k:.4f}, rho={p.rho:g}, predicted R={p.predicted_radius:.1f} m about '{spec.target_id}', {form}"
        return Prepared(spec, self, 0.0, lambda t, nb, own: p, summary)

    def compute(self, inp: LawInput, spec_params: BearingCircularParams | Mapping[str, Any]) -> GuidanceOutput:
        """Heading-rate command of one vehicle (seed 002 eq. (3), saturated)."""
        p = (
            spec_params
            if isinstance(spec_params, BearingCircularParams)
            else BearingCircularParams.from_mapping(spec_params)
        )
        others = inp.bearings[None, :]
        target = None if inp.target_bearing is None else np.array([inp.target_bearing])
        airspeed_cmd = p.airspeed
        extra: dict[str, Any] = {"frame": "heading"}
        if p.ground_frame:
            vt = getattr(inp, "target_velocity", None)
            at_ = getattr(inp, "target_acceleration", None)
            sol = target_frame_commands(
                p,
                target,
                others,
                np.array([inp.yaw]),
                inp.velocity[None, :],
                # the measured airspeed matters once the airspeed varies (speed hold); the node passes the
                # state's airspeed when it has one; at constant airspeed the commanded V is used
                np.array([inp.speed]) if p.speed_hold else None,
                None if vt is None else np.asarray(vt, dtype=float)[None, :],
                None if at_ is None else np.asarray(at_, dtype=float)[None, :],
            )
            raw = float(sol.omega_unsaturated[0])
            airspeed_cmd = float(sol.airspeed[0])
            extra = {
                "frame": "target" if bool(sol.valid[0]) else "heading (no usable ground velocity)",
                "relative_wind": float(np.hypot(*sol.relative_wind[0])),
                "rho_eff": float(sol.rho_eff[0]),
                "omega_course": float(sol.omega_course[0]),
                "target_velocity_used": bool(vt is not None and p.target_frame),
            }
        else:
            rho = effective_rho(p, np.isfinite(others).sum(axis=-1))
            raw = float(turn_rates(target, others, p.k, rho, math.inf)[0])
        omega = min(raw, p.omega_max) if raw >= 0.0 else max(raw, -p.omega_max)
        return GuidanceOutput(
            mode="heading_rate",
            law=self.name,
            heading_rate=omega,
            altitude=p.altitude,
            airspeed=airspeed_cmd,
            diagnostics={
                "n_seen": int(np.isfinite(inp.bearings).sum()),
                "target_seen": inp.target_bearing is not None,
                "omega_unsaturated": raw,
                "saturated": omega != raw,
                "predicted_radius": p.predicted_radius,
                **extra,
            },
        )


# ---------------------------------------------------------------- held bearings: first-order hold in the world frame
#: LOS rates above this are not trusted for the hold (rad/s); the turn-rate limit of the seed's MAVs is ~0.4.
LOS_RATE_MAX: float = 1.0


def first_order_hold(
    alpha_sample: ArrayLike,
    heading_sample: ArrayLike,
    los_rate: ArrayLike,
    age: ArrayLike,
    heading_now: ArrayLike,
) -> NDArray[np.float64]:
    """Held heading-relative bearings brought to now (module docstring, "Held bearings").

    alpha_now = alpha_s + psi_s + lambda' * age - psi_now, in [0, 2*pi): the
    line of sight of the sample (world frame, alpha_s + psi_s) extrapolated at
    its rate ``los_rate`` (from the last two samples) and seen from the
    current heading.  ``los_rate = 0`` is the heading-only propagation;
    ``los_rate = psi'`` (own turn rate) is the plain hold.  NaN stays NaN.
    Arrays broadcast: bearings (..., N[, K]) with headings (..., N[, 1]).
    """
    a = (
        np.asarray(alpha_sample, dtype=float)
        + np.asarray(heading_sample, dtype=float)
        + np.asarray(los_rate, dtype=float) * np.asarray(age, dtype=float)
        - np.asarray(heading_now, dtype=float)
    )
    a = np.mod(a, TWO_PI)
    return np.where(a >= TWO_PI, 0.0, a)


class HeldBearings:
    """One vehicle's held bearings with the first-order hold (per source id; no rclpy).

    ``sample(t, heading, bearings)`` stores a new sensor sample (a mapping id ->
    heading-relative bearing, rad; the own heading at the sample time) and
    updates each source's line-of-sight rate from its previous sample (not
    older than ``max_gap`` s; clipped at ``LOS_RATE_MAX``).  ``at(t, heading)``
    returns the bearings propagated to ``t`` (:func:`first_order_hold`), in the
    order of the last sample; a source seen once has rate 0 (heading-only
    propagation) until its second sample.  ``hold = False`` returns the plain
    held bearings (the seed's literal reading).
    """

    def __init__(self, max_gap: float = 2.5, hold: bool = True) -> None:
        if not (math.isfinite(max_gap) and max_gap > 0.0):
            raise ValueError(f"max_gap must be finite and > 0 s, got {max_gap!r}")
        self.max_gap = max_gap
        self.hold = hold
        self._t = math.nan
        self._psi = math.nan
        self._los: dict[str, float] = {}
        self._rate: dict[str, float] = {}
        self._alpha: dict[str, float] = {}

    def sample(self, t: float, heading: float, bearings: Mapping[str, float]) -> None:
        if not (math.isfinite(t) and math.isfinite(heading)):
            raise ValueError(f"sample time and heading must be finite, got t={t!r}, heading={heading!r}")
        dt = t - self._t if math.isfinite(self._t) else math.inf
        if dt <= 0.0:
            return  # a re-published sample: nothing new
        los, rate = {}, {}
        for sid, a in bearings.items():
            if not math.isfinite(a):
                continue
            lam = float(a) + heading
            prev = self._los.get(sid)
            r = 0.0
            if prev is not None and dt <= self.max_gap:
                r = float(wrap_pi(lam - prev)) / dt
                r = r if abs(r) <= LOS_RATE_MAX else 0.0
            los[sid], rate[sid] = lam, r
        self._t, self._psi = t, heading
        self._los, self._rate = los, rate
        self._alpha = {sid: float(a) for sid, a in bearings.items() if math.isfinite(a)}

    def at(self, t: float, heading: float) -> dict[str, float]:
        if not math.isfinite(self._t):
            return {}
        if not self.hold:
            return dict(self._alpha)
        age = max(t - self._t, 0.0)
        return {
            sid: float(first_order_hold(self._alpha[sid], self._psi, self._rate[sid], age, heading))
            for sid in self._alpha
        }

    @property
    def sample_time(self) -> float:
        return self._t


# ---------------------------------------------------------------- the law in the target's frame, speed held
def effective_rho(p: BearingCircularParams, n_seen: ArrayLike) -> NDArray[np.float64]:
    """rho as eq. (3) uses it: c * rho * n_i with ``normalize_agents = c > 0`` (agents' mean), else rho."""
    n = np.asarray(n_seen, dtype=float)
    c = p.normalize_agents
    return c * p.rho * np.maximum(n, 1.0) if c > 0.0 else np.broadcast_to(np.float64(p.rho), n.shape).copy()


@dataclass(frozen=True)
class TargetFrameCommands:
    """Result of :func:`target_frame_commands` (arrays of shape (..., N)).

    Attributes:
        omega: heading-rate command, rad/s, saturated at omega_max.
        omega_unsaturated: the same before saturation.
        airspeed: airspeed command, m/s (V without ``speed_hold``).
        omega_course: eq. (3) on bearings from the course relative to the target, rad/s.
        rho_eff: the target weight used.
        relative_wind: (..., N, 2) estimate of w - v_T (air mass relative to the target), m/s.
        valid: the relative velocity was usable (elsewhere the heading form was flown).
    """

    omega: NDArray[np.float64]
    omega_unsaturated: NDArray[np.float64]
    airspeed: NDArray[np.float64]
    omega_course: NDArray[np.float64]
    rho_eff: NDArray[np.float64]
    relative_wind: NDArray[np.float64]
    valid: NDArray[np.bool_]


def target_frame_commands(
    p: BearingCircularParams,
    alpha_target: ArrayLike | None,
    alpha_others: ArrayLike,
    heading: ArrayLike,
    ground_velocity: ArrayLike,
    airspeed: ArrayLike | None = None,
    target_velocity: ArrayLike | None = None,
    target_acceleration: ArrayLike | None = None,
) -> TargetFrameCommands:
    """The default law for a team: eq. (3) flown on the path relative to the target (module docstring).

    Args:
        p: parameters (``ground_frame`` must be 1; use :func:`team_commands`).
        alpha_target, alpha_others: heading-relative bearings as :func:`turn_rates`.
        heading: (..., N) psi, rad.  ground_velocity: (..., N, 2|3) GPS velocity, m/s.
        airspeed: (..., N) measured airspeed, m/s (None: ``p.airspeed``).
        target_velocity: (2|3,) or (..., N, 2|3) target ground velocity, m/s
            (None or ``p.target_frame = 0``: a static target).
        target_acceleration: the same for its acceleration, m/s^2 (None: 0).
    """
    psi = np.asarray(heading, dtype=float)
    vg = np.asarray(ground_velocity, dtype=float)[..., :2]
    V = p.airspeed
    va_now = np.broadcast_to(np.asarray(V if airspeed is None else airspeed, dtype=float), psi.shape)
    va_now = np.where(np.isfinite(va_now) & (va_now > 0.0), va_now, V)
    vt = np.zeros(2) if target_velocity is None or not p.target_frame else np.asarray(target_velocity, float)[..., :2]
    at_ = (
        np.zeros(2)
        if target_acceleration is None or not p.target_frame
        else np.asarray(target_acceleration, float)[..., :2]
    )
    vt = np.where(np.isfinite(vt), vt, 0.0)
    at_ = np.where(np.isfinite(at_), at_, 0.0)
    e = np.stack([np.cos(psi), np.sin(psi)], axis=-1)
    w_rel = vg - vt - va_now[..., None] * e  # air mass relative to the target
    w_rel = np.where(np.isfinite(w_rel), w_rel, 0.0)
    g0 = _relative_geometry(p, psi, w_rel)
    crab = np.where(g0["valid"], g0["crab"], 0.0)
    others = course_relative(alpha_others, crab[..., None])
    target = None if alpha_target is None else course_relative(alpha_target, crab)
    n_seen = np.isfinite(others).sum(axis=-1)
    rho0 = effective_rho(p, n_seen)
    if p.wind_rho_gain > 0.0 and p.rho > 0.0:
        sched = p.wind_rho_gain * np.maximum(n_seen, 1.0) * g0["w_res"] / V
        rho_eff = np.maximum(rho0, np.where(np.isfinite(sched), sched, 0.0))
    else:
        rho_eff = rho0
    omega_c = turn_rates(target, others, p.k, rho_eff, math.inf, "drop")
    raw = _heading_rate(omega_c, V, g0, at_)
    g1 = g0
    if p.lead > 0.0:  # the command is held until the next law step: realise it at the mid-step heading
        g1 = _relative_geometry(p, psi + p.lead * np.clip(raw, -p.omega_max, p.omega_max), w_rel)
        g1["valid"] = g1["valid"] & g0["valid"]
        raw = _heading_rate(omega_c, V, g1, at_)
    valid = g1["valid"]
    va_out = np.where(valid, g1["va_cmd"], V)
    return TargetFrameCommands(np.clip(raw, -p.omega_max, p.omega_max), raw, va_out, omega_c, rho_eff, w_rel, valid)


def _relative_geometry(p: BearingCircularParams, psi: NDArray[np.float64], w_rel: NDArray[np.float64]) -> dict:
    """Airspeed command, the relative course and the heading-rate denominator at heading ``psi``."""
    V = p.airspeed
    e = np.stack([np.cos(psi), np.sin(psi)], axis=-1)
    e_l = np.stack([-np.sin(psi), np.cos(psi)], axis=-1)
    we = np.sum(e * w_rel, axis=-1)
    wl = np.sum(e_l * w_rel, axis=-1)
    disc = V * V - wl * wl
    if p.speed_hold:  # airspeed that makes |V_a e + w_rel| = V, within the limits
        root = np.sqrt(np.maximum(disc, 0.0))
        va_want = np.where(disc > 0.0, -we + root, V)
        va_cmd = np.clip(va_want, p.airspeed_min, p.airspeed_max)
        free = (disc > 0.0) & (va_want >= p.airspeed_min) & (va_want <= p.airspeed_max)
        with np.errstate(invalid="ignore", divide="ignore"):
            dva = np.where(free, -wl + wl * we / np.where(root > 0.0, root, 1.0), 0.0)
        # the part of the relative wind the airspeed limits cannot absorb (drives the rho schedule)
        w_res = np.maximum(np.hypot(we, wl) - min(V - p.airspeed_min, p.airspeed_max - V), 0.0)
    else:
        va_cmd = np.full(np.shape(psi), V)
        dva = np.zeros(np.shape(psi))
        w_res = np.hypot(we, wl)
    v_rel = va_cmd[..., None] * e + w_rel  # the relative velocity the command will fly
    spd = np.hypot(v_rel[..., 0], v_rel[..., 1])
    chi = np.arctan2(v_rel[..., 1], v_rel[..., 0])
    crab = wrap_pi(psi - chi)
    den = va_cmd * np.cos(crab) + dva * np.sin(crab)
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(spd) & np.isfinite(psi) & (spd >= MIN_GROUND_SPEED_RATIO * V) & (den > 0.1 * va_cmd)
    return {"va_cmd": va_cmd, "w_res": w_res, "spd": spd, "chi": chi, "crab": crab, "den": den, "valid": valid}


def _heading_rate(omega_c: NDArray[np.float64], V: float, g: dict, a_t: NDArray[np.float64]) -> NDArray[np.float64]:
    """psi' = (kappa |v_rel|^2 + a_T . n) / (V_a cos c + dV_a/dpsi sin c), kappa = omega_c / V."""
    chi = g["chi"]
    n_l = np.stack([-np.sin(chi), np.cos(chi)], axis=-1)
    a_n = np.sum(np.broadcast_to(a_t, n_l.shape) * n_l, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = (omega_c / V * g["spd"] ** 2 + a_n) / np.where(g["valid"], g["den"], 1.0)
    return np.where(g["valid"], rel, omega_c)


def team_commands(
    p: BearingCircularParams,
    alpha_target: ArrayLike | None,
    alpha_others: ArrayLike,
    heading: ArrayLike,
    ground_velocity: ArrayLike,
    airspeed: ArrayLike | None = None,
    target_velocity: ArrayLike | None = None,
    target_acceleration: ArrayLike | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(heading rate, airspeed) commands of a team, (..., N) each: the default law or the seed's.

    ``p.ground_frame = 1``: :func:`target_frame_commands`; 0: the literal eq.
    (3) on heading-relative bearings (with ``normalize_agents``) at airspeed V.
    """
    if p.ground_frame:
        c = target_frame_commands(
            p, alpha_target, alpha_others, heading, ground_velocity, airspeed, target_velocity, target_acceleration
        )
        return c.omega, c.airspeed
    others = np.asarray(alpha_others, dtype=float)
    rho = effective_rho(p, np.isfinite(others).sum(axis=-1))
    omega = turn_rates(alpha_target, others, p.k, rho, p.omega_max)
    return omega, np.full(omega.shape, p.airspeed)
