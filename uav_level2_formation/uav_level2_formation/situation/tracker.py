"""Multi-target tracker of the local situation awareness agent (pure numpy + scipy).

Model: every object moves with (nearly) constant velocity in 3-D,
state ``x = [px, py, pz, vx, vy, vz]`` (m, m/s, ENU map), driven by continuous
white acceleration noise of power spectral density ``accel_psd`` (m^2/s^3) per
axis. Over a step dt (Bar-Shalom, Li & Kirubarajan, *Estimation with
Applications to Tracking and Navigation*, 2001, section 6.2.2, the CWNA model)::

    F = [[I, dt I], [0, I]],   Q = q [[dt^3/3 I, dt^2/2 I], [dt^2/2 I, dt I]]

Measurements come in *scans* (one DetectionArray, or one neighbour table): a
set of positions (optionally positions and velocities, for the cooperative
vehicles of the neighbour table) taken at one time, each with its covariance.

Per scan:

1. *Prediction* of every track to the scan time. A scan older than the filter
   time (two sources arrive out of order) is not predicted backwards; its
   measurement model becomes ``H = [I, dt I]`` with dt < 0, i.e. the track's
   state retrodicted to the scan time without the process-noise correction
   (adequate for the tens of milliseconds two topics drift apart; scans older
   than ``max_lag`` are dropped).
2. *Gating*: the normalised innovation squared ``d2 = nu^T S^-1 nu`` against
   the chi-square quantile of ``gate_probability`` for the measurement's
   dimension; tracks and measurements whose classes are both known and differ
   never pair.
3. *Assignment* (global nearest neighbour): one measurement per track and one
   track per measurement, minimising ``sum(d2 + ln det S)`` (the negative
   log-likelihood up to a constant) with `scipy.optimize.linear_sum_assignment`
   over the gated pairs.
4. *Update* of the assigned tracks (Kalman gain, Joseph form).
5. *Track management*: an unassigned measurement starts a tentative track at
   its position (velocity 0 with ``init_velocity_sigma``, or the measured
   velocity) - unless it lies within twice the gate radius (d2 <= 4 x the
   gate) of a track: then it most likely is that track's object, with an
   error the model did not foresee, and a new track would only duplicate it.
   A tentative track is confirmed after ``confirm_hits`` hits within
   its first ``confirm_window`` scans in which it was visible, and deleted as
   soon as it can no longer reach them. A confirmed track is deleted after
   ``delete_misses`` consecutive visible scans without a hit. Any track not
   updated for ``max_coast`` s is deleted. "Visible": a scan that reports
   misses (a detector scan, not the neighbour table) and whose sensor range,
   from the scan's origin, covers the track's predicted position.

A detection's object id (the simulator's ground-truth label) is never used for
association; it only names the track (``label``). An *identified* scan - the
neighbour table, where each cooperative vehicle reports its own id - pairs a
measurement with the track that identity was given to before, without gating,
and never with a track identified as another vehicle; its other measurements
go through gating and assignment like detections, and give their identity to
the track they join (so a detector track and a neighbour report of the same
vehicle become one track).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.stats import chi2

from uav_team_common import validate as V

CLASS_UNKNOWN = 0
_BIG = 1e12  # cost of a forbidden pair


@dataclass(frozen=True)
class TrackerConfig:
    accel_psd: float = 2.0  # m^2/s^3, CWNA process noise spectral density per axis
    gate_probability: float = 0.999  # probability that the true measurement falls inside the gate
    init_velocity_sigma: float = 20.0  # m/s, per axis, of a new track without a velocity measurement
    confirm_hits: int = 3  # M of the M-of-N confirmation
    confirm_window: int = 5  # N: visible scans of a tentative track to reach M hits in
    delete_misses: int = 5  # consecutive visible scans without a hit that delete a confirmed track
    max_coast: float = 3.0  # s without an update that delete any track
    max_lag: float = 1.0  # s: scans older than the filter time by more than this are dropped
    min_position_sigma: float = 0.2  # m, floor on a measurement's position sigma (a zero covariance is not trusted)

    def validate(self) -> None:
        if not (math.isfinite(self.max_lag) and self.max_lag >= 0):
            raise ValueError(f"max_lag must be a finite number >= 0 s, got {self.max_lag!r}")
        for name in ("accel_psd", "init_velocity_sigma", "max_coast", "min_position_sigma"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
        if not (0.5 <= self.gate_probability < 1.0):
            raise ValueError(f"gate_probability must be in [0.5, 1), got {self.gate_probability!r}")
        if not (1 <= self.confirm_hits <= self.confirm_window):
            raise ValueError(
                f"need 1 <= confirm_hits <= confirm_window, got {self.confirm_hits} of {self.confirm_window}"
            )
        if self.delete_misses < 1:
            raise ValueError(f"delete_misses must be >= 1, got {self.delete_misses}")


@dataclass(frozen=True)
class Scan:
    """Measurements taken at one time by one source."""

    t: float  # s
    positions: np.ndarray  # (M, 3) m, ENU
    position_covariances: np.ndarray  # (M, 3, 3) m^2
    classes: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))  # (M,) Detection.CLASS_*
    labels: tuple[str, ...] = ()  # (M,) object ids ("" unknown): names only
    radii: np.ndarray | None = None  # (M,) m
    velocities: np.ndarray | None = None  # (M, 3) m/s: measured velocities (cooperative source), or None
    velocity_covariances: np.ndarray | None = None  # (M, 3, 3)
    origin: np.ndarray | None = None  # (3,) sensor position at t (for visibility); None: scan reports no misses
    max_range: float = math.inf  # m, sensor range from `origin`
    identified: bool = False  # labels are identities the objects assert (neighbour table), not guesses

    def __len__(self) -> int:
        return int(self.positions.shape[0])


def check_scan(scan: Scan) -> tuple[Scan, list[str]]:
    """The scan without its non-physical measurements, and why each was left out.

    A measurement needs a position within the world (validate.position), a velocity (if the
    source measures one) within MAX_SPEED_MS, and covariances that are finite, symmetric,
    positive semi-definite and bounded (validate.covariance; all zeros = unknown, floored).
    """
    m = len(scan)
    keep = np.ones(m, dtype=bool)
    why: list[str] = []
    pos = np.asarray(scan.positions, dtype=float).reshape(m, 3)
    cov = np.asarray(scan.position_covariances, dtype=float).reshape(m, 9)
    vel = None if scan.velocities is None else np.asarray(scan.velocities, dtype=float).reshape(m, 3)
    vcov = None if scan.velocity_covariances is None else np.asarray(scan.velocity_covariances).reshape(m, 9)
    for j in range(m):
        name = scan.labels[j] if j < len(scan.labels) and scan.labels[j] else f"#{j}"
        try:
            V.position(f"measurement {V.excerpt(name, 40)} position", pos[j])
            V.covariance(f"measurement {V.excerpt(name, 40)} position_covariance", cov[j], 3)
            if vel is not None:
                V.velocity(f"measurement {V.excerpt(name, 40)} velocity", vel[j])
                V.covariance(f"measurement {V.excerpt(name, 40)} velocity_covariance", vcov[j], 3, 1e4)
            if scan.radii is not None:
                V.number(f"measurement {V.excerpt(name, 40)} radius", scan.radii[j], 0.0, V.MAX_RANGE_M, "m")
        except V.Rejected as err:
            keep[j] = False
            why.append(str(err))
    if keep.all():
        return scan, why
    idx = np.flatnonzero(keep)
    return (
        replace(
            scan,
            positions=pos[idx],
            position_covariances=cov[idx].reshape(-1, 3, 3),
            classes=scan.classes[idx] if len(scan.classes) == m else scan.classes,
            labels=tuple(scan.labels[j] for j in idx) if len(scan.labels) == m else scan.labels,
            radii=None if scan.radii is None else np.asarray(scan.radii)[idx],
            velocities=None if vel is None else vel[idx],
            velocity_covariances=None if vcov is None else vcov[idx].reshape(-1, 3, 3),
        ),
        why,
    )


@dataclass(frozen=True)
class TrackView:
    """One track as published, predicted to the query time."""

    number: int  # unique per tracker, never reused
    label: str  # object id of the newest labelled measurement ("" if none)
    object_class: int
    confirmed: bool
    state: np.ndarray  # (6,) [p, v] at the query time
    covariance: np.ndarray  # (6, 6)
    radius: float  # m
    age: float  # s since the last update
    hits: int


def transition(dt: float) -> np.ndarray:
    """F of the constant-velocity model for a step dt (6x6)."""
    f = np.eye(6)
    f[:3, 3:] = dt * np.eye(3)
    return f


def process_noise(dt: float, q: float) -> np.ndarray:
    """Q of the continuous white-noise acceleration model for a step dt >= 0 (6x6)."""
    i3 = np.eye(3)
    return q * np.block([[dt**3 / 3.0 * i3, dt**2 / 2.0 * i3], [dt**2 / 2.0 * i3, dt * i3]])


class MultiTargetTracker:
    """Global-nearest-neighbour multi-target tracker with CV Kalman filters (module docstring)."""

    def __init__(self, config: TrackerConfig | None = None) -> None:
        self.config = config or TrackerConfig()
        self.config.validate()
        self.t = -math.inf  # filter time: every track's state refers to it
        self.x = np.zeros((0, 6))
        self.P = np.zeros((0, 6, 6))
        self.number: list[int] = []
        self.label: list[str] = []
        self.ident: list[str] = []  # identity asserted by an identified source (the vehicle's own broadcast)
        self.cls: list[int] = []
        self.radius: list[float] = []
        self.hits: list[int] = []
        self.visible_scans: list[int] = []  # visible scans since birth (tentative bookkeeping)
        self.misses: list[int] = []  # consecutive visible scans without a hit
        self.confirmed: list[bool] = []
        self.t_update: list[float] = []
        self._next_number = 1
        self.dropped_scans = 0
        self.rejected_measurements = 0  # measurements that failed `check_scan` (non-physical), never used
        self._gates: dict[int, float] = {}

    def __len__(self) -> int:
        return len(self.number)

    def _gate(self, dim: int) -> float:
        """Chi-square gate on d2 for a measurement dimension (cached: scipy's ppf is slow)."""
        g = self._gates.get(dim)
        if g is None:
            g = self._gates[dim] = float(chi2.ppf(self.config.gate_probability, dim))
        return g

    # -- the filter ---------------------------------------------------------------------
    def _predict(self, t: float) -> None:
        if not math.isfinite(self.t):
            self.t = t
            return
        dt = t - self.t
        if dt <= 0.0:
            return
        if len(self):
            f = transition(dt)
            self.x = self.x @ f.T
            self.P = f @ self.P @ f.T + process_noise(dt, self.config.accel_psd)
        self.t = t

    def update(self, scan: Scan) -> list[str]:
        """Take in one scan: predict, gate, assign, update, manage tracks.

        Returns why measurements were refused (see `check_scan`): a non-physical measurement (a
        covariance of 1e300 raised LinAlgError here and killed every vehicle's level 2) is left
        out and counted; the scan's other measurements are used.
        """
        c = self.config
        if not math.isfinite(scan.t):
            self.dropped_scans += 1
            return [f"scan time {scan.t} is not finite"]
        if math.isfinite(self.t) and scan.t < self.t - c.max_lag:
            self.dropped_scans += 1
            return []
        scan, refused = check_scan(scan)
        self.rejected_measurements += len(refused)
        self._update(scan)
        return refused

    def _update(self, scan: Scan) -> None:
        c = self.config
        self._predict(scan.t)
        lag = min(0.0, scan.t - self.t)  # < 0 for a late scan: retrodicted measurement model
        m = len(scan)
        z, r, h = self._measurements(scan, lag)
        n = len(self)
        assigned_tracks = np.zeros(n, dtype=bool)
        assigned_meas = np.zeros(m, dtype=bool)
        near_track = np.zeros(m, dtype=bool)  # inside twice the gate radius of some track: starts no track
        if n and m:
            hx = self.x @ h.T  # (N, d)
            hph = h @ self.P @ h.T  # (N, d, d)
            s = hph[:, None] + r[None]  # (N, M, d, d)
            nu = z[None] - hx[:, None]  # (N, M, d)
            sol = np.linalg.solve(s, nu[..., None])[..., 0]
            d2 = np.einsum("nmi,nmi->nm", nu, sol)
            logdet = np.linalg.slogdet(s)[1]
            gate = self._gate(z.shape[1])
            ok = d2 <= gate
            near_track = np.any(d2 <= 4.0 * gate, axis=0)
            tc = np.array(self.cls)[:, None]
            mc = scan.classes.reshape(1, -1) if len(scan.classes) == m else np.zeros((1, m), dtype=int)
            ok &= (tc == CLASS_UNKNOWN) | (mc == CLASS_UNKNOWN) | (tc == mc)
            forced_rows, forced_cols = [], []
            if scan.identified:
                ident = np.array(self.ident, dtype=object)[:, None]
                lab = np.array([scan.labels[j] if j < len(scan.labels) else "" for j in range(m)], dtype=object)[None]
                same = (ident == lab) & (lab != "")
                ok &= (ident == "") | (lab == "") | same  # an identified vehicle is no other vehicle's track
                for i, j in zip(*np.nonzero(same), strict=True):
                    if int(i) not in forced_rows and int(j) not in forced_cols:  # one pair per identity
                        forced_rows.append(int(i))
                        forced_cols.append(int(j))
                ok[forced_rows, :] = False
                ok[:, forced_cols] = False
            cost = np.where(ok, d2 + logdet, _BIG)
            rows, cols = linear_sum_assignment(cost)
            keep = ok[rows, cols]
            rows = np.concatenate([np.array(forced_rows, dtype=int), rows[keep]])
            cols = np.concatenate([np.array(forced_cols, dtype=int), cols[keep]])
            if len(rows):
                self._kalman_update(rows, h, nu[rows, cols], s[rows, cols], r[cols])
                assigned_tracks[rows] = True
                assigned_meas[cols] = True
                for i, j in zip(rows, cols, strict=True):
                    self._adopt(int(i), scan, int(j))
        visible = self._visible(scan)
        for i in range(n):
            if assigned_tracks[i]:
                self.hits[i] += 1
                self.misses[i] = 0
                self.t_update[i] = max(self.t_update[i], scan.t)
            elif visible[i]:
                self.misses[i] += 1
            if visible[i] or assigned_tracks[i]:
                self.visible_scans[i] += 1
            if not self.confirmed[i] and self.hits[i] >= c.confirm_hits:
                self.confirmed[i] = True
        self._prune(scan.t)
        for j in np.flatnonzero(~assigned_meas & ~near_track):
            self._spawn(scan, int(j), lag)

    def _measurements(self, scan: Scan, lag: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """z (M, d), R (M, d, d) and H (d, 6) of a scan, with the position sigma floor."""
        m = len(scan)
        floor = self.config.min_position_sigma**2 * np.eye(3)
        rp = np.asarray(scan.position_covariances, dtype=float).reshape(m, 3, 3)
        rp = np.where(np.isfinite(rp), rp, 0.0)
        rp = rp + floor
        hp = np.hstack([np.eye(3), lag * np.eye(3)])
        if scan.velocities is None:
            return np.asarray(scan.positions, dtype=float).reshape(m, 3), rp, hp
        rv = np.asarray(scan.velocity_covariances, dtype=float).reshape(m, 3, 3) + 1e-6 * np.eye(3)
        z = np.hstack([np.asarray(scan.positions, dtype=float).reshape(m, 3), scan.velocities.reshape(m, 3)])
        r = np.zeros((m, 6, 6))
        r[:, :3, :3], r[:, 3:, 3:] = rp, rv
        h = np.vstack([hp, np.hstack([np.zeros((3, 3)), np.eye(3)])])
        return z, r, h

    def _kalman_update(self, rows: np.ndarray, h: np.ndarray, nu: np.ndarray, s: np.ndarray, r: np.ndarray) -> None:
        p = self.P[rows]
        pht = p @ h.T  # (K, 6, d)
        k = np.linalg.solve(s, np.swapaxes(pht, 1, 2)).swapaxes(1, 2)  # P H^T S^-1 (S symmetric)
        self.x[rows] = self.x[rows] + np.einsum("kij,kj->ki", k, nu)
        a = np.eye(6)[None] - k @ h
        self.P[rows] = a @ p @ np.swapaxes(a, 1, 2) + k @ r @ np.swapaxes(k, 1, 2)  # Joseph form

    def _adopt(self, i: int, scan: Scan, j: int) -> None:
        """Name, class and size from an associated measurement."""
        if j < len(scan.labels) and scan.labels[j]:
            self.label[i] = scan.labels[j]
        if j < len(scan.classes) and scan.classes[j] != CLASS_UNKNOWN:
            self.cls[i] = int(scan.classes[j])
        if scan.radii is not None and scan.radii[j] > 0:
            self.radius[i] = float(scan.radii[j])
        if scan.identified and j < len(scan.labels) and scan.labels[j]:
            self.ident[i] = scan.labels[j]

    def _visible(self, scan: Scan) -> np.ndarray:
        if scan.origin is None or not len(self):
            return np.zeros(len(self), dtype=bool)
        lag = scan.t - self.t
        p = self.x[:, :3] + lag * self.x[:, 3:]
        return np.linalg.norm(p - np.asarray(scan.origin, dtype=float), axis=1) <= scan.max_range

    def _spawn(self, scan: Scan, j: int, lag: float) -> None:
        c = self.config
        x = np.zeros(6)
        x[:3] = scan.positions[j]
        p = np.zeros((6, 6))
        rp = np.asarray(scan.position_covariances[j], dtype=float).reshape(3, 3)
        p[:3, :3] = np.where(np.isfinite(rp), rp, 0.0) + c.min_position_sigma**2 * np.eye(3)
        if scan.velocities is not None:
            x[3:] = scan.velocities[j]
            p[3:, 3:] = np.asarray(scan.velocity_covariances[j], dtype=float).reshape(3, 3) + 1e-6 * np.eye(3)
        else:
            p[3:, 3:] = c.init_velocity_sigma**2 * np.eye(3)
        if lag < 0.0:  # a late scan: carry the new track to the filter time
            f = transition(-lag)
            x, p = f @ x, f @ p @ f.T + process_noise(-lag, c.accel_psd)
        self.x = np.vstack([self.x, x[None]])
        self.P = np.concatenate([self.P, p[None]])
        self.number.append(self._next_number)
        self._next_number += 1
        self.label.append(scan.labels[j] if j < len(scan.labels) else "")
        self.ident.append(self.label[-1] if scan.identified else "")
        self.cls.append(int(scan.classes[j]) if j < len(scan.classes) else CLASS_UNKNOWN)
        self.radius.append(float(scan.radii[j]) if scan.radii is not None else 0.0)
        self.hits.append(1)
        self.visible_scans.append(1)
        self.misses.append(0)
        self.confirmed.append(self.config.confirm_hits <= 1)
        self.t_update.append(scan.t)

    def _prune(self, t: float) -> None:
        c = self.config
        keep = []
        for i in range(len(self)):
            if t - self.t_update[i] > c.max_coast:
                continue
            if self.confirmed[i]:
                if self.misses[i] >= c.delete_misses:
                    continue
            elif self.hits[i] + max(0, c.confirm_window - self.visible_scans[i]) < c.confirm_hits:
                continue  # can no longer be confirmed in its window
            keep.append(i)
        if len(keep) == len(self):
            return
        idx = np.array(keep, dtype=int)
        self.x, self.P = self.x[idx], self.P[idx]
        for name in (
            "number",
            "label",
            "ident",
            "cls",
            "radius",
            "hits",
            "visible_scans",
            "misses",
            "confirmed",
            "t_update",
        ):
            old = getattr(self, name)
            setattr(self, name, [old[i] for i in keep])

    # -- output -------------------------------------------------------------------------
    def tracks(self, t: float, confirmed_only: bool = True) -> list[TrackView]:
        """Every (confirmed) track predicted to time t (the tracker's state is not changed)."""
        c = self.config
        out = []
        dt = t - self.t if math.isfinite(self.t) else 0.0
        f = transition(dt)
        q = process_noise(max(dt, 0.0), c.accel_psd)
        for i in range(len(self)):
            if confirmed_only and not self.confirmed[i]:
                continue
            if t - self.t_update[i] > c.max_coast:
                continue
            out.append(
                TrackView(
                    number=self.number[i],
                    label=self.label[i],
                    object_class=self.cls[i],
                    confirmed=self.confirmed[i],
                    state=f @ self.x[i],
                    covariance=f @ self.P[i] @ f.T + q,
                    radius=self.radius[i],
                    age=max(0.0, t - self.t_update[i]),
                    hits=self.hits[i],
                )
            )
        return out
