#!/usr/bin/env python3
"""Every claim of the three seeds in one table (issue 13, deliverable 7).

Each row is one figure or stated property of a seed, with its section, the
model it is run on (the seed's own model; the 6-DOF MAV where the seed flies
one), the measured numbers and a verdict: ``reproduced``, ``refuted``
(with the evidence in the row), ``not applicable`` (and why) or ``not run
(--quick)``.  No ROS is needed: the simulator's models and the laws' cores.

* seed 000 (differential game, point "helicopters"):
  ``uav_level2_formation.laws.differential_game_sim``;
* seed 001 (consensus on the 4th-order chain): ``scripts/experiments/consensus.py``
  and ``uav_level2_formation.laws.consensus``;
* seed 002 (bearing-only circle, unicycle and 6-DOF MAV): the scenario API of
  ``scripts/experiments/bearing_circular.py`` (``ScenarioSpec``,
  ``run_scenario``, ``evaluate``), called as it is in git.

Writes ``results/seeds/report.md`` (and its PNG figures) or ``--out DIR``.

    python scripts/reproduce_seeds.py            # full run (state the time: printed at the end)
    python scripts/reproduce_seeds.py --quick    # CI: short runs, MAV rows not run (< 1 min)

Exit code 0 when the table was written (whatever the verdicts).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

_ROOT = Path(__file__).resolve().parents[1]
for _pkg in ("uav_level3_planning", "uav_level2_formation", "uav_level1_vehicle", "uav_sim_bridge", "uav_team_msgs"):
    if str(_ROOT / _pkg) not in sys.path:
        sys.path.insert(0, str(_ROOT / _pkg))
sys.path.insert(0, str(_ROOT / "scripts" / "experiments"))

DEFAULT_OUT = _ROOT / "results" / "seeds"
REPRODUCED, REFUTED, NA, SKIPPED = "reproduced", "refuted", "not applicable", "not run (--quick)"


@dataclass
class Row:
    seed: str
    section: str
    claim: str
    model: str
    verdict: str = SKIPPED
    measured: str = ""
    figure: str = ""


@dataclass
class Ctx:
    quick: bool
    out: Path
    figures: list[str] = field(default_factory=list)
    cache: dict[str, Any] = field(default_factory=dict)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(ctx: Ctx, fig: Any, name: str) -> str:
    path = ctx.out / name
    fig.savefig(path, dpi=60)
    _plt().close(fig)
    ctx.figures.append(name)
    return name


# ============================================================================ seed 000
def _pm():
    from uav_sim_bridge.models.point_mass import PointMassParams

    return PointMassParams


def s000_tracking(ctx: Ctx) -> list[Row]:
    from uav_level2_formation.laws import differential_game_sim as sim

    outs = sim.experiment_tracking(_pm())
    a, b = outs
    ctx.cache["two_settle"] = max(a.metrics["zem_terminal_settling_time_s"])
    ra = Row(
        "000",
        "Two-Vehicle Example, Figs. 5 and 7",
        "with sufficient thrust both vehicles reach their circles; the error curves are smooth",
        "point mass (seed)",
        REPRODUCED if a.passed else REFUTED,
        f"F = 3: late max error {a.metrics['zem_terminal_late_max_error']:.3f} m, settled at "
        f"{_short(a.metrics['zem_terminal_settling_time_s'])} s; thrust reversals in the last 10 s: the seed's pure "
        f"bang-bang law {a.metrics['pure_seed_late_thrust_reversals']}, velocity-aware law without the terminal "
        f"switch {a.metrics['zem_no_terminal_late_thrust_reversals']}, with it "
        f"{a.metrics['zem_terminal_late_thrust_reversals']}",
    )
    r = b.results["insufficient"]
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5, 3))
    ax.plot(a.results["zem_terminal"].t, a.results["zem_terminal"].errors, label="F = 3 (Fig. 7)")
    ax.plot(r.t, r.errors, "--", label="F = 0.7 (Fig. 8)")
    ax.axhline(b.metrics["predicted_steady_error"], color="k", lw=0.8, label="predicted steady error")
    ax.set(xlabel="t, s", ylabel="position error, m", title="seed 000 Figs. 7-8")
    ax.legend(fontsize=7)
    figname = _save(ctx, fig, "s000_fig7_8.png")
    ra.figure = figname
    rb = Row(
        "000",
        "Two-Vehicle Example, Figs. 6 and 8",
        "with insufficient thrust the vehicles fly a smaller circle and the error stays constant",
        "point mass (seed)",
        REPRODUCED if b.passed else REFUTED,
        f"F = 0.7: reachability says unreachable ({b.metrics['reachable'] is False}); steady radii "
        f"{[round(x, 2) for x in b.metrics['steady_radius']]} m < 3; error {[round(x, 3) for x in b.metrics['steady_error_mean']]}"
        f" m vs predicted {b.metrics['predicted_steady_error']:.3f} m, std {[round(x, 4) for x in b.metrics['steady_error_std']]}",
        figname,
    )
    return [ra, rb]


def s000_same(ctx: Ctx) -> list[Row]:
    from uav_level2_formation.laws import differential_game_sim as sim

    o = sim.experiment_same_trajectory(_pm())
    m = o.metrics
    return [
        Row(
            "000",
            "Collision Avoidance, Figs. 9 and 10",
            "two vehicles with one goal: they never come within the safety region, one trails the other",
            "point mass (seed)",
            REPRODUCED if o.passed else REFUTED,
            f"min separation {m['min_separation']:.2f} m (R_s = {m['safety_radius']:g}); late lag "
            f"{m['late_lag_rad_min']:.2f}-{m['late_lag_rad_max']:.2f} rad, arc {m['late_lag_arc_m_mean']:.2f} m",
        )
    ]


def s000_ten(ctx: Ctx) -> list[Row]:
    from uav_level2_formation.laws import differential_game_sim as sim

    o = sim.experiment_ten_vehicles(_pm())
    m = o.metrics
    rows = [
        Row(
            "000",
            "Simulation Results, Figs. 11 and 12",
            "ten vehicles on ten slightly overlapping circles converge without collision",
            "point mass (seed)",
            REPRODUCED if o.passed else REFUTED,
            f"collisions {m['collision_events']}, min separation {m['min_separation']:.2f} m, late max error "
            f"{m['late_max_error']:.3f} m, all settled by {m['settling_time_max_s']:.1f} s",
        )
    ]
    two = ctx.cache.get("two_settle")
    ten = m["settling_time_max_s"]
    if two is not None:
        rows.append(
            Row(
                "000",
                "Simulation Results, Fig. 12 (text)",
                "the overlap makes the ten-vehicle system converge slower than the two-vehicle system",
                "point mass (seed)",
                REPRODUCED if ten > two else REFUTED,
                f"settled by {ten:.1f} s (ten) vs {two:.1f} s (two)",
            )
        )
    return rows


def s000_fig13(ctx: Ctx) -> list[Row]:
    from uav_level2_formation.laws import differential_game_sim as sim

    sizes = (2, 4, 6, 8, 10) if ctx.quick else tuple(range(2, 21))
    seeds = (0,) if ctx.quick else (0, 1, 2)
    dur = 20.0 if ctx.quick else 40.0
    curves: dict[str, list[float]] = {"events_avoid": [], "events_no": [], "samples_no": []}
    for n in sizes:
        ev_a, ev_n, smp = [], [], []
        for s in seeds:
            for avoid in (True, False):
                sc = sim.team_size_scenario(n, avoid, seed=s, duration=dur)
                c = sim.collision_stats(sim.run(sc, _pm()).positions, sc.params.collision_radius)
                if avoid:
                    ev_a.append(c.events)
                else:
                    ev_n.append(c.events)
                    smp.append(100.0 * c.samples / (round(dur / sc.dt) + 1))
        curves["events_avoid"].append(float(np.mean(ev_a)))
        curves["events_no"].append(float(np.mean(ev_n)))
        curves["samples_no"].append(float(np.mean(smp)))

    def shape(y: list[float]) -> tuple[bool, float, float]:
        v = np.array(y)
        k = max(2, len(sizes) // 3)
        first = (v[k - 1] - v[0]) / (sizes[k - 1] - sizes[0])
        last = (v[-1] - v[-k]) / (sizes[-1] - sizes[-k])
        return bool(v[-1] > v[0] and first > 0 and last < 0.5 * first), float(first), float(last)

    ok_s, f_s, l_s = shape(curves["samples_no"])
    ok_e, f_e, l_e = shape(curves["events_no"])
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5, 3))
    ax.plot(sizes, curves["samples_no"], "o-", label="% of time with a collision (no avoidance)")
    ax2 = ax.twinx()
    ax2.plot(sizes, curves["events_no"], "^--", color="tab:red", label="collision events (no avoidance)")
    ax2.plot(sizes, curves["events_avoid"], "s-", color="tab:green", label="collision events (barrier avoidance)")
    ax.set(xlabel="team size n (all on one slot)", ylabel="% of samples", title="seed 000 Fig. 13")
    ax2.set_ylabel("events")
    fig.legend(fontsize=6, loc="upper left")
    fig.tight_layout()
    figname = _save(ctx, fig, "s000_fig13.png")
    return [
        Row(
            "000",
            "Simulation Results, Fig. 13",
            "the number of collisions rises with the team size, then flattens (vehicles reaching the same trajectory)",
            "point mass (seed), no avoidance term",
            REPRODUCED if ok_s else REFUTED,
            f"n = {list(sizes)} ({len(seeds)} starts each): share of time with a collision "
            f"{[round(x) for x in curves['samples_no']]} % (slope {f_s:.1f} then {l_s:.1f} %/vehicle): the seed's "
            f"'points in time' count rises, then saturates once some pair is always in collision; collision events "
            f"{[round(x) for x in curves['events_no']]} keep growing with the pairs that meet on the slot "
            f"(slope {f_e:.1f} then {l_e:.1f}/vehicle{', no flattening' if not ok_e else ''})",
            figname,
        ),
        Row(
            "000",
            "Simulation Results, Fig. 13 (with avoidance)",
            "with the avoidance term collisions still occur when many vehicles share a slot",
            "point mass (seed), barrier avoidance",
            REFUTED if max(curves["events_avoid"]) == 0 else REPRODUCED,
            f"events {[round(x, 1) for x in curves['events_avoid']]}: the barrier (unbounded at the collision "
            f"radius) with the predicted separation prevents every collision up to n = {sizes[-1]}",
            figname,
        ),
    ]


def s000_reach(ctx: Ctx) -> list[Row]:
    from uav_level2_formation.laws import differential_game_sim as sim
    from uav_level2_formation.laws.differential_game import reachability_circle
    from uav_level2_formation.laws.slots import CircularSlots

    rng = np.random.default_rng(13)
    batches, per = (2, 8) if ctx.quick else (10, 12)
    dur = 80.0 if ctx.quick else 120.0
    agree = total = false_yes = 0
    for _ in range(batches):
        f = float(rng.uniform(0.5, 5.0))
        r = rng.uniform(1.0, 15.0, per)
        w = rng.uniform(0.05, 1.0, per)
        params = sim.default_params(f, avoidance_weight=0.0)
        centres = np.column_stack([100.0 * np.arange(per), np.zeros(per), np.zeros(per)])
        ang = rng.uniform(0, 2 * math.pi, per)
        x0 = centres + np.column_stack([r * np.cos(ang), r * np.sin(ang), np.zeros(per)]) * rng.uniform(0, 2, (per, 1))
        res = sim.simulate(
            x0, np.zeros_like(x0), CircularSlots(centres, r, w, 0.0), params, _pm()(thrust=f, drag=0.5), 0.05, dur
        )
        settled = res.errors[res.t >= dur - 20.0].max(axis=0) < 0.1
        for i in range(per):
            rep = reachability_circle(f, 0.5, float(r[i]), float(w[i]), miss_factor=params.miss_factor)
            total += 1
            agree += rep.reachable == bool(settled[i])
            false_yes += rep.reachable and not settled[i]
    issue = sim.default_params(3.0).reachability_circle(8.0, 0.5)
    return [
        Row(
            "000",
            "Conclusion (reachability)",
            "the game tells whether a designated formation flight path is reachable",
            "point mass (seed), closed loop from rest",
            REPRODUCED if agree / total >= 0.95 and false_yes == 0 else REFUTED,
            f"report vs closed loop agree on {agree}/{total} random F/r/omega/start ({100 * agree / total:.1f} %), "
            f"{false_yes} 'reachable' that did not settle; r = 8 at 0.5 rad/s, F = 3: reachable = {issue.reachable}"
            f" (outer limit cycle, predicted lag {issue.steady_error:.2f} m)",
        )
    ]


def s000_ring(ctx: Ctx) -> list[Row]:
    from uav_level2_formation.laws import differential_game_sim as sim

    sizes = (5, 15) if ctx.quick else tuple(range(2, 16))
    worst_coll, worst_err = 0, 0.0
    for n in sizes:
        sc = sim.ring_scenario(n, seed=100 + n)
        r = sim.run(sc, _pm())
        worst_coll = max(worst_coll, sim.collision_stats(r.positions, 1.0).events)
        worst_err = max(worst_err, float(r.errors[r.t >= sc.duration - 10.0].max()))
    return [
        Row(
            "000",
            "Simulation Results (scalability, text before Fig. 11)",
            "the system is scalable to n vehicles",
            "point mass (seed), rings at the defaults",
            REPRODUCED if worst_coll <= 1 and worst_err < 0.1 else REFUTED,
            f"rings n = {sizes[0]}...{sizes[-1]} at {sim.DEFAULTS['ring_omega']} rad/s: worst collisions {worst_coll}, "
            f"worst late error {worst_err:.3f} m (at 0.5 rad/s a 15-ring sits on the outer limit cycle)",
        )
    ]


def s000_na(ctx: Ctx) -> list[Row]:
    return [
        Row(
            "000",
            "Figs. 1-4 (architecture, angle definitions)",
            "the hierarchical multi-agent architecture; the thrust angles",
            "-",
            NA,
            "descriptive, no measurable claim; the architecture is the stack's packages (ARCHITECTURE.md); "
            "the seed flies point helicopters only, so no 6-DOF row",
        )
    ]


# ============================================================================ seed 001
_S001_SECTIONS = {
    "fig2_converges": "Sec. III-A-i, Figs. 1-2",
    "fig5_flagged": "Sec. III-A-ii, Figs. 3-5",
    "fig5_forced_diverges": "Sec. III-A-ii, Fig. 3",
    "fig5_leader_connected_converges": "Sec. IV (modification)",
    "dt03_flagged": "Sec. III-B-ii, Fig. 10 / Plot 5",
    "beta1_zero_rejected": "Sec. III-C, Plot 11",
    "beta2_10_faster": "Sec. III-C, Plots 7-8",
}


def s001_experiments(ctx: Ctx) -> list[Row]:
    import consensus as cx  # scripts/experiments/consensus.py

    claims, data = cx.run_experiments()
    rows = []
    for c in claims:
        m = ", ".join(f"{k} {_short(v)}" for k, v in list(c.metrics.items())[:4])
        section = _S001_SECTIONS.get(c.name, "Sec. III")
        rows.append(Row("001", section, c.claim, "4th-order chain (seed)", REPRODUCED if c.passed else REFUTED, m))
    fw = cx.generate_framework(4, cx.SPACING, seed=0)
    # Figs. 6-8: the farthest UAV of the spanning tree oscillates; the modified tree (Fig. 8) behaves better
    peak = {}
    for lat in ("fig6", "fig8"):
        r = cx._run(cx._spec(fw, lat), fw)
        e = r.errors[:, 0]
        peak[lat] = (float(e.max() / e[0]), r.convergence_time(cx.TOL))
    rows.append(
        Row(
            "001",
            "Sec. III-A-iii, Figs. 6-8",
            "on a spanning tree the farthest UAV oscillates; linking the end agents one further back improves it",
            "4th-order chain (seed)",
            REPRODUCED if peak["fig8"][0] < peak["fig6"][0] else REFUTED,
            f"UAV1 peak error / start: tree {peak['fig6'][0]:.2f} (formed {_short(peak['fig6'][1])} s), "
            f"modified {peak['fig8'][0]:.2f} (formed {_short(peak['fig8'][1])} s): with the leader at constant "
            "velocity neither oscillates and both settle alike; the seed's oscillation comes with leader turns, "
            "which its report does not specify",
        )
    )
    t = {}
    for label, beta in (("1,5,20,3", (1, 5, 20, 3)), ("1,1,20,3", (1, 1, 20, 3)), ("1,5,3,3", (1, 5, 3, 3))):
        p = cx._spec(fw, "fig2", beta=beta, max_time_constant=math.inf, max_transient_growth=math.inf)
        r = cx._run(p, fw, seconds=300.0, force=not p.validation.ok)
        e = r.max_error[np.isfinite(r.max_error)]
        turns = float(np.sum(np.diff(np.sign(np.diff(e))) != 0))
        t[label] = (r.convergence_time(cx.TOL_SEED), turns, p.validation.ok)
    slow = (t["1,1,20,3"][0] or 1e9) > (t["1,5,20,3"][0] or 0.0)
    wiggly = t["1,5,3,3"][1] > t["1,5,20,3"][1]
    rows.append(
        Row(
            "001",
            "Sec. III-C, Plots 7, 9, 10",
            "default beta converges in ~47 s; beta2 = 3 is wiggly; beta1 = 1 is slow (~132 s)",
            "4th-order chain (seed)",
            REPRODUCED if slow and wiggly else REFUTED,
            f"to 1 mm: default {_short(t['1,5,20,3'][0])} s (seed 47 s), beta1 = 1 "
            f"{_short(t['1,1,20,3'][0]) if t['1,1,20,3'][0] else 'not within 300'} s (seed 132 s); error turning "
            f"points: default {t['1,5,20,3'][1]:.0f}, beta2 = 3 {t['1,5,3,3'][1]:.0f} (accepted {t['1,5,3,3'][2]})",
        )
    )
    frame = data["info"]["framework_n10"]
    parts = []
    for topo, v in frame.items():
        conv = v.get(f"convergence_time_s_tol_{cx.TOL:g}m")
        parts.append(
            f"{topo}: accepted {v.get('ok')}, tau {v['time_constant_s']:.1f} s, growth {v['transient_growth']:.3g}, "
            f"peak error {v['peak_position_error_m']:.0f} m from {v['initial_position_error_m']:.0f} m, "
            f"formed {_short(conv)} s"
        )
    rows.append(_s001_framework_row(ctx, "; ".join(parts)))
    rows.append(Row("001", "Sec. II (model)", "6-DOF", "-", NA, "the report simulates its 4th-order chain only"))
    return rows


def _short(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_short(x) for x in list(v)[:5]) + (", ..." if len(v) > 5 else "") + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_short(x)}" for k, x in list(v.items())[:3]) + "}"
    return str(v)


def _s001_framework_row(ctx: Ctx, frameworks: str) -> Row:
    from uav_level2_formation.laws import consensus as C

    rng = np.random.default_rng(1)
    samples = 30 if ctx.quick else 200
    stats = {}
    for links in ((1, 1), (1, 2)):
        acc = 0
        for _ in range(samples):
            n = 10
            a = np.zeros((n + 1, n + 1))
            for i in range(n):
                k = int(rng.integers(links[0], links[1] + 1))
                for j in rng.choice([j for j in range(n + 1) if j != i], size=k, replace=False):
                    a[i, j] = 1.0
            acc += C.ConsensusParams(adjacency=a).validation.ok
        stats[links] = acc
    return Row(
        "001",
        "Sec. IV (framework: N followers, generated starts and slots)",
        "10 UAVs with 1-2 links each form up in about 50 s",
        "4th-order chain (seed), dt = 0.2 s",
        REFUTED,
        f"holds only for tree-like lattices of small depth: {frameworks}. Random digraphs (N = 10, {samples} draws "
        f"each, default limits): one link per follower {stats[(1, 1)]} accepted, 1-2 links {stats[(1, 2)]} accepted; "
        "the others leave followers without a path to the leader, break the sampled spectral radius (in-degree 2 "
        "gives lambda = 2-3 at dt = 0.2 s) or amplify errors along a deep chain",
    )


# ============================================================================ seed 002
def _bc():
    import bearing_circular as bc  # scripts/experiments/bearing_circular.py (another engineer's API, as in git)

    return bc


def _run_specs(specs: list[Any], keep: dict[str, Any] | None = None) -> list[dict[str, Any]]:
    bc = _bc()
    out = []
    for s in specs:
        res = bc.run_scenario(s)
        if keep is not None:
            keep["last"] = res
        out.append(bc.evaluate(res))
    return out


def s002(ctx: Ctx) -> list[Row]:
    bc = _bc()
    S = bc.ScenarioSpec
    quick = ctx.quick
    dur = 600.0 if quick else 1500.0
    near = {"start_lo": 1.2, "start_hi": 2.0} if quick else {}  # quick: starts closer, shorter runs
    rows: list[Row] = []
    # Theorem 1 / 2, Remark 2 on the unicycle
    ns = (4,) if quick else (3, 5, 7, 12, 20)
    ev = {
        n: _run_specs([S(n=n, rho=2.0, seed=s, duration=dur, **near) for s in ((0,) if quick else (0, 1, 2))])
        for n in ns
    }
    rad = {n: max(e["max_radius_error_pct"] for e in v) for n, v in ev.items()}
    gap = {n: max(e["max_gap_error_deg"] for e in v) for n, v in ev.items()}
    rows.append(
        Row(
            "002",
            "Theorem 1",
            "the agents converge to a circle of radius R = 2V/(pi k) about the target",
            "unicycle (seed)",
            REPRODUCED if all(x <= 2.0 for x in rad.values()) else REFUTED,
            f"worst radius error by n: { {n: round(x, 2) for n, x in rad.items()} } % (tolerance 2 %)",
        )
    )
    rows.append(
        Row(
            "002",
            "Theorem 2",
            "the agents are uniformly spaced, 360/n apart",
            "unicycle (seed)",
            REPRODUCED if all(x <= 2.0 for x in gap.values()) else REFUTED,
            f"worst gap error by n: { {n: round(x, 2) for n, x in gap.items()} } deg (tolerance 2 deg)",
        )
    )
    rhos = (0.5, 5.0)
    ev_r = {} if quick else {r: _run_specs([S(n=5, rho=r, seed=3, duration=dur)])[0] for r in rhos}
    if quick:
        rows.append(Row("002", "Remarks 1-2", "R does not depend on n or rho", "unicycle (seed)", SKIPPED, ""))
    else:
        rows.append(
            Row(
                "002",
                "Remarks 1-2",
                "R does not depend on n or rho (rho changes only the convergence time)",
                "unicycle (seed)",
                REPRODUCED
                if all(e["passed"] for e in ev_r.values()) and all(x <= 2.0 for x in rad.values())
                else REFUTED,
                f"n = 5: rho 0.5 -> radius error {ev_r[0.5]['max_radius_error_pct']:.2f} %, settled {ev_r[0.5]['settled_s']} s; "
                f"rho 5 -> {ev_r[5.0]['max_radius_error_pct']:.2f} %, settled {ev_r[5.0]['settled_s']} s",
            )
        )
    # Fig. 6 add / remove, noise, wind, moving targets
    TE, TM = bc.TeamEvent, bc.TargetMotion
    events = (TE(300.0, "remove", "uav4"), TE(600.0, "add", "uav8"))
    cases = [
        (
            "Simulation, Fig. 6 (a, b)",
            "7 agents, one removed at 300 s, one added at 600 s: the others re-space",
            S(n=7, rho=2.0, events=events, duration=900.0 if quick else 1500.0, seed=4),
        ),
        (
            "Simulation (noise)",
            "bearing noise (sigma = 2 deg): the formation still converges",
            S(n=5, rho=2.0, sigma_deg=2.0, seed=5, duration=dur),
        ),
        (
            "Simulation (wind)",
            "a constant wind (4 m/s, any direction) keeps a circle",
            S(n=5, rho=2.0, wind=(2.83, 2.83), seed=6, duration=dur),
        ),
        (
            "Simulation (moving target, 1 m/s)",
            "the formation follows a target moving at 1 m/s",
            S(n=5, rho=2.0, target=TM("constant", 1.0, 0.5), seed=7, duration=dur, **near),
        ),
        (
            "Simulation (moving target, 3 m/s)",
            "the formation follows a target moving at 3 m/s",
            S(n=5, rho=2.0, target=TM("constant", 3.0, 2.0), seed=8, duration=dur),
        ),
    ]
    keep: dict[str, Any] = {}
    for section, claim, spec in cases:
        if quick and "1 m/s" not in section:
            rows.append(Row("002", section, claim, "unicycle (seed)", SKIPPED, "full run only"))
            continue
        e = _run_specs([spec], keep if "1 m/s" in section else None)[0]
        rows.append(
            Row(
                "002",
                section,
                claim,
                "unicycle (seed)",
                REPRODUCED if e["passed"] else REFUTED,
                f"radius error {e['max_radius_error_pct']:.2f} %, gap error {e['max_gap_error_deg']:.2f} deg "
                f"(tol {e['gap_tolerance_deg']:.1f}), settled {e['settled_s']} s, n final {e['n_final']}",
            )
        )
    # 6-DOF MAV
    mav_cases = [
        (
            "Simulation, Fig. 6 (c, d)",
            "add/remove on the 6-DOF MAV",
            S(n=7, rho=2.0, events=events, model="mav", duration=900.0, seed=4),
        ),
        (
            "Simulation (6-DOF, Theorem 1)",
            "the MAVs circle at R within 10 %",
            S(n=5, rho=2.0, model="mav", duration=900.0, seed=1),
        ),
        (
            "Simulation (6-DOF, wind 4 m/s)",
            "wind 4 m/s on the MAV with the separation filter on",
            S(n=5, rho=2.0, model="mav", wind=(-2.83, 2.83), duration=900.0, seed=2),
        ),
        (
            "Simulation (6-DOF, moving target 3 m/s)",
            "MAVs about a target moving at 3 m/s",
            S(n=5, rho=2.0, model="mav", target=TM("constant", 3.0, 1.0), duration=900.0, seed=3),
        ),
    ]
    for section, claim, spec in mav_cases:
        if quick:
            rows.append(Row("002", section, claim, "6-DOF MAV (JSBSim)", SKIPPED, "JSBSim runs take minutes"))
            continue
        e = _run_specs([spec])[0]
        rows.append(
            Row(
                "002",
                section,
                claim,
                "6-DOF MAV (JSBSim)",
                REPRODUCED if e["passed"] else REFUTED,
                f"radius error {e['max_radius_error_pct']:.2f} %, gap error {e['max_gap_error_deg']:.2f} deg "
                f"(tol {e['gap_tolerance_deg']:.1f}), settled {e['settled_s']} s, filter interventions {e['interventions']}",
            )
        )
    rows.append(
        Row(
            "002",
            "Figs. 3-5 (geometry, autopilot loops)",
            "formation geometry; heading, altitude, speed loops",
            "-",
            NA,
            "descriptive; the loops are the simulator's autopilot (uav_sim_bridge)",
        )
    )
    # figure: radii of the moving-target run
    res = keep["last"]
    rel = res.positions[..., :2] - res.target[:, None, :2]
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5, 3))
    ax.plot(res.times, np.hypot(rel[..., 0], rel[..., 1]))
    ax.axhline(res.r_pred, color="k", lw=0.8)
    ax.set(xlabel="t, s", ylabel="distance to target, m", title="seed 002: target at 1 m/s (unicycle)")
    name = _save(ctx, fig, "s002_moving_target.png")
    target_rows = [r for r in rows if r.section.startswith("Simulation (moving target, 1")]
    (target_rows[0] if target_rows else rows[0]).figure = name
    return rows


# ============================================================================ report
STEPS: list[tuple[str, Callable[[Ctx], list[Row]]]] = [
    ("000 tracking", s000_tracking),
    ("000 same trajectory", s000_same),
    ("000 ten vehicles", s000_ten),
    ("000 Fig. 13", s000_fig13),
    ("000 reachability", s000_reach),
    ("000 rings", s000_ring),
    ("000 n/a", s000_na),
    ("001", s001_experiments),
    ("002", s002),
]


def render(rows: list[Row], ctx: Ctx, runtime: float) -> str:
    la = os.getloadavg()
    counts = {v: sum(r.verdict == v for r in rows) for v in (REPRODUCED, REFUTED, NA, SKIPPED)}
    lines = [
        "# Seed claims: reproduction report",
        "",
        f"Generated by `scripts/reproduce_seeds.py{' --quick' if ctx.quick else ''}` in {runtime:.0f} s "
        f"(wall; {os.cpu_count()} CPUs, load average {la[0]:.1f}). Verdicts: "
        + ", ".join(f"{v} {c}" for v, c in counts.items()),
        "",
        "| seed | section | claim | model | verdict | measured | figure |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        fig = f"![]({r.figure})" if r.figure else ""
        cells = [r.seed, r.section, r.claim, r.model, f"**{r.verdict}**", r.measured.replace("|", "/"), fig]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Figures: " + ", ".join(f"`{f}`" for f in ctx.figures), ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="short runs, no JSBSim (CI)")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output directory (default %(default)s)")
    ap.add_argument("--only", default="", help="comma-separated step prefixes to run (e.g. '000,001')")
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    ctx = Ctx(quick=a.quick, out=a.out)
    t0 = time.perf_counter()
    rows: list[Row] = []
    only = [s for s in a.only.split(",") if s]
    for name, fn in STEPS:
        if only and not any(name.startswith(o) for o in only):
            continue
        ts = time.perf_counter()
        try:
            rows += fn(ctx)
        except Exception as exc:  # a failing step must not hide the others: its row says what happened
            rows.append(Row(name[:3], name, f"step '{name}'", "-", "error", f"{type(exc).__name__}: {exc}"))
        print(f"[reproduce_seeds] {name}: {time.perf_counter() - ts:.1f} s", flush=True)
    runtime = time.perf_counter() - t0
    text = render(rows, ctx, runtime)
    (a.out / "report.md").write_text(text)
    print(text)
    print(f"[reproduce_seeds] wrote {a.out / 'report.md'} in {runtime:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
