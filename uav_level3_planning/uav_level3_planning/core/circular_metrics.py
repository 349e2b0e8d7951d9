"""Circular-formation metrics from recorded time series (performance measurement core).

Measures what seed 002 (Theorem 1, Remark 2, Figs. 5-6) claims: the agents
settle on a circle about the target of radius ``R_pred = 2V/(pi k)``, evenly
spaced (gaps 360/n degrees), and how long that takes; plus the separation
minimum the performance_measurement_agent reports (ARCHITECTURE.md §5).

Definitions (all vectorised over time and vehicles):

* radius ``r_i(t) = |p_i(t) - c(t)|`` in the horizontal plane, about the target
  ``c`` (fixed (2,) or moving (T, 2));
* final radius: mean of ``r_i`` over the samples with ``t >= t_end - window``;
* angular gaps at time t: the vehicles' angles about the target, sorted CCW,
  and the differences between consecutive ones (the last wraps to the first),
  in degrees, summing to 360; "final" = last sample;
* minimum separation: smallest 3-D distance between any two vehicles over the
  whole run (with its time and pair);
* convergence time: the first sample time after which **every** later sample
  has all radii within ``radius_tol`` (relative) of the reference radius and
  all gaps within ``gap_tol_deg`` of 360/n; ``None`` if the last sample is not
  converged.  The reference radius is ``predicted_radius`` if given,
  otherwise the mean final radius (then only the spread is judged).

Pure numpy: no rclpy, no global state, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "CircularFormationMetrics",
    "radii",
    "angular_gaps_deg",
    "min_separation",
    "circular_metrics",
    "to_markdown",
]

# Pairwise distances are evaluated in time chunks of about this many (time, pair) entries.
_CHUNK_ENTRIES: int = 2_000_000


@dataclass(frozen=True)
class CircularFormationMetrics:
    """Result of :func:`circular_metrics` (arrays are read-only).

    Attributes:
        n: number of vehicles.
        predicted_radius: reference R, m (``None`` if not given).
        final_radius: (n,) mean radius over the final window, m.
        final_radius_error_pct: (n,) 100 (final_radius - R) / R, or NaN if no R.
        max_abs_radius_error_pct: max |final_radius_error_pct| (NaN if no R).
        final_gaps_deg: (n,) gaps at the last sample, CCW order, degrees.
        gap_order: (n,) vehicle indices in CCW angular order at the last
            sample; ``final_gaps_deg[m]`` is from ``gap_order[m]`` to ``gap_order[m+1]``.
        max_abs_gap_error_deg: max |gap - 360/n| at the last sample, degrees.
        min_separation: smallest inter-vehicle distance over the run, m
            (inf for n < 2).
        min_separation_time: when, s (NaN for n < 2).
        min_separation_pair: (i, j) with i < j ((-1, -1) for n < 2).
        convergence_time: s, or None if not converged at the end.
        window: averaging window used, s.
        radius_tol: relative radius tolerance used.
        gap_tol_deg: gap tolerance used, degrees.
    """

    n: int
    predicted_radius: float | None
    final_radius: NDArray[np.float64]
    final_radius_error_pct: NDArray[np.float64]
    max_abs_radius_error_pct: float
    final_gaps_deg: NDArray[np.float64]
    gap_order: NDArray[np.int64]
    max_abs_gap_error_deg: float
    min_separation: float
    min_separation_time: float
    min_separation_pair: tuple[int, int]
    convergence_time: float | None
    window: float
    radius_tol: float
    gap_tol_deg: float

    @property
    def converged(self) -> bool:
        """True if the run ended converged (see ``convergence_time``)."""
        return self.convergence_time is not None


def _target_track(target: ArrayLike, t_len: int) -> NDArray[np.float64]:
    c = np.asarray(target, dtype=float)
    if c.shape == (2,) or c.shape == (3,):
        return np.broadcast_to(c[:2], (t_len, 2))
    if c.ndim == 2 and c.shape[0] == t_len and c.shape[1] in (2, 3):
        return c[:, :2]
    raise ValueError(f"target must be (2,), (3,) or (T, 2|3) with T = {t_len}; got shape {c.shape}")


def radii(positions: ArrayLike, target: ArrayLike) -> NDArray[np.float64]:
    """Horizontal distance of each vehicle from the target: (T, N), m."""
    p = np.asarray(positions, dtype=float)
    c = _target_track(target, p.shape[0])
    return np.hypot(p[..., 0] - c[:, None, 0], p[..., 1] - c[:, None, 1])


def angular_gaps_deg(positions: ArrayLike, target: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Gaps between angularly consecutive vehicles about the target.

    Returns ``(gaps (T, N) degrees, order (T, N) vehicle indices CCW)``;
    the order starts at the vehicle with the smallest angle in [0, 360)
    (measured from +x, east) and each row of gaps sums to 360.
    """
    p = np.asarray(positions, dtype=float)
    c = _target_track(target, p.shape[0])
    ang = np.mod(np.arctan2(p[..., 1] - c[:, None, 1], p[..., 0] - c[:, None, 0]), 2.0 * math.pi)
    order = np.argsort(ang, axis=1)
    s = np.take_along_axis(ang, order, axis=1)
    gaps = np.diff(np.concatenate([s, s[:, :1] + 2.0 * math.pi], axis=1), axis=1)
    return np.degrees(gaps), order


