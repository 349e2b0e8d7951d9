"""Closed-loop simulation of the seed-000 experiments (shared by the experiment script and the tests).

The loop samples the slots, evaluates :func:`.differential_game.guidance`
for the whole team and advances a team model with the command held over the
step.  The model is passed in (any object with
``advance(positions, velocities, u, dt) -> (positions, velocities)``, e.g.
``uav_sim_bridge.models.point_mass.PointMassParams``), so this package does
not depend on the simulator package.

Scenarios (seed 000, "Simulation Results ..."; numbers the seed does not
give are choices, documented on each builder and in :data:`DEFAULTS`):

* :func:`two_vehicle_scenario` -- two vehicles on two radius-3 circles,
  with sufficient / insufficient thrust (Figs. 5-8);
* :func:`same_trajectory_scenario` -- two vehicles, one slot (Figs. 9-10);
* :func:`ten_vehicle_scenario` -- ten vehicles on ten radius-6 circles that
  overlap slightly (Figs. 11-12);
* :func:`team_size_scenario` -- n vehicles, all on one slot, with or without
  the avoidance term (Fig. 13).

Pure numpy: no rclpy, no global state, no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .differential_game import DifferentialGameParams, guidance
from .slots import CircularSlots, SlotTrajectory, one_trajectory

__all__ = [
    "DEFAULTS",
    "TeamModel",
    "SimResult",
    "CollisionStats",
    "Scenario",
    "simulate",
    "run",
    "pair_distances",
    "collision_stats",
    "settling_times",
    "direction_reversals",
    "angular_positions",
    "two_vehicle_scenario",
    "same_trajectory_scenario",
    "ten_vehicle_scenario",
    "team_size_scenario",
    "ring_radius",
    "ring_scenario",
    "ExperimentOutcome",
    "SETTLE_TOL",
    "default_params",
    "random_starts",
    "experiment_tracking",
    "experiment_same_trajectory",
    "experiment_ten_vehicles",
    "experiment_team_size",
]


class TeamModel(Protocol):
    """A team dynamics model stepped with throttle vectors ``u`` (N, d), ``|u| <= 1``."""

    def advance(
        self, positions: NDArray[np.float64], velocities: NDArray[np.float64], u: NDArray[np.float64], dt: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Return the positions and velocities after ``dt`` with ``u`` held."""
        ...


@dataclass(frozen=True)
class SimResult:
    """Sampled closed-loop run (T samples, N vehicles, d axes).

    ``u[k]`` is the command computed at ``t[k]`` and held over
    ``[t[k], t[k+1])``; ``terminal``/``avoiding`` are the law's flags then.
    """

    t: NDArray[np.float64]
    positions: NDArray[np.float64]
    velocities: NDArray[np.float64]
    slot_positions: NDArray[np.float64]
    slot_velocities: NDArray[np.float64]
    u: NDArray[np.float64]
    terminal: NDArray[np.bool_]
    avoiding: NDArray[np.bool_]

    @property
    def errors(self) -> NDArray[np.float64]:
        """(T, N) position errors ``|x - x_d|``, m."""
        return np.linalg.norm(self.positions - self.slot_positions, axis=-1)

    @property
    def min_separation(self) -> NDArray[np.float64]:
        """(T,) smallest pairwise distance at each sample, m (inf for one vehicle)."""
        d = pair_distances(self.positions)
        return d.min(axis=(1, 2)) if d.shape[1] > 1 else np.full(d.shape[0], math.inf)


@dataclass(frozen=True)
class CollisionStats:
    """Collisions of a run: a pair at distance <= the collision radius (seed 000, Fig. 13).

    Attributes:
        events: number of times a pair enters the collision radius (from outside).
        pairs: number of distinct pairs that ever collide.
        samples: number of samples with at least one pair in collision (the
            seed's "point in time" count; depends on the time step).
        min_distance: smallest pairwise distance of the run, m.
    """

    events: int
    pairs: int
    samples: int
    min_distance: float


