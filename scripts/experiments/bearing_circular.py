#!/usr/bin/env python3
"""Reproduce the experiments of seed 002 (bearing-only circular formation, ARCHITECTURE.md §6.3).

Runs the law of ``uav_level2_formation.laws.bearing_circular`` in closed loop
on the seed's unicycle (exact arc steps, constant airspeed, wind added to the
ground velocity) and on the JSBSim Zagi MAV (``TeamSimulator`` with its 50 Hz
baseline autopilot, level 1's ``VehicleController`` and the stack's separation
filter in the loop, no ROS), with the stack's timing: bearings sampled every
1 s and held, the law at 10 Hz with the current own state. It judges the
bearing-only acceptance claims of issue 5:

(a) unicycle, n = 3...7: every final radius within 2 % of 2V/(pi k);
(b) JSBSim MAV, circle5_wind4.yaml (4 m/s wind): every final radius within 10 %;
(c) seven vehicles (circle7.yaml), uav4 removed at 300 s, uav8 added at 600 s:
    re-spaced to 360/n within 10 % after each change, unicycle and MAV;
(d) bearing noise sigma = 2 deg: still converges, unicycle and MAV;

and studies the wind (information): the seed's law (heading-relative
bearings) against course-frame bearings alone, a larger rho, and the
ground-track form with and without its rho schedule, at 0, 2 and 4 m/s; the
scaling of the remaining distortion with (|w|/V) n_i / rho; and the noise
levels 0, 1, 2, 5 deg.  The analysis is in ``WIND_ANALYSIS`` (and in the law's
module docstring, "Wind").

Writes into ``--out`` (default ``results/experiments/bearing_circular/``):
``summary.json``, ``summary.md`` and the figures ``unicycle_radius_n.png``,
``trajectories_wind.png``, ``radius_wind.png``, ``wind_scaling.png``,
``fig6_add_remove.png`` (seed Fig. 6: agent-target and inter-agent distance,
unicycle and MAV), ``trajectories_add_remove.png``, ``noise.png``.

Usage::

    python scripts/experiments/bearing_circular.py [--out DIR] [--no-mav]
    python scripts/experiments/bearing_circular.py run [-n N] [--rho RHO] [-k K | -R R] [--wind E N]
        [--target static|constant|circle|waypoints] [--target-speed V] [--event remove@T] [--event add@T]
        [--sigma-deg S] [--model unicycle|mav] [--seed S] [--duration T] [--random SEED] [--plot PNG]

The second form is the scenario API of issue 13 (``ScenarioSpec``, ``run_scenario``, ``evaluate``,
``random_scenario``; see docs/bearing_law.md): one scenario, its verdict printed as JSON.

Exit code 0 when the experiments ran (whatever the verdicts).  Runtime: about
3 min for the unicycle part and 4 min for the JSBSim part on one free core.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

_REPO_ROOT = Path(__file__).resolve().parents[2]
_PACKAGE_ROOTS = (
    "uav_level3_planning",
    "uav_level2_formation",
    "uav_level1_vehicle",
    "uav_sim_bridge",
    "uav_team_msgs",
)


def _add_source_roots() -> None:
    """Make the project packages importable from a source checkout (installed ones win)."""
    for pkg in _PACKAGE_ROOTS:
        root = str(_REPO_ROOT / pkg)
        if (_REPO_ROOT / pkg).is_dir() and root not in sys.path:
            sys.path.append(root)


_add_source_roots()

from uav_level1_vehicle.core.bearings import bearing_matrix, bearings_to_point
from uav_level1_vehicle.core.envelope import VehicleType
from uav_level1_vehicle.core.vehicle_control import Guidance, VehicleController, VehicleSnapshot
from uav_level2_formation.avoidance.predictive import InterventionCounter, PredictiveConfig, filter_turn_rate
from uav_level2_formation.avoidance.separation import filter_heading_rate
from uav_level2_formation.laws.bearing_circular import (
    LOS_RATE_MAX,
    BearingCircularParams,
    HeldBearings,
    course_relative,
    first_order_hold,
    gain_for_radius,
    ground_track,
    max_turn_rate,
    team_commands,
    team_turn_rates,
    turn_rates,
)
from uav_level2_formation.laws.bearing_circular import wrap_pi as wrap_angle
from uav_level3_planning.core.circular_metrics import angular_gaps_deg, radii
from uav_sim_bridge.models.types import HeadingAltSpeedCommand
from uav_sim_bridge.models.unicycle import arc_step
from uav_sim_bridge.scenario import Scenario, VehicleSpec, load_scenario
from uav_sim_bridge.sim_core import TeamSimulator

DEFAULT_OUT = _REPO_ROOT / "results" / "experiments" / "bearing_circular"
SCENARIOS = _REPO_ROOT / "uav_sim_bridge" / "scenarios"

# The seed's unicycle (Theorem 1 numbers): V = 15 m/s, k = 0.1 -> R = 95.5 m.
UNI_V = 15.0
UNI_K = 0.1
# The 6-DOF MAV of the stack (orbit_t1 mission): V = 15 m/s, R = 100 m, 30 deg bank limit.
MAV_V = 15.0
MAV_R = 100.0
MAV_BANK_DEG = 30.0
MAV_ALT = 100.0

BEARING_PERIOD = 1.0  # s, bearings sampled every second (seed 002, "Implementation in 6-DOF")
LAW_PERIOD = 0.1  # s, the formation agent's rate (10 Hz), bearings held between samples
SETPOINT_PERIOD = 0.05  # s, vehicle control's setpoint rate (20 Hz)
RECORD_PERIOD = 1.0  # s
# The stack's separation filter (obstacle_avoidance_agent defaults).
SAFETY_RADIUS = 40.0  # m
G = 9.80665  # m/s^2
SEPARATION_LOOKAHEAD = 8.0  # s


#: A team law for the simulations: (alpha_target, alpha_others, heading, ground velocity, airspeed) -> omega.
LawFn = Callable[[Any, Any, Any, Any, Any], NDArray[np.float64]]


# ----------------------------------------------------------------------------- runs
@dataclass(frozen=True)
class Event:
    """A change of the team at time ``t``: ``remove`` vehicle ``vid`` or ``add`` one at ``position``/``yaw``."""

    t: float
    kind: str  # "remove" | "add"
    vid: str
    position: tuple[float, float] = (0.0, 0.0)
    yaw: float = 0.0


@dataclass
class Run:
    """A recorded closed-loop run (one sample per ``RECORD_PERIOD``).

    positions: (T, M, 2) m ENU for every vehicle that ever flew (NaN while absent).
    """

    label: str
    model: str
    times: NDArray[np.float64]
    ids: list[str]
    positions: NDArray[np.float64]
    r_pred: float
    params: BearingCircularParams
    wind: tuple[float, float]
    events: tuple[Event, ...] = ()
    wall_s: float = 0.0
    interventions: int = 0  # law steps (per vehicle) the separation filter changed

    def present(self, t0: float, t1: float) -> list[int]:
        """Indices of the vehicles recorded at every sample in [t0, t1]."""
        m = (self.times >= t0 - 1e-9) & (self.times <= t1 + 1e-9)
        ok = np.all(np.isfinite(self.positions[m, :, 0]), axis=0)
        return [int(i) for i in np.flatnonzero(ok)]


def _record(pos_by_id: dict[str, np.ndarray], ids: list[str]) -> np.ndarray:
    row = np.full((len(ids), 2), np.nan)
    for vid, p in pos_by_id.items():
        row[ids.index(vid)] = p[:2]
    return row


def _all_ids(ids0: Sequence[str], events: Sequence[Event]) -> list[str]:
    out = list(ids0)
    out += [e.vid for e in events if e.kind == "add" and e.vid not in out]
    return out


def simulate_unicycle(
    positions: NDArray[np.float64],
    headings: NDArray[np.float64],
    params: BearingCircularParams,
    duration: float,
    *,
    wind: tuple[float, float] = (0.0, 0.0),
    sigma_deg: float = 0.0,
    events: Sequence[Event] = (),
    seed: int = 0,
    label: str = "",
    dt: float = LAW_PERIOD,
    bearing_period: float = BEARING_PERIOD,
    law: LawFn | None = None,
) -> Run:
    """The seed's unicycle team (exact arc steps, constant airspeed, wind added) under the law.

    Bearings (heading-relative, Gaussian noise ``sigma_deg``) are sampled every
    ``bearing_period`` and held; the law runs every ``dt`` with the current own
    state (heading, ground velocity, airspeed), like the formation agent does.
    Vehicles ``uav1..uavN``; ``events`` remove and add vehicles.  ``law``
    replaces :func:`team_turn_rates` (for the variants of the wind study).
    """
    t_wall = time.perf_counter()
    rng = np.random.default_rng(seed)
    ids = [f"uav{i + 1}" for i in range(len(headings))]
    p = np.array(positions, dtype=float)[:, :2].copy()
    th = np.array(headings, dtype=float).copy()
    w = np.array(wind, dtype=float)
    every_b = max(1, int(round(bearing_period / dt)))
    every_r = max(1, int(round(RECORD_PERIOD / dt)))
    pending = sorted(events, key=lambda e: e.t)
    all_ids = _all_ids(ids, pending)
    times, rec = [], []
    at = bm = None
    sigma = math.radians(sigma_deg)
    steps = int(round(duration / dt))
    for s in range(steps + 1):
        t = s * dt
        while pending and pending[0].t <= t + 1e-9:
            e = pending.pop(0)
            if e.kind == "remove":
                k = ids.index(e.vid)
                ids.pop(k)
                p, th = np.delete(p, k, axis=0), np.delete(th, k)
            else:
                ids.append(e.vid)
                p, th = np.vstack([p, e.position]), np.r_[th, e.yaw]
            at = None  # the sensor sees the new team at its next sample
        if s % every_r == 0:
            times.append(t)
            rec.append(_record(dict(zip(ids, p, strict=True)), all_ids))
        if s == steps:
            break
        if at is None or s % every_b == 0:
            at = bearings_to_point(p, th, np.zeros(2), sigma, rng)
            bm = bearing_matrix(p, th, sigma, rng)
        v_g = UNI_V * np.stack([np.cos(th), np.sin(th)], axis=-1) + w
        omega = law(at, bm, th, v_g, UNI_V) if law is not None else team_turn_rates(params, at, bm, th, v_g)
        p, th = arc_step(p, th, omega, UNI_V, dt, wind=w)
    r_pred = 2.0 * params.airspeed / (math.pi * params.k)
    return Run(
        label,
        "unicycle",
        np.array(times),
        all_ids,
        np.array(rec),
        r_pred,
        params,
        (float(w[0]), float(w[1])),
        tuple(events),
        time.perf_counter() - t_wall,
    )


def mav_params(rho: float = 2.0, **kw: Any) -> BearingCircularParams:
    """The stack's law parameters for the Zagi MAV (orbit_t1: R = 100 m, V = 15 m/s, 30 deg bank)."""
    base = {
        "k": gain_for_radius(MAV_V, MAV_R),
        "rho": rho,
        "omega_max": max_turn_rate(MAV_V, MAV_BANK_DEG),
        "altitude": MAV_ALT,
        "airspeed": MAV_V,
    }
    base.update(kw)
    return BearingCircularParams(**base)


def uni_params(rho: float = 2.0, **kw: Any) -> BearingCircularParams:
    """The seed's unicycle parameters: V = 15 m/s, k = 0.1 (R = 95.5 m), no turn-rate limit."""
    return BearingCircularParams(k=UNI_K, rho=rho, airspeed=UNI_V, **kw)


