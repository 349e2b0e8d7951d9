"""Bearing-only triangulation and track-to-track fusion (knowledge fusion agent, level 3).

Seed 000 names knowledge fusion among the level-3 functions; ARCHITECTURE.md
§5 (knowledge_fusion_agent): "fuses detections and bearings from all
vehicles ... into tracks: bearing-only triangulation of a target from several
UAVs, track-to-track fusion with covariances".

Conventions (2-D, ENU metres, radians): a bearing ``β`` is the direction from
an observer at ``p = (x, y)`` to the target, counter-clockwise from east
(+x), ``β = atan2(y_t − y, x_t − x)``.  A bearing measured relative to the
vehicle's heading (counter-clockwise from the nose, as in seed 002) becomes a
world bearing with :func:`world_bearings` (``β = yaw + α``).  The noise of
bearing i is zero-mean Gaussian with standard deviation ``σ_i``.  Several
bearings from one moving vehicle at different positions are just several
observers.

Estimation (:func:`triangulate`):

1. pseudo-linear least squares: each bearing gives the line
   ``n_iᵀ x = n_iᵀ p_i`` with normal ``n_i = (−sin β_i, cos β_i)``; solved
   with weights ``1/(σ_i² r̂_i²)`` (range ``r̂_i`` from an unweighted first
   solve), which is the first-order maximum-likelihood weighting since a
   bearing error δβ displaces the line by ``r·δβ``;
2. Gauss–Newton on the exact bearing model ``h_i(x) = atan2(·)`` (residuals
   wrapped to (−π, π], step halving if the cost rises), which removes the
   known bias of the pseudo-linear estimate;
3. covariance = inverse Fisher information at the estimate,
   ``J = Σ u_i u_iᵀ / (σ_i² r_i²)`` with ``u_i = (−sin θ_i, cos θ_i)``,
   ``θ_i`` the bearing to the estimate — the Cramér–Rao bound, which the
   maximum-likelihood estimate attains for small noise.

Consistency: :func:`nees` and :func:`nees_bounds` (average NEES over N runs
of a d-dimensional estimate lies in ``[χ²_{α/2}(Nd)/N, χ²_{1−α/2}(Nd)/N]``).

Track-to-track fusion of two estimates ``(x₁, P₁)``, ``(x₂, P₂)``:
:func:`fuse_information` (independent errors), :func:`fuse_with_cross_covariance`
(Bar-Shalom–Campo, known cross-covariance) and :func:`covariance_intersection`
(unknown correlation; consistent for any correlation, ω minimising the trace
or determinant of the fused covariance).

Pure numpy/scipy: no rclpy, no global state, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize_scalar
from scipy.stats import chi2

from uav_team_common.geometry import wrap_pi as _wrap

__all__ = [
    "BearingFix",
    "FusedEstimate",
    "bearing_fisher_information",
    "bearings_to",
    "covariance_intersection",
    "fuse_information",
    "fuse_with_cross_covariance",
    "linear_triangulation",
    "nees",
    "nees_bounds",
    "triangulate",
    "world_bearings",
]

# Observable only if the smallest eigenvalue of the (normalised) line-normal matrix exceeds this.
_MIN_NORMAL_EIG: float = 1e-9


def _readonly(a: NDArray[np.float64]) -> NDArray[np.float64]:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _readonly_bool(a: NDArray) -> NDArray[np.bool_]:
    out = np.array(a, dtype=bool)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class BearingFix:
    """Result of :func:`triangulate` (arrays are read-only).

    Attributes:
        position: (2,) estimated target position, m, ENU.
        covariance: (2, 2) inverse Fisher information at the estimate, m².
        linear_position: (2,) the weighted pseudo-linear estimate GN started from.
        residuals: (n,) measured minus predicted bearing, rad, wrapped.
        ranges: (n,) observer-to-estimate distances, m.
        ahead: (n,) True where the estimate lies in front of the observer
            along its bearing (False means the bearing points away from it).
        residual_chi2: Σ (residual_i / σ_i)², χ² with n − 2 degrees of freedom
            if the noise model is right (a large value flags a bad bearing or
            a wrong association).
        iterations: Gauss–Newton iterations used.
        converged: the last GN step was below the tolerance.
    """

    position: NDArray[np.float64]
    covariance: NDArray[np.float64]
    linear_position: NDArray[np.float64]
    residuals: NDArray[np.float64]
    ranges: NDArray[np.float64]
    ahead: NDArray[np.bool_]
    residual_chi2: float
    iterations: int
    converged: bool

    @property
    def std(self) -> NDArray[np.float64]:
        """(2,) one-sigma uncertainty along x and y, m."""
        return np.sqrt(np.diag(self.covariance))


@dataclass(frozen=True)
class FusedEstimate:
    """Result of a track-to-track fusion: state (d,), covariance (d, d), CI weight ω (NaN if not CI)."""

    x: NDArray[np.float64]
    P: NDArray[np.float64]
    omega: float = float("nan")


# ---------------------------------------------------------------------------------------------------------------------
# Bearings


def world_bearings(relative: ArrayLike, yaw: ArrayLike) -> NDArray[np.float64]:
    """World bearings (CCW from east) from bearings measured CCW from the nose and the vehicle yaw, wrapped to (−π, π]."""
    rel = np.asarray(relative, dtype=float)
    yw = np.asarray(yaw, dtype=float)
    if not (np.all(np.isfinite(rel)) and np.all(np.isfinite(yw))):
        raise ValueError("bearings and yaw must be finite")
    return _wrap(yw + rel)


def bearings_to(observers: ArrayLike, target: ArrayLike) -> NDArray[np.float64]:
    """True bearings (CCW from east, rad) from each observer (n, 2) to the target (2,)."""
    p = _observers(observers)
    t = np.asarray(target, dtype=float).reshape(2)
    return np.arctan2(t[1] - p[:, 1], t[0] - p[:, 0])


def _observers(observers: ArrayLike) -> NDArray[np.float64]:
    p = np.asarray(observers, dtype=float)
    if p.ndim != 2 or p.shape[1] < 2:
        raise ValueError(f"observers must be an (n, 2) array of positions (m, ENU); got shape {p.shape}")
    p = p[:, :2]
    if not np.all(np.isfinite(p)):
        raise ValueError("observer positions must be finite")
    return p


def _inputs(
    observers: ArrayLike, bearings: ArrayLike, sigma: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    p = _observers(observers)
    b = np.asarray(bearings, dtype=float).reshape(-1)
    n = p.shape[0]
    if b.shape != (n,):
        raise ValueError(f"need one bearing per observer: {n} observers, {b.size} bearings")
    if n < 2:
        raise ValueError(f"triangulation needs at least 2 bearings; got {n}")
    if not np.all(np.isfinite(b)):
        raise ValueError("bearings must be finite (rad)")
    try:
        s = np.broadcast_to(np.asarray(sigma, dtype=float), (n,)).copy()
    except ValueError as exc:
        raise ValueError(f"sigma must be a scalar or one value per bearing ({n}); got {sigma!r}") from exc
    if not (np.all(np.isfinite(s)) and np.all(s > 0.0)):
        raise ValueError(f"bearing noise sigma must be finite and > 0 rad; got {sigma!r}")
    return p, b, s


def _normals(b: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.column_stack([-np.sin(b), np.cos(b)])


def linear_triangulation(
    observers: ArrayLike, bearings: ArrayLike, weights: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Weighted least-squares intersection of the bearing lines (pseudo-linear estimate), (2,), m.

    Minimises ``Σ w_i (n_iᵀ (x − p_i))²``, the weighted squared distances of
    ``x`` to the lines.

    Raises:
        ValueError: fewer than 2 bearings, or the lines (nearly) parallel so
            the target position is not observable.
    """
    p, b, _ = _inputs(observers, bearings, 1.0)
    w = np.ones(p.shape[0]) if weights is None else np.asarray(weights, dtype=float).reshape(-1)
    if w.shape != (p.shape[0],) or not (np.all(np.isfinite(w)) and np.all(w > 0.0)):
        raise ValueError("weights must be one finite positive number per bearing")
    n = _normals(b)
    A = (n * w[:, None]).T @ n
    eig = np.linalg.eigvalsh(A / np.trace(A))
    if eig[0] < _MIN_NORMAL_EIG:
        raise ValueError(
            "bearing lines are (nearly) parallel: the target position is not observable from this geometry"
        )
    rhs = (n * w[:, None]).T @ np.einsum("ij,ij->i", n, p)
    return np.linalg.solve(A, rhs)