def min_separation(times: ArrayLike, positions: ArrayLike) -> tuple[float, float, tuple[int, int]]:
    """Smallest inter-vehicle distance over the run: ``(distance m, time s, (i, j))``.

    Uses all coordinates given (3-D if positions are (T, N, 3)); memory is
    bounded by evaluating the (T, N(N-1)/2) distances in time chunks.
    """
    t = np.asarray(times, dtype=float)
    p = np.asarray(positions, dtype=float)
    n = p.shape[1]
    if n < 2:
        return math.inf, math.nan, (-1, -1)
    iu, ju = np.triu_indices(n, k=1)
    chunk = max(1, _CHUNK_ENTRIES // iu.size)
    best = (math.inf, 0, 0)
    for start in range(0, p.shape[0], chunk):
        blk = p[start : start + chunk]
        d = np.linalg.norm(blk[:, iu, :] - blk[:, ju, :], axis=-1)
        k = int(np.nanargmin(d)) if np.any(np.isfinite(d)) else -1
        if k >= 0:
            tk, pk = divmod(k, iu.size)
            if d[tk, pk] < best[0]:
                best = (float(d[tk, pk]), start + tk, pk)
    if not math.isfinite(best[0]):
        return math.inf, math.nan, (-1, -1)
    return best[0], float(t[best[1]]), (int(iu[best[2]]), int(ju[best[2]]))


def _frozen(a: ArrayLike, dtype: type = float) -> NDArray:
    out = np.array(a, dtype=dtype)
    out.setflags(write=False)
    return out


def circular_metrics(
    times: ArrayLike,
    positions: ArrayLike,
    target: ArrayLike,
    predicted_radius: float | None = None,
    *,
    window: float = 60.0,
    radius_tol: float = 0.02,
    gap_tol_deg: float = 2.0,
) -> CircularFormationMetrics:
    """Compute the circular-formation metrics of one run (see module docstring).

    Args:
        times: (T,) strictly increasing, s.
        positions: (T, N, 2|3), m ENU.
        target: (2,) fixed target or (T, 2) moving target, m ENU.
        predicted_radius: reference radius, m; normally ``2V/(pi k)`` (seed 002
            Theorem 1).  ``None``: judge radii against the mean final radius.
        window: final averaging window, s (> 0).
        radius_tol: relative radius tolerance for convergence, e.g. 0.02 = 2 %.
        gap_tol_deg: gap tolerance for convergence, degrees.
    """
    t = np.asarray(times, dtype=float)
    p = np.asarray(positions, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"times must be a non-empty (T,) array, got shape {t.shape}")
    if p.ndim != 3 or p.shape[0] != t.size or p.shape[2] not in (2, 3) or p.shape[1] < 1:
        raise ValueError(f"positions must be (T, N, 2|3) with T = {t.size} and N >= 1, got shape {p.shape}")
    if t.size > 1 and not np.all(np.diff(t) > 0.0):
        raise ValueError("times must be strictly increasing")
    if not (window > 0.0):
        raise ValueError(f"window must be > 0 s, got {window!r}")
    if not (radius_tol > 0.0 and gap_tol_deg > 0.0):
        raise ValueError(f"radius_tol and gap_tol_deg must be > 0, got {radius_tol!r}, {gap_tol_deg!r}")
    if predicted_radius is not None and not (math.isfinite(predicted_radius) and predicted_radius > 0.0):
        raise ValueError(f"predicted_radius must be finite and > 0 m or None, got {predicted_radius!r}")

    n = p.shape[1]
    r = radii(p, target)
    final_mask = t >= t[-1] - window
    final_radius = r[final_mask].mean(axis=0)
    r_ref = float(predicted_radius) if predicted_radius is not None else float(final_radius.mean())
    if predicted_radius is not None:
        err_pct = 100.0 * (final_radius - r_ref) / r_ref
        max_err = float(np.max(np.abs(err_pct)))
    else:
        err_pct = np.full(n, np.nan)
        max_err = math.nan

    gaps, order = angular_gaps_deg(p, target)
    ideal = 360.0 / n
    gap_err = np.abs(gaps - ideal)

    ok = np.all(np.abs(r - r_ref) <= radius_tol * r_ref, axis=1) & np.all(gap_err <= gap_tol_deg, axis=1)
    bad = np.flatnonzero(~ok)
    if bad.size == 0:
        t_conv: float | None = float(t[0])
    elif bad[-1] == t.size - 1:
        t_conv = None
    else:
        t_conv = float(t[bad[-1] + 1])

    d_min, t_min, pair = min_separation(t, p)
    return CircularFormationMetrics(
        n=n,
        predicted_radius=None if predicted_radius is None else float(predicted_radius),
        final_radius=_frozen(final_radius),
        final_radius_error_pct=_frozen(err_pct),
        max_abs_radius_error_pct=max_err,
        final_gaps_deg=_frozen(gaps[-1]),
        gap_order=_frozen(order[-1], np.int64),
        max_abs_gap_error_deg=float(gap_err[-1].max()),
        min_separation=d_min,
        min_separation_time=t_min,
        min_separation_pair=pair,
        convergence_time=t_conv,
        window=float(window),
        radius_tol=float(radius_tol),
        gap_tol_deg=float(gap_tol_deg),
    )


def to_markdown(m: CircularFormationMetrics, title: str | None = None, ids: list[str] | None = None) -> str:
    """A readable Markdown report: a summary table and a per-vehicle table."""
    names = ids if ids is not None else [str(i) for i in range(m.n)]
    if len(names) != m.n:
        raise ValueError(f"ids has {len(names)} names for {m.n} vehicles")
    r_txt = "-" if m.predicted_radius is None else f"{m.predicted_radius:.2f} m"
    tc = "not converged" if m.convergence_time is None else f"{m.convergence_time:.1f} s"
    pair = (
        "-" if m.min_separation_pair[0] < 0 else f"{names[m.min_separation_pair[0]]}-{names[m.min_separation_pair[1]]}"
    )
    lines = []
    if title:
        lines += [f"### {title}", ""]
    lines += [
        "| metric | value |",
        "|---|---|",
        f"| vehicles | {m.n} |",
        f"| predicted radius | {r_txt} |",
        f"| mean final radius (last {m.window:g} s) | {float(np.mean(m.final_radius)):.2f} m |",
        f"| max abs radius error | {m.max_abs_radius_error_pct:.3f} % |",
        f"| ideal gap | {360.0 / m.n:.2f} deg |",
        f"| max abs gap error (end) | {m.max_abs_gap_error_deg:.3f} deg |",
        f"| min separation | {m.min_separation:.2f} m at t = {m.min_separation_time:.1f} s ({pair}) |",
        f"| convergence (radius {100 * m.radius_tol:g} %, gaps {m.gap_tol_deg:g} deg) | {tc} |",
        "",
        "| vehicle | final radius (m) | radius error (%) | gap to next CCW (deg) |",
        "|---|---|---|---|",
    ]
    gap_of = {int(v): float(g) for v, g in zip(m.gap_order, m.final_gaps_deg, strict=True)}
    for i in range(m.n):
        e = m.final_radius_error_pct[i]
        e_txt = "-" if not np.isfinite(e) else f"{e:+.3f}"
        lines.append(f"| {names[i]} | {m.final_radius[i]:.2f} | {e_txt} | {gap_of[i]:.2f} |")
    return "\n".join(lines) + "\n"