def simulate_mav(
    scenario: Scenario,
    params: BearingCircularParams,
    duration: float,
    *,
    wind: tuple[float, float] | None = None,
    sigma_deg: float = 0.0,
    events: Sequence[Event] = (),
    seed: int = 0,
    label: str = "",
    physics_rate: float = 120.0,
    safety_radius: float | None = SAFETY_RADIUS,
) -> Run:
    """JSBSim Zagi MAVs (TeamSimulator, 50 Hz baseline autopilot) under the law, no ROS.

    Per vehicle, like the stack: bearings from the true state every
    ``BEARING_PERIOD`` (heading-relative, noise ``sigma_deg``), the law every
    ``LAW_PERIOD`` with the current own state, and level 1's
    ``VehicleController`` (follow_guidance: heading reference integrated from
    the turn rate, bank feed-forward) at ``SETPOINT_PERIOD``, flown as
    heading/altitude/airspeed commands.  Between the law and level 1, the
    stack's separation filter (obstacle_avoidance_agent's core, with the true
    neighbour states) at ``safety_radius`` (None = no filter).  Not modelled:
    the state estimator (GPS noise), message latency.
    """
    t_wall = time.perf_counter()
    rng = np.random.default_rng(seed)
    if wind is not None:
        scenario = replace(scenario, wind=(float(wind[0]), float(wind[1]), 0.0))
    sim = TeamSimulator(scenario, physics_rate=physics_rate)
    pending = sorted(events, key=lambda e: e.t)
    all_ids = _all_ids(scenario.vehicle_ids(), pending)
    ctl: dict[str, VehicleController] = {}

    def new_controller(vid: str) -> None:
        c = VehicleController(vehicle_type=VehicleType.FIXED_WING)
        c.command_follow_guidance()
        ctl[vid] = c

    for vid in sim.vehicles:
        new_controller(vid)
    n_b = int(round(BEARING_PERIOD * physics_rate))
    n_l = int(round(LAW_PERIOD * physics_rate))
    n_s = int(round(SETPOINT_PERIOD * physics_rate))
    n_r = int(round(RECORD_PERIOD * physics_rate))
    sigma = math.radians(sigma_deg)
    guidance: dict[str, Guidance] = {}
    interventions = 0
    held: tuple[list[str], np.ndarray, np.ndarray] | None = None
    times, rec = [], []
    steps = int(round(duration * physics_rate))
    for s in range(steps + 1):
        t = s / physics_rate
        while pending and pending[0].t <= t + 1e-9:
            e = pending.pop(0)
            if e.kind == "remove":
                sim.remove_vehicle(e.vid)
                ctl.pop(e.vid)
                guidance.pop(e.vid, None)
            else:
                x, y = e.position
                sim.add_vehicle(VehicleSpec(e.vid, "zagi_mav", (x, y, MAV_ALT), e.yaw, MAV_V))
                new_controller(e.vid)
            held = None
        states = sim.states() if (s % n_s == 0 or s % n_r == 0) else None
        if states is not None and s % n_r == 0:
            times.append(t)
            rec.append(_record({v: st.position for v, st in states.items()}, all_ids))
        if s == steps:
            break
        if states is not None and s % n_s == 0:
            ids = list(states)
            pos = np.array([states[v].position for v in ids])
            yaw = np.array([states[v].rpy[2] for v in ids])
            vel = np.array([states[v].velocity for v in ids])
            va = np.array([states[v].airspeed for v in ids])
            if held is None or s % n_b == 0:
                held = (ids, bearings_to_point(pos, yaw, np.zeros(3), sigma, rng), bearing_matrix(pos, yaw, sigma, rng))
            if s % n_l == 0:
                omega = team_turn_rates(params, held[1], held[2], yaw, vel)
                for i, v in enumerate(ids):
                    w_i = float(omega[i])
                    if safety_radius is not None and len(ids) > 1:
                        others = [j for j in range(len(ids)) if j != i]
                        w_max = max_turn_rate(max(float(va[i]), 1.0), MAV_BANK_DEG)
                        w_i, why = filter_heading_rate(
                            pos[i], vel[i], float(yaw[i]), w_i, pos[others], vel[others], safety_radius, w_max,
                            lookahead=SEPARATION_LOOKAHEAD,
                        )  # fmt: skip
                        interventions += why is not None
                    guidance[v] = Guidance(t, w_i, params.altitude, params.airspeed)
            for i, v in enumerate(ids):
                st = states[v]
                snap = VehicleSnapshot(
                    t, st.position, float(yaw[i]), math.atan2(vel[i, 1], vel[i, 0]), float(va[i]), st.velocity
                )
                sp = ctl[v].update(snap, guidance.get(v))
                sim.set_command(v, HeadingAltSpeedCommand(sp.yaw, sp.yaw_rate, sp.altitude, sp.airspeed))
        sim.step()
    w = sim.wind
    return Run(
        label,
        "zagi_mav",
        np.array(times),
        all_ids,
        np.array(rec),
        2.0 * params.airspeed / (math.pi * params.k),
        params,
        (float(w[0]), float(w[1])),
        tuple(events),
        time.perf_counter() - t_wall,
        interventions,
    )


def course_bearings_only(p: BearingCircularParams) -> LawFn:
    """Variant of the wind study: eq. (3) on course-relative bearings, heading rate not scaled."""

    def law(at: Any, bm: Any, heading: Any, v_g: Any, airspeed: Any) -> NDArray[np.float64]:
        tr = ground_track(heading, v_g, airspeed)
        return turn_rates(
            course_relative(at, tr.crab), course_relative(bm, tr.crab[..., None]), p.k, p.rho, p.omega_max
        )

    return law


# ----------------------------------------------------------------------------- metrics
RADIUS_TOL_UNI = 0.02  # unicycle: radius within 2 % of 2V/(pi k) (issue 5)
TOL = 0.10  # MAV radius, re-spacing and noise: within 10 % (issue 5)
FINAL_WINDOW = 60.0  # s, final radius = mean over this window
PHASE_WINDOW = 30.0  # s, a phase is judged on its last 30 s
PEAK_WINDOW = 300.0  # s, peak radius deviation over the last 300 s


def _window(run: Run, t0: float, t1: float) -> tuple[NDArray[np.float64], NDArray[np.float64], list[int]]:
    idx = run.present(t0, t1)
    m = (run.times >= t0 - 1e-9) & (run.times <= t1 + 1e-9)
    return run.times[m], run.positions[m][:, idx], idx


def radius_metrics(run: Run, t_end: float | None = None) -> dict[str, Any]:
    """Final radii (mean over the last FINAL_WINDOW s) and peak deviation over the last PEAK_WINDOW s."""
    t1 = float(run.times[-1]) if t_end is None else t_end
    _, p_fin, idx = _window(run, t1 - FINAL_WINDOW, t1)
    r_fin = radii(p_fin, np.zeros(2)).mean(axis=0)
    _, p_pk, idx_pk = _window(run, t1 - PEAK_WINDOW, t1)
    r_pk = radii(p_pk, np.zeros(2)) / run.r_pred - 1.0
    err = r_fin / run.r_pred - 1.0
    return {
        "vehicles": [run.ids[i] for i in idx],
        "final_radii_m": [round(float(x), 2) for x in r_fin],
        "max_final_radius_error_pct": float(100 * np.max(np.abs(err))),
        "peak_radius_deviation_pct": float(100 * np.max(np.abs(r_pk))) if idx_pk else math.nan,
        "target_lost": bool(np.max(r_fin) > 2.0 * run.r_pred),
    }


def phase_metrics(run: Run, t0: float, t1: float) -> dict[str, Any]:
    """One phase [t0, t1] of an add/remove run: the team flying through it, judged on its last PHASE_WINDOW s.

    ``respaced_after_s``: time after t0 from which every gap stays within TOL of
    360/n and every radius within TOL of R until t1 (None if not by t1).
    """
    times, p, idx = _window(run, t0, t1)
    n = len(idx)
    gaps, _ = angular_gaps_deg(p, np.zeros(2))
    gap_err = np.max(np.abs(gaps - 360.0 / n), axis=1) / (360.0 / n)
    rad_err = np.max(np.abs(radii(p, np.zeros(2)) / run.r_pred - 1.0), axis=1)
    ok = (gap_err <= TOL) & (rad_err <= TOL)
    last = times >= t1 - PHASE_WINDOW
    bad = np.flatnonzero(~ok)
    if bad.size == 0:
        settle: float | None = 0.0
    elif bad[-1] == ok.size - 1:
        settle = None
    else:
        settle = float(times[bad[-1] + 1] - t0)
    return {
        "t0_s": t0,
        "t1_s": t1,
        "n": n,
        "ideal_gap_deg": 360.0 / n,
        "max_gap_error_pct": float(100 * gap_err[last].max()),
        "max_radius_error_pct": float(100 * rad_err[last].max()),
        "respaced_after_s": settle,
        "passed": bool(ok[last].all()),
    }


def converged_metrics(run: Run) -> dict[str, Any]:
    """End of a run: radius and gap errors over the last PHASE_WINDOW s and when they settled (TOL each)."""
    return phase_metrics(run, float(run.times[0]), float(run.times[-1]))


def neighbour_distance(run: Run) -> NDArray[np.float64]:
    """(T, M) distance from each vehicle to the next one counter-clockwise about the target (NaN absent)."""
    out = np.full(run.positions.shape[:2], np.nan)
    for k, row in enumerate(run.positions):
        idx = np.flatnonzero(np.isfinite(row[:, 0]))
        if idx.size < 2:
            continue
        ang = np.arctan2(row[idx, 1], row[idx, 0])
        order = idx[np.argsort(ang)]
        nxt = np.roll(order, -1)
        out[k, order] = np.linalg.norm(row[nxt] - row[order], axis=1)
    return out


# ----------------------------------------------------------------------------- scenarios
def random_starts(n: int, r_pred: float, seed: int, lo: float = 2.0, hi: float = 6.0) -> tuple[np.ndarray, np.ndarray]:
    """Starts lo R - hi R from the target at random angles, random headings (as the unit tests)."""
    rng = np.random.default_rng(seed)
    r0 = rng.uniform(lo * r_pred, hi * r_pred, n)
    a0 = rng.uniform(0.0, 2.0 * math.pi, n)
    return np.stack([r0 * np.cos(a0), r0 * np.sin(a0)], axis=-1), rng.uniform(-math.pi, math.pi, n)


#: Seed 002 Fig. 6 schedule on circle7.yaml: uav4 leaves at 300 s, uav8 joins at 600 s (see the YAML).
ADD_REMOVE_END = 900.0
ADD_POSITION = (-107.6, -197.5)  # m, 2.2 R from T1
ADD_YAW_DEG = 53.0


def add_remove_events(scale: float = 1.0) -> tuple[Event, ...]:
    return (
        Event(300.0, "remove", "uav4"),
        Event(600.0, "add", "uav8", (ADD_POSITION[0] * scale, ADD_POSITION[1] * scale), math.radians(ADD_YAW_DEG)),
    )


def add_remove_phases(run: Run) -> list[dict[str, Any]]:
    """The three phases, each up to the sample before the next change (the change itself is at 300 s, 600 s)."""
    ends = (300.0 - RECORD_PERIOD, 600.0 - RECORD_PERIOD, ADD_REMOVE_END)
    return [phase_metrics(run, t0, t1) for t0, t1 in zip((0.0, 300.0, 600.0), ends, strict=True)]


