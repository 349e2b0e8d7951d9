"""Differential-game pursuit formation law (seed 000, ARCHITECTURE.md §6.1).

Source: seed 000 (Vachtsevanos, Tang, Reimann, "An Intelligent Approach to
Coordinated Control of Multiple Unmanned Aerial Vehicles", AHS 2004),
sections "Formation Control as a Pursuit Game", "Two-Vehicle Example",
"Simulation Results ..." and "Collision Avoidance".

Game.  The team is the pursuer, the formation slots are the evader.  Vehicle
i is a point mass ``x' = v, v' = F u - k v, |u| = 1`` (seed: the "point
helicopters", u given by two angles); its slot moves with its own bound
``F_d`` and drag ``k_d``.  The main equation (seed eq. (1))
``min_phi max_psi [sum_j V_j f_j + G] = 0`` with Lemma 1
(``max_theta a cos(theta) + b sin(theta) = rho = sqrt(a^2 + b^2)`` at
``(cos, sin) = (a, b) / rho``) gives bang-bang strategies: full thrust along
``-V_v / |V_v|`` for the vehicle and ``+V_vd / |V_vd|`` for the slot, where
``V_v`` is the gradient of the value with respect to the vehicle velocity.
For the terminal condition "position error zero" the retrograde path
equations give, per axis, the closed form

    V_v = (x - x_d) (1 - e^{-k t}) / k                 (seed, after Lemma 1)

so the *pure law* (mode ``'pure'``) thrusts from the vehicle to its slot,
``u = -(x - x_d) / |x - x_d|``.

Reconstructions and deviations (the seed gives no formulas for these):

* Velocity-aware form (mode ``'zem'``, ARCHITECTURE.md §6.1 (b)).  The
  direction is taken along minus the zero-effort miss over a horizon tau,
  ``z = (x - x_d) + (v - v_d) (1 - e^{-k tau}) / k`` -- the relative position
  after tau if neither vehicle nor slot thrusts (both with drag k).  For
  ``v = v_d`` it is the pure law.  The pure law ignores the relative velocity
  and overshoots; the ZEM form slides onto ``z = 0``, i.e. the error decays
  like ``e^{-t / phi}``.
* Chatter cure (the seed: "switching controllers at some error threshold").
  Inside ``|x - x_d| <= terminal_threshold`` a bounded linear law replaces
  the bang-bang one: ``a = a_d + k v_d - K_p e - K_d e'`` (e = x - x_d),
  scaled back to ``|a| <= F``.  ``a_d + k v_d`` is the force that keeps a
  vehicle on a slot moving with acceleration ``a_d``; without saturation the
  error obeys ``e'' + (K_d + k) e' + K_p e = 0``.  ``a_d`` is the slot
  acceleration when known (0 otherwise).
* Collision avoidance "by designing the value function so that it ensures
  that the two vehicles move away from one another when they come too close"
  (seed, "Collision Avoidance").  The vehicle's value gets, for each other
  vehicle j whose separation ``d*_ij = min(|r_ij|, |rho_ij|)`` is below the
  safety radius ``R_s`` (seed: 2 units), a barrier term
  ``beta_ij = w (R_s - R_c) / (d*_ij - R_c)`` along the predicted relative
  position ``rho_ij = r_ij + (v_i - v_j) (1 - e^{-k tau_a}) / k``
  (``r_ij = x_i - x_j``, horizon ``tau_a``; ``tau_a = 0`` uses the actual
  separation).  ``beta`` equals ``w`` at ``R_s`` and grows without bound
  towards the collision radius ``R_c`` (seed: a collision is a distance <= 1).
  The thrust is then full, along ``s_i + sum_j beta_ij rho_ij / |rho_ij|``
  (``s_i`` = the slot term, a unit vector outside the terminal region).
  With ``w > 1`` and a single conflicting neighbour both thrusts have a
  positive component along their own ``rho`` -- they point apart -- and the
  predicted separation grows.  The prediction makes a closing pair brake
  before its actual separation reaches ``R_s``.  A pair that does not close
  (e.g. trailing on one circle, seed Figs. 9-10) slides along the boundary
  of the region and, sampled, dips a few cm inside it; ``avoidance_margin``
  (default 0) moves the boundary out to ``R_s + margin`` so that the
  separation stays >= R_s (the experiments use 0.1 m).  As the seed notes, this
  changes the value without changing the dynamics, so convergence time is no
  longer guaranteed, and with several vehicles on one slot collisions are
  not excluded (seed Fig. 13: their count rises with the team size).  With
  this barrier (unbounded at R_c) and the prediction, the Fig. 13 experiment
  of ``differential_game_sim`` has no collision up to 20 vehicles: the
  seed's rising curve is reproduced only without the avoidance term.
* Reachability (seed, Conclusion: the game tells "whether a designated
  formation flight path is reachable"): see :func:`reachability`.

Pure numpy: no rclpy, no global state, no I/O.
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .base import GuidanceOutput, LawInput, Neighbors, Prepared, SpecView, member_index

__all__ = [
    "LAW_NAME",
    "MODES",
    "DifferentialGameParams",
    "DifferentialGameSpec",
    "DifferentialGameLaw",
    "GameGuidance",
    "Reachability",
    "drag_factor",
    "value_velocity_gradient",
    "miss_vectors",
    "avoidance_terms",
    "guidance",
    "thrust_directions",
    "reachability",
    "reachability_circle",
    "reachability_evader",
]

LAW_NAME: str = "differential_game"
MODES: tuple[str, ...] = ("pure", "zem")
_TINY = 1e-12
_BARRIER_CAP = 1e6  # beta at or inside the collision radius, in units of w


def drag_factor(k: ArrayLike, t: ArrayLike) -> NDArray[np.float64] | float:
    """``(1 - e^{-k t}) / k`` elementwise (``t`` for ``k = 0``): seed 000's V_v factor, s."""
    kk = np.asarray(k, dtype=float)
    tt = np.asarray(t, dtype=float)
    u = kk * tt
    small = np.abs(u) < 1e-8
    us = np.where(small, 1.0, u)
    out = tt * np.where(small, 1.0 - u / 2.0, -np.expm1(-us) / us)
    return float(out) if out.ndim == 0 else out


