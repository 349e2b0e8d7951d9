#!/usr/bin/env python3
"""Reproduce the experiments of seed 000 (differential-game formation, ARCHITECTURE.md §6.1).

Runs, on the point-mass model (``uav_sim_bridge.models.point_mass``), the
scenarios of ``uav_level2_formation.laws.differential_game_sim`` and judges
the acceptance claims:

(i)   two vehicles on radius-3 circles: with sufficient thrust the tracking
      error settles below 0.1 m; with insufficient thrust the slot is
      unreachable and the error stays constant on a smaller circle (seed Figs. 5-8);
(ii)  two vehicles on one slot: the separation never drops below the safety
      radius of 2, the second trails the first (Figs. 9-10);
(iii) ten vehicles on radius-6 circles: no collision (distance <= 1), settled
      by the end (Figs. 11-12);
(iv)  collisions vs team size 2..20, all on one slot, with and without the
      avoidance term (Fig. 13).

Writes into ``--out`` (default ``results/experiments/differential_game/``):
``summary.json`` (numbers), ``summary.md`` (report) and the figures
``fig05_08_two_vehicles.png``, ``fig09_10_same_trajectory.png``,
``fig11_12_ten_vehicles.png``, ``fig13_collisions_vs_team_size.png``.

Usage::

    python scripts/experiments/differential_game.py [--out DIR]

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

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from uav_level2_formation.laws.differential_game_sim import (
    DEFAULTS,
    SETTLE_TOL,
    TEN_CENTERS,
    TWO_CENTERS,
    ExperimentOutcome,
    SimResult,
    experiment_same_trajectory,
    experiment_team_size,
    experiment_ten_vehicles,
    experiment_tracking,
)
from uav_sim_bridge.models.point_mass import PointMassParams

DEFAULT_OUT = _REPO_ROOT / "results" / "experiments" / "differential_game"


def _circle(center: Sequence[float], radius: float, n: int = 200) -> np.ndarray:
    a = np.linspace(0.0, 2.0 * math.pi, n)
    return np.stack([center[0] + radius * np.cos(a), center[1] + radius * np.sin(a), np.full(n, center[2])], axis=-1)


def _paths_3d(ax: Any, r: SimResult, circles: Sequence[tuple[Sequence[float], float]], title: str) -> None:
    for c, rad in circles:
        p = _circle(c, rad)
        ax.plot(p[:, 0], p[:, 1], p[:, 2], "k--", lw=0.7)
    for j in range(r.positions.shape[1]):
        ax.plot(r.positions[:, j, 0], r.positions[:, j, 1], r.positions[:, j, 2], lw=1.0)
        ax.scatter(*r.positions[0, j], marker="o", s=12)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")
    ax.set_title(title, fontsize=9)


def plot_two_vehicles(tracking: list[ExperimentOutcome], path: Path) -> None:
    """Figs. 5-8: trajectories and errors, sufficient / insufficient thrust."""
    suf, ins = tracking
    fig = plt.figure(figsize=(12, 8))
    circles = [(TWO_CENTERS[0], 3.0), (TWO_CENTERS[1], 3.0)]
    _paths_3d(fig.add_subplot(2, 2, 1, projection="3d"), suf.results["zem_terminal"], circles, "Fig. 5: sufficient F")
    _paths_3d(fig.add_subplot(2, 2, 2, projection="3d"), ins.results["insufficient"], circles, "Fig. 6: insufficient F")
    ax = fig.add_subplot(2, 2, 3)
    styles = {"zem_terminal": "-", "zem_no_terminal": ":", "pure_seed": "--"}
    for label, r in suf.results.items():
        for j in range(r.errors.shape[1]):
            ax.semilogy(r.t, np.maximum(r.errors[:, j], 1e-4), styles[label], lw=0.9, label=f"{label} #{j}")
    ax.axhline(SETTLE_TOL, color="k", lw=0.6)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|x - x_d|")
    ax.set_title("Fig. 7: position error, sufficient F", fontsize=9)
    ax.legend(fontsize=6)
    ax = fig.add_subplot(2, 2, 4)
    r = ins.results["insufficient"]
    for j in range(r.errors.shape[1]):
        ax.plot(r.t, r.errors[:, j], lw=0.9, label=f"vehicle {j}")
    ax.axhline(float(ins.metrics["predicted_steady_error"]), color="k", ls="--", lw=0.7, label="predicted")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|x - x_d|")
    ax.set_title("Fig. 8: position error, insufficient F", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_same_trajectory(o: ExperimentOutcome, path: Path) -> None:
    """Figs. 9-10: two vehicles on one slot."""
    r = o.results["same_trajectory"]
    fig = plt.figure(figsize=(12, 4))
    _paths_3d(fig.add_subplot(1, 3, 1, projection="3d"), r, [((0.0, 0.0, 0.0), 3.0)], "Fig. 9: one slot for two")
    ax = fig.add_subplot(1, 3, 2)
    for j in range(r.errors.shape[1]):
        ax.plot(r.t, r.errors[:, j], lw=0.9, label=f"vehicle {j}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|x - x_d|")
    ax.set_title("Fig. 10: position error", fontsize=9)
    ax.legend(fontsize=7)
    ax = fig.add_subplot(1, 3, 3)
    ax.plot(r.t, r.min_separation, lw=0.9)
    ax.axhline(float(o.metrics["safety_radius"]), color="r", lw=0.7, label="safety radius")
    ax.set_ylim(0.0, None)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("separation")
    ax.set_title("separation", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_ten_vehicles(o: ExperimentOutcome, path: Path) -> None:
    """Figs. 11-12: ten vehicles."""
    r = o.results["ten_vehicles"]
    fig = plt.figure(figsize=(12, 4))
    ax = fig.add_subplot(1, 3, 1)
    for c in TEN_CENTERS:
        p = _circle(c, 6.0)
        ax.plot(p[:, 0], p[:, 1], "k--", lw=0.6)
    for j in range(r.positions.shape[1]):
        ax.plot(r.positions[:, j, 0], r.positions[:, j, 1], lw=0.8)
        ax.plot(*r.positions[0, j, :2], "o", ms=3)
    ax.set_aspect("equal")
    ax.set_title("Fig. 11: ten vehicles (x-y)", fontsize=9)
    ax = fig.add_subplot(1, 3, 2)
    for j in range(r.errors.shape[1]):
        ax.semilogy(r.t, np.maximum(r.errors[:, j], 1e-4), lw=0.8)
    ax.axhline(SETTLE_TOL, color="k", lw=0.6)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|x - x_d|")
    ax.set_title("Fig. 12: convergence", fontsize=9)
    ax = fig.add_subplot(1, 3, 3)
    ax.plot(r.t, r.min_separation, lw=0.9)
    ax.axhline(float(o.metrics["collision_radius"]), color="r", lw=0.7, label="collision")
    ax.axhline(2.0, color="orange", lw=0.7, label="safety radius")
    ax.set_ylim(0.0, 6.0)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("min separation")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_team_size(o: ExperimentOutcome, path: Path) -> None:
    """Fig. 13: collisions vs team size."""
    m = o.metrics
    n = m["n"]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    for tag, style in (("no_avoid", "o-"), ("avoid", "s-")):
        label = "with avoidance" if tag == "avoid" else "without avoidance"
        axes[0].plot(n, m[f"events_{tag}"], style, ms=3, label=label)
        axes[1].plot(n, m[f"samples_{tag}"], style, ms=3, label=label)
        axes[2].plot(n, m[f"min_distance_{tag}"], style, ms=3, label=label)
    axes[0].set_title("Fig. 13: collision events (pair enters d <= 1)", fontsize=9)
    axes[1].set_title(f"samples with a collision (dt = {DEFAULTS['dt']:g} s)", fontsize=9)
    axes[2].set_title("minimum distance", fontsize=9)
    axes[2].axhline(1.0, color="r", lw=0.6)
    for ax in axes:
        ax.set_xticks(range(2, max(n) + 1, 2))
        ax.set_xlabel("number of vehicles")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return str(v)


def render_markdown(outcomes: list[ExperimentOutcome], runtime_s: float, figures: dict[str, str]) -> str:
    """summary.md text."""
    lines = [
        "# Differential-game formation (seed 000): experiments",
        "",
        "Point-mass model `x' = v, v' = F u - k v`, exact zero-order-hold integration; law "
        "`uav_level2_formation.laws.differential_game` (ZEM bang-bang + terminal linear law + "
        "value-function avoidance), scenarios in `differential_game_sim`.",
        "",
        "## Choices (the seed gives no numbers beyond radii 3 and 6, safety region 2, collision distance <= 1)",
        "",
        "| parameter | value |",
        "|---|---|",
        *[f"| {k} | {v:g} |" for k, v in DEFAULTS.items()],
        "",
        "## Verdicts",
        "",
        "| claim | verdict |",
        "|---|---|",
        *[f"| {o.name}: {o.claim} | {'PASS' if o.passed else 'FAIL'} |" for o in outcomes],
        "",
    ]
    for o in outcomes:
        lines += [f"## {o.name}", "", o.claim, ""]
        if o.name == "iv_team_size":
            m = o.metrics
            keys = [k for k in m if k not in ("seed", "n")]
            lines += ["| n | " + " | ".join(keys) + " |", "|---" * (len(keys) + 1) + "|"]
            for i, n in enumerate(m["n"]):
                lines.append(f"| {n} | " + " | ".join(_fmt(m[k][i]) for k in keys) + " |")
            lines.append("")
        else:
            lines += [f"- {k}: {_fmt(v)}" for k, v in o.metrics.items()]
            lines.append("")
    lines += ["## Figures", ""] + [f"![{k}]({v})" for k, v in figures.items()]
    lines += ["", f"Runtime: {runtime_s:.1f} s.", ""]
    return "\n".join(lines)


def _jsonable(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, list):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.generic):
        return _jsonable(v.item())
    return v


def main(argv: Sequence[str] | None = None) -> int:
    """CLI entry point."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output directory (default: %(default)s)")
    args = ap.parse_args(argv)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    tracking = experiment_tracking(PointMassParams)
    same = experiment_same_trajectory(PointMassParams)
    ten = experiment_ten_vehicles(PointMassParams)
    team = experiment_team_size(PointMassParams)
    outcomes = [*tracking, same, ten, team]
    figures = {
        "Figs. 5-8": "fig05_08_two_vehicles.png",
        "Figs. 9-10": "fig09_10_same_trajectory.png",
        "Figs. 11-12": "fig11_12_ten_vehicles.png",
        "Fig. 13": "fig13_collisions_vs_team_size.png",
    }
    plot_two_vehicles(tracking, out / figures["Figs. 5-8"])
    plot_same_trajectory(same, out / figures["Figs. 9-10"])
    plot_ten_vehicles(ten, out / figures["Figs. 11-12"])
    plot_team_size(team, out / figures["Fig. 13"])
    runtime = time.perf_counter() - t0
    summary = {
        "seed": "000",
        "defaults": dict(DEFAULTS),
        "runtime_s": runtime,
        "claims": {
            o.name: {"claim": o.claim, "passed": o.passed, "metrics": {k: _jsonable(v) for k, v in o.metrics.items()}}
            for o in outcomes
        },
        "figures": figures,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / "summary.md").write_text(render_markdown(outcomes, runtime, figures))
    for o in outcomes:
        print(f"{'PASS' if o.passed else 'FAIL'}  {o.name}: {o.claim}")
    print(f"wrote {out} ({runtime:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