@dataclass(frozen=True)
class Scenario:
    """One experiment: initial state, slots, law and vehicle model parameters, timing."""

    name: str
    x0: NDArray[np.float64]
    v0: NDArray[np.float64]
    slots: SlotTrajectory
    params: DifferentialGameParams
    thrust: float
    drag: float
    dt: float
    duration: float
    feed_forward: bool = True


# Choices where the seed gives no numbers (the seed: radii 3 and 6, safety
# region 2 units, collision distance <= 1).  Units are the seed's "units"
# (read as m) and seconds.
DEFAULTS: dict[str, float] = {
    "dt": 0.05,  # s, 20 Hz control, command held over the step
    "omega": 0.5,  # rad/s, slot angular rate (CCW); radius-3 slot speed 1.5, radius-6 speed 3
    "drag": 0.5,  # 1/s, vehicle drag k (time constant 2 s)
    "thrust_sufficient": 3.0,  # m/s^2, F; riding r=3 needs 1.06, r=6 needs 2.12
    "thrust_insufficient": 0.7,  # m/s^2, F < 1.06: terminal speed 1.4 < slot speed 1.5
    "horizon": 1.0,  # s, ZEM horizon tau
    "terminal_threshold": 0.25,  # m, switch to the linear law inside this error
    "linear_gain": 8.0,  # 1/s^2, K_p (natural frequency 2.8 rad/s; K_d critical)
    "avoidance_weight": 2.0,  # w > 1: a pair's thrusts point apart inside R_s
    "avoidance_horizon": 1.0,  # s
    "avoidance_margin": 0.1,  # m, term acts inside 2.1 m so the sampled loop keeps >= 2 m
    "safety_radius": 2.0,  # m (seed)
    "collision_radius": 1.0,  # m (seed)
    # ring formations (all slots evenly spaced on one circle, formation_setup's 'differential_game' ring):
    "ring_omega": 0.25,  # rad/s; 0.5 leaves a 15-vehicle ring (r = 8.4 m) on the outer limit cycle
    "ring_spacing": 3.5,  # m of arc between adjacent slots: radius = max(ring_min_radius, n * spacing / 2 pi)
    "ring_min_radius": 4.0,  # m
}


def default_params(thrust: float, **overrides: object) -> DifferentialGameParams:
    """Law parameters of the experiments (:data:`DEFAULTS`), with ``F = thrust``."""
    d = DEFAULTS
    p = DifferentialGameParams(
        F=thrust,
        k_drag=d["drag"],
        mode="zem",
        horizon=d["horizon"],
        terminal_threshold=d["terminal_threshold"],
        linear_gain=d["linear_gain"],
        safety_radius=d["safety_radius"],
        collision_radius=d["collision_radius"],
        avoidance_weight=d["avoidance_weight"],
        avoidance_horizon=d["avoidance_horizon"],
        avoidance_margin=d["avoidance_margin"],
    )
    return replace(p, **overrides) if overrides else p


def simulate(
    x0: ArrayLike,
    v0: ArrayLike,
    slots: SlotTrajectory,
    params: DifferentialGameParams,
    model: TeamModel,
    dt: float,
    duration: float,
    feed_forward: bool = True,
) -> SimResult:
    """Run the closed loop from ``t = 0`` to ``duration`` with step ``dt``.

    Args:
        x0, v0: (N, d) initial positions (m) and velocities (m/s).
        slots: the N slot trajectories (``slots.at(t)``).
        params: law parameters (the law's F, k; the model may differ).
        model: team model, e.g. ``PointMassParams(thrust=F, drag=k)``.
        dt, duration: s.
        feed_forward: give the slot acceleration to the terminal law.
    """
    if not (math.isfinite(dt) and dt > 0.0 and math.isfinite(duration) and duration >= 0.0):
        raise ValueError(f"dt must be > 0 s and duration >= 0 s, finite; got {dt!r}, {duration!r}")
    x = np.array(x0, dtype=float)
    v = np.array(v0, dtype=float)
    if x.ndim != 2 or v.shape != x.shape or slots.n != x.shape[0]:
        raise ValueError(f"x0, v0 must be (N, d) with N = slots.n = {slots.n}; got {x.shape}, {v.shape}")
    steps = int(round(duration / dt))
    n, d = x.shape
    t = np.arange(steps + 1) * dt
    pos = np.empty((steps + 1, n, d))
    vel = np.empty_like(pos)
    spos = np.empty_like(pos)
    svel = np.empty_like(pos)
    uu = np.empty_like(pos)
    term = np.empty((steps + 1, n), dtype=bool)
    avo = np.empty((steps + 1, n), dtype=bool)
    for i in range(steps + 1):
        s = slots.at(t[i])
        xd, vd = s.position[:, :d], s.velocity[:, :d]
        g = guidance(x, v, xd, vd, params, a_d=s.acceleration[:, :d] if feed_forward else None)
        pos[i], vel[i], spos[i], svel[i], uu[i] = x, v, xd, vd, g.u
        term[i], avo[i] = g.terminal, g.avoiding
        if i < steps:
            x, v = model.advance(x, v, g.u, dt)
    return SimResult(t, pos, vel, spos, svel, uu, term, avo)