def value_velocity_gradient(x: ArrayLike, x_d: ArrayLike, k: float, t: float) -> NDArray[np.float64]:
    """Seed 000 closed form ``V_v = (x - x_d)(1 - e^{-k t}) / k`` per axis (t = time of the retrograde path)."""
    return (np.asarray(x, dtype=float) - np.asarray(x_d, dtype=float)) * drag_factor(k, t)


def _check(cond: bool, msg: str) -> None:
    if not cond:
        raise ValueError(msg)


def _finite(v: float) -> bool:
    return math.isfinite(v)


@dataclass(frozen=True)
class DifferentialGameParams:
    """Parameters of the differential-game pursuit law (seed 000; module docstring).

    Attributes:
        F: vehicle acceleration limit, m/s^2 (> 0).
        k_drag: vehicle linear drag k, 1/s (>= 0).
        mode: ``'pure'`` (thrust to the slot, seed's closed form) or ``'zem'``
            (thrust against the zero-effort miss over ``horizon``).
        horizon: ZEM horizon tau, s (> 0; used in mode 'zem').
        terminal_threshold: position error below which the bounded linear law
            takes over, m (>= 0; 0 = pure bang-bang everywhere, the seed's law).
        linear_gain: K_p of the linear law, 1/s^2 (> 0).
        linear_damping: K_d of the linear law, 1/s (>= 0); ``None`` = critical
            damping of the error, ``max(2 sqrt(K_p) - k, 0)``.
        safety_radius: separation below which the avoidance term acts, m (seed: 2).
        collision_radius: separation at which the barrier is infinite, m
            (seed: a collision is a distance <= 1; 0 < R_c < R_s).
        avoidance_weight: w, weight of the avoidance term (>= 0; 0 = no
            avoidance; > 1 guarantees a pair's thrusts point apart).
        avoidance_horizon: prediction horizon of the pair separation, s (>= 0).
        avoidance_margin: the term acts inside ``safety_radius + avoidance_margin``,
            m (>= 0; default 0 = exactly inside R_s).  A small margin keeps the
            sampled closed loop at or above R_s (module docstring).
    """

    F: float = 1.0
    k_drag: float = 0.5
    mode: Literal["pure", "zem"] = "zem"
    horizon: float = 1.0
    terminal_threshold: float = 0.5
    linear_gain: float = 4.0
    linear_damping: float | None = None
    safety_radius: float = 2.0
    collision_radius: float = 1.0
    avoidance_weight: float = 2.0
    avoidance_horizon: float = 1.0
    avoidance_margin: float = 0.0

    def __post_init__(self) -> None:
        s = object.__setattr__
        for f in fields(self):
            if f.name in ("mode", "linear_damping"):
                continue
            try:
                s(self, f.name, float(getattr(self, f.name)))
            except (TypeError, ValueError):
                raise ValueError(f"{f.name} must be a number, got {getattr(self, f.name)!r}") from None
        _check(self.mode in MODES, f"mode must be one of {MODES}, got {self.mode!r}")
        _check(_finite(self.F) and self.F > 0.0, f"F (acceleration limit) must be finite and > 0 m/s^2, got {self.F!r}")
        _check(_finite(self.k_drag) and self.k_drag >= 0.0, f"k_drag must be finite and >= 0 1/s, got {self.k_drag!r}")
        _check(_finite(self.horizon) and self.horizon > 0.0, f"horizon must be finite and > 0 s, got {self.horizon!r}")
        _check(
            _finite(self.terminal_threshold) and self.terminal_threshold >= 0.0,
            f"terminal_threshold must be finite and >= 0 m (0 = off), got {self.terminal_threshold!r}",
        )
        _check(
            _finite(self.linear_gain) and self.linear_gain > 0.0,
            f"linear_gain must be finite and > 0 1/s^2, got {self.linear_gain!r}",
        )
        if self.linear_damping is None:
            s(self, "linear_damping", max(2.0 * math.sqrt(self.linear_gain) - self.k_drag, 0.0))
        else:
            try:
                kd = float(self.linear_damping)
            except (TypeError, ValueError):
                raise ValueError(f"linear_damping must be a number or None, got {self.linear_damping!r}") from None
            _check(_finite(kd) and kd >= 0.0, f"linear_damping must be finite and >= 0 1/s, got {kd!r}")
            s(self, "linear_damping", kd)
        _check(
            _finite(self.collision_radius) and self.collision_radius > 0.0,
            f"collision_radius must be finite and > 0 m, got {self.collision_radius!r}",
        )
        _check(
            _finite(self.safety_radius) and self.safety_radius > self.collision_radius,
            f"safety_radius must be finite and > collision_radius = {self.collision_radius} m, "
            f"got {self.safety_radius!r}",
        )
        _check(
            _finite(self.avoidance_weight) and self.avoidance_weight >= 0.0,
            f"avoidance_weight must be finite and >= 0 (0 = no avoidance), got {self.avoidance_weight!r}",
        )
        _check(
            _finite(self.avoidance_horizon) and self.avoidance_horizon >= 0.0,
            f"avoidance_horizon must be finite and >= 0 s, got {self.avoidance_horizon!r}",
        )
        _check(
            _finite(self.avoidance_margin) and self.avoidance_margin >= 0.0,
            f"avoidance_margin must be finite and >= 0 m, got {self.avoidance_margin!r}",
        )

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> DifferentialGameParams:
        """Build from a FormationSpec gains mapping; unknown keys are rejected."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown {LAW_NAME} parameter(s) {unknown}; expected a subset of {sorted(known)}")
        return cls(**dict(values))

    @property
    def miss_factor(self) -> float:
        """Weight of the velocity error in the miss vector: 0 ('pure') or ``(1 - e^{-k tau}) / k`` ('zem'), s."""
        return 0.0 if self.mode == "pure" else float(drag_factor(self.k_drag, self.horizon))

    @property
    def terminal_speed(self) -> float:
        """``F / k``, m/s (inf without drag)."""
        return self.F / self.k_drag if self.k_drag > 0.0 else math.inf

    def reachability_circle(self, radius: float, omega: float) -> Reachability:
        """:func:`reachability_circle` for this vehicle (F, k) and law mode."""
        return reachability_circle(self.F, self.k_drag, radius, omega, miss_factor=self.miss_factor)


# ----------------------------------------------------------------- team core
def _unit(a: NDArray[np.float64]) -> NDArray[np.float64]:
    n = np.linalg.norm(a, axis=-1, keepdims=True)
    return np.where(n > _TINY, a / np.where(n > _TINY, n, 1.0), 0.0)


def _clip_unit(a: NDArray[np.float64]) -> NDArray[np.float64]:
    n = np.linalg.norm(a, axis=-1, keepdims=True)
    return np.where(n > 1.0, a / np.where(n > 1.0, n, 1.0), a)


def _rows(a: ArrayLike, name: str) -> NDArray[np.float64]:
    out = np.asarray(a, dtype=float)
    if out.ndim != 2 or out.shape[1] not in (2, 3):
        raise ValueError(f"{name} must be (N, 2|3), got shape {out.shape}")
    return out


def miss_vectors(
    x: ArrayLike, v: ArrayLike, x_d: ArrayLike, v_d: ArrayLike, params: DifferentialGameParams
) -> NDArray[np.float64]:
    """Miss vectors (N, d): ``x - x_d`` ('pure') or the ZEM ``(x - x_d) + (v - v_d) phi(tau)`` ('zem')."""
    e = np.asarray(x, dtype=float) - np.asarray(x_d, dtype=float)
    if params.mode == "pure":
        return e
    return e + (np.asarray(v, dtype=float) - np.asarray(v_d, dtype=float)) * params.miss_factor


def avoidance_terms(
    x: ArrayLike,
    v: ArrayLike,
    x_other: ArrayLike,
    v_other: ArrayLike,
    params: DifferentialGameParams,
    mask: ArrayLike | None = None,
    fallback: ArrayLike | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.float64]]:
    """Value-function avoidance term of each vehicle (module docstring), vectorised.

    Args:
        x, v: (N, d) own positions/velocities.
        x_other, v_other: (N, M, d) the M others seen by each vehicle.
        params: law parameters (R_s + margin, R_c, w, tau_a, k).
        mask: (N, M) bool, which others count (default all).
        fallback: (N, M, d) unit direction used when both the actual and the
            predicted relative position vanish (default +x axis).

    Returns:
        ``(A, active, d_star)``: A (N, d) = ``sum_j beta_ij rho_ij/|rho_ij|``
        (points away from the conflicting others), active (N,) = some
        ``beta_ij > 0``, d_star (N, M) = ``min(|r|, |rho|)`` (inf where masked).
    """
    xi = np.asarray(x, dtype=float)[:, None, :]
    vi = np.asarray(v, dtype=float)[:, None, :]
    xo = np.asarray(x_other, dtype=float)
    vo = np.asarray(v_other, dtype=float)
    n, m, d = xo.shape
    if m == 0:
        return np.zeros((n, d)), np.zeros(n, dtype=bool), np.full((n, 0), math.inf)
    r = xi - xo
    rho = r + (vi - vo) * float(drag_factor(params.k_drag, params.avoidance_horizon))
    nr = np.linalg.norm(r, axis=-1)
    nrho = np.linalg.norm(rho, axis=-1)
    d_star = np.minimum(nr, nrho)
    msk = np.ones((n, m), dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    d_star = np.where(msk, d_star, math.inf)
    if fallback is None:
        fb = np.zeros((n, m, d))
        fb[..., 0] = 1.0
    else:
        fb = np.asarray(fallback, dtype=float)
    direction = np.where(
        (nrho > _TINY)[..., None],
        rho / np.where(nrho > _TINY, nrho, 1.0)[..., None],
        np.where((nr > _TINY)[..., None], r / np.where(nr > _TINY, nr, 1.0)[..., None], fb),
    )
    rs, rc, w = params.safety_radius + params.avoidance_margin, params.collision_radius, params.avoidance_weight
    inside = (d_star < rs) & (w > 0.0)
    gap = np.maximum(d_star - rc, (rs - rc) / _BARRIER_CAP)
    beta = np.where(inside, w * (rs - rc) / np.where(inside, gap, 1.0), 0.0)
    return (beta[..., None] * direction).sum(axis=1), inside.any(axis=1), d_star


@dataclass(frozen=True)
class GameGuidance:
    """Output of :func:`guidance` for N vehicles.

    Attributes:
        u: (N, d) throttle vectors, ``|u| <= 1``; the acceleration command is ``F u``.
            Unit length (bang-bang) outside the terminal region or while avoiding.
        miss: (N, d) miss vectors (``x - x_d`` or the ZEM).
        terminal: (N,) bool, the bounded linear law is active.
        avoiding: (N,) bool, the avoidance term is active.
        min_separation: (N,) distance to the nearest other vehicle seen, m (inf if none).
    """

    u: NDArray[np.float64]
    miss: NDArray[np.float64]
    terminal: NDArray[np.bool_]
    avoiding: NDArray[np.bool_]
    min_separation: NDArray[np.float64]


def _guidance_core(
    x: NDArray[np.float64],
    v: NDArray[np.float64],
    x_d: NDArray[np.float64],
    v_d: NDArray[np.float64],
    a_d: NDArray[np.float64],
    x_other: NDArray[np.float64],
    v_other: NDArray[np.float64],
    mask: NDArray[np.bool_] | None,
    fallback: NDArray[np.float64] | None,
    p: DifferentialGameParams,
) -> GameGuidance:
    e = x - x_d
    de = v - v_d
    miss = miss_vectors(x, v, x_d, v_d, p)
    slot_term = -_unit(miss)  # bang-bang: Lemma 1, u = -V_v/|V_v|
    terminal = np.zeros(x.shape[0], dtype=bool)
    if p.terminal_threshold > 0.0:
        terminal = np.linalg.norm(e, axis=-1) <= p.terminal_threshold
        a_lin = a_d + p.k_drag * v_d - p.linear_gain * e - float(p.linear_damping) * de
        slot_term = np.where(terminal[:, None], _clip_unit(a_lin / p.F), slot_term)
    avoid, avoiding, _ = avoidance_terms(x, v, x_other, v_other, p, mask, fallback)
    u = np.where(avoiding[:, None], _unit(slot_term + avoid), slot_term)
    sep = np.linalg.norm(x[:, None, :] - x_other, axis=-1) if x_other.shape[1] else np.full((x.shape[0], 0), math.inf)
    if mask is not None and sep.size:
        sep = np.where(mask, sep, math.inf)
    min_sep = sep.min(axis=1) if sep.shape[1] else np.full(x.shape[0], math.inf)
    return GameGuidance(u=u, miss=miss, terminal=terminal, avoiding=avoiding, min_separation=min_sep)


def guidance(
    x: ArrayLike,
    v: ArrayLike,
    x_d: ArrayLike,
    v_d: ArrayLike,
    params: DifferentialGameParams,
    a_d: ArrayLike | None = None,
    adjacency: ArrayLike | None = None,
) -> GameGuidance:
    """Team guidance of the differential-game law (vectorised over N; module docstring).

    Args:
        x, v: (N, d) vehicle positions (m) and velocities (m/s), d = 2 or 3.
        x_d, v_d: (N, d) slot positions and velocities.
        params: law parameters.
        a_d: (N, d) slot accelerations for the terminal law's feed-forward (default 0).
        adjacency: (N, N) bool, vehicle i sees vehicle j for avoidance (default
            all pairs; the diagonal is ignored).  Perfect information, as in the seed.
    """
    xx, vv = _rows(x, "x"), _rows(v, "v")
    xd, vd = _rows(x_d, "x_d"), _rows(v_d, "v_d")
    if not (vv.shape == xd.shape == vd.shape == xx.shape):
        raise ValueError(f"x, v, x_d, v_d must share one shape; got {xx.shape}, {vv.shape}, {xd.shape}, {vd.shape}")
    ad = np.zeros_like(xx) if a_d is None else np.broadcast_to(np.asarray(a_d, dtype=float), xx.shape)
    n = xx.shape[0]
    mask = ~np.eye(n, dtype=bool)
    if adjacency is not None:
        adj = np.asarray(adjacency, dtype=bool)
        if adj.shape != (n, n):
            raise ValueError(f"adjacency must be ({n}, {n}), got {adj.shape}")
        mask &= adj
    idx = np.arange(n)
    fallback = np.zeros((n, n, xx.shape[1]))
    fallback[..., 0] = np.sign(idx[:, None] - idx[None, :])  # antisymmetric tie-break
    xo = np.broadcast_to(xx[None, :, :], (n, n, xx.shape[1]))
    vo = np.broadcast_to(vv[None, :, :], (n, n, xx.shape[1]))
    return _guidance_core(xx, vv, xd, vd, ad, xo, vo, mask, fallback, params)


def thrust_directions(
    x: ArrayLike,
    v: ArrayLike,
    x_d: ArrayLike,
    v_d: ArrayLike,
    params: DifferentialGameParams,
    a_d: ArrayLike | None = None,
    adjacency: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """(N, d) thrust vectors of :func:`guidance`: unit (bang-bang), shorter inside the terminal region."""
    return guidance(x, v, x_d, v_d, params, a_d=a_d, adjacency=adjacency).u


# --------------------------------------------------------- per-vehicle law
_SLOT_KEYS = ("slot_position", "slot_velocity", "slot_acceleration")


def _vec3(value: ArrayLike, name: str) -> NDArray[np.float64]:
    a = np.array(value, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be a finite 3-vector, got {value!r}")
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class DifferentialGameSpec:
    """Spec parameters of one vehicle: the law parameters and its slot's state (ENU).

    Attributes:
        params: :class:`DifferentialGameParams`.
        slot_position: (3,) m.  slot_velocity: (3,) m/s.
        slot_acceleration: (3,) m/s^2 (feed-forward of the terminal law; default 0).
    """

    params: DifferentialGameParams
    slot_position: NDArray[np.float64]
    slot_velocity: NDArray[np.float64]
    slot_acceleration: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.params, DifferentialGameParams):
            raise ValueError(f"params must be DifferentialGameParams, got {type(self.params).__name__}")
        object.__setattr__(self, "slot_position", _vec3(self.slot_position, "slot_position"))
        object.__setattr__(self, "slot_velocity", _vec3(self.slot_velocity, "slot_velocity"))
        acc = np.zeros(3) if self.slot_acceleration is None else self.slot_acceleration
        object.__setattr__(self, "slot_acceleration", _vec3(acc, "slot_acceleration"))

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> DifferentialGameSpec:
        """Law parameters plus ``slot_position``, ``slot_velocity`` (required), ``slot_acceleration`` (optional)."""
        missing = [key for key in _SLOT_KEYS[:2] if key not in values]
        if missing:
            raise ValueError(f"{LAW_NAME} spec needs {missing} (the vehicle's formation slot)")
        law = {key: val for key, val in values.items() if key not in _SLOT_KEYS}
        return cls(
            DifferentialGameParams.from_mapping(law),
            values["slot_position"],
            values["slot_velocity"],
            values.get("slot_acceleration"),
        )


class DifferentialGameLaw:
    """Per-vehicle :class:`~.base.FormationLaw` for seed 000 (mode 'acceleration').

    Uses ``inp.position``/``inp.velocity``, the slot of the spec, and the
    neighbour table (positions/velocities) for the avoidance term.  The
    command is the acceleration ``F u`` (ENU, m/s^2); the vehicle's own drag
    ``-k v`` is not part of the command.
    """

    name: str = LAW_NAME

    def prepare(self, spec: SpecView, vehicle_id: str) -> Prepared:
        """The spec check: gains F (m/s^2), k_drag (1/s), optionally any other DifferentialGameParams field.

        The slot is the leader's position + this member's offset when ``leader`` is set (leader from the
        neighbour table); otherwise member i of n rides a circle about ``center`` with gains slot_radius (m)
        and slot_rate (rad/s) at phase 2*pi*i/n (seed 000's circular-trajectory experiments).
        """
        slot_keys = ("slot_radius", "slot_rate")
        law_gains = {k: v for k, v in spec.gains.items() if k not in slot_keys}
        if "F" not in law_gains:
            raise ValueError("differential_game spec needs gain 'F' (acceleration bound, m/s^2)")
        params = DifferentialGameParams.from_mapping(law_gains)
        i = member_index(spec, vehicle_id)
        if spec.leader:
            if len(spec.offsets) != len(spec.members):
                raise ValueError(f"{len(spec.offsets)} offsets for {len(spec.members)} members")
            off = np.array(spec.offsets[i], dtype=float)

            def at(t: float, nb: Neighbors, own: np.ndarray) -> DifferentialGameSpec:
                lead = nb.get(spec.leader)
                if lead is None:
                    raise LookupError(f"leader '{spec.leader}' is not in the neighbour table")
                return DifferentialGameSpec(params, lead[0] + off, lead[1])

            return Prepared(spec, self, 0.0, at, f"F={params.F:g}, slot = {spec.leader} + {tuple(off)}")
        r, w = spec.gains.get("slot_radius", math.nan), spec.gains.get("slot_rate", math.nan)
        if not (math.isfinite(r) and r > 0 and math.isfinite(w)):
            raise ValueError("differential_game without a leader needs gains slot_radius > 0 (m) and slot_rate (rad/s)")
        reach = params.reachability_circle(r, w)
        phase = 2.0 * math.pi * i / max(len(spec.members), 1)
        c = np.array(spec.center, dtype=float)
        alt = spec.altitude if math.isfinite(spec.altitude) else c[2]

        def circle(t: float, nb: Neighbors, own: np.ndarray) -> DifferentialGameSpec:
            a = phase + w * t
            pos = np.array([c[0] + r * math.cos(a), c[1] + r * math.sin(a), alt])
            vel = np.array([-r * w * math.sin(a), r * w * math.cos(a), 0.0])
            acc = np.array([-r * w * w * math.cos(a), -r * w * w * math.sin(a), 0.0])
            return DifferentialGameSpec(params, pos, vel, acc)

        verdict = "reachable" if reach.reachable else f"NOT reachable ({reach.reason})"
        return Prepared(spec, self, 0.0, circle, f"F={params.F:g}, circle r={r:g} m w={w:g} rad/s: {verdict}")

    def compute(self, inp: LawInput, spec_params: DifferentialGameSpec | Mapping[str, Any]) -> GuidanceOutput:
        """Acceleration command of one vehicle."""
        spec = (
            spec_params
            if isinstance(spec_params, DifferentialGameSpec)
            else DifferentialGameSpec.from_mapping(spec_params)
        )
        p = spec.params
        x, v = inp.position[None, :], inp.velocity[None, :]
        xo, vo = inp.neighbor_positions[None, :, :], inp.neighbor_velocities[None, :, :]
        g = _guidance_core(
            x,
            v,
            spec.slot_position[None, :],
            spec.slot_velocity[None, :],
            np.asarray(spec.slot_acceleration)[None, :],
            xo,
            vo,
            None,
            None,
            p,
        )
        u = g.u[0]
        err = float(np.linalg.norm(inp.position - spec.slot_position))
        return GuidanceOutput(
            mode="acceleration",
            law=self.name,
            acceleration=p.F * u,
            diagnostics={
                "position_error": err,
                "miss": float(np.linalg.norm(g.miss[0])),
                "throttle": float(np.linalg.norm(u)),
                "terminal": bool(g.terminal[0]),
                "avoiding": bool(g.avoiding[0]),
                "min_separation": float(g.min_separation[0]),
                "law_mode": p.mode,
            },
        )


# ------------------------------------------------------------- reachability
@dataclass(frozen=True)
class Reachability:
    """Whether a slot is reachable by a vehicle (F, k) -- seed 000, Conclusion.

    Attributes:
        reachable: True if the vehicle can reach (and, for a circle, ride) its slot.
        reason: one sentence with the numbers behind the verdict.
        case: ``'circle'`` (prescribed circular slot) or ``'evader'`` (slot
            evading optimally with F_d, k_d: the worst case of the game).
        thrust, drag: the vehicle's F (m/s^2) and k (1/s).
        terminal_speed: F / k, m/s (inf without drag).
        slot_speed: r |omega| (circle) or the slot's terminal speed F_d / k_d (evader), m/s.
        required_acceleration: circle: thrust needed to ride the slot,
            ``r |omega| sqrt(omega^2 + k^2)`` m/s^2; evader: NaN.
        margin: circle: ``F - required_acceleration``; evader: ``F/k - F_d/k_d``.
        steady_radius: circle: radius of the vehicle's steady circle (r if
            reachable, else ``F / (|omega| sqrt(omega^2 + k^2))``); evader: NaN.
        steady_error: circle: predicted constant position error in the steady
            state (0 if reachable); evader: NaN.
        limit_cycle: circle: the thrust would suffice (need < F) but the
            closed loop has an outer limit cycle (full thrust on a wider
            circle, lagging), so the slot is reported unreachable (conservative).
    """

    reachable: bool
    reason: str
    case: str
    thrust: float
    drag: float
    terminal_speed: float
    slot_speed: float
    required_acceleration: float
    margin: float
    steady_radius: float
    steady_error: float
    limit_cycle: bool = False


def _outer_cycle(F: float, w: float, k: float, radius: float, miss_factor: float) -> tuple[float, float, float] | None:
    """The closed loop's full-thrust steady circle about a circular slot, if one exists.

    Rotating frame, complex notation (p = vehicle, s = slot, both at rate
    ``w``): at full thrust on a circle of radius ``rho = F / (w sqrt(w^2 + k^2))``
    the bang-bang law is consistent iff ``s = p (1 + c gamma)`` for some
    ``c > 0``, ``gamma = (-w^2 + i k w) / (1 + i w phi)``, ``|1 + c gamma| = r / rho``.
    Returns ``(rho, error, lag deg)`` of the solution with the larger error, or None.
    For ``rho < r`` (thrust too small) there is always one; for ``rho > r``
    there are two or none (an outer limit cycle next to the riding state).
    """
    rho = F / (w * math.hypot(w, k))
    gamma = complex(-w * w, k * w) / complex(1.0, w * miss_factor)
    q = radius / rho
    a2, b1, c0 = abs(gamma) ** 2, 2.0 * gamma.real, 1.0 - q * q
    disc = b1 * b1 - 4.0 * a2 * c0
    if disc < 0.0:
        return None
    c = (-b1 + math.sqrt(disc)) / (2.0 * a2)
    if c <= 0.0:
        return None
    lag = math.degrees(cmath.phase(1.0 + c * gamma))  # slot angle minus vehicle angle (CCW)
    return rho, c * abs(gamma) * rho, lag


def _speed(F: float, k: float) -> float:
    return F / k if k > 0.0 else math.inf


def reachability_circle(F: float, k: float, radius: float, omega: float, miss_factor: float = 0.0) -> Reachability:
    """Can a vehicle (F, k) settle on a circular slot of radius r and rate omega?

    To ride the slot the vehicle must supply ``a_d + k v_d`` (centripetal
    plus drag), of magnitude ``r |omega| sqrt(omega^2 + k^2)``: necessary is
    that this is below F (strictly: some thrust must be left to correct errors).
    This implies terminal speed F/k > slot speed r|omega|.  It is not
    sufficient for the closed loop: close to the limit the bang-bang law also
    has an *outer limit cycle* (full thrust on a wider concentric circle,
    lagging the slot with a constant error; e.g. F = 3, k = 0.5, r = 8,
    omega = 0.5: need 2.83 < 3 but the loop from rest keeps a 5.5 m lag).
    The verdict is "reachable" only if need < F **and** no such cycle exists
    (``limit_cycle`` flags the second case); checked against closed-loop
    simulations from rest in tests/unit/uav_level2_formation/test_differential_game_reach.py.

    Otherwise (seed 000, Fig. 6: "the vehicles simply move in a smaller
    circle, which ensures that the error remains constant") the vehicle
    flies, at full thrust, a concentric circle at the slot's rate, radius
    ``rho = F / (|omega| sqrt(omega^2 + k^2))``, lagging the slot.  In complex
    notation (p = vehicle, s = slot, rotating rigidly), ``F u = (-omega^2 + i k omega) p``
    and the bang-bang law points ``u`` along ``-(p - s)(1 + i omega phi)``, so
    ``s = p (1 + c gamma)``, ``gamma = (-omega^2 + i k omega) / (1 + i omega phi)``,
    ``c > 0`` from ``|1 + c gamma| = r / rho``; the error is ``c |gamma| rho``.
    ``phi`` = ``miss_factor`` (0 for the pure law, ``(1 - e^{-k tau})/k`` for the
    ZEM law).  The prediction assumes the bang-bang regime (error above the
    terminal threshold) and no avoidance.

    Args:
        F: acceleration limit, m/s^2 (> 0).  k: drag, 1/s (>= 0).
        radius: circle radius, m (> 0).  omega: angular rate, rad/s.
        miss_factor: phi, s (>= 0).
    """
    _check(_finite(F) and F > 0.0, f"F must be finite and > 0 m/s^2, got {F!r}")
    _check(_finite(k) and k >= 0.0, f"k must be finite and >= 0 1/s, got {k!r}")
    _check(_finite(radius) and radius > 0.0, f"radius must be finite and > 0 m, got {radius!r}")
    _check(_finite(omega), f"omega must be finite rad/s, got {omega!r}")
    _check(_finite(miss_factor) and miss_factor >= 0.0, f"miss_factor must be finite and >= 0 s, got {miss_factor!r}")
    w = abs(float(omega))
    slot_speed = radius * w
    need = radius * w * math.hypot(w, k)
    vt = _speed(F, k)
    cycle = _outer_cycle(F, w, k, radius, miss_factor) if w > 0.0 else None
    if need < F and cycle is not None:
        rho, err, lag = cycle
        return Reachability(
            False,
            f"not reachable by this closed loop: riding the circle needs {need:.3f} < F = {F:.3f} m/s^2, but the "
            f"bang-bang law (miss factor {miss_factor:.3f} s) also has an outer limit cycle: full thrust on a circle "
            f"of radius {rho:.3f} m lagging {lag:.1f} deg, constant error {err:.3f} m, which attracts a vehicle "
            f"from rest; lower the slot rate or raise F",
            "circle",
            float(F),
            float(k),
            vt,
            slot_speed,
            need,
            F - need,
            rho,
            err,
            True,
        )
    if need < F:
        return Reachability(
            True,
            f"reachable: riding the circle needs {need:.3f} m/s^2 (centripetal {radius * w * w:.3f}, drag "
            f"{k * slot_speed:.3f}) < F = {F:.3f} m/s^2; terminal speed {vt:.3f} > slot speed {slot_speed:.3f} m/s",
            "circle",
            float(F),
            float(k),
            vt,
            slot_speed,
            need,
            F - need,
            float(radius),
            0.0,
        )
    # |1 + c gamma|^2 = q^2: for rho <= r one positive root c (w > 0 here: need >= F > 0)
    assert cycle is not None
    rho, err, lag = cycle
    speed_note = (
        f"terminal speed {vt:.3f} m/s < slot speed {slot_speed:.3f} m/s"
        if vt < slot_speed
        else f"terminal speed {vt:.3f} m/s >= slot speed {slot_speed:.3f} m/s but the turn costs too much"
    )
    return Reachability(
        False,
        f"unreachable: riding the circle needs {need:.3f} m/s^2 >= F = {F:.3f} m/s^2 ({speed_note}); "
        f"steady state: circle of radius {rho:.3f} m lagging {lag:.1f} deg, constant error {err:.3f} m",
        "circle",
        float(F),
        float(k),
        vt,
        slot_speed,
        need,
        F - need,
        rho,
        err,
    )


def reachability_evader(F: float, k: float, F_d: float, k_d: float) -> Reachability:
    """Worst case of the game: can the vehicle catch a slot that evades optimally?

    Both are "isotropic rockets" (seed 000: "this solution closely resembles
    the isotropic rocket pursuit game" of Isaacs, seed Ref. 14).  The evader
    can always run straight at its terminal speed ``F_d / k_d``, and any
    evader with speed bounded by that is no better than a simple-motion one
    of that speed, which the rocket catches iff its terminal speed ``F / k``
    is larger.  So: reachable iff ``F / k > F_d / k_d`` (without drag the
    speeds are unbounded and the acceleration limits decide, ``F > F_d``).
    Assumes the slot starts no faster than its terminal speed.
    """
    for value, name in ((F, "F"), (F_d, "F_d")):
        _check(_finite(value) and value >= 0.0, f"{name} must be finite and >= 0 m/s^2, got {value!r}")
    for value, name in ((k, "k"), (k_d, "k_d")):
        _check(_finite(value) and value >= 0.0, f"{name} must be finite and >= 0 1/s, got {value!r}")
    _check(F > 0.0, f"F must be > 0 m/s^2, got {F!r}")
    vt = _speed(F, k)
    vd = _speed(F_d, k_d) if F_d > 0.0 else 0.0
    if math.isinf(vt) and math.isinf(vd):
        ok = F > F_d
        why = f"no drag on either: acceleration limit F = {F:.3f} {'>' if ok else '<='} F_d = {F_d:.3f} m/s^2"
        margin = F - F_d
    else:
        ok = vt > vd
        why = f"terminal speed F/k = {vt:.3f} {'>' if ok else '<='} slot terminal speed F_d/k_d = {vd:.3f} m/s"
        margin = vt - vd
    return Reachability(
        ok,
        ("reachable against an optimally evading slot: " if ok else "unreachable: the slot can evade: ") + why,
        "evader",
        float(F),
        float(k),
        vt,
        vd,
        math.nan,
        margin,
        math.nan,
        math.nan,
    )


def reachability(
    F: float,
    k: float,
    *,
    radius: float | None = None,
    omega: float | None = None,
    F_d: float | None = None,
    k_d: float | None = None,
    miss_factor: float = 0.0,
) -> Reachability:
    """Reachability of a slot (seed 000, Conclusion): give ``radius`` and ``omega``
    (:func:`reachability_circle`) or ``F_d`` and ``k_d`` (:func:`reachability_evader`)."""
    circle = radius is not None or omega is not None
    evader = F_d is not None or k_d is not None
    if circle == evader:
        raise ValueError("give either radius and omega (circular slot) or F_d and k_d (evading slot)")
    if circle:
        if radius is None or omega is None:
            raise ValueError("a circular slot needs both radius and omega")
        return reachability_circle(F, k, radius, omega, miss_factor=miss_factor)
    if F_d is None or k_d is None:
        raise ValueError("an evading slot needs both F_d and k_d")
    return reachability_evader(F, k, F_d, k_d)