def bearing_fisher_information(observers: ArrayLike, target: ArrayLike, sigma: ArrayLike) -> NDArray[np.float64]:
    """Fisher information (2, 2) of the target position from bearings with noise ``sigma`` (rad), 1/m².

    ``J = Σ u_i u_iᵀ / (σ_i² r_i²)``, ``u_i`` the unit vector perpendicular to
    the line of sight, ``r_i`` the range; its inverse is the Cramér–Rao bound.
    """
    p = _observers(observers)
    t = np.asarray(target, dtype=float).reshape(2)
    s = np.broadcast_to(np.asarray(sigma, dtype=float), (p.shape[0],))
    if not (np.all(np.isfinite(s)) and np.all(s > 0.0)):
        raise ValueError(f"sigma must be finite and > 0 rad; got {sigma!r}")
    d = t[None, :] - p
    r2 = np.einsum("ij,ij->i", d, d)
    if np.any(r2 <= 0.0):
        raise ValueError("an observer is at the target position (range 0): bearing undefined")
    # Jacobian row of atan2(dy, dx) w.r.t. the target: (−dy, dx)/r²
    H = np.column_stack([-d[:, 1], d[:, 0]]) / r2[:, None]
    return (H / (s**2)[:, None]).T @ H


def triangulate(
    observers: ArrayLike,
    bearings: ArrayLike,
    sigma: ArrayLike,
    *,
    initial: ArrayLike | None = None,
    max_iter: int = 25,
    tol: float = 1e-6,
) -> BearingFix:
    """Target position from bearings of several observers: pseudo-linear LS, then Gauss–Newton (module docstring).

    Args:
        observers: (n, 2) observer positions, m, ENU (extra columns ignored).
        bearings: (n,) world bearings, rad CCW from east (see :func:`world_bearings`).
        sigma: bearing noise, rad, scalar or (n,).
        initial: optional starting point for GN instead of the pseudo-linear estimate.
        max_iter: GN iteration limit.
        tol: GN stops when a step is shorter than this, m.

    Raises:
        ValueError: fewer than 2 bearings, non-finite input, sigma <= 0, or an
            unobservable (parallel-line) geometry.
    """
    p, b, s = _inputs(observers, bearings, sigma)
    if max_iter < 0 or not (tol > 0.0):
        raise ValueError("max_iter must be >= 0 and tol > 0")
    x_lin = linear_triangulation(p, b)
    r = np.maximum(np.hypot(*(x_lin[None, :] - p).T), 1e-6)
    x_lin = linear_triangulation(p, b, 1.0 / (s**2 * r**2))
    x = x_lin.copy() if initial is None else np.asarray(initial, dtype=float).reshape(2).copy()

    def residual(xx: NDArray[np.float64]) -> NDArray[np.float64]:
        return _wrap(b - np.arctan2(xx[1] - p[:, 1], xx[0] - p[:, 0]))

    def cost(xx: NDArray[np.float64]) -> float:
        return float(np.sum((residual(xx) / s) ** 2))

    iterations = 0
    converged = max_iter == 0
    c_now = cost(x)
    for _ in range(max_iter):
        iterations += 1
        d = x[None, :] - p
        r2 = np.einsum("ij,ij->i", d, d)
        if np.any(r2 <= 1e-12):
            break
        H = np.column_stack([-d[:, 1], d[:, 0]]) / r2[:, None]
        Hw = H / (s**2)[:, None]
        info = Hw.T @ H
        try:
            step = np.linalg.solve(info, Hw.T @ residual(x))
        except np.linalg.LinAlgError:
            break
        alpha = 1.0
        while True:
            x_new = x + alpha * step
            c_new = cost(x_new)
            if c_new <= c_now or alpha < 1e-4:
                break
            alpha *= 0.5
        moved = float(np.hypot(*(x_new - x)))
        if c_new > c_now:  # no descent even with tiny steps: at the optimum to numerical precision
            converged = True
            break
        x, c_now = x_new, c_new
        if moved < tol:
            converged = True
            break
    info = bearing_fisher_information(p, x, s)
    cov = np.linalg.inv(info)
    cov = 0.5 * (cov + cov.T)
    d = x[None, :] - p
    ahead = np.einsum("ij,ij->i", d, np.column_stack([np.cos(b), np.sin(b)])) > 0.0
    return BearingFix(
        position=_readonly(x),
        covariance=_readonly(cov),
        linear_position=_readonly(x_lin),
        residuals=_readonly(residual(x)),
        ranges=_readonly(np.hypot(d[:, 0], d[:, 1])),
        ahead=_readonly_bool(ahead),
        residual_chi2=c_now,
        iterations=iterations,
        converged=converged,
    )


