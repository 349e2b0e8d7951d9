"""Knowledge fusion core: bearings from several vehicles -> target tracks (pure Python).

Each vehicle reports bearings relative to its own heading (seed 002's sensor)
with its yaw and position at the measurement time; `BearingPool` keeps the
newest report per (vehicle, target) and `fuse` triangulates every target seen
by at least `min_observers` vehicles within `window` seconds
(core/triangulation.py: pseudo-linear least squares + Gauss-Newton, covariance
from the Fisher information). Geometry too close to parallel is skipped with
the reason, never guessed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uav_level3_planning.core.triangulation import triangulate


@dataclass(frozen=True)
class BearingReport:
    vehicle_id: str
    target_id: str
    t: float  # s
    observer: tuple[float, float]  # m, ENU, observer position at t
    world_bearing: float  # rad, ENU, CCW from east
    sigma: float  # rad


@dataclass(frozen=True)
class FusedTrack:
    target_id: str
    t: float  # s, newest bearing used
    position: np.ndarray  # (2,) m, ENU
    covariance: np.ndarray  # (2, 2) m^2
    sources: tuple[str, ...]


class BearingPool:
    def __init__(self, window: float = 1.5, min_observers: int = 2, min_sigma: float = math.radians(0.5)) -> None:
        if not (window > 0 and math.isfinite(window)):
            raise ValueError(f"window must be > 0 s, got {window}")
        if min_observers < 2:
            raise ValueError(f"min_observers must be >= 2 (triangulation), got {min_observers}")
        self.window = window
        self.min_observers = min_observers
        self.min_sigma = min_sigma
        self._latest: dict[tuple[str, str], BearingReport] = {}

    def add(self, r: BearingReport) -> None:
        vals = (r.t, *r.observer, r.world_bearing, r.sigma)
        if not all(math.isfinite(v) for v in vals):
            raise ValueError(f"non-finite bearing report from {r.vehicle_id} on {r.target_id}")
        key = (r.vehicle_id, r.target_id)
        old = self._latest.get(key)
        if old is None or r.t >= old.t:
            self._latest[key] = r

    def fuse(self, now: float) -> tuple[list[FusedTrack], dict[str, str]]:
        """(tracks, {target: why it was not fused})."""
        by_target: dict[str, list[BearingReport]] = {}
        for r in self._latest.values():
            if now - r.t <= self.window:
                by_target.setdefault(r.target_id, []).append(r)
        tracks, skipped = [], {}
        for tid, reps in sorted(by_target.items()):
            if len(reps) < self.min_observers:
                skipped[tid] = f"{len(reps)} observer(s), need {self.min_observers}"
                continue
            obs = np.array([r.observer for r in reps])
            b = np.array([r.world_bearing for r in reps])
            s = np.array([max(r.sigma, self.min_sigma) for r in reps])
            try:
                fix = triangulate(obs, b, s)
            except (ValueError, np.linalg.LinAlgError) as exc:
                where = ", ".join(
                    f"{r.vehicle_id}@({r.observer[0]:.0f},{r.observer[1]:.0f}) {math.degrees(r.world_bearing):.1f} deg"
                    for r in reps
                )
                skipped[tid] = f"{exc} [{where}]"
                continue
            eig = np.linalg.eigvalsh(0.5 * (fix.covariance + fix.covariance.T))
            if not (np.all(np.isfinite(eig)) and eig.min() > 0 and np.all(fix.ahead)):
                skipped[tid] = (
                    "ill-conditioned geometry (lines of sight nearly parallel, or the fix behind an observer)"
                )
                continue
            tracks.append(
                FusedTrack(
                    tid, max(r.t for r in reps), fix.position, fix.covariance, tuple(sorted(r.vehicle_id for r in reps))
                )
            )
        return tracks, skipped
