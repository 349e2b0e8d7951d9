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

Pure numpy: no rclpy, no global state, no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .base import GuidanceOutput, LawInput

__all__ = [
    "LAW_NAME",
    "BearingCircularParams",
    "BearingCircularLaw",
    "turn_rates",
    "predicted_radius",
    "gain_for_radius",
    "min_turn_radius",
    "max_turn_rate",
]

LAW_NAME: str = "bearing_circular"
STANDARD_GRAVITY: float = 9.80665  # m/s^2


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
    rho: float,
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
        rho: pursuit gain, the target's weight (>= 0).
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
    if alpha_target is not None:
        at = np.broadcast_to(np.asarray(alpha_target, dtype=float), num.shape)
        t_seen = np.isfinite(at)
        num = num + rho * np.where(t_seen, at, 0.0)
        if missing_target == "drop":
            den = den + rho * t_seen
        elif missing_target == "zero":
            den = den + rho
        else:
            raise ValueError(f"missing_target must be 'drop' or 'zero', got {missing_target!r}")
    elif missing_target == "zero":
        den = den + rho
    elif missing_target != "drop":
        raise ValueError(f"missing_target must be 'drop' or 'zero', got {missing_target!r}")
    with np.errstate(invalid="ignore", divide="ignore"):
        omega = np.where(den > 0.0, k * num / np.where(den > 0.0, den, 1.0), 0.0)
    return np.clip(omega, -omega_max, omega_max)


def _check_gains(k: float, rho: float, omega_max: float) -> None:
    if not (math.isfinite(k) and k > 0.0):
        raise ValueError(f"gain k must be finite and > 0 (1/s), got {k!r}")
    if not (math.isfinite(rho) and rho >= 0.0):
        raise ValueError(f"pursuit gain rho must be finite and >= 0, got {rho!r}")
    if not (omega_max > 0.0):  # rejects NaN; inf allowed (no limit)
        raise ValueError(f"turn-rate limit omega_max must be > 0 rad/s (inf = none), got {omega_max!r}")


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
    """

    k: float = 0.1
    rho: float = 1.0
    omega_max: float = math.inf
    altitude: float = 100.0
    airspeed: float = 15.0

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, float(getattr(self, f.name)))
        _check_gains(self.k, self.rho, self.omega_max)
        if not math.isfinite(self.altitude):
            raise ValueError(f"altitude must be finite (m), got {self.altitude!r}")
        if not (math.isfinite(self.airspeed) and self.airspeed > 0.0):
            raise ValueError(f"airspeed must be finite and > 0 m/s, got {self.airspeed!r}")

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


class BearingCircularLaw:
    """Per-vehicle :class:`~.base.FormationLaw` for seed 002 eq. (3).

    Uses only ``inp.target_bearing`` and ``inp.bearings``; positions and
    velocities in the input are ignored (the law is bearing-only).
    """

    name: str = LAW_NAME

    def compute(self, inp: LawInput, spec_params: BearingCircularParams | Mapping[str, Any]) -> GuidanceOutput:
        """Heading-rate command of one vehicle (seed 002 eq. (3), saturated)."""
        p = (
            spec_params
            if isinstance(spec_params, BearingCircularParams)
            else BearingCircularParams.from_mapping(spec_params)
        )
        others = inp.bearings[None, :]
        target = None if inp.target_bearing is None else np.array([inp.target_bearing])
        raw = float(turn_rates(target, others, p.k, p.rho, math.inf)[0])
        omega = min(raw, p.omega_max) if raw >= 0.0 else max(raw, -p.omega_max)
        return GuidanceOutput(
            mode="heading_rate",
            law=self.name,
            heading_rate=omega,
            altitude=p.altitude,
            airspeed=p.airspeed,
            diagnostics={
                "n_seen": int(np.isfinite(inp.bearings).sum()),
                "target_seen": inp.target_bearing is not None,
                "omega_unsaturated": raw,
                "saturated": omega != raw,
                "predicted_radius": p.predicted_radius,
            },
        )