@dataclass
class Claim:
    name: str
    claim: str
    passed: bool
    metrics: dict[str, Any] = field(default_factory=dict)


WIND_SPEEDS = (0.0, 2.0, 4.0)


def run_unicycle(claims: list[Claim], info: dict[str, Any], runs: dict[str, Any]) -> None:
    r_uni = 2.0 * UNI_V / (math.pi * UNI_K)
    # (1) Theorem 1: n = 3..7, no wind
    rows = {}
    for n in range(3, 8):
        errs = []
        for seed in range(3):
            p0, h0 = random_starts(n, r_uni, seed)
            r = simulate_unicycle(p0, h0, uni_params(2.0), 1500.0, label=f"n{n}_s{seed}")
            errs.append(radius_metrics(r)["max_final_radius_error_pct"])
            if seed == 0:
                runs.setdefault("uni_n", {})[n] = r
        rows[n] = {"max_final_radius_error_pct": max(errs), "per_start": errs}
    claims.append(
        Claim(
            "unicycle_radius_n3_7",
            "unicycle, n = 3...7 (3 starts each, rho = 2, no wind): every final radius within 2 % of 2V/(pi k)",
            all(v["max_final_radius_error_pct"] < 100 * RADIUS_TOL_UNI for v in rows.values()),
            {"r_pred_m": r_uni, "by_n": rows},
        )
    )

    # (2) wind study, n = 5, rho = 2: the seed's law against the variants and the ground-track form
    p0, h0 = random_starts(5, r_uni, 0)
    variants: dict[str, tuple[BearingCircularParams, LawFn | None]] = {
        "seed (heading frame), rho 2": (uni_params(2.0, ground_frame=0.0), None),
        "seed (heading frame), rho 10": (uni_params(10.0, ground_frame=0.0), None),
        "course-frame bearings only, rho 2": (uni_params(2.0), course_bearings_only(uni_params(2.0))),
        "ground-track form, no rho schedule, rho 2": (uni_params(2.0, wind_rho_gain=0.0), None),
        "ground-track form + rho schedule (default), rho 2": (uni_params(2.0), None),
    }
    table: dict[str, dict[str, Any]] = {}
    for name, (prm, law) in variants.items():
        table[name] = {}
        for w in WIND_SPEEDS:
            r = simulate_unicycle(p0, h0, prm, 1500.0, wind=(w, 0.0), law=law, label=name)
            table[name][f"{w:g}"] = radius_metrics(r)
            if w == 4.0 and name.startswith(("seed (heading frame), rho 2", "ground-track form + rho")):
                runs.setdefault("uni_wind4", {})[name] = r
    info["unicycle_wind_n5"] = table

    # (3) the scaling of the remaining wind distortion (ground-track form without the schedule)
    pts = []
    for n in (3, 5, 7):
        q0, g0 = random_starts(n, r_uni, 1)
        for rho in (2.0, 5.0, 10.0):
            r = simulate_unicycle(q0, g0, uni_params(rho, wind_rho_gain=0.0), 1500.0, wind=(4.0, 0.0))
            m = radius_metrics(r)
            pts.append({"n": n, "rho": rho, "x": 4.0 / UNI_V * (n - 1) / rho, **m})
        r = simulate_unicycle(q0, g0, uni_params(2.0), 1500.0, wind=(4.0, 0.0))
        m = radius_metrics(r)
        pts.append({"n": n, "rho": "scheduled", "x": math.nan, **m})
    xs = np.array([p["x"] for p in pts if p["rho"] != "scheduled"])
    peak = np.array([p["peak_radius_deviation_pct"] for p in pts if p["rho"] != "scheduled"]) / 100.0
    mean = np.array([p["max_final_radius_error_pct"] for p in pts if p["rho"] != "scheduled"]) / 100.0
    info["wind_scaling"] = {
        "points": pts,
        "peak_coefficient": float(np.sum(xs * peak) / np.sum(xs * xs)),
        "final_coefficient": float(np.sum(xs * mean) / np.sum(xs * xs)),
    }

    # (4) Fig. 6: seven agents, one removed at 300 s, one added at 600 s (circle7 starts scaled to R)
    sc = load_scenario(SCENARIOS / "circle7.yaml")
    scale = r_uni / MAV_R
    p7 = np.array([v.position[:2] for v in sc.vehicles]) * scale
    h7 = np.array([v.yaw for v in sc.vehicles])
    r = simulate_unicycle(p7, h7, uni_params(2.0), ADD_REMOVE_END, events=add_remove_events(scale), label="fig6")
    runs["uni_add_remove"] = r
    phases = add_remove_phases(r)
    claims.append(
        Claim(
            "unicycle_add_remove",
            "unicycle, 7 agents, uav4 removed at 300 s, uav8 added at 600 s: re-spaced to 360/n within 10 % "
            "(gaps and radii, last 30 s of each phase) after each change",
            phases[1]["passed"] and phases[2]["passed"],
            {"phases": phases},
        )
    )

    # (5) bearing noise
    noise = {}
    for sig in (0.0, 1.0, 2.0, 5.0):
        noise[f"{sig:g}"] = {}
        for n in (5, 7):
            q0, g0 = random_starts(n, r_uni, 2)
            r = simulate_unicycle(q0, g0, uni_params(2.0), 1500.0, sigma_deg=sig, seed=n, label=f"noise{sig:g}_n{n}")
            noise[f"{sig:g}"][n] = {**converged_metrics(r), **radius_metrics(r)}
            if sig == 2.0 and n == 7:
                runs["uni_noise2"] = r
    s2 = noise["2"]
    claims.append(
        Claim(
            "unicycle_noise_2deg",
            "unicycle, n = 5 and 7, bearing noise sigma = 2 deg: still converges (gaps and radii within 10 %)",
            all(m["passed"] for m in s2.values()),
            {"by_n": s2},
        )
    )
    info["unicycle_noise"] = noise


def run_mav(claims: list[Claim], info: dict[str, Any], runs: dict[str, Any], duration: float = 900.0) -> None:
    sc5w = load_scenario(SCENARIOS / "circle5_wind4.yaml")
    table: dict[str, dict[str, Any]] = {}
    for name, prm in (
        ("seed (heading frame), rho 2", mav_params(2.0, ground_frame=0.0)),
        ("ground-track form + rho schedule (default), rho 2", mav_params(2.0)),
    ):
        table[name] = {}
        for w in WIND_SPEEDS:
            if w == 2.0 and name.startswith("seed"):
                continue
            r = simulate_mav(sc5w, prm, duration, wind=(w, 0.0), label=name)
            table[name][f"{w:g}"] = {
                **radius_metrics(r),
                "at_400_s": radius_metrics(r, 400.0),
                "separation_filter_interventions": r.interventions,
                "wall_s": r.wall_s,
            }
            if w == 4.0:
                runs.setdefault("mav_wind4", {})[name] = r
    info["mav_wind_n5"] = table
    m = table["ground-track form + rho schedule (default), rho 2"]["4"]
    claims.append(
        Claim(
            "mav_wind4_radius",
            f"JSBSim MAV, circle5_wind4.yaml (5 MAVs, 4 m/s wind), default law, separation filter on: every final "
            f"radius (last 60 s of {duration:g} s) within 10 % of R",
            m["max_final_radius_error_pct"] < 100 * TOL,
            {**m, "seed_heading_form": table["seed (heading frame), rho 2"]["4"]},
        )
    )

    sc7 = load_scenario(SCENARIOS / "circle7.yaml")
    r = simulate_mav(sc7, mav_params(2.0), ADD_REMOVE_END, events=add_remove_events(), label="fig6 mav")
    runs["mav_add_remove"] = r
    phases = add_remove_phases(r)
    claims.append(
        Claim(
            "mav_add_remove",
            "JSBSim MAV, circle7.yaml, uav4 removed at 300 s, uav8 added at 600 s: re-spaced to 360/n within "
            "10 % after each change",
            phases[1]["passed"] and phases[2]["passed"],
            {"phases": phases, "wall_s": r.wall_s},
        )
    )

    sc5 = load_scenario(SCENARIOS / "circle5.yaml")
    r = simulate_mav(sc5, mav_params(2.0), 600.0, sigma_deg=2.0, seed=5, label="mav noise 2 deg")
    runs["mav_noise2"] = r
    m = {**converged_metrics(r), **radius_metrics(r), "wall_s": r.wall_s}
    claims.append(
        Claim(
            "mav_noise_2deg",
            "JSBSim MAV, circle5.yaml, bearing noise sigma = 2 deg: still converges (gaps and radii within 10 %)",
            m["passed"],
            m,
        )
    )