def run(scenario: Scenario, model_factory: Callable[[float, float], TeamModel]) -> SimResult:
    """Simulate ``scenario`` with ``model_factory(thrust, drag)`` (e.g. ``PointMassParams``)."""
    s = scenario
    model = model_factory(s.thrust, s.drag)
    return simulate(s.x0, s.v0, s.slots, s.params, model, s.dt, s.duration, s.feed_forward)


# ----------------------------------------------------------------- metrics
def pair_distances(positions: ArrayLike) -> NDArray[np.float64]:
    """(T, N, N) pairwise distances of (T, N, d) positions; the diagonal is inf."""
    p = np.asarray(positions, dtype=float)
    d = np.linalg.norm(p[:, :, None, :] - p[:, None, :, :], axis=-1)
    n = p.shape[1]
    d[:, np.arange(n), np.arange(n)] = math.inf
    return d


def collision_stats(positions: ArrayLike, collision_radius: float = 1.0) -> CollisionStats:
    """Collision counts of a run (seed 000: a collision is a distance <= 1)."""
    d = pair_distances(positions)
    n = d.shape[1]
    iu = np.triu_indices(n, 1)
    dd = d[:, iu[0], iu[1]]  # (T, P)
    if dd.shape[1] == 0:
        return CollisionStats(0, 0, 0, math.inf)
    hit = dd <= collision_radius
    entering = hit[1:] & ~hit[:-1]
    events = int(entering.sum() + hit[0].sum())
    return CollisionStats(events, int(hit.any(axis=0).sum()), int(hit.any(axis=1).sum()), float(dd.min()))


def settling_times(t: ArrayLike, errors: ArrayLike, tol: float) -> NDArray[np.float64]:
    """(N,) first time after which each error stays <= ``tol`` to the end (NaN if it never does)."""
    tt = np.asarray(t, dtype=float)
    e = np.asarray(errors, dtype=float)
    out = np.full(e.shape[1], math.nan)
    for j in range(e.shape[1]):
        bad = np.nonzero(e[:, j] > tol)[0]
        if bad.size == 0:
            out[j] = tt[0]
        elif bad[-1] < tt.shape[0] - 1:
            out[j] = tt[bad[-1] + 1]
    return out


def direction_reversals(u: ArrayLike) -> NDArray[np.int64]:
    """(N,) number of steps where the thrust turns by more than 90 degrees (``u_k . u_{k-1} < 0``)."""
    a = np.asarray(u, dtype=float)
    dots = (a[1:] * a[:-1]).sum(axis=-1)
    return (dots < 0.0).sum(axis=0)


def angular_positions(positions: ArrayLike, center: ArrayLike) -> NDArray[np.float64]:
    """(T, N) unwrapped angles of the vehicles about ``center`` in the x-y plane, rad."""
    p = np.asarray(positions, dtype=float)
    c = np.asarray(center, dtype=float)
    ang = np.arctan2(p[..., 1] - c[1], p[..., 0] - c[0])
    return np.unwrap(ang, axis=0)


