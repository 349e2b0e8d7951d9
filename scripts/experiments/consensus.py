#!/usr/bin/env python3
"""Reproduce the experiments of seed 001 (consensus formation on the 4th-order model, ARCHITECTURE.md §6.2).

Runs the team simulation of ``uav_level2_formation.laws.consensus`` (exact
discrete chain, leader = agent N+1 flying at 1 m/s along x) and judges the
acceptance claims of the issue:

(a) the Fig. 2 lattice converges (Td = 0.2 s, beta = [1, 5, 20, 3]);
(b) the Fig. 5 lattice at dt = 0.2 s is flagged unstable by the validator,
(c) diverges when forced (in UAV1 only, as the seed describes), and
(d) converges with the leader-connected option (seed Sec. IV);
(e) beta = [1, 5, 20, 3] at dt = 0.3 s is flagged (seed Sec. III-B-ii);
(f) beta1 = 0 is rejected (seed Plot 11);
(g) beta2 = 10 converges faster than beta2 = 20 (seed Plots 7-8);

plus information: the seed's printed ``B_bar[3] = dt/2`` against the exact
``dt`` (only ``dt`` reproduces (b) and (e)), the beta variations of seed
Sec. III-C, and the N = 10 framework of seed Sec. VII with one and two links
per UAV.

Writes into ``--out`` (default ``results/experiments/consensus/``):
``summary.json`` (numbers), ``summary.md`` (report) and the figures
``fig2_fig5_trajectories.png``, ``fig5_errors.png``, ``stability_map.png``,
``beta_variations.png``, ``framework_n10.png``.

Usage::

    python scripts/experiments/consensus.py [--out DIR]

Exit code 0 when the experiments ran (whatever the verdicts).  Runtime: a
few seconds.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

_REPO_ROOT = Path(__file__).resolve().parents[2]
_PACKAGE_ROOTS = ("uav_level2_formation", "uav_sim_bridge")


def _add_source_roots() -> None:
    """Make the project packages importable from a source checkout (installed ones win)."""
    for pkg in _PACKAGE_ROOTS:
        root = str(_REPO_ROOT / pkg)
        if (_REPO_ROOT / pkg).is_dir() and root not in sys.path:
            sys.path.append(root)


_add_source_roots()

from uav_level2_formation.laws.consensus import (
    DEFAULT_BETA,
    ConsensusParams,
    Framework,
    SimulationResult,
    ValidationResult,
    continuous_max_real_part,
    generate_framework,
    max_stable_dt,
    sampled_spectral_radius,
    seed_lattice,
    simulate,
    stable_lambda_interval,
    validate_spec,
)

DEFAULT_OUT = _REPO_ROOT / "results" / "experiments" / "consensus"
SPACING = 5.0  # m, slot spacing of the generated V (not in the seed)
LEADER_SPEED = 1.0  # m/s along +x
TOL = 0.1  # m, "in formation" for the convergence time
TOL_SEED = 0.001  # the seed's convergence accuracy (Sec. III-B-i)
SECONDS = 200.0


@dataclass
class Claim:
    name: str
    claim: str
    passed: bool
    metrics: dict[str, Any] = field(default_factory=dict)


# ----------------------------------------------------------------------------- scenarios
def _x0(fw: Framework) -> np.ndarray:
    x0 = fw.initial_state()
    x0[-1, 0, 1] = LEADER_SPEED
    return x0


def _spec(fw: Framework, lattice: str | None = None, **kw: Any) -> ConsensusParams:
    a = fw.adjacency if lattice is None else seed_lattice(lattice)
    return ConsensusParams(a, offsets=fw.offsets, **kw)


def _run(p: ConsensusParams, fw: Framework, seconds: float = SECONDS, force: bool = False) -> SimulationResult:
    return simulate(p, _x0(fw), int(round(seconds / p.dt)), force=force)


def _lam_list(v: ValidationResult) -> list[Any]:
    out: list[Any] = []
    for lam in v.eigenvalues:
        out.append(round(float(lam.real), 6) if abs(lam.imag) < 1e-9 else [float(lam.real), float(lam.imag)])
    return out


def _validation_metrics(v: ValidationResult) -> dict[str, Any]:
    return {
        "ok": v.ok,
        "eigenvalues": _lam_list(v),
        "spectral_radii": [round(float(r), 6) for r in v.spectral_radii],
        "lambda_min": v.lambda_min,
        "lambda_bound": v.lambda_bound,
        "failures": [
            {"condition": f.condition, "value": f.value, "bound": f.bound, "margin": f.margin, "message": f.message}
            for f in v.failures
        ],
    }


def _conv(r: SimulationResult) -> dict[str, Any]:
    return {
        f"convergence_time_s_tol_{TOL:g}m": r.convergence_time(TOL),
        f"convergence_time_s_tol_{TOL_SEED:g}m": r.convergence_time(TOL_SEED),
        "initial_max_error_m": float(r.max_error[0]),
        "final_max_error_m": float(r.max_error[-1]),
        "peak_max_error_m": float(np.nanmax(r.max_error)),
        "diverged": r.diverged,
    }


def run_experiments() -> tuple[list[Claim], dict[str, Any]]:
    fw = generate_framework(4, SPACING, seed=0)  # its adjacency is the Fig. 2 lattice
    claims: list[Claim] = []
    runs: dict[str, Any] = {"framework": fw}

    # (a) Fig. 2 converges
    p2 = _spec(fw, "fig2")
    r2 = _run(p2, fw)
    runs["fig2"] = r2
    m = {**_validation_metrics(p2.validation), **_conv(r2)}
    claims.append(
        Claim(
            "fig2_converges",
            "Fig. 2 lattice, dt = 0.2 s, beta = [1,5,20,3]: accepted and converges",
            p2.validation.ok and not r2.diverged and r2.convergence_time(TOL) is not None,
            m,
        )
    )

    # (b) Fig. 5 flagged
    p5 = _spec(fw, "fig5")
    v5 = p5.validation
    worst = complex(v5.eigenvalues[int(np.argmax(v5.spectral_radii))])
    lo, hi = stable_lambda_interval(DEFAULT_BETA, p5.dt)
    m = {
        **_validation_metrics(v5),
        "worst_lambda": worst.real,
        "max_stable_dt_for_worst_lambda_s": max_stable_dt(DEFAULT_BETA, worst),
        "stable_real_lambda_interval_at_dt": [lo, hi],
    }
    only_sampled = [f.condition for f in v5.failures] == ["sampled_spectral_radius"]
    claims.append(
        Claim(
            "fig5_flagged",
            "Fig. 5 lattice at dt = 0.2 s is flagged unstable (sampled loop, lambda = 4)",
            (not v5.ok) and only_sampled,
            m,
        )
    )

    # (c) Fig. 5 forced diverges
    r5 = _run(p5, fw, seconds=60.0, force=True)
    runs["fig5_forced"] = r5
    e = r5.errors
    k = np.arange(100, 200)
    growth = float(np.exp(np.polyfit(k, np.log(e[k, 0]), 1)[0]))
    above = np.flatnonzero(e[:, 0] > 1e3)
    m = {
        "diverged": r5.diverged,
        "uav1_growth_per_step": growth,
        "predicted_spectral_radius": float(v5.spectral_radii.max()),
        "uav1_error_above_1km_at_s": float(r5.t[above[0]]) if above.size else None,
        "final_errors_uav2_4_m": [float(x) for x in e[-1, 1:]],
    }
    claims.append(
        Claim(
            "fig5_forced_diverges",
            "Fig. 5 forced: UAV1 diverges (growth per step = spectral radius), UAV2-4 keep converging",
            r5.diverged and bool(np.all(e[-1, 1:] < 0.5)) and abs(growth / m["predicted_spectral_radius"] - 1) < 0.02,
            m,
        )
    )

    # (d) Fig. 5 + leader-connected option converges
    p5o = _spec(fw, "fig5", leader_connected_option=True)
    r5o = _run(p5o, fw)
    runs["fig5_option"] = r5o
    m = {**_validation_metrics(p5o.validation), **_conv(r5o)}
    claims.append(
        Claim(
            "fig5_leader_connected_converges",
            "Fig. 5 with the leader-connected option (seed Sec. IV): accepted and converges",
            p5o.validation.ok and not r5o.diverged and r5o.convergence_time(TOL) is not None,
            m,
        )
    )

    # (e) dt = 0.3 flagged
    p3 = _spec(fw, "fig2", dt=0.3)
    r3 = _run(p3, fw, force=True)
    runs["dt03_forced"] = r3
    lo3, _ = stable_lambda_interval(DEFAULT_BETA, 0.3)
    m = {
        **_validation_metrics(p3.validation),
        "max_stable_dt_lambda_1_s": max_stable_dt(DEFAULT_BETA, 1.0),
        "any_real_lambda_stable_at_dt_0.3": math.isfinite(lo3),
        "forced": _conv(r3),
    }
    claims.append(
        Claim(
            "dt03_flagged",
            "beta = [1,5,20,3] at dt = 0.3 s is flagged (and diverges when forced)",
            (not p3.validation.ok) and r3.diverged,
            m,
        )
    )

    # (f) beta1 = 0 rejected
    pb = _spec(fw, "fig2", beta=(1.0, 0.0, 20.0, 3.0))
    rb = _run(pb, fw, force=True)
    runs["beta1_zero_forced"] = rb
    names = {f.condition for f in pb.validation.failures}
    m = {**_validation_metrics(pb.validation), "forced": _conv(rb)}
    claims.append(
        Claim(
            "beta1_zero_rejected",
            "beta1 = 0 is rejected (beta1 > 0 and Routh-Hurwitz fail; forced: never converges)",
            {"beta1_positive", "rh_lambda_seed"} <= names and rb.convergence_time(TOL) is None,
            m,
        )
    )

    # (g) beta2 = 10 faster than 20
    variants = {
        "beta2_20": (1.0, 5.0, 20.0, 3.0),
        "beta2_10": (1.0, 5.0, 10.0, 3.0),
        "beta2_3": (1.0, 5.0, 3.0, 3.0),
        "beta1_1": (1.0, 1.0, 20.0, 3.0),
    }
    var_runs = {}
    var_metrics = {}
    for key, beta in variants.items():
        p = _spec(fw, "fig2", beta=beta)
        r = _run(p, fw, seconds=300.0)
        var_runs[key] = r
        rho = float(p.validation.spectral_radii.max())
        var_metrics[key] = {
            "beta": list(beta),
            "ok": p.validation.ok,
            "spectral_radius": rho,
            "decay_time_constant_s": -p.dt / math.log(rho) if rho < 1 else None,
            "dominant_continuous_pole_real": float(continuous_max_real_part(beta, 1.0)),
            "lambda_bound": p.validation.lambda_bound,
            **_conv(r),
        }
    runs["variants"] = var_runs
    t10 = var_metrics["beta2_10"][f"convergence_time_s_tol_{TOL:g}m"]
    t20 = var_metrics["beta2_20"][f"convergence_time_s_tol_{TOL:g}m"]
    s10 = var_metrics["beta2_10"][f"convergence_time_s_tol_{TOL_SEED:g}m"]
    s20 = var_metrics["beta2_20"][f"convergence_time_s_tol_{TOL_SEED:g}m"]
    claims.append(
        Claim(
            "beta2_10_faster",
            "beta2 = 10 converges faster than beta2 = 20 (seed: ~36 s vs 47 s)",
            None not in (t10, t20, s10, s20) and t10 < t20 and s10 < s20,
            {"beta2_10": var_metrics["beta2_10"], "beta2_20": var_metrics["beta2_20"]},
        )
    )

    # info: B_bar convention
    conv = {}
    for label, p in (
        ("fig2_dt0.2", _spec(fw, "fig2")),
        ("fig5_dt0.2", _spec(fw, "fig5")),
        ("fig5_option_dt0.2", _spec(fw, "fig5", leader_connected_option=True)),
        ("fig2_dt0.3", _spec(fw, "fig2", dt=0.3)),
    ):
        conv[label] = {}
        for c in ("zoh", "report"):
            v = validate_spec(p.with_changes(b_convention=c))
            conv[label][c] = {"ok": v.ok, "max_spectral_radius": float(v.spectral_radii.max())}
    seed_says = {"fig2_dt0.2": True, "fig5_dt0.2": False, "fig5_option_dt0.2": True, "fig2_dt0.3": False}

    # info: N = 10 framework
    frame = {}
    frame_runs = {}
    for topo in ("wedge", "chain", "chain2"):
        f10 = generate_framework(10, SPACING, seed=1, topology=topo)
        p = f10.params()
        verdict = p.validation
        # run even a refused spec (the single chain fails the transient-growth limit) to show why
        r = _run(p, f10, seconds=300.0, force=not verdict.ok)
        frame_runs[topo] = (f10, r)
        e = r.errors.max(axis=1)
        frame[topo] = {
            **_validation_metrics(verdict),
            "validator_message": verdict.message(),
            "time_constant_s": verdict.time_constant,
            "transient_growth": verdict.transient_growth,
            "peak_position_error_m": float(np.nanmax(e)),
            "initial_position_error_m": float(e[0]),
            "links_per_uav": sorted({int(x) for x in (f10.adjacency[:-1] > 0).sum(axis=1)}),
            **_conv(r),
        }
    runs["framework_n10"] = frame_runs

    info = {
        "b_convention": {"seed_outcome_stable": seed_says, "validator": conv},
        "beta_variations": var_metrics,
        "framework_n10": frame,
    }
    return claims, {"runs": runs, "info": info}


# ----------------------------------------------------------------------------- figures
def _new_figure(**kwargs: Any) -> Any:
    """A matplotlib Figure on the Agg canvas (no pyplot, no global figure state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def _tracks(
    ax: Any, r: SimulationResult, title: str, t_max: float | None = None, cut: dict[int, float] | None = None
) -> None:
    """Top view of a run; ``cut`` = {agent index: time} ends that agent's track early."""
    n = r.X.shape[1] - 1
    idx = np.ones(r.t.shape, dtype=bool) if t_max is None else r.t <= t_max
    ids = r.params.agent_ids
    for i in range(n + 1):
        keep = idx & (r.t <= (cut or {}).get(i, math.inf))
        xy = r.X[keep, i, :, 0]
        style = {"color": "k", "lw": 1.5, "ls": "--"} if i == n else {"color": f"C{i % 10}", "lw": 0.9}
        ax.plot(xy[:, 0], xy[:, 1], label=("leader " if i == n else "") + ids[i], **style)
        ax.plot(*xy[0], marker="D", ms=5, mfc="none", mec=style["color"], ls="none")
        ax.plot(*xy[-1], marker="*", ms=10, color=style["color"], ls="none")
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")


def plot_trajectories(runs: dict[str, Any], path: Path) -> None:
    fig = _new_figure(figsize=(13, 5), layout="constrained")
    axs = fig.subplots(1, 3)
    _tracks(axs[0], runs["fig2"], "Fig. 2 lattice, dt 0.2 s, beta [1,5,20,3]", t_max=100.0)
    r5 = runs["fig5_forced"]
    left = np.flatnonzero(r5.errors[:, 0] > 60.0)
    t_out = float(r5.t[left[0]]) if left.size else math.nan
    title = f"Fig. 5 lattice forced: UAV1 (track cut) leaves at t = {t_out:.1f} s, others first 60 s"
    _tracks(axs[1], r5, title, cut={0: t_out})
    _tracks(axs[2], runs["fig5_option"], "Fig. 5 + leader-connected option", t_max=100.0)
    fig.savefig(path, dpi=110)


def plot_fig5_errors(runs: dict[str, Any], path: Path) -> None:
    fig = _new_figure(figsize=(12, 4.2), layout="constrained")
    axs = fig.subplots(1, 3)
    for ax, key, title in (
        (axs[0], "fig2", "Fig. 2, dt 0.2 s"),
        (axs[1], "fig5_forced", "Fig. 5 forced, dt 0.2 s"),
        (axs[2], "fig5_option", "Fig. 5 + leader-connected option"),
    ):
        r = runs[key]
        for i in range(r.errors.shape[1]):
            ax.semilogy(r.t, np.maximum(r.errors[:, i], 1e-12), lw=1.0, label=r.params.agent_ids[i])
        ax.axhline(TOL, color="k", ls=":", lw=0.8)
        if key == "fig5_forced":
            ax.set_ylim(1e-4, 1e6)  # UAV1 grows x1.88 per step, off the top within seconds
            title += " (UAV1 off the top)"
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("slot error [m]")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.savefig(path, dpi=110)


def plot_stability_map(path: Path) -> None:
    lam = np.geomspace(0.05, 20.0, 220)
    dts = np.linspace(0.02, 0.4, 190)
    fig = _new_figure(figsize=(11, 4.5), layout="constrained")
    axs = fig.subplots(1, 2)
    for ax, conv, title in ((axs[0], "zoh", "exact ZOH B[3] = dt (used)"), (axs[1], "report", "seed's printed dt/2")):
        rho = np.array([sampled_spectral_radius(DEFAULT_BETA, lam, dt, conv) for dt in dts])
        cs = ax.pcolormesh(lam, dts, np.clip(rho, 0.9, 1.1), cmap="RdBu_r", vmin=0.9, vmax=1.1, shading="auto")
        ax.contour(lam, dts, rho, levels=[1.0], colors="k", linewidths=1.2)
        ax.set_xscale("log")
        for (lx, dy), lab in (((1.0, 0.2), "Fig. 2"), ((4.0, 0.2), "Fig. 5"), ((1.0, 0.3), "dt 0.3")):
            ax.plot(lx, dy, "k^", ms=7)
            ax.annotate(lab, (lx, dy), textcoords="offset points", xytext=(5, 5), fontsize=8)
        ax.set_xlabel("eigenvalue lambda of H")
        ax.set_ylabel("dt [s]")
        ax.set_title(f"spectral radius of A - lambda B beta^T, beta [1,5,20,3]\n{title}", fontsize=9)
        fig.colorbar(cs, ax=ax, label="rho (clipped to [0.9, 1.1])")
    fig.savefig(path, dpi=110)


def plot_beta_variations(runs: dict[str, Any], path: Path) -> None:
    fig = _new_figure(figsize=(7.5, 4.5), layout="constrained")
    ax = fig.add_subplot()
    for key, r in runs["variants"].items():
        ax.semilogy(r.t, np.maximum(r.max_error, 1e-12), lw=1.1, label=f"{key} beta={list(r.params.beta)}")
    r = runs["beta1_zero_forced"]
    ax.semilogy(r.t, r.max_error, lw=1.1, ls="--", label="beta1=0 (forced)")
    ax.axhline(TOL, color="k", ls=":", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("max slot error [m]")
    ax.set_title("Fig. 2 lattice, dt 0.2 s: beta variations (seed Sec. III-C)", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.savefig(path, dpi=110)


def plot_framework(runs: dict[str, Any], path: Path) -> None:
    fig = _new_figure(figsize=(12, 4.8), layout="constrained")
    axs = fig.subplots(1, 2)
    _f10, r = runs["framework_n10"]["wedge"]
    _tracks(axs[0], r, "N = 10 framework, wedge (1 link per UAV)", t_max=120.0)
    axs[0].get_legend().remove()
    for topo, (_f, rr) in runs["framework_n10"].items():
        axs[1].semilogy(rr.t, np.maximum(rr.max_error, 1e-12), lw=1.1, label=topo)
    axs[1].axhline(TOL, color="k", ls=":", lw=0.8)
    axs[1].set_xlabel("t [s]")
    axs[1].set_ylabel("max slot error [m]")
    axs[1].set_title("N = 10: wedge / chain (1 link) / chain2 (2 links)", fontsize=9)
    axs[1].grid(alpha=0.3, which="both")
    axs[1].legend(fontsize=8)
    fig.savefig(path, dpi=110)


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


def _fmt(v: Any) -> str:
    if v is None:
        return "never"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def render_markdown(claims: list[Claim], info: dict[str, Any], runtime_s: float, figures: Sequence[str]) -> str:
    t_key, s_key = f"convergence_time_s_tol_{TOL:g}m", f"convergence_time_s_tol_{TOL_SEED:g}m"
    lines = [
        "# Seed 001: consensus formation on the 4th-order model",
        "",
        "Exact discrete chain (B_bar[3] = dt, zero-order hold), followers listen per the seed's lattices, leader",
        f"(agent N+1) at {LEADER_SPEED:g} m/s along x, V-shaped slots with {SPACING:g} m spacing and generated starts",
        f"(`generate_framework(4, {SPACING:g}, seed=0)`, whose adjacency is the Fig. 2 lattice). Convergence time:",
        f"first time after which every follower stays within {TOL:g} m (and {TOL_SEED:g} m, the seed's accuracy) of",
        "its slot.",
        "",
        "## Acceptance claims",
        "",
        "| claim | verdict | key numbers |",
        "|---|---|---|",
    ]
    for c in claims:
        m = c.metrics
        if c.name in ("fig2_converges", "fig5_leader_connected_converges"):
            key = (
                f"lambda = {m['eigenvalues']}, rho = {m['spectral_radii'][0]:.4f}; "
                f"t_conv = {_fmt(m[t_key])} s ({TOL:g} m), {_fmt(m[s_key])} s ({TOL_SEED:g} m)"
            )
        elif c.name == "fig5_flagged":
            f = m["failures"][0]
            key = (
                f"lambda = {m['eigenvalues']}; {f['condition']}: rho = {f['value']:.4f} vs bound 1 at lambda = 4; "
                f"needs dt < {m['max_stable_dt_for_worst_lambda_s']:.4f} s; stable lambda at 0.2 s: "
                f"({m['stable_real_lambda_interval_at_dt'][0]:.3f}, {m['stable_real_lambda_interval_at_dt'][1]:.3f})"
            )
        elif c.name == "fig5_forced_diverges":
            key = (
                f"UAV1 error x{m['uav1_growth_per_step']:.4f}/step (predicted {m['predicted_spectral_radius']:.4f}), "
                f"> 1 km at {_fmt(m['uav1_error_above_1km_at_s'])} s; UAV2-4 final errors "
                f"{', '.join(f'{x:.2g}' for x in m['final_errors_uav2_4_m'])} m"
            )
        elif c.name == "dt03_flagged":
            f = m["failures"][0]
            key = (
                f"{f['condition']}: rho = {f['value']:.4f} vs bound 1 (lambda = 1 needs dt < "
                f"{m['max_stable_dt_lambda_1_s']:.4f} s); forced: final error {m['forced']['final_max_error_m']:.3g} m"
            )
        elif c.name == "beta1_zero_rejected":
            key = "; ".join(
                f"{f['condition']} (value {_fmt(f['value'])}, bound {_fmt(f['bound'])})" for f in m["failures"]
            )
            key += (
                f"; forced: error {m['forced']['initial_max_error_m']:.3g} -> {m['forced']['final_max_error_m']:.3g} m"
            )
        elif c.name == "beta2_10_faster":
            a, b = m["beta2_10"], m["beta2_20"]
            key = (
                f"beta2=10: rho {a['spectral_radius']:.4f}, t_conv {_fmt(a[t_key])} / {_fmt(a[s_key])} s; "
                f"beta2=20: rho {b['spectral_radius']:.4f}, t_conv {_fmt(b[t_key])} / {_fmt(b[s_key])} s"
            )
        else:
            key = ""
        lines.append(f"| {c.claim} | {'PASS' if c.passed else 'FAIL'} | {key} |")
    lines += ["", "Validator messages of the rejected specs:", ""]
    for c in claims:
        for f in c.metrics.get("failures", []):
            lines.append(f"- `{c.name}`: {f['message']}")
    bc = info["b_convention"]
    lines += [
        "",
        "## B_bar[3]: exact dt against the seed's printed dt/2",
        "",
        "| case | seed outcome | dt (ZOH): ok / max rho | dt/2 (printed): ok / max rho |",
        "|---|---|---|---|",
    ]
    for case, row in bc["validator"].items():
        seed = "converges" if bc["seed_outcome_stable"][case] else "fails"
        z, r = row["zoh"], row["report"]
        lines.append(
            f"| {case} | {seed} | {z['ok']} / {z['max_spectral_radius']:.4f} | {r['ok']} / {r['max_spectral_radius']:.4f} |"
        )
    lines += [
        "",
        "Only the exact ZOH value reproduces the seed's failures (Fig. 5 erratic at Td = 0.2 s, no convergence at",
        "dt = 0.3 s); with dt/2 all four cases would be stable.",
        "",
        "## beta variations (seed Sec. III-C, Fig. 2 lattice, dt = 0.2 s)",
        "",
        f"| variant | beta | rho | decay tau [s] | t_conv {TOL:g} m | t_conv {TOL_SEED:g} m | peak error [m] |",
        "|---|---|---|---|---|---|---|",
    ]
    for key, v in info["beta_variations"].items():
        lines.append(
            f"| {key} | {v['beta']} | {v['spectral_radius']:.4f} | {_fmt(v['decay_time_constant_s'])} | "
            f"{_fmt(v[t_key])} | {_fmt(v[s_key])} | {v['peak_max_error_m']:.3g} |"
        )
    lines += [
        "",
        "Seed: beta2 = 20 -> 47 s, beta2 = 10 -> ~36 s, beta2 = 3 wiggly, beta1 = 1 -> 132 s (slower).",
        "",
        "## N = 10 framework (seed Sec. VII; seed: converges in ~50 s with 1 or 2 links per UAV)",
        "",
        f"| topology | links per UAV | eigenvalues | max rho | t_conv {TOL:g} m | peak error [m] |",
        "|---|---|---|---|---|---|",
    ]
    for topo, v in info["framework_n10"].items():
        lam = sorted({x if isinstance(x, float) else tuple(x) for x in v["eigenvalues"]})
        lines.append(
            f"| {topo} | {v['links_per_uav']} | {lam} | {max(v['spectral_radii']):.4f} | {_fmt(v[t_key])} | "
            f"{v['peak_max_error_m']:.4g} |"
        )
    lines += [
        "",
        "The spectral radius does not bound transients: the 10-long directed chain (one Jordan block of H) is",
        "accepted and converges, but its far end first swings far out (peak error column) -- the seed's",
        "'farthest UAV oscillates' (Sec. III-A-iii).",
        "",
        "## Figures",
        "",
    ]
    lines += [f"![{f}]({f})" for f in figures]
    lines += ["", f"Runtime: {runtime_s:.1f} s.", ""]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n", 1)[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output directory (default {DEFAULT_OUT})")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    claims, data = run_experiments()
    runs = data["runs"]
    figures = {
        "fig2_fig5_trajectories.png": plot_trajectories,
        "fig5_errors.png": plot_fig5_errors,
        "beta_variations.png": plot_beta_variations,
        "framework_n10.png": plot_framework,
    }
    for name, fn in figures.items():
        fn(runs, out / name)
    plot_stability_map(out / "stability_map.png")
    names = [*figures, "stability_map.png"]
    runtime = time.perf_counter() - t0
    summary = {
        "seed": "001",
        "all_passed": all(c.passed for c in claims),
        "settings": {
            "beta_default": list(DEFAULT_BETA),
            "spacing_m": SPACING,
            "leader_speed_mps": LEADER_SPEED,
            "tol_m": TOL,
            "tol_seed": TOL_SEED,
            "b_convention": "zoh",
        },
        "claims": {c.name: {"claim": c.claim, "passed": c.passed, "metrics": _jsonable(c.metrics)} for c in claims},
        "info": _jsonable(data["info"]),
        "figures": names,
        "runtime_s": runtime,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    (out / "summary.md").write_text(render_markdown(claims, data["info"], runtime, names))
    for c in claims:
        print(f"{'PASS' if c.passed else 'FAIL'}  {c.name}: {c.claim}")
    print(f"wrote {out}/summary.md, summary.json and {len(names)} figures in {runtime:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
