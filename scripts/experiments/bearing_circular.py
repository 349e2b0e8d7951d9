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

Exit code 0 when the experiments ran (whatever the verdicts).  Runtime: about
3 min for the unicycle part and 4 min for the JSBSim part on one free core.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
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
from uav_level2_formation.avoidance.separation import filter_heading_rate
from uav_level2_formation.laws.bearing_circular import (
    BearingCircularParams,
    course_relative,
    gain_for_radius,
    ground_track,
    max_turn_rate,
    team_turn_rates,
    turn_rates,
)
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


def main(argv: Sequence[str] | None = None) -> int:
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