# --------------------------------------------------------------- scenarios
_TWO_STARTS = np.array([[-1.0, -5.0, 2.0], [1.0, -5.0, -2.0]])
#: Centres of the two radius-3 circles of Figs. 5-8.
TWO_CENTERS: NDArray[np.float64] = np.array([[-3.5, 0.0, 0.0], [3.5, 0.0, 0.0]])


def two_vehicle_scenario(thrust: float | None = None, duration: float = 40.0) -> Scenario:
    """Seed 000 Figs. 5-8: two vehicles, two radius-3 circles.

    Circles in the plane z = 0 centred at (-3.5, 0, 0) and (3.5, 0, 0), both
    at phase 0 and rate :data:`DEFAULTS` ``omega`` (the slots are translates,
    always 7 m apart).  Vehicles start at rest at (-1, -5, 2) and (1, -5, -2).
    ``thrust`` defaults to the sufficient F = 3 m/s^2; F = 0.7 m/s^2 is the
    insufficient case.
    """
    f = DEFAULTS["thrust_sufficient"] if thrust is None else float(thrust)
    slots = CircularSlots(TWO_CENTERS, 3.0, DEFAULTS["omega"], 0.0)
    return Scenario(
        f"two_vehicles_F{f:g}",
        _TWO_STARTS.copy(),
        np.zeros((2, 3)),
        slots,
        default_params(f),
        f,
        DEFAULTS["drag"],
        DEFAULTS["dt"],
        duration,
    )


def same_trajectory_scenario(duration: float = 40.0) -> Scenario:
    """Seed 000 Figs. 9-10: two vehicles, both slots the same point of one radius-3 circle (centre origin)."""
    f = DEFAULTS["thrust_sufficient"]
    slots = one_trajectory(np.zeros(3), 3.0, DEFAULTS["omega"], 2)
    return Scenario(
        "same_trajectory",
        _TWO_STARTS.copy(),
        np.zeros((2, 3)),
        slots,
        default_params(f),
        f,
        DEFAULTS["drag"],
        DEFAULTS["dt"],
        duration,
    )


#: Ten radius-6 circle centres: 2 rows x 5, 11.5 m apart (adjacent circles overlap by 0.5 m).
TEN_CENTERS: NDArray[np.float64] = np.array(
    [[11.5 * (c - 2), 5.75 * (1 - 2 * r), 0.0] for r in range(2) for c in range(5)], dtype=float
)
#: Circle assigned to the vehicle starting at x = -11.25 + 2.5 i (paths cross on approach).
TEN_ASSIGNMENT: tuple[int, ...] = (4, 9, 3, 8, 2, 7, 1, 6, 0, 5)


def ten_vehicle_scenario(duration: float = 60.0) -> Scenario:
    """Seed 000 Figs. 11-12: ten vehicles, ten radius-6 circles that overlap slightly.

    Centres :data:`TEN_CENTERS`, all slots at phase 0 (translates of each
    other, so no two slots come closer than 11.5 m -- "no two vehicles will be
    in those regions at the same time").  Vehicles start at rest on the line
    y = 0, z = +-1 (alternating), x = -11.25 ... 11.25 (2.5 m apart), and are
    assigned to circles per :data:`TEN_ASSIGNMENT`, so their paths cross and
    conflicts are resolved on approach.
    """
    f = DEFAULTS["thrust_sufficient"]
    x0 = np.array([[-11.25 + 2.5 * i, 0.0, 1.0 if i % 2 == 0 else -1.0] for i in range(10)])
    slots = CircularSlots(TEN_CENTERS[list(TEN_ASSIGNMENT)], 6.0, DEFAULTS["omega"], 0.0)
    return Scenario(
        "ten_vehicles",
        x0,
        np.zeros((10, 3)),
        slots,
        default_params(f),
        f,
        DEFAULTS["drag"],
        DEFAULTS["dt"],
        duration,
    )


