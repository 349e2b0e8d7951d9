"""When is a target localized? (mission planning, level 3; pure Python.)

A track_target task with ``localize_sigma`` starts with its members searching
(core/mission.py, "Localize, then track"). The knowledge fusion agent
publishes a triangulated fix of each target with its covariance
(core/fusion.py); :class:`LocalizationMonitor` declares the target localized
once ``fixes`` consecutive fixes, each from at least ``min_sources`` vehicles,
have a 1-sigma error (square root of the covariance's largest eigenvalue)
within the task's ``localize_sigma``. Level 3 then re-plans: the formation
flies about the estimate. A fix that fails the test starts the count again,
so one lucky fix is not enough.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Localized:
    target_id: str
    t: float  # s, time of the fix that completed the test
    position: tuple[float, float]  # m, ENU
    sigma: float  # m, 1-sigma (largest semi-axis) of that fix


def fix_sigma(covariance: Sequence[Sequence[float]]) -> float:
    """1-sigma of a 2-D fix along its worst direction, m (inf for an invalid covariance)."""
    c = np.asarray(covariance, dtype=float)
    if c.shape != (2, 2) or not np.all(np.isfinite(c)):
        return math.inf
    eig = np.linalg.eigvalsh(0.5 * (c + c.T))
    return float(math.sqrt(eig[-1])) if eig[0] >= 0 else math.inf


@dataclass
class LocalizationMonitor:
    """Consecutive good fixes per target; `required` = {target: localize_sigma (m)}."""

    required: Mapping[str, float]
    fixes: int = 3
    min_sources: int = 2
    streak: dict[str, int] = field(default_factory=dict)
    localized: dict[str, Localized] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.fixes < 1:
            raise ValueError(f"fixes must be >= 1, got {self.fixes}")
        for tid, s in self.required.items():
            if not (math.isfinite(s) and s > 0):
                raise ValueError(f"localize sigma of target {tid!r} must be > 0 m, got {s}")

    def update(
        self, target_id: str, t: float, position: Sequence[float], covariance: Sequence[Sequence[float]], sources: int
    ) -> Localized | None:
        """One fused fix; the Localized result the first time the target passes the test, else None."""
        need = self.required.get(target_id)
        if need is None or target_id in self.localized:
            return None
        s = fix_sigma(covariance)
        ok = sources >= self.min_sources and s <= need and all(math.isfinite(c) for c in position[:2])
        self.streak[target_id] = self.streak.get(target_id, 0) + 1 if ok else 0
        if self.streak[target_id] < self.fixes:
            return None
        done = Localized(target_id, float(t), (float(position[0]), float(position[1])), s)
        self.localized[target_id] = done
        return done


__all__ = ["Localized", "LocalizationMonitor", "fix_sigma"]