# ---------------------------------------------------------------------------------------------------------------------
# Consistency


def nees(x_est: ArrayLike, P: ArrayLike, x_true: ArrayLike) -> float:
    """Normalised estimation error squared ``eᵀ P⁻¹ e`` (χ² with d degrees of freedom if consistent)."""
    e = np.asarray(x_est, dtype=float).reshape(-1) - np.asarray(x_true, dtype=float).reshape(-1)
    Pm = _covariance(P, e.size, "P")
    return float(e @ np.linalg.solve(Pm, e))


def nees_bounds(n_runs: int, dim: int = 2, confidence: float = 0.95) -> tuple[float, float]:
    """Two-sided ``confidence`` interval of the **average** NEES over ``n_runs`` independent runs."""
    if n_runs < 1 or dim < 1 or not (0.0 < confidence < 1.0):
        raise ValueError("need n_runs >= 1, dim >= 1 and 0 < confidence < 1")
    a = 1.0 - confidence
    dof = n_runs * dim
    return float(chi2.ppf(a / 2.0, dof) / n_runs), float(chi2.ppf(1.0 - a / 2.0, dof) / n_runs)


# ---------------------------------------------------------------------------------------------------------------------
# Track-to-track fusion


def _covariance(P: ArrayLike, dim: int, name: str) -> NDArray[np.float64]:
    m = np.asarray(P, dtype=float)
    if m.shape != (dim, dim):
        raise ValueError(f"{name} must be ({dim}, {dim}); got {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ValueError(f"{name} must be finite")
    if not np.allclose(m, m.T, rtol=1e-9, atol=1e-12 * max(1.0, float(np.abs(m).max()))):
        raise ValueError(f"{name} must be symmetric")
    if np.linalg.eigvalsh(m)[0] <= 0.0:
        raise ValueError(f"{name} must be positive definite")
    return 0.5 * (m + m.T)


def _pair(
    x1: ArrayLike, P1: ArrayLike, x2: ArrayLike, P2: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    a = np.asarray(x1, dtype=float).reshape(-1)
    b = np.asarray(x2, dtype=float).reshape(-1)
    if a.shape != b.shape:
        raise ValueError(f"estimates differ in dimension: {a.size} vs {b.size}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ValueError("estimates must be finite")
    return a, _covariance(P1, a.size, "P1"), b, _covariance(P2, a.size, "P2")


def fuse_information(x1: ArrayLike, P1: ArrayLike, x2: ArrayLike, P2: ArrayLike) -> FusedEstimate:
    """Information-weighted fusion, optimal if the two errors are **independent**.

    ``P = (P₁⁻¹ + P₂⁻¹)⁻¹``, ``x = P (P₁⁻¹ x₁ + P₂⁻¹ x₂)``.  Over-confident
    if the errors are correlated (common process noise, shared measurements):
    use :func:`covariance_intersection` or :func:`fuse_with_cross_covariance` then.
    """
    a, A, b, B = _pair(x1, P1, x2, P2)
    Ia, Ib = np.linalg.inv(A), np.linalg.inv(B)
    P = np.linalg.inv(Ia + Ib)
    P = 0.5 * (P + P.T)
    return FusedEstimate(_readonly(P @ (Ia @ a + Ib @ b)), _readonly(P))


def fuse_with_cross_covariance(
    x1: ArrayLike, P1: ArrayLike, x2: ArrayLike, P2: ArrayLike, P12: ArrayLike
) -> FusedEstimate:
    """Bar-Shalom–Campo fusion with known cross-covariance ``P12 = E[e₁ e₂ᵀ]`` (best linear unbiased).

    ``x = x₁ + (P₁ − P₁₂)(P₁ + P₂ − P₁₂ − P₂₁)⁻¹ (x₂ − x₁)``,
    ``P = P₁ − (P₁ − P₁₂)(P₁ + P₂ − P₁₂ − P₂₁)⁻¹ (P₁ − P₂₁)``.
    """
    a, A, b, B = _pair(x1, P1, x2, P2)
    C = np.asarray(P12, dtype=float)
    if C.shape != A.shape or not np.all(np.isfinite(C)):
        raise ValueError(f"P12 must be finite and {A.shape}; got {C.shape}")
    S = A + B - C - C.T
    if np.linalg.eigvalsh(0.5 * (S + S.T))[0] <= 0.0:
        raise ValueError("P1 + P2 - P12 - P21 is not positive definite: inconsistent cross-covariance")
    K = (A - C) @ np.linalg.inv(S)
    P = A - K @ (A - C.T)
    P = 0.5 * (P + P.T)
    return FusedEstimate(_readonly(a + K @ (b - a)), _readonly(P))


def covariance_intersection(
    x1: ArrayLike,
    P1: ArrayLike,
    x2: ArrayLike,
    P2: ArrayLike,
    *,
    omega: float | None = None,
    criterion: str = "trace",
) -> FusedEstimate:
    """Covariance intersection (Julier & Uhlmann): consistent for **any** unknown correlation.

    ``P⁻¹ = ω P₁⁻¹ + (1 − ω) P₂⁻¹``, ``x = P (ω P₁⁻¹ x₁ + (1 − ω) P₂⁻¹ x₂)``,
    with ``ω ∈ [0, 1]`` given or chosen to minimise the ``"trace"`` or
    ``"det"`` of P (bounded scalar search).
    """
    a, A, b, B = _pair(x1, P1, x2, P2)
    Ia, Ib = np.linalg.inv(A), np.linalg.inv(B)
    if criterion not in ("trace", "det"):
        raise ValueError(f"criterion must be 'trace' or 'det'; got {criterion!r}")

    def fused_cov(w: float) -> NDArray[np.float64]:
        return np.linalg.inv(w * Ia + (1.0 - w) * Ib)

    def score(w: float) -> float:
        P = fused_cov(w)
        return float(np.trace(P)) if criterion == "trace" else float(np.linalg.slogdet(P)[1])

    if omega is None:
        res = minimize_scalar(score, bounds=(0.0, 1.0), method="bounded", options={"xatol": 1e-6})
        w = float(res.x)
        for end in (0.0, 1.0):  # the optimum may sit on a bound
            if score(end) <= score(w):
                w = end
    else:
        w = float(omega)
        if not (0.0 <= w <= 1.0):
            raise ValueError(f"omega must be in [0, 1]; got {omega!r}")
    P = fused_cov(w)
    P = 0.5 * (P + P.T)
    return FusedEstimate(_readonly(P @ (w * Ia @ a + (1.0 - w) * Ib @ b)), _readonly(P), w)