# ----------------------------------------------------------------------------- figures
def _new_figure(**kwargs: Any) -> Any:
    """A matplotlib Figure on the Agg canvas (no pyplot, no global figure state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def _tracks(ax: Any, run: Run, title: str) -> None:
    """Top view: tracks, starts (diamond), ends (star), the target and the predicted circle."""
    for j, vid in enumerate(run.ids):
        xy = run.positions[:, j]
        ok = np.isfinite(xy[:, 0])
        if not ok.any():
            continue
        c = f"C{j % 10}"
        ax.plot(xy[ok, 0], xy[ok, 1], lw=0.6, color=c, label=vid)
        first, last = np.flatnonzero(ok)[[0, -1]]
        ax.plot(*xy[first], marker="D", ms=5, mfc="none", mec=c, ls="none")
        ax.plot(*xy[last], marker="*", ms=10, color=c, ls="none")
    a = np.linspace(0.0, 2.0 * math.pi, 200)
    ax.plot(run.r_pred * np.cos(a), run.r_pred * np.sin(a), "k--", lw=0.8)
    ax.plot(0.0, 0.0, "kx", ms=8)
    if any(run.wind):
        ax.annotate(
            "",
            xytext=(0.0, 0.0),
            xy=(run.r_pred * run.wind[0] / 4.0, run.r_pred * run.wind[1] / 4.0),
            arrowprops={"arrowstyle": "->", "color": "0.4"},
        )
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6, loc="best")


def _radius_plot(ax: Any, run: Run, title: str, band: float = TOL) -> None:
    r = radii(run.positions, np.zeros(2))
    for j, vid in enumerate(run.ids):
        ax.plot(run.times, r[:, j], lw=0.8, color=f"C{j % 10}", label=vid)
    ax.axhline(run.r_pred, color="k", ls="--", lw=0.8)
    ax.axhspan(run.r_pred * (1 - band), run.r_pred * (1 + band), color="0.85", zorder=0)
    for e in run.events:
        ax.axvline(e.t, color="0.3", ls=":", lw=0.8)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("distance to target R [m]")
    ax.grid(alpha=0.3)


def _neighbour_plot(ax: Any, run: Run, title: str) -> None:
    d = neighbour_distance(run)
    for j, vid in enumerate(run.ids):
        ax.plot(run.times, d[:, j], lw=0.8, color=f"C{j % 10}", label=vid)
    for n in sorted({int(np.isfinite(row[:, 0]).sum()) for row in run.positions}):
        if n >= 2:
            ax.axhline(2 * run.r_pred * math.sin(math.pi / n), color="k", ls="--", lw=0.7)
            ax.annotate(f"n={n}", (run.times[-1], 2 * run.r_pred * math.sin(math.pi / n)), fontsize=7)
    for e in run.events:
        ax.axvline(e.t, color="0.3", ls=":", lw=0.8)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("distance to next agent CCW [m]")
    ax.set_ylim(0.0, 4.0 * run.r_pred)
    ax.grid(alpha=0.3)


def _gap_plot(ax: Any, run: Run, title: str) -> None:
    idx = run.present(float(run.times[0]), float(run.times[-1]))
    gaps, _ = angular_gaps_deg(run.positions[:, idx], np.zeros(2))
    n = len(idx)
    ax.plot(run.times, np.max(np.abs(gaps - 360.0 / n), axis=1) / (360.0 / n) * 100, lw=0.8, label="gaps")
    r = radii(run.positions[:, idx], np.zeros(2))
    ax.plot(run.times, np.max(np.abs(r / run.r_pred - 1.0), axis=1) * 100, lw=0.8, label="radii")
    ax.axhline(100 * TOL, color="k", ls="--", lw=0.8)
    ax.set_yscale("log")
    ax.set_ylim(0.05, 1000)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("max error [% of 360/n, of R]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)


def _short(name: str) -> str:
    return "seed's law (heading frame)" if name.startswith("seed") else "ground-track form (default)"


def plot_wind(runs: dict[str, Any], out: Path) -> list[str]:
    names = []
    panels = [(k, r, "unicycle") for k, r in runs.get("uni_wind4", {}).items()]
    panels += [(k, r, "JSBSim MAV") for k, r in runs.get("mav_wind4", {}).items()]
    if not panels:
        return names
    fig = _new_figure(figsize=(5.2 * len(panels), 5.0), layout="constrained")
    axs = np.atleast_1d(fig.subplots(1, len(panels)))
    for ax, (k, r, model) in zip(axs, panels, strict=True):
        _tracks(ax, r, f"{model}, 4 m/s wind (arrow), rho 2: {_short(k)}")
    fig.savefig(out / "trajectories_wind.png", dpi=110)
    names.append("trajectories_wind.png")
    fig = _new_figure(figsize=(5.2 * len(panels), 4.0), layout="constrained")
    axs = np.atleast_1d(fig.subplots(1, len(panels)))
    for ax, (k, r, model) in zip(axs, panels, strict=True):
        _radius_plot(ax, r, f"{model}, 4 m/s, rho 2: {_short(k)}")
        if radius_metrics(r)["target_lost"]:
            ax.set_yscale("log")
        else:
            ax.set_ylim(0.0, 3.0 * r.r_pred)
    fig.savefig(out / "radius_wind.png", dpi=110)
    names.append("radius_wind.png")
    return names


def plot_fig6(runs: dict[str, Any], out: Path) -> list[str]:
    models = [(k, m) for k, m in (("uni_add_remove", "unicycle"), ("mav_add_remove", "JSBSim MAV")) if k in runs]
    fig = _new_figure(figsize=(12, 4.2 * len(models)), layout="constrained")
    axs = np.atleast_2d(fig.subplots(len(models), 2))
    for row, (k, model) in zip(axs, models, strict=True):
        _radius_plot(row[0], runs[k], f"{model}: agent-target distance (7 -> 6 at 300 s -> 7 at 600 s)")
        row[0].set_ylim(0.0, 3.0 * runs[k].r_pred)
        row[0].legend(fontsize=6, ncol=2)
        _neighbour_plot(row[1], runs[k], f"{model}: inter-agent distance (next CCW; dashed 2R sin(pi/n))")
    fig.savefig(out / "fig6_add_remove.png", dpi=110)
    fig = _new_figure(figsize=(6 * len(models), 5.5), layout="constrained")
    axs = np.atleast_1d(fig.subplots(1, len(models)))
    for ax, (k, model) in zip(axs, models, strict=True):
        _tracks(ax, runs[k], f"{model}: 7 agents, uav4 leaves at 300 s, uav8 joins at 600 s")
    fig.savefig(out / "trajectories_add_remove.png", dpi=110)
    return ["fig6_add_remove.png", "trajectories_add_remove.png"]


def plot_scaling(info: dict[str, Any], out: Path) -> list[str]:
    ws = info.get("wind_scaling")
    if not ws:
        return []
    fig = _new_figure(figsize=(7.5, 4.8), layout="constrained")
    ax = fig.add_subplot()
    pts = [p for p in ws["points"] if p["rho"] != "scheduled"]
    x = np.array([p["x"] for p in pts])
    for key, mk, coef, lab in (
        ("peak_radius_deviation_pct", "o", ws["peak_coefficient"], "peak over the last 300 s"),
        ("max_final_radius_error_pct", "s", ws["final_coefficient"], "final (60 s mean)"),
    ):
        y = np.array([p[key] for p in pts])
        ax.plot(x, y, mk, mfc="none", label=f"{lab}, no schedule")
        xx = np.linspace(0, x.max() * 1.05, 10)
        ax.plot(xx, 100 * coef * xx, "--", lw=0.8, label=f"{coef:.2f} (|w|/V) n_i / rho")
        sch = [p[key] for p in ws["points"] if p["rho"] == "scheduled"]
        ax.plot([0.1] * len(sch), sch, mk, label=f"{lab}, rho scheduled (x = 1/c_w = 0.1)")
    for p in pts:
        ax.annotate(f"n{p['n']} rho{p['rho']:g}", (p["x"], p["peak_radius_deviation_pct"]), fontsize=6)
    ax.axhline(100 * TOL, color="k", ls=":", lw=0.8)
    ax.set_xlabel("(|w| / V) * n_i / rho")
    ax.set_ylabel("radius deviation [% of R]")
    ax.set_title(
        "unicycle, 4 m/s wind, ground-track form: remaining distortion (n = 3, 5, 7; rho = 2, 5, 10)", fontsize=9
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.savefig(out / "wind_scaling.png", dpi=110)
    return ["wind_scaling.png"]


def plot_noise(runs: dict[str, Any], out: Path) -> list[str]:
    models = [(k, m) for k, m in (("uni_noise2", "unicycle n = 7"), ("mav_noise2", "JSBSim MAV n = 5")) if k in runs]
    if not models:
        return []
    fig = _new_figure(figsize=(12, 4.0 * len(models)), layout="constrained")
    axs = np.atleast_2d(fig.subplots(len(models), 2))
    for row, (k, model) in zip(axs, models, strict=True):
        _radius_plot(row[0], runs[k], f"{model}, bearing noise 2 deg: agent-target distance")
        row[0].set_ylim(0.0, 4.0 * runs[k].r_pred)
        _gap_plot(row[1], runs[k], f"{model}, bearing noise 2 deg: worst gap / radius error")
    fig.savefig(out / "noise.png", dpi=110)
    return ["noise.png"]


def plot_unicycle_n(runs: dict[str, Any], out: Path) -> list[str]:
    if "uni_n" not in runs:
        return []
    fig = _new_figure(figsize=(7.5, 4.5), layout="constrained")
    ax = fig.add_subplot()
    for n, r in sorted(runs["uni_n"].items()):
        err = np.max(np.abs(radii(r.positions, np.zeros(2)) / r.r_pred - 1.0), axis=1) * 100
        ax.semilogy(r.times, np.maximum(err, 1e-4), lw=0.9, label=f"n = {n}")
    ax.axhline(100 * RADIUS_TOL_UNI, color="k", ls="--", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("max |R_i / R_pred - 1| [%]")
    ax.set_title("unicycle, no wind, rho = 2, starts 2R-6R (seed 0): radius error, tolerance 2 %", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.savefig(out / "unicycle_radius_n.png", dpi=110)
    return ["unicycle_radius_n.png"]


# ----------------------------------------------------------------------------- report
def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.generic):
        return _jsonable(v.item())
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return v


def _fmt(v: Any, spec: str = ".3g") -> str:
    if v is None:
        return "never"
    if isinstance(v, float):
        return "-" if not math.isfinite(v) else format(v, spec)
    return str(v)


def _settled(t: float | None) -> str:
    return (
        "not within 10 % by the end of the phase"
        if t is None
        else f"within 10 % from {t:.0f} s after the phase start on"
    )


WIND_ANALYSIS = """\
**Why the seed's law loses the target in wind.** Bearings measured from the heading make eq. (3) the
seed's law in the frame of the air mass, where the target moves at -w. Nothing but the target term
holds the ring on the target (the agent-agent bearings do not change when the whole ring moves): an
offset c of the ring centre changes agent i's target bearing by (c . t_i)/R (t_i its direction of
motion) and its turn rate by k_t (c . t_i)/R with k_t = k rho/(rho + n_i); a turn-rate change moves
the circle's centre by -R dw t_i, and over a revolution (<t t^T> = I/2) this gives dc/dt = -(k_t/2) c.
Against a target drifting at |w| the ring lags by |c| = 2|w|/k_t = 2|w|(rho + n_i)/(k rho): 240 m for
n = 5, rho = 2, k = 0.1, w = 4 m/s -- beyond R, so the target leaves the ring and the team drifts away
downwind (the 1-3 km seen) -- and still 2|w|/k = 80 m (0.84 R) for rho -> infinity. A proportional
bearing law cannot hold a circle about a point that moves through the air at 27 % of the airspeed;
the crab angle (nose vs. track, up to asin(w/V) = 15.5 deg) adds a once-per-turn error on top.
Course-frame bearings alone do not help (table): the geometry is right, the turn rate is not.