def random_starts(n: int, seed: int = 0, min_spacing: float = 2.5) -> NDArray[np.float64]:
    """n random positions (rejection sampling, reproducible): x-y disc about (0, -14), z in [-1, 1]."""
    rng = np.random.default_rng(seed)
    radius = 2.0 + 1.6 * math.sqrt(n)
    pts: list[NDArray[np.float64]] = []
    while len(pts) < n:
        a, r = rng.uniform(0.0, 2.0 * math.pi), radius * math.sqrt(rng.uniform())
        p = np.array([r * math.cos(a), -14.0 + r * math.sin(a), rng.uniform(-1.0, 1.0)])
        if all(np.linalg.norm(p - q) >= min_spacing for q in pts):
            pts.append(p)
    return np.array(pts)


def team_size_scenario(n: int, avoidance: bool = True, seed: int = 0, duration: float = 40.0) -> Scenario:
    """Seed 000 Fig. 13: n vehicles "attempting to reach the same trajectory".

    All n slots are the same point of one radius-6 circle about the origin
    (the seed's impossible case).  Vehicles start at rest at
    :func:`random_starts` (``seed``), at least 2.5 m apart.  ``avoidance=False``
    sets the avoidance weight to 0.
    """
    f = DEFAULTS["thrust_sufficient"]
    params = default_params(f) if avoidance else default_params(f, avoidance_weight=0.0)
    return Scenario(
        f"team_{n}_{'avoid' if avoidance else 'no_avoid'}",
        random_starts(n, seed),
        np.zeros((n, 3)),
        one_trajectory(np.zeros(3), 6.0, DEFAULTS["omega"], n),
        params,
        f,
        DEFAULTS["drag"],
        DEFAULTS["dt"],
        duration,
    )


def ring_radius(n: int) -> float:
    """Default ring radius for n vehicles, m (:data:`DEFAULTS` ring_spacing of arc between slots)."""
    return max(DEFAULTS["ring_min_radius"], n * DEFAULTS["ring_spacing"] / (2.0 * math.pi))


def ring_scenario(n: int, seed: int = 0, duration: float = 60.0, omega: float | None = None) -> Scenario:
    """n vehicles on one ring (slot i at phase 2 pi i / n, radius :func:`ring_radius`, rate ``ring_omega``).

    The default rate keeps every ring up to 20 vehicles reachable by the
    closed loop (:func:`.differential_game.reachability_circle`, no outer
    limit cycle).  Vehicles start at rest at :func:`random_starts` (``seed``).
    """
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    f = DEFAULTS["thrust_sufficient"]
    w = DEFAULTS["ring_omega"] if omega is None else float(omega)
    phases = 2.0 * math.pi * np.arange(n) / n
    slots = CircularSlots(np.zeros((n, 3)), ring_radius(n), w, phases)
    return Scenario(
        f"ring_{n}",
        random_starts(n, seed),
        np.zeros((n, 3)),
        slots,
        default_params(f),
        f,
        DEFAULTS["drag"],
        DEFAULTS["dt"],
        duration,
    )


# -------------------------------------------------------------- experiments
@dataclass(frozen=True)
class ExperimentOutcome:
    """One acceptance claim: verdict, JSON-ready numbers and the runs behind them.

    Attributes:
        name: short id.  claim: the claim in words.  passed: verdict.
        metrics: numbers (floats, ints, bools, str, lists) for summary.json.
        results: the simulation runs by label (for plots).
    """

    name: str
    claim: str
    passed: bool
    metrics: dict[str, object]
    results: dict[str, SimResult]


ModelFactory = Callable[[float, float], TeamModel]
SETTLE_TOL: float = 0.1  # m, "settled" error (acceptance claims i and iii)


def _floats(a: ArrayLike) -> list[float]:
    return [float(x) for x in np.asarray(a, dtype=float).reshape(-1)]


