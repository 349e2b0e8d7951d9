"""Online team performance measurement (performance_measurement_agent, level 3; pure Python).

Fed with the vehicles' positions as they come, it keeps:

- circular formation (bearing-only law): mean radius about the formation
  centre, RMS radius error against the predicted radius (the formation
  error), the worst gap error against 360°/n, and the convergence time: the
  first time from which every radius stayed within `radius_tol` and every gap
  within `gap_tol` for `hold` seconds (the time reported is the start of that
  stretch, measured from the formation's start);
- separation: current and run minimum of the pairwise 3-D distances (the
  pair), and the number of collision events (a pair closing below
  `collision_distance`; counted once until it opens again);
- coverage: the fraction of each survey polygon's cells (size `cell`) that
  came within half the swath of a vehicle flying the survey;
- recommendations: plain sentences for the commander, e.g. a separation
  below the safety distance, a formation not converged after
  `converge_deadline`, a survey whose coverage stalled.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from uav_team_common.geometry import inside_polygon as _inside


@dataclass(frozen=True)
class PerformanceConfig:
    radius_tol: float = 0.10  # relative radius tolerance of "converged"
    gap_tol_deg: float = 7.2  # deg (10 % of 72 deg for five vehicles)
    hold: float = 30.0  # s the tolerances must hold
    collision_distance: float = 3.0  # m
    safety_distance: float = 20.0  # m: separations below it are recommended against
    converge_deadline: float = 600.0  # s after a formation started
    coverage_stall: float = 60.0  # s without coverage gain while a survey is being flown
    cell: float = 10.0  # m, coverage grid

    def validate(self) -> None:
        for k in ("radius_tol", "gap_tol_deg", "hold", "collision_distance", "safety_distance", "cell"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{k} must be a finite number > 0, got {v}")


@dataclass
class Formation:
    formation_id: str
    members: tuple[str, ...]
    center: tuple[float, float]
    predicted_radius: float
    started: float
    ok_since: float | None = None
    convergence_time: float | None = None


@dataclass
class Survey:
    task_id: str
    vehicle_id: str
    polygon: NDArray[np.float64]
    swath: float
    cells: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))  # centres inside the polygon
    covered: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    last_gain: float = 0.0

    @property
    def coverage(self) -> float:
        return float(self.covered.mean()) if self.covered.size else 0.0


@dataclass(frozen=True)
class Snapshot:
    formation_id: str
    formation_error: float  # m, RMS radius error (NaN without a formation)
    radius_mean: float
    radius_predicted: float
    max_gap_error: float  # deg
    converged: bool
    convergence_time: float  # s since the formation started (NaN until converged)
    min_separation: float
    current_min_separation: float
    min_separation_pair: tuple[str, ...]
    collisions: int
    coverage: float
    recommendations: tuple[str, ...]


class PerformanceTracker:
    def __init__(self, config: PerformanceConfig = PerformanceConfig()) -> None:
        config.validate()
        self.cfg = config
        self.formation: Formation | None = None
        self.surveys: dict[str, Survey] = {}
        self.min_sep = math.inf
        self.min_pair: tuple[str, ...] = ()
        self.collisions = 0
        self._closed: set[tuple[str, str]] = set()
        self._snap: Snapshot | None = None
        self._t = 0.0

    # -- what is being flown -------------------------------------------------------------------------------------------
    def set_formation(
        self, formation_id: str, members: Sequence[str], center: Sequence[float], radius: float, t: float
    ):
        """A (new) circular formation; the same id and members keep its convergence bookkeeping."""
        f = self.formation
        if f is not None and f.formation_id == formation_id and f.members == tuple(members):
            f.center = (float(center[0]), float(center[1]))
            return
        self.formation = Formation(formation_id, tuple(members), (float(center[0]), float(center[1])), float(radius), t)

    def clear_formation(self) -> None:
        self.formation = None

    def set_survey(self, task_id: str, vehicle_id: str, polygon: Sequence[Sequence[float]], swath: float) -> None:
        if task_id in self.surveys:
            self.surveys[task_id].vehicle_id = vehicle_id
            return
        poly = np.asarray(polygon, dtype=float)[:, :2]
        if poly.shape[0] < 3 or not np.all(np.isfinite(poly)):
            raise ValueError(f"survey {task_id}: polygon needs >= 3 finite points")
        c = self.cfg.cell
        xs = np.arange(poly[:, 0].min() + c / 2, poly[:, 0].max(), c)
        ys = np.arange(poly[:, 1].min() + c / 2, poly[:, 1].max(), c)
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        keep = _inside(gx.ravel(), gy.ravel(), poly)
        cells = np.column_stack([gx.ravel()[keep], gy.ravel()[keep]])
        self.surveys[task_id] = Survey(
            task_id, vehicle_id, poly, float(swath), cells, np.zeros(len(cells), bool), self._t
        )

    # -- measurements -------------------------------------------------------------------------------------------------
    def update(self, t: float, positions: Mapping[str, Sequence[float]]) -> Snapshot:
        """One measurement instant: positions (x, y, z) m ENU of the vehicles that are flying."""
        self._t = t
        ids = sorted(v for v, p in positions.items() if len(p) >= 3 and all(math.isfinite(c) for c in p[:3]))
        p = np.array([positions[v][:3] for v in ids], dtype=float).reshape(-1, 3)
        cur, pair = math.inf, ()
        if len(ids) >= 2:
            d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=2)
            iu = np.triu_indices(len(ids), 1)
            k = int(np.argmin(d[iu]))
            cur, pair = float(d[iu][k]), (ids[iu[0][k]], ids[iu[1][k]])
            for i, j, dij in zip(iu[0], iu[1], d[iu], strict=True):
                key = (ids[i], ids[j])
                if dij < self.cfg.collision_distance:
                    if key not in self._closed:
                        self._closed.add(key)
                        self.collisions += 1
                elif dij > 2 * self.cfg.collision_distance:
                    self._closed.discard(key)
        if cur < self.min_sep:
            self.min_sep, self.min_pair = cur, pair
        recs: list[str] = []
        if cur < self.cfg.safety_distance:
            recs.append(
                f"separation {cur:.1f} m between {pair[0]} and {pair[1]} is below {self.cfg.safety_distance:g} m"
            )

        err = rmean = gap_err = math.nan
        f = self.formation
        if f is not None:
            members = [v for v in f.members if v in positions]
            if members:
                q = np.array([positions[v][:2] for v in members], dtype=float) - np.array(f.center)
                r = np.hypot(q[:, 0], q[:, 1])
                rmean = float(r.mean())
                err = float(np.sqrt(np.mean((r - f.predicted_radius) ** 2)))
                ok = bool(np.all(np.abs(r - f.predicted_radius) <= self.cfg.radius_tol * f.predicted_radius))
                if len(members) >= 2:
                    ang = np.sort(np.arctan2(q[:, 1], q[:, 0]))
                    gaps = np.degrees(np.diff(np.append(ang, ang[0] + 2 * math.pi)))
                    gap_err = float(np.max(np.abs(gaps - 360.0 / len(members))))
                    ok = ok and gap_err <= self.cfg.gap_tol_deg
                if ok:
                    f.ok_since = t if f.ok_since is None else f.ok_since
                    if f.convergence_time is None and t - f.ok_since >= self.cfg.hold:
                        f.convergence_time = f.ok_since - f.started
                else:
                    f.ok_since = None
                if f.convergence_time is None and t - f.started > self.cfg.converge_deadline:
                    recs.append(
                        f"formation {f.formation_id} not converged {t - f.started:.0f} s after its start"
                        f" (radius error {err:.1f} m, gap error {gap_err:.1f} deg): consider re-planning"
                    )
        for s in self.surveys.values():
            if s.vehicle_id in positions and s.cells.size:
                x, y = positions[s.vehicle_id][:2]
                hit = np.hypot(s.cells[:, 0] - x, s.cells[:, 1] - y) <= s.swath / 2
                if np.any(hit & ~s.covered):
                    s.covered |= hit
                    s.last_gain = t
                elif s.coverage < 1.0 and t - s.last_gain > self.cfg.coverage_stall:
                    recs.append(f"survey {s.task_id}: coverage stalled at {s.coverage:.0%} for {t - s.last_gain:.0f} s")
        cov = float(np.mean([s.coverage for s in self.surveys.values()])) if self.surveys else math.nan
        self._snap = Snapshot(
            f.formation_id if f else "", err, rmean, f.predicted_radius if f else math.nan, gap_err,
            bool(f and f.convergence_time is not None),
            f.convergence_time if f and f.convergence_time is not None else math.nan,
            self.min_sep, cur, pair, self.collisions, cov, tuple(recs),
        )  # fmt: skip
        return self._snap