**The fix: fly eq. (3) on the ground track.** For the unicycle, eq. (3) is a law for the path's
curvature, kappa = omega/V = (k/V) * (weighted mean bearing), and Theorem 1 is a statement about that
geometry; the speed only sets how fast the path is flown. In wind the ground path has direction chi
(GPS course) and speed V_g. The ground-track form (1) measures the bearings from the course,
alpha + psi - chi, (2) evaluates eq. (3) -> omega_c, (3) commands the heading rate that gives the ground
path the curvature omega_c/V at constant airspeed: chi' = psi' V cos(psi - chi)/V_g, so
psi' = omega_c V_g^2 / (V^2 cos(psi - chi)). Then every ground path obeys the no-wind law exactly: a
single agent converges to the circle R = 2V/(pi k) about the target in any steady wind below V. The
inputs are own navigation data (GPS velocity, heading, airspeed): no range, no relative position --
the law stays bearing-only, and without wind every step is the identity (the seed's law).

**What remains: the team cannot stay evenly spaced.** At constant airspeed the ground speed on the
circle varies between V - |w| and V + |w|, so the agents bunch on the upwind side; the uneven gaps
change each agent's sum of bearings, and eq. (3) answers with a curvature change of weight
n_i/(rho + n_i): the ring distorts. Measured (unicycle, figure wind_scaling.png): peak radius deviation
~ c_peak (|w|/V) n_i/rho. The remedy is a gain schedule: rho_eff = max(rho, c_w n_i |w_hat|/V) with the
vehicle's own wind estimate w_hat = v_g - V (cos psi, sin psi) and c_w = 10 (`wind_rho_gain`), which
bounds the distortion to about c_peak/c_w. rho does not change R (Theorem 1) and without wind rho_eff
= rho; in wind the spacing is slower and stays uneven (upwind bunching is physics, not the law).
"""


def render_markdown(claims: list[Claim], info: dict[str, Any], runtime_s: float, figures: Sequence[str]) -> str:
    lines = [
        "# Seed 002: bearing-only circular formation (unicycle and JSBSim MAV)",
        "",
        f"Unicycle: V = {UNI_V:g} m/s, k = {UNI_K:g} (R = {2 * UNI_V / (math.pi * UNI_K):.1f} m), no turn-rate limit.",
        f"JSBSim Zagi MAV (TeamSimulator, level 1's VehicleController): V = {MAV_V:g} m/s, R = {MAV_R:g} m,",
        f"bank limit {MAV_BANK_DEG:g} deg. Both: bearings sampled every {BEARING_PERIOD:g} s and held, law at "
        f"{1 / LAW_PERIOD:g} Hz with the current own state, rho = 2 (the stack's mission) unless stated.",
        "Final radius = mean over the last 60 s per vehicle; peak = largest deviation over the last 300 s.",
        "",
        "## Acceptance claims (issue 5, bearing-only)",
        "",
        "| claim | verdict | key numbers |",
        "|---|---|---|",
    ]
    for c in claims:
        m = c.metrics
        if c.name == "unicycle_radius_n3_7":
            key = ", ".join(f"n={n}: {v['max_final_radius_error_pct']:.3f} %" for n, v in m["by_n"].items())
        elif c.name == "mav_wind4_radius":
            key = (
                f"final radii {m['final_radii_m']} m (max error {m['max_final_radius_error_pct']:.1f} %; at 400 s "
                f"{m['at_400_s']['max_final_radius_error_pct']:.1f} %), peak over the last 300 s "
                f"{m['peak_radius_deviation_pct']:.1f} %, separation filter changed "
                f"{m['separation_filter_interventions']} law steps; seed's heading form: radii "
                f"{m['seed_heading_form']['final_radii_m']} m"
            )
        elif c.name in ("unicycle_add_remove", "mav_add_remove"):
            key = "; ".join(
                f"{p['t0_s']:g}-{p['t1_s']:g} s, n={p['n']}: gaps {p['max_gap_error_pct']:.1f} %, radii "
                f"{p['max_radius_error_pct']:.1f} %, {_settled(p['respaced_after_s'])}"
                for p in m["phases"]
            )
        elif c.name == "unicycle_noise_2deg":
            key = "; ".join(
                f"n={n}: gaps {v['max_gap_error_pct']:.1f} %, radii {v['max_radius_error_pct']:.1f} %, "
                f"{_settled(v['respaced_after_s'])}"
                for n, v in m["by_n"].items()
            )
        elif c.name == "mav_noise_2deg":
            key = (
                f"gaps {m['max_gap_error_pct']:.1f} %, radii {m['max_radius_error_pct']:.1f} %, "
                f"{_settled(m['respaced_after_s'])}"
            )
        else:
            key = ""
        lines.append(f"| {c.claim} | {'PASS' if c.passed else 'FAIL'} | {key} |")
    lines += ["", "## Wind", "", WIND_ANALYSIS]
    for key, title in (("unicycle_wind_n5", "unicycle, n = 5"), ("mav_wind_n5", "JSBSim MAV, circle5_wind4 starts")):
        if key not in info:
            continue
        t = info[key]
        winds = sorted({w for row in t.values() for w in row}, key=float)
        lines += [
            f"### {title}: max final radius error / peak deviation [% of R]",
            "",
            "| law | " + " | ".join(f"{w} m/s" for w in winds) + " |",
            "|---|" + "---|" * len(winds),
        ]
        for name, row in t.items():
            cells = []
            for w in winds:
                m = row.get(w)
                if m is None:
                    cells.append("-")
                elif m["target_lost"]:
                    cells.append(f"lost (R ~ {np.mean(m['final_radii_m']):.0f} m)")
                else:
                    cells.append(f"{m['max_final_radius_error_pct']:.1f} / {m['peak_radius_deviation_pct']:.1f}")
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        lines.append("")
    if "wind_scaling" in info:
        ws = info["wind_scaling"]
        lines += [
            f"Scaling fit (ground-track form without schedule, 4 m/s, n = 3, 5, 7, rho = 2, 5, 10): peak deviation "
            f"= {ws['peak_coefficient']:.2f} (|w|/V) n_i/rho, final error = {ws['final_coefficient']:.2f} "
            f"(|w|/V) n_i/rho; with the schedule (c_w = 10): peak "
            + ", ".join(
                f"{p['peak_radius_deviation_pct']:.1f} % (n={p['n']})" for p in ws["points"] if p["rho"] == "scheduled"
            )
            + ".",
            "",
        ]
    if "unicycle_noise" in info:
        lines += [
            "## Bearing noise (unicycle, rho = 2, 1500 s): worst gap / radius error over the last 30 s [%]",
            "",
            "| sigma | n = 5 | n = 7 |",
            "|---|---|---|",
        ]
        for sig, row in info["unicycle_noise"].items():
            cells = [f"{row[n]['max_gap_error_pct']:.1f} / {row[n]['max_radius_error_pct']:.1f}" for n in (5, 7)]
            lines.append(f"| {sig} deg | " + " | ".join(cells) + " |")
        lines.append("")
    lines += [
        "## Not modelled",
        "",
        "The MAV runs use the true state (no estimator, no GPS noise) and no message latency; the separation",
        f"filter runs on the true neighbour states (safety radius {SAFETY_RADIUS:g} m, look-ahead "
        f"{SEPARATION_LOOKAHEAD:g} s). The full stack flies circle5_wind4.yaml in",
        "tests/integration/test_bearing_wind_full_stack.py.",
        "",
        "## Figures",
        "",
    ]
    lines += [f"![{f}]({f})" for f in figures]
    lines += ["", f"Runtime: {runtime_s:.0f} s.", ""]
    return "\n".join(lines)


# ============================================================================= scenario API (issue 13)
# Every seed-002 scenario from Python or the command line: team size, speed, k or R, rho, wind vector,
# target motion (static, constant velocity, circle, waypoints), add/remove events, bearing noise,
# model (unicycle or JSBSim MAV), seed.  ``run_scenario(ScenarioSpec(...))`` -> ``ScenarioResult``;
# ``evaluate(result)`` -> the acceptance verdict; ``random_scenario(seed, ranges)`` draws one over ranges
# (scripts/campaign_bearing.py).  Pure Python/numpy + the simulator's models, no ROS.
TARGET_KINDS = ("static", "constant", "circle", "waypoints")
TARGET_VELOCITY_SOURCES = ("true", "fused", "none")
MODELS = ("unicycle", "mav")
#: Acceptance (issue 13): unicycle radius within 2 % of 2V/(pi k), gaps within 2 deg of 360/n; MAV 10 % / 10 %.
ACCEPT = {
    "unicycle": {"radius": 0.02, "gap_deg": 2.0, "gap_rel": None},
    "mav": {"radius": 0.10, "gap_deg": None, "gap_rel": 0.10},
}
JUDGE_WINDOW = 60.0  # s: the verdict is on the last 60 s of the run (after settling)


@dataclass(frozen=True)
class TargetMotion:
    """The target's ground path (z ignored): ``position(t)``, ``velocity(t)``, ``acceleration(t)``.

    kind: "static" (at ``start``); "constant" (straight, ``speed`` m/s along ``heading`` rad);
    "circle" (``speed`` along a circle of ``radius`` m, counter-clockwise if ``radius > 0``, starting at
    ``start`` with course ``heading``); "waypoints" (``speed`` from ``start`` through ``waypoints``...
    and back, repeated, turning at most at speed / WAYPOINT_TURN_RADIUS: no sharp corners).
    """

    kind: str = "static"
    speed: float = 0.0
    heading: float = 0.0
    radius: float = 0.0
    start: tuple[float, float] = (0.0, 0.0)
    waypoints: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in TARGET_KINDS:
            raise ValueError(f"target kind must be one of {TARGET_KINDS}, got {self.kind!r}")
        if not (math.isfinite(self.speed) and 0.0 <= self.speed <= 30.0):
            raise ValueError(f"target speed must be in [0, 30] m/s, got {self.speed!r}")
        if self.kind == "circle" and not (math.isfinite(self.radius) and abs(self.radius) >= 10.0):
            raise ValueError(f"a circling target needs |radius| >= 10 m, got {self.radius!r}")
        if self.kind == "waypoints" and len(self.waypoints) < 1:
            raise ValueError("a waypoint target needs at least one waypoint after its start")
        if not all(math.isfinite(v) for v in (*self.start, self.heading)):
            raise ValueError(f"target start and heading must be finite, got {self.start!r}, {self.heading!r}")

    def _track(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return _waypoint_track(self)

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position, velocity, acceleration) at t, each (2,)."""
        p0 = np.array(self.start, dtype=float)
        v = self.speed
        if self.kind == "static" or v == 0.0:
            return p0, np.zeros(2), np.zeros(2)
        if self.kind == "constant":
            e = np.array([math.cos(self.heading), math.sin(self.heading)])
            return p0 + v * t * e, v * e, np.zeros(2)
        if self.kind == "circle":
            r = self.radius
            w = v / r  # signed: CCW for r > 0
            chi = self.heading + w * t
            c = p0 + r * np.array([-math.sin(self.heading), math.cos(self.heading)])
            pos = c + r * np.array([math.sin(chi), -math.cos(chi)])
            vel = v * np.array([math.cos(chi), math.sin(chi)])
            return pos, vel, w * v * np.array([-math.sin(chi), math.cos(chi)])
        tt, pos, vel, acc = self._track()
        if t >= tt[-1]:
            raise ValueError(f"waypoint target tabulated up to {tt[-1]:.0f} s only, asked for t = {t:.0f} s")
        i = int(t // WAYPOINT_DT)
        f = (t - tt[i]) / WAYPOINT_DT
        return pos[i] + f * (pos[i + 1] - pos[i]), vel[i] + f * (vel[i + 1] - vel[i]), acc[i].copy()


#: A waypoint target turns towards its next waypoint at most at speed / WAYPOINT_TURN_RADIUS (a vehicle,
#: no sharp corners; the same lower bound as the circling targets of the campaign).
WAYPOINT_TURN_RADIUS = 150.0  # m
WAYPOINT_REACHED = 20.0  # m
WAYPOINT_DT = 0.5  # s, tabulation step
WAYPOINT_SPAN = 4000.0  # s tabulated (the campaign flies at most 1800 s)


@functools.cache
def _waypoint_track(m: TargetMotion) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Tabulate a waypoint target: constant speed, turn rate limited, back and forth along the list."""
    pts = [np.array(m.start, dtype=float)] + [np.array(w, dtype=float) for w in m.waypoints]
    order = list(range(1, len(pts))) + list(range(len(pts) - 2, -1, -1))
    k = int(WAYPOINT_SPAN / WAYPOINT_DT) + 2
    pos, vel, acc = np.zeros((k, 2)), np.zeros((k, 2)), np.zeros((k, 2))
    p, chi, j = pts[0].copy(), m.heading, 0
    w_max = m.speed / WAYPOINT_TURN_RADIUS
    for i in range(k):
        goal = pts[order[j % len(order)]]
        d = goal - p
        if math.hypot(*d) < WAYPOINT_REACHED:
            j += 1
            goal = pts[order[j % len(order)]]
            d = goal - p
        err = math.atan2(d[1], d[0]) - chi
        err = (err + math.pi) % (2.0 * math.pi) - math.pi
        w = max(-w_max, min(w_max, 0.2 * err))
        e = np.array([math.cos(chi), math.sin(chi)])
        pos[i], vel[i] = p, m.speed * e
        acc[i] = m.speed * w * np.array([-e[1], e[0]])
        p = p + m.speed * WAYPOINT_DT * np.array(
            [math.cos(chi + 0.5 * w * WAYPOINT_DT), math.sin(chi + 0.5 * w * WAYPOINT_DT)]
        )
        chi += w * WAYPOINT_DT
    return np.arange(k) * WAYPOINT_DT, pos, vel, acc


@dataclass(frozen=True)
class TeamEvent:
    """``remove`` vehicle ``vid`` (empty: a random one) or ``add`` a new vehicle at time ``t``, s.

    An added vehicle starts at ``distance`` x R from the target at a random angle and heading (the
    seed's "new agent from a random position"), or at ``position``/``yaw`` when given.
    """

    t: float
    kind: str
    vid: str = ""
    distance: float = 2.2
    position: tuple[float, float] | None = None
    yaw: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in ("remove", "add"):
            raise ValueError(f"event kind must be 'remove' or 'add', got {self.kind!r}")
        if not (math.isfinite(self.t) and self.t >= 0.0):
            raise ValueError(f"event time must be finite and >= 0 s, got {self.t!r}")


@dataclass(frozen=True)
class ScenarioSpec:
    """One seed-002 run (all SI; angles in rad unless named _deg).

    n: team size at the start (>= 1).  speed: V, m/s.  k or R (one of them; R = 2V/(pi k)).
    rho: pursuit gain.  wind: (east, north) m/s.  target: :class:`TargetMotion`.
    events: :class:`TeamEvent` s.  sigma_deg: bearing noise, deg (1 sigma).  model: "unicycle" |
    "mav" (JSBSim Zagi through TeamSimulator, level 1's VehicleController, the predictive
    separation filter).  seed: starts, noise and random events.  duration: s.
    start_lo, start_hi: starts at lo R - hi R from the target, random angles and headings.
    target_velocity: what the law is told about the target's motion: "true", "fused" (the
    team's least-squares bearing fix, differentiated and filtered: a stand-in for the fused track)
    or "none" (the law ignores target motion).  bearing_period: s (the seed's 1 s).
    bearing_hold: "foh" (first-order hold, default) or "hold" (the seed's plain hold).
    law: extra :class:`BearingCircularParams` fields (e.g. {"normalize_agents": 0}).
    filter: the separation filter on the MAV (True: predictive, air-mass frame, trigger 0).
    safety_radius: m.  physics_rate: Hz (MAV).
    """

    n: int = 5
    speed: float = 15.0
    k: float | None = None
    R: float | None = None
    rho: float = 2.0
    wind: tuple[float, float] = (0.0, 0.0)
    target: TargetMotion = field(default_factory=TargetMotion)
    events: tuple[TeamEvent, ...] = ()
    sigma_deg: float = 0.0
    model: str = "unicycle"
    seed: int = 0
    duration: float = 1500.0
    start_lo: float = 2.0
    start_hi: float = 6.0
    target_velocity: str = "true"
    bearing_period: float = BEARING_PERIOD
    bearing_hold: str = "foh"
    law: tuple[tuple[str, float], ...] = ()
    filter: bool = True
    safety_radius: float = SAFETY_RADIUS
    physics_rate: float = 60.0

    def __post_init__(self) -> None:
        if not (isinstance(self.n, int) and 1 <= self.n <= 100):
            raise ValueError(f"team size n must be an integer in [1, 100], got {self.n!r}")
        if self.model not in MODELS:
            raise ValueError(f"model must be one of {MODELS}, got {self.model!r}")
        if self.target_velocity not in TARGET_VELOCITY_SOURCES:
            raise ValueError(f"target_velocity must be one of {TARGET_VELOCITY_SOURCES}, got {self.target_velocity!r}")
        if self.bearing_hold not in ("foh", "hold"):
            raise ValueError(f"bearing_hold must be 'foh' or 'hold', got {self.bearing_hold!r}")
        if (self.k is None) == (self.R is None):
            if self.k is None:
                object.__setattr__(self, "R", 100.0 if self.model == "mav" else predicted_radius_of(self.speed, UNI_K))
            else:
                raise ValueError("give k or R, not both")
        w = np.asarray(self.wind, dtype=float)
        if w.shape != (2,) or not np.all(np.isfinite(w)) or np.hypot(*w) >= 0.8 * self.speed:
            raise ValueError(f"wind must be a finite (east, north) vector below 0.8 V, got {self.wind!r}")
        for name in ("speed", "duration", "bearing_period", "safety_radius", "physics_rate"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
        if not (math.isfinite(self.sigma_deg) and 0.0 <= self.sigma_deg <= 45.0):
            raise ValueError(f"sigma_deg must be in [0, 45] deg, got {self.sigma_deg!r}")
        if not (0.0 < self.start_lo <= self.start_hi):
            raise ValueError(f"need 0 < start_lo <= start_hi, got {self.start_lo!r}, {self.start_hi!r}")

    @property
    def gain(self) -> float:
        return gain_for_radius(self.speed, self.R) if self.k is None else float(self.k)

    @property
    def r_pred(self) -> float:
        return 2.0 * self.speed / (math.pi * self.gain)

    def params(self) -> BearingCircularParams:
        base: dict[str, Any] = {"k": self.gain, "rho": self.rho, "airspeed": self.speed}
        if self.model == "mav":
            base.update(
                omega_max=max_turn_rate(self.speed, MAV_BANK_DEG),
                altitude=MAV_ALT,
                airspeed_min=14.0,
                airspeed_max=20.0,
            )
        base.update(dict(self.law))
        return BearingCircularParams(**base)

    def to_dict(self) -> dict[str, Any]:
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["target"] = {f.name: getattr(self.target, f.name) for f in fields(self.target)}
        d["events"] = [{f.name: getattr(e, f.name) for f in fields(e)} for e in self.events]
        d["law"] = dict(self.law)
        return _jsonable(d)


def predicted_radius_of(V: float, k: float) -> float:
    return 2.0 * V / (math.pi * k)


@dataclass
class ScenarioResult:
    """A run of :func:`run_scenario`: samples every RECORD_PERIOD s.

    positions (T, M, 2) m for every vehicle that ever flew (NaN while absent); target (T, 2) m.
    interventions: separation-filter counts (MAV; :class:`InterventionCounter` as a dict).
    """

    spec: ScenarioSpec
    times: NDArray[np.float64]
    ids: list[str]
    positions: NDArray[np.float64]
    target: NDArray[np.float64]
    wall_s: float
    interventions: dict[str, Any] = field(default_factory=dict)
    min_separation_m: float = math.nan

    @property
    def r_pred(self) -> float:
        return self.spec.r_pred


def _starts(
    n: int, r: float, rng: np.random.Generator, lo: float, hi: float, centre: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    r0 = rng.uniform(lo * r, hi * r, n)
    a0 = rng.uniform(0.0, 2.0 * math.pi, n)
    return centre + np.stack([r0 * np.cos(a0), r0 * np.sin(a0)], axis=-1), rng.uniform(-math.pi, math.pi, n)


class _TargetFix:
    """The team's least-squares fix of the target from its bearing lines, then an alpha-beta-gamma filter.

    Stand-in for the fused track of knowledge fusion: every vehicle knows its own position (GPS),
    each bearing line is p_i + s (cos(psi_i + alpha_i), sin(...)); their intersection in the least-squares
    sense is the fix.  Velocity and acceleration from a g-h-k filter on the fixes (time constant ~5 s).
    """

    def __init__(self) -> None:
        self.x: np.ndarray | None = None
        self.v = np.zeros(2)
        self.a = np.zeros(2)
        self.t = math.nan

    def update(self, t: float, pos: np.ndarray, yaw: np.ndarray, alpha: np.ndarray) -> None:
        ok = np.isfinite(alpha)
        if ok.sum() < 2:
            return
        lam = yaw[ok] + alpha[ok]
        nrm = np.stack([-np.sin(lam), np.cos(lam)], axis=-1)  # normals of the lines
        A = nrm.T @ nrm
        if np.linalg.cond(A) > 1e6:
            return
        z = np.linalg.solve(A, nrm.T @ np.sum(nrm * pos[ok, :2], axis=1))
        if self.x is None:
            self.x, self.t = z, t
            return
        dt = t - self.t
        if dt <= 0.0:
            return
        xp = self.x + self.v * dt + 0.5 * self.a * dt * dt
        vp = self.v + self.a * dt
        r = z - xp
        g, h, k = 0.35, 0.06, 0.002  # ~ a 5 s smoothing at a 1 s sample period
        self.x = xp + g * r
        self.v = vp + h * r / dt
        self.a = self.a + 2.0 * k * r / (dt * dt)
        self.t = t

    def velocity(self) -> tuple[np.ndarray, np.ndarray]:
        return self.v.copy(), self.a.copy()


def _pad(rows: list[np.ndarray], m: int) -> np.ndarray:
    """Stack per-sample (M_t, 2) rows into (T, m, 2), NaN for vehicles not yet added."""
    out = np.full((len(rows), m, 2), np.nan)
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out


def _event_target(e: TeamEvent, ids: list[str], rng: np.random.Generator) -> str:
    if e.vid:
        return e.vid
    return ids[int(rng.integers(len(ids)))]


def run_scenario(spec: ScenarioSpec) -> ScenarioResult:
    """Fly one scenario (see :class:`ScenarioSpec`); the team circles the (moving) target."""
    return _run_unicycle(spec) if spec.model == "unicycle" else _run_mav(spec)


def _target_inputs(spec: ScenarioSpec, fix: _TargetFix, t: float) -> tuple[np.ndarray | None, np.ndarray | None]:
    if spec.target_velocity == "none":
        return None, None
    if spec.target_velocity == "fused":
        return fix.velocity()
    _, v, a = spec.target.state(t)
    return v, a


def _run_unicycle(spec: ScenarioSpec) -> ScenarioResult:
    t_wall = time.perf_counter()
    rng = np.random.default_rng(spec.seed)
    prm = spec.params()
    R = spec.r_pred
    dt = LAW_PERIOD
    p, th = _starts(spec.n, R, rng, spec.start_lo, spec.start_hi, spec.target.state(0.0)[0])
    va = np.full(spec.n, spec.speed)
    ids = [f"uav{i + 1}" for i in range(spec.n)]
    w = np.asarray(spec.wind, dtype=float)
    every_b = max(1, int(round(spec.bearing_period / dt)))
    every_r = max(1, int(round(RECORD_PERIOD / dt)))
    pending = sorted(spec.events, key=lambda e: e.t)
    all_ids = list(ids)
    sigma = math.radians(spec.sigma_deg)
    fix = _TargetFix()
    times, rec, trec = [], [], []
    held = None  # (t_s, yaw_s, alpha_t, alpha_o, rate_t, rate_o, lam_t, lam_o)
    steps = int(round(spec.duration / dt))
    n_next = spec.n + 1
    for s in range(steps + 1):
        t = s * dt
        pt, _, _ = spec.target.state(t)
        while pending and pending[0].t <= t + 1e-9:
            e = pending.pop(0)
            if e.kind == "remove" and len(ids) > 1:
                k = ids.index(_event_target(e, ids, rng)) if (e.vid in ids or not e.vid) else None
                if k is not None:
                    ids.pop(k)
                    p, th, va = np.delete(p, k, axis=0), np.delete(th, k), np.delete(va, k)
            elif e.kind == "add":
                vid = e.vid or f"uav{n_next}"
                n_next += 1
                if e.position is not None:
                    q = np.asarray(e.position, dtype=float)
                else:
                    a = rng.uniform(0.0, 2.0 * math.pi)
                    q = pt + e.distance * R * np.array([math.cos(a), math.sin(a)])
                yaw = rng.uniform(-math.pi, math.pi) if e.yaw is None else e.yaw
                ids.append(vid)
                if vid not in all_ids:
                    all_ids.append(vid)
                p, th, va = np.vstack([p, q]), np.r_[th, yaw], np.r_[va, spec.speed]
            held = None  # the sensor sees the new team at once (a new sample, no rates yet)
        if s % every_r == 0:
            times.append(t)
            rec.append(_record(dict(zip(ids, p, strict=True)), all_ids))
            trec.append(pt.copy())
        if s == steps:
            break
        if held is None or s % every_b == 0:
            at = bearings_to_point(p, th, pt, sigma, rng)
            bm = bearing_matrix(p, th, sigma, rng)
            lam_t, lam_o = at + th, bm + th[:, None]
            if held is not None and t - held[0] > 0.0:
                T = t - held[0]
                rt = np.asarray(wrap_angle(lam_t - held[6])) / T
                ro = np.asarray(wrap_angle(lam_o - held[7])) / T
                rt = np.where(np.abs(rt) <= LOS_RATE_MAX, rt, 0.0)
                ro = np.where(np.isfinite(ro) & (np.abs(ro) <= LOS_RATE_MAX), ro, 0.0)
            else:
                rt, ro = np.zeros_like(at), np.zeros_like(bm)
            held = (t, th.copy(), at, bm, rt, ro, lam_t, lam_o)
            fix.update(t, p, th, at)
        age = t - held[0]
        if spec.bearing_hold == "foh":
            a_t = first_order_hold(held[2], held[1], held[4], age, th)
            a_o = first_order_hold(held[3], held[1][:, None], held[5], age, th[:, None])
        else:
            a_t, a_o = held[2], held[3]
        vt, at_ = _target_inputs(spec, fix, t)
        v_g = va[:, None] * np.stack([np.cos(th), np.sin(th)], axis=-1) + w
        omega, va = team_commands(prm, a_t, a_o, th, v_g, va, vt, at_)
        p, th = arc_step(p, th, omega, va, dt, wind=w)
    return ScenarioResult(
        spec, np.array(times), all_ids, _pad(rec, len(all_ids)), np.array(trec), time.perf_counter() - t_wall
    )


def _run_mav(spec: ScenarioSpec) -> ScenarioResult:
    t_wall = time.perf_counter()
    rng = np.random.default_rng(spec.seed)
    prm = spec.params()
    R = spec.r_pred
    rate = spec.physics_rate
    p0, h0 = _starts(spec.n, R, rng, spec.start_lo, spec.start_hi, spec.target.state(0.0)[0])
    vehicles = tuple(
        VehicleSpec(f"uav{i + 1}", "zagi_mav", (float(p0[i, 0]), float(p0[i, 1]), MAV_ALT), float(h0[i]), spec.speed)
        for i in range(spec.n)
    )
    base = load_scenario(SCENARIOS / "circle5.yaml")
    sc = replace(base, vehicles=vehicles, wind=(float(spec.wind[0]), float(spec.wind[1]), 0.0))
    sim = TeamSimulator(sc, physics_rate=rate)
    ctl: dict[str, VehicleController] = {}

    def new_controller(vid: str) -> None:
        c = VehicleController(vehicle_type=VehicleType.FIXED_WING)
        c.command_follow_guidance()
        ctl[vid] = c

    for vid in sim.vehicles:
        new_controller(vid)
    n_b = max(1, int(round(spec.bearing_period * rate)))
    n_l = max(1, int(round(LAW_PERIOD * rate)))
    n_s = max(1, int(round(SETPOINT_PERIOD * rate)))
    n_r = max(1, int(round(RECORD_PERIOD * rate)))
    sigma = math.radians(spec.sigma_deg)
    cfg = PredictiveConfig(trigger=0.0).validate()
    counter = InterventionCounter()
    pending = sorted(spec.events, key=lambda e: e.t)
    all_ids = list(sim.vehicles)
    guidance: dict[str, Guidance] = {}
    held: dict[str, HeldBearings] = {}
    fix = _TargetFix()
    times, rec, trec = [], [], []
    min_sep = math.inf
    n_next = spec.n + 1
    steps = int(round(spec.duration * rate))
    for s in range(steps + 1):
        t = s / rate
        pt, _, _ = spec.target.state(t)
        while pending and pending[0].t <= t + 1e-9:
            e = pending.pop(0)
            ids_now = list(sim.vehicles)
            if e.kind == "remove" and len(ids_now) > 1:
                vid = _event_target(e, ids_now, rng)
                if vid in ids_now:
                    sim.remove_vehicle(vid)
                    ctl.pop(vid)
                    guidance.pop(vid, None)
                    held.pop(vid, None)
            elif e.kind == "add":
                vid = e.vid or f"uav{n_next}"
                n_next += 1
                if e.position is not None:
                    q = np.asarray(e.position, dtype=float)
                else:
                    a = rng.uniform(0.0, 2.0 * math.pi)
                    q = pt + e.distance * R * np.array([math.cos(a), math.sin(a)])
                yaw = rng.uniform(-math.pi, math.pi) if e.yaw is None else e.yaw
                sim.add_vehicle(
                    VehicleSpec(vid, "zagi_mav", (float(q[0]), float(q[1]), MAV_ALT), float(yaw), spec.speed)
                )
                new_controller(vid)
                if vid not in all_ids:
                    all_ids.append(vid)
        states = sim.states() if (s % n_s == 0 or s % n_r == 0) else None
        if states is not None and s % n_r == 0:
            times.append(t)
            rec.append(_record({v: st.position for v, st in states.items()}, all_ids))
            trec.append(pt.copy())
            if len(states) > 1:
                P = np.array([st.position for st in states.values()])
                D = np.linalg.norm(P[:, None] - P[None], axis=-1) + np.eye(len(P)) * 1e9
                min_sep = min(min_sep, float(D.min()))
        if s == steps:
            break
        if states is not None and s % n_s == 0:
            ids = list(states)
            pos = np.array([states[v].position for v in ids])
            yaw = np.array([states[v].rpy[2] for v in ids])
            roll = np.array([states[v].rpy[0] for v in ids])
            vel = np.array([states[v].velocity for v in ids])
            va = np.array([states[v].airspeed for v in ids])
            if s % n_b == 0 or any(v not in held for v in ids):
                at = bearings_to_point(pos, yaw, np.r_[pt, MAV_ALT], sigma, rng)
                bm = bearing_matrix(pos, yaw, sigma, rng)
                for i, v in enumerate(ids):
                    hb = held.setdefault(v, HeldBearings(hold=spec.bearing_hold == "foh"))
                    obs = {"target": float(at[i]), **{ids[j]: float(bm[i, j]) for j in range(len(ids)) if j != i}}
                    hb.sample(t, float(yaw[i]), obs)
                fix.update(t, pos, yaw, at)
            if s % n_l == 0:
                vt, at_ = _target_inputs(spec, fix, t)
                a_t = np.full(len(ids), np.nan)
                a_o = np.full((len(ids), len(ids)), np.nan)
                for i, v in enumerate(ids):
                    cur = held[v].at(t, float(yaw[i]))
                    a_t[i] = cur.get("target", math.nan)
                    for j, u in enumerate(ids):
                        if j != i and u in cur:
                            a_o[i, j] = cur[u]
                omega, va_cmd = team_commands(prm, a_t, a_o, yaw, vel, va, vt, at_)
                turn = -G * np.tan(roll) / np.maximum(va, 1.0)  # coordinated-turn rate (FLU roll > 0: right turn)
                for i, v in enumerate(ids):
                    w_i = float(omega[i])
                    if spec.filter and len(ids) > 1:
                        others = [j for j in range(len(ids)) if j != i]
                        w_max = max_turn_rate(max(float(va[i]), 1.0), MAV_BANK_DEG)
                        wind_hat = vel[i, :2] - va[i] * np.array([math.cos(yaw[i]), math.sin(yaw[i])])
                        w_i, why = filter_turn_rate(
                            pos[i], vel[i], float(turn[i]), w_i, w_max, pos[others], vel[others], turn[others],
                            np.full(len(others), spec.safety_radius), cfg, wind=wind_hat,
                        )  # fmt: skip
                        counter.record(why)
                    guidance[v] = Guidance(t, w_i, prm.altitude, float(va_cmd[i]))
            for i, v in enumerate(ids):
                st = states[v]
                snap = VehicleSnapshot(
                    t, st.position, float(yaw[i]), math.atan2(vel[i, 1], vel[i, 0]), float(va[i]), st.velocity
                )
                sp = ctl[v].update(snap, guidance.get(v))
                sim.set_command(v, HeadingAltSpeedCommand(sp.yaw, sp.yaw_rate, sp.altitude, sp.airspeed))
        sim.step()
    return ScenarioResult(
        spec,
        np.array(times),
        all_ids,
        _pad(rec, len(all_ids)),
        np.array(trec),
        time.perf_counter() - t_wall,
        counter.as_dict(),
        min_sep,
    )


def evaluate(res: ScenarioResult, window: float = JUDGE_WINDOW) -> dict[str, Any]:
    """The acceptance verdict of a run on its last ``window`` s (after settling; issue 13).

    Radii and gaps about the target's true position at each sample; the team flying through the
    whole window.  Unicycle: every radius within 2 % of 2V/(pi k) and every gap within 2 deg of
    360/n; MAV: radius within 10 % and gaps within 10 % of 360/n.  ``settled_s``: from when on every
    sample (after the last event) stays within the tolerances (None: not by the end).
    """
    acc = ACCEPT[res.spec.model]
    t1 = float(res.times[-1])
    last_event = max([e.t for e in res.spec.events], default=0.0)
    m_all = res.times >= last_event + RECORD_PERIOD - 1e-9
    ok_all = np.all(np.isfinite(res.positions[m_all, :, 0]), axis=0)
    idx = np.flatnonzero(ok_all)
    n = len(idx)
    rel = res.positions[m_all][:, idx] - res.target[m_all][:, None, :]
    r = np.hypot(rel[..., 0], rel[..., 1])
    rad_err = np.max(np.abs(r / res.r_pred - 1.0), axis=1) if n else np.full(m_all.sum(), np.inf)
    if n >= 2:
        ang = np.sort(np.mod(np.arctan2(rel[..., 1], rel[..., 0]), 2.0 * math.pi), axis=1)
        gaps = np.degrees(np.diff(np.concatenate([ang, ang[:, :1] + 2.0 * math.pi], axis=1), axis=1))
        gap_err = np.max(np.abs(gaps - 360.0 / n), axis=1)
    else:
        gap_err = np.zeros(m_all.sum())
    gap_tol = acc["gap_deg"] if acc["gap_deg"] is not None else acc["gap_rel"] * 360.0 / max(n, 1)
    ok = (rad_err <= acc["radius"]) & (gap_err <= gap_tol)
    tt = res.times[m_all]
    last = tt >= t1 - window - 1e-9
    bad = np.flatnonzero(~ok)
    settled = 0.0 if bad.size == 0 else (None if bad[-1] == ok.size - 1 else float(tt[bad[-1] + 1] - tt[0]))
    return {
        "passed": bool(n >= 1 and ok[last].all()),
        "n_final": n,
        "max_radius_error_pct": float(100 * rad_err[last].max()),
        "max_gap_error_deg": float(gap_err[last].max()),
        "gap_tolerance_deg": float(gap_tol),
        "settled_s": settled,
        "wall_s": round(res.wall_s, 1),
        "interventions": res.interventions.get("interventions"),
        "min_separation_m": None if not math.isfinite(res.min_separation_m) else round(res.min_separation_m, 1),
    }


# ----------------------------------------------------------------------------- random scenarios (campaigns)
@dataclass(frozen=True)
class Ranges:
    """Ranges a campaign draws from (uniform; the whole claim space of issue 13 by default)."""

    n: tuple[int, int] = (2, 20)
    rho: tuple[float, float] = (0.5, 5.0)
    wind: tuple[float, float] = (0.0, 4.0)  # m/s, direction uniform over 360 deg
    target_speed: tuple[float, float] = (0.0, 3.0)  # m/s, straight / circle / waypoints at random
    sigma_deg: tuple[float, float] = (0.0, 0.0)
    events: bool = True  # one removal and one addition at random times


def random_scenario(seed: int, model: str = "unicycle", ranges: Ranges = Ranges(), **overrides: Any) -> ScenarioSpec:
    """Draw one scenario over ``ranges`` (reproducible from ``seed``).

    Sizing (not narrowing): the unicycle flies V = 15 m/s, k = 0.1 (R = 95.5 m); the MAV V = 15 m/s
    and R = max(100 m, the radius whose neighbour spacing 2R sin(pi/n_max) is 1.5 x (safety radius +
    margin)), so that an evenly spaced ring is not itself a separation conflict.  Events: a removal
    at ~1/4 and an addition at ~1/2 of the run, the rest to settle.  Durations: unicycle 1800 s,
    MAV 600 s (override ``duration``).
    """
    rng = np.random.default_rng(10_000 + seed)
    n = int(rng.integers(ranges.n[0], ranges.n[1] + 1))
    rho = float(rng.uniform(*ranges.rho))
    ws, wd = float(rng.uniform(*ranges.wind)), float(rng.uniform(0.0, 2.0 * math.pi))
    vs = float(rng.uniform(*ranges.target_speed))
    kind = ("constant", "circle", "waypoints")[int(rng.integers(3))] if vs > 0.0 else "static"
    hdg = float(rng.uniform(-math.pi, math.pi))
    if kind == "circle":
        target = TargetMotion("circle", vs, hdg, float(rng.choice([-1.0, 1.0]) * rng.uniform(150.0, 600.0)))
    elif kind == "waypoints":
        pts, q, h = [], np.zeros(2), hdg
        for _ in range(4):
            h += rng.uniform(-math.pi / 2, math.pi / 2)
            q = q + rng.uniform(300.0, 800.0) * np.array([math.cos(h), math.sin(h)])
            pts.append((float(q[0]), float(q[1])))
        target = TargetMotion("waypoints", vs, hdg, waypoints=tuple(pts))
    else:
        target = TargetMotion(kind, vs, hdg)
    duration = float(overrides.pop("duration", 1800.0 if model == "unicycle" else 600.0))
    events: tuple[TeamEvent, ...] = ()
    n_max = n
    if ranges.events and n >= 2:
        t_rm = float(rng.uniform(0.2, 0.3) * duration)
        t_add = float(rng.uniform(0.4, 0.5) * duration)
        events = (TeamEvent(t_rm, "remove"), TeamEvent(t_add, "add"))
    sigma = float(rng.uniform(*ranges.sigma_deg))
    kw: dict[str, Any] = {}
    if model == "mav":
        margin = PredictiveConfig().margin
        kw["R"] = max(100.0, 1.5 * (SAFETY_RADIUS + margin) / (2.0 * math.sin(math.pi / max(n_max, 2))))
    else:
        kw["k"] = UNI_K
    spec = dict(
        n=n, rho=rho, wind=(ws * math.cos(wd), ws * math.sin(wd)), target=target, events=events,
        sigma_deg=sigma, model=model, seed=seed, duration=duration, **kw,
    )  # fmt: skip
    spec.update(overrides)
    return ScenarioSpec(**spec)


def describe(spec: ScenarioSpec) -> str:
    w = math.hypot(*spec.wind)
    wd = math.degrees(math.atan2(spec.wind[1], spec.wind[0])) % 360
    ev = ",".join(f"{e.kind}@{e.t:.0f}" for e in spec.events) or "-"
    return (
        f"n={spec.n} rho={spec.rho:.2f} R={spec.r_pred:.0f} wind={w:.1f}@{wd:.0f} "
        f"target={spec.target.kind}:{spec.target.speed:.1f} events={ev}"
    )


def _target_from_args(a: argparse.Namespace) -> TargetMotion:
    if a.target == "static":
        return TargetMotion("static", start=tuple(a.target_start))
    hdg = math.radians(a.target_heading_deg)
    if a.target == "constant":
        return TargetMotion("constant", a.target_speed, hdg, start=tuple(a.target_start))
    if a.target == "circle":
        return TargetMotion("circle", a.target_speed, hdg, a.target_radius, start=tuple(a.target_start))
    pts = tuple((float(x), float(y)) for x, y in (p.split(",") for p in a.waypoints))
    return TargetMotion("waypoints", a.target_speed, hdg, start=tuple(a.target_start), waypoints=pts)


def _event_from_arg(text: str) -> TeamEvent:
    kind, _, rest = text.partition("@")
    t, _, vid = rest.partition(":")
    return TeamEvent(float(t), kind, vid)


def scenario_main(argv: Sequence[str]) -> int:
    """``bearing_circular.py run [options]``: one scenario, its verdict as JSON (and an optional figure)."""
    ap = argparse.ArgumentParser(prog="bearing_circular.py run", description="one seed-002 scenario (issue 13)")
    ap.add_argument("--model", choices=MODELS, default="unicycle")
    ap.add_argument("-n", type=int, default=5, help="team size at the start")
    ap.add_argument("--speed", type=float, default=15.0, help="V, m/s")
    g = ap.add_mutually_exclusive_group()
    g.add_argument("-k", type=float, help="law gain, 1/s (R = 2V/(pi k))")
    g.add_argument("-R", type=float, help="circle radius, m (sets k)")
    ap.add_argument("--rho", type=float, default=2.0)
    ap.add_argument("--wind", type=float, nargs=2, default=(0.0, 0.0), metavar=("EAST", "NORTH"), help="m/s")
    ap.add_argument("--target", choices=TARGET_KINDS, default="static")
    ap.add_argument("--target-speed", type=float, default=0.0, help="m/s")
    ap.add_argument("--target-heading-deg", type=float, default=0.0)
    ap.add_argument("--target-radius", type=float, default=300.0, help="m (circle; < 0 clockwise)")
    ap.add_argument("--target-start", type=float, nargs=2, default=(0.0, 0.0), metavar=("X", "Y"))
    ap.add_argument("--waypoints", nargs="*", default=[], metavar="X,Y")
    ap.add_argument("--event", action="append", default=[], metavar="KIND@T[:VID]", help="remove@300, add@600:uav9")
    ap.add_argument("--sigma-deg", type=float, default=0.0, help="bearing noise, deg")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--duration", type=float, default=1500.0, help="s")
    ap.add_argument(
        "--target-velocity",
        choices=TARGET_VELOCITY_SOURCES,
        help='default "true"; "fused" with --random (as the campaign)',
    )
    ap.add_argument("--bearing-period", type=float, default=BEARING_PERIOD)
    ap.add_argument("--bearing-hold", choices=("foh", "hold"), default="foh")
    ap.add_argument("--no-filter", action="store_true", help="MAV: separation filter off")
    ap.add_argument("--law", action="append", default=[], metavar="NAME=VALUE", help="a law parameter")
    ap.add_argument("--random", type=int, metavar="SEED", help="draw the scenario like the campaign does")
    ap.add_argument("--plot", type=Path, help="write a top view and the radii to this PNG")
    a = ap.parse_args(list(argv))
    law = tuple((k, float(v)) for k, v in (x.split("=", 1) for x in a.law))
    if a.random is not None:
        spec = random_scenario(a.random, a.model, target_velocity=a.target_velocity or "fused", filter=not a.no_filter)
    else:
        spec = ScenarioSpec(
            n=a.n, speed=a.speed, k=a.k, R=a.R, rho=a.rho, wind=tuple(a.wind), target=_target_from_args(a),
            events=tuple(_event_from_arg(e) for e in a.event), sigma_deg=a.sigma_deg, model=a.model, seed=a.seed,
            duration=a.duration, target_velocity=a.target_velocity or "true", bearing_period=a.bearing_period,
            bearing_hold=a.bearing_hold, law=law, filter=not a.no_filter,
        )  # fmt: skip
    res = run_scenario(spec)
    out = {"scenario": describe(spec), "spec": spec.to_dict(), "verdict": evaluate(res)}
    print(json.dumps(_jsonable(out), indent=2))
    if a.plot:
        plot_scenario(res, a.plot)
    return 0


def plot_scenario(res: ScenarioResult, path: Path) -> None:
    fig = _new_figure(figsize=(12, 5), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    for j in range(len(res.ids)):
        xy = res.positions[:, j]
        ok = np.isfinite(xy[:, 0])
        if ok.any():
            ax1.plot(xy[ok, 0], xy[ok, 1], lw=0.5, color=f"C{j % 10}")
            rel = xy - res.target
            ax2.plot(res.times[ok], np.hypot(rel[ok, 0], rel[ok, 1]), lw=0.6, color=f"C{j % 10}")
    ax1.plot(res.target[:, 0], res.target[:, 1], "k-", lw=1.0)
    ax1.set_aspect("equal", adjustable="datalim")
    ax1.set_title(describe(res.spec), fontsize=8)
    ax2.axhline(res.r_pred, color="k", ls="--", lw=0.8)
    ax2.set_ylim(0.0, 3.0 * res.r_pred)
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("distance to the target [m]")
    fig.savefig(path, dpi=100)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["run"]:
        return scenario_main(argv[1:])
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n", 1)[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output directory (default {DEFAULT_OUT})")
    ap.add_argument("--no-mav", action="store_true", help="skip the JSBSim runs (the unicycle part takes ~2 min)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    claims: list[Claim] = []
    info: dict[str, Any] = {}
    runs: dict[str, Any] = {}
    run_unicycle(claims, info, runs)
    if not args.no_mav:
        run_mav(claims, info, runs)
    names = [
        *plot_unicycle_n(runs, out),
        *plot_wind(runs, out),
        *plot_scaling(info, out),
        *plot_fig6(runs, out),
        *plot_noise(runs, out),
    ]
    runtime = time.perf_counter() - t0
    summary = {
        "seed": "002",
        "all_passed": all(c.passed for c in claims),
        "settings": {
            "unicycle": {"V_mps": UNI_V, "k": UNI_K, "r_pred_m": 2 * UNI_V / (math.pi * UNI_K)},
            "mav": {"V_mps": MAV_V, "r_pred_m": MAV_R, "bank_limit_deg": MAV_BANK_DEG, "altitude_m": MAV_ALT},
            "bearing_period_s": BEARING_PERIOD,
            "law_period_s": LAW_PERIOD,
            "setpoint_period_s": SETPOINT_PERIOD,
            "tolerances": {"unicycle_radius": RADIUS_TOL_UNI, "mav_radius_spacing_noise": TOL},
        },
        "claims": {c.name: {"claim": c.claim, "passed": c.passed, "metrics": _jsonable(c.metrics)} for c in claims},
        "info": _jsonable(info),
        "wind_analysis": WIND_ANALYSIS,
        "figures": names,
        "runtime_s": runtime,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    (out / "summary.md").write_text(render_markdown(claims, info, runtime, names))
    for c in claims:
        print(f"{'PASS' if c.passed else 'FAIL'}  {c.name}: {c.claim}")
    print(f"wrote {out}/summary.md, summary.json and {len(names)} figures in {runtime:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