def experiment_tracking(model_factory: ModelFactory, settle_window: float = 10.0) -> list[ExperimentOutcome]:
    """Claims (i): Figs. 5-8, two vehicles on radius-3 circles.

    (i-a) sufficient thrust: error < :data:`SETTLE_TOL` over the last
    ``settle_window`` s; also the seed's pure bang-bang law and the ZEM law
    without the terminal switch for comparison (chatter = thrust reversals).
    (i-b) insufficient thrust: unreachable per :func:`reachability_circle`,
    the error settles to a constant (std < 2 % of the mean over the last
    half) on a smaller circle, close to the predicted steady error.
    """
    out = []
    sc = two_vehicle_scenario()
    runs = {
        "zem_terminal": run(sc, model_factory),
        "pure_seed": run(replace(sc, params=replace(sc.params, mode="pure", terminal_threshold=0.0)), model_factory),
        "zem_no_terminal": run(replace(sc, params=replace(sc.params, terminal_threshold=0.0)), model_factory),
    }
    late = runs["zem_terminal"].t >= sc.duration - settle_window
    m: dict[str, object] = {"thrust": sc.thrust, "drag": sc.drag, "settle_window_s": settle_window}
    late_max = float(runs["zem_terminal"].errors[late].max())
    for label, r in runs.items():
        m[f"{label}_late_max_error"] = float(r.errors[late].max())
        m[f"{label}_settling_time_s"] = _floats(settling_times(r.t, r.errors, SETTLE_TOL))
        m[f"{label}_late_thrust_reversals"] = [int(x) for x in direction_reversals(r.u[late])]
    reach = sc.params.reachability_circle(3.0, DEFAULTS["omega"])
    m["reachable"] = reach.reachable
    m["reachability"] = reach.reason
    ok = bool(reach.reachable and late_max < SETTLE_TOL)
    out.append(
        ExperimentOutcome(
            "i_a_sufficient_thrust",
            f"two vehicles, radius-3 circles, F = {sc.thrust:g}: tracking error < {SETTLE_TOL} m after settling",
            ok,
            m,
            runs,
        )
    )
    f_low = DEFAULTS["thrust_insufficient"]
    sl = two_vehicle_scenario(f_low)
    r = run(sl, model_factory)
    half = r.t >= sl.duration / 2.0
    e = r.errors[half]
    reach = sl.params.reachability_circle(3.0, DEFAULTS["omega"])
    centers = TWO_CENTERS[None, :, :2]
    radius = np.linalg.norm(r.positions[half][:, :, :2] - centers, axis=-1).mean(axis=0)
    mean_e, std_e = e.mean(axis=0), e.std(axis=0)
    m2: dict[str, object] = {
        "thrust": sl.thrust,
        "drag": sl.drag,
        "reachable": reach.reachable,
        "reachability": reach.reason,
        "required_acceleration": reach.required_acceleration,
        "predicted_steady_radius": reach.steady_radius,
        "predicted_steady_error": reach.steady_error,
        "steady_radius": _floats(radius),
        "steady_error_mean": _floats(mean_e),
        "steady_error_std": _floats(std_e),
        "steady_error_vs_prediction_rel": _floats(mean_e / reach.steady_error - 1.0),
    }
    ok2 = bool(
        not reach.reachable
        and np.all(std_e < 0.02 * mean_e)
        and np.all(radius < 3.0)
        and np.all(np.abs(mean_e / reach.steady_error - 1.0) < 0.05)
    )
    out.append(
        ExperimentOutcome(
            "i_b_insufficient_thrust",
            f"two vehicles, radius-3 circles, F = {f_low:g}: unreachable, bounded constant error on a smaller circle",
            ok2,
            m2,
            {"insufficient": r},
        )
    )
    return out


def experiment_same_trajectory(model_factory: ModelFactory, trail_window: float = 20.0) -> ExperimentOutcome:
    """Claim (ii): Figs. 9-10, two vehicles on one slot: separation never below R_s = 2, one trails the other.

    Trailing: over the last ``trail_window`` s the along-track angle of one
    vehicle stays behind the other's (same sign, not zero).
    """
    sc = same_trajectory_scenario()
    r = run(sc, model_factory)
    late = r.t >= sc.duration - trail_window
    ang = angular_positions(r.positions, np.zeros(3))
    lag = ang[:, 0] - ang[:, 1]
    lag_late = lag[late]
    leader = 0 if lag_late.mean() > 0.0 else 1
    sep = r.min_separation
    rs = sc.params.safety_radius
    trailing = bool(np.all(np.sign(lag_late) == np.sign(lag_late.mean())) and np.abs(lag_late).min() > 0.1)
    m: dict[str, object] = {
        "safety_radius": rs,
        "min_separation": float(sep.min()),
        "min_separation_time_s": float(r.t[int(sep.argmin())]),
        "late_separation_mean": float(sep[late].mean()),
        "leader": leader,
        "late_lag_rad_min": float(np.abs(lag_late).min()),
        "late_lag_rad_max": float(np.abs(lag_late).max()),
        "late_lag_arc_m_mean": float(np.abs(lag_late).mean() * 3.0),
        "final_errors": _floats(r.errors[-1]),
        "avoidance_margin": sc.params.avoidance_margin,
    }
    return ExperimentOutcome(
        "ii_same_trajectory",
        f"two vehicles on one slot: separation never below {rs:g} m, the second trails the first",
        bool(sep.min() >= rs and trailing),
        m,
        {"same_trajectory": r},
    )


def experiment_ten_vehicles(model_factory: ModelFactory, settle_window: float = 10.0) -> ExperimentOutcome:
    """Claim (iii): Figs. 11-12, ten vehicles on radius-6 circles: no collision, settled by the end."""
    sc = ten_vehicle_scenario()
    r = run(sc, model_factory)
    late = r.t >= sc.duration - settle_window
    c = collision_stats(r.positions, sc.params.collision_radius)
    ts = settling_times(r.t, r.errors, SETTLE_TOL)
    late_max = float(r.errors[late].max())
    m: dict[str, object] = {
        "collision_radius": sc.params.collision_radius,
        "min_separation": c.min_distance,
        "min_separation_time_s": float(r.t[int(r.min_separation.argmin())]),
        "collision_events": c.events,
        "late_max_error": late_max,
        "final_max_error": float(r.errors[-1].max()),
        "settling_times_s": _floats(ts),
        "settling_time_max_s": float(np.nanmax(ts)) if np.any(np.isfinite(ts)) else math.nan,
        "avoiding_fraction": float(r.avoiding.mean()),
        "reachable": sc.params.reachability_circle(6.0, DEFAULTS["omega"]).reachable,
    }
    return ExperimentOutcome(
        "iii_ten_vehicles",
        f"ten vehicles, radius-6 circles: no collision (distance <= 1), error < {SETTLE_TOL} m by the end",
        bool(c.events == 0 and late_max < SETTLE_TOL),
        m,
        {"ten_vehicles": r},
    )


def experiment_team_size(
    model_factory: ModelFactory, sizes: tuple[int, ...] = tuple(range(2, 21)), seed: int = 0
) -> ExperimentOutcome:
    """Claim (iv): Fig. 13, collisions vs team size, all on one slot, with and without avoidance.

    Reported, not judged against the seed's curve (which has no numbers):
    the verdict is "avoidance never increases the collision count".
    """
    rows: dict[str, list[Any]] = {
        "n": list(sizes),
        **{
            f"{key}_{tag}": []
            for key in ("events", "pairs", "samples", "min_distance")
            for tag in ("avoid", "no_avoid")
        },
    }
    for n in sizes:
        for avoid, tag in ((True, "avoid"), (False, "no_avoid")):
            sc = team_size_scenario(n, avoid, seed=seed)
            c = collision_stats(run(sc, model_factory).positions, sc.params.collision_radius)
            rows[f"events_{tag}"].append(c.events)
            rows[f"pairs_{tag}"].append(c.pairs)
            rows[f"samples_{tag}"].append(c.samples)
            rows[f"min_distance_{tag}"].append(c.min_distance)
    ok = all(a <= b for a, b in zip(rows["events_avoid"], rows["events_no_avoid"], strict=True))
    return ExperimentOutcome(
        "iv_team_size",
        "collisions vs team size (all on one slot), with and without the avoidance term",
        bool(ok),
        {"seed": seed, **rows},
        {},
    )
