#!/usr/bin/env python3
"""Offline analysis of a bearing-only circular-formation run (seed 002).

Reads the simulator's ``trajectories.csv`` of one run, the scenario and the
mission it flew, measures the formation with
``uav_level3_planning.core.circular_metrics`` and judges the project's
acceptance criteria:

* every final radius within 10 % of ``R_pred = 2V/(pi k)`` (seed 002, Theorem 1),
* every final angular gap within 10 % of ``360/n`` degrees,
* the minimum inter-vehicle separation over the whole run above ``0.2 R_pred``;

and reports the convergence time with the same 10 % tolerances (information,
not a criterion).  Writes into the run directory:

* ``summary.json`` - the numbers (machine-readable, see :func:`analyze`),
* ``summary.md``   - a readable report with the verdict and the figures,
* ``trajectories.png``, ``radius_separation.png`` - the figures.

Usage (as ``scripts/demo.sh`` calls it)::

    python scripts/analyze_circle.py --run-dir results/<run> \\
        --scenario uav_sim_bridge/scenarios/circle5.yaml \\
        --mission uav_level3_planning/missions/orbit_t1.yaml

Exit code 0 when the analysis ran (whatever the verdict), 2 with a one-line
message when an input is missing or malformed.

Vehicles removed during the run (last sample more than ``END_TOLERANCE_S``
before the end of the recording) are excluded from the final formation: the
radius, gap and convergence figures are for the vehicles still flying at the
end (ARCHITECTURE.md 6.3: "the others re-space"), aligned on the sample times
they all share; the minimum separation covers every vehicle over the whole run.

Python API: :func:`analyze` (numbers only, returns the ``summary.json`` dict),
and underneath it :func:`load_run` -> :class:`RunData`, :func:`evaluate` ->
:class:`Evaluation`, :func:`render_markdown`, :func:`plot_trajectories`,
:func:`plot_radius_separation`, :func:`write_outputs`; :func:`main` is the CLI.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

_REPO_ROOT = Path(__file__).resolve().parents[1]
_PACKAGE_ROOTS = ("uav_level3_planning", "uav_level2_formation", "uav_sim_bridge", "uav_team_msgs")


def _add_source_roots() -> None:
    """Make the project packages importable from a source checkout (installed ones win)."""
    for pkg in _PACKAGE_ROOTS:
        root = str(_REPO_ROOT / pkg)
        if (_REPO_ROOT / pkg).is_dir() and root not in sys.path:
            sys.path.append(root)


_add_source_roots()

from uav_level2_formation.laws.bearing_circular import gain_for_radius, predicted_radius
from uav_level3_planning.core.circular_metrics import (
    CircularFormationMetrics,
    circular_metrics,
    min_separation,
    radii,
    to_markdown,
)
from uav_level3_planning.core.mission import load_mission
from uav_sim_bridge.scenario import load_scenario
from uav_team_common.config_reader import ConfigError

__all__ = [
    "Evaluation",
    "InputError",
    "RunData",
    "analyze",
    "evaluate",
    "load_run",
    "load_trajectories",
    "main",
    "plot_radius_separation",
    "plot_trajectories",
    "render_markdown",
    "write_outputs",
]

#: Acceptance tolerances (project acceptance for the circular formation).
RADIUS_TOL: float = 0.10  # relative, of R_pred
GAP_TOL: float = 0.10  # relative, of 360/n
SEPARATION_FRACTION: float = 0.20  # minimum separation must exceed this times R_pred
#: Default final averaging window for the radius, s (circular_metrics' default).
DEFAULT_WINDOW_S: float = 60.0
#: A vehicle whose last sample is earlier than this before the end counts as removed, s.
END_TOLERANCE_S: float = 1.0

CSV_COLUMNS: tuple[str, ...] = ("t", "vehicle_id", "x", "y", "z", "yaw", "airspeed")
TRAJECTORIES_CSV = "trajectories.csv"
SUMMARY_JSON = "summary.json"
SUMMARY_MD = "summary.md"
TRAJECTORIES_PNG = "trajectories.png"
RADIUS_SEPARATION_PNG = "radius_separation.png"

# Sample times are matched across vehicles after rounding to this many decimals (s).
_TIME_DECIMALS = 6


class InputError(Exception):
    """An input file is missing or malformed; ``str(err)`` is a one-line explanation."""


# ----------------------------------------------------------------------------- inputs
@dataclass(frozen=True)
class RunData:
    """One run, aligned on a common time grid.

    Attributes:
        run_dir: the run directory.
        scenario_name, scenario_file, mission_id, mission_file, task_id: provenance.
        target_id: the orbited target.
        ids: every recorded vehicle, scenario order first.
        times: (T,) union of all sample times, s.
        positions: (T, N, 3) ENU m, NaN where a vehicle has no sample.
        target_track: (T, 3) target position at ``times`` (p0 + v t), m ENU.
        target_velocity: (3,) m/s ENU.
        airspeed: V, m/s; k: law gain, 1/s; rho: target-bearing weight;
        desired_radius: the mission's R, m; predicted_radius: 2V/(pi k), m.
        warnings: non-fatal inconsistencies found while loading.
    """

    run_dir: Path
    scenario_name: str
    scenario_file: str
    mission_id: str
    mission_file: str
    task_id: str
    target_id: str
    ids: tuple[str, ...]
    times: NDArray[np.float64]
    positions: NDArray[np.float64]
    target_track: NDArray[np.float64]
    target_velocity: tuple[float, float, float]
    airspeed: float
    k: float
    rho: float
    desired_radius: float
    predicted_radius: float
    warnings: tuple[str, ...] = ()

    @property
    def present(self) -> NDArray[np.bool_]:
        """(T, N) True where the vehicle has a sample."""
        return np.all(np.isfinite(self.positions), axis=2)


def load_trajectories(path: Path) -> tuple[list[str], NDArray[np.float64], dict[str, dict[float, tuple[float, ...]]]]:
    """Read ``trajectories.csv``: ``(ids in file order, sorted unique times, id -> {t: (x, y, z)})``.

    Raises InputError for a missing file, missing columns, no data rows,
    unparsable or non-finite numbers, or a repeated (t, vehicle_id) sample.
    """
    if not path.is_file():
        raise InputError(f"{path}: trajectories file not found")
    samples: dict[str, dict[float, tuple[float, ...]]] = {}
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            header = reader.fieldnames
            if not header:
                raise InputError(f"{path}: empty file (expected the header {','.join(CSV_COLUMNS)})")
            missing = [c for c in CSV_COLUMNS if c not in [h.strip() for h in header]]
            if missing:
                raise InputError(
                    f"{path}: missing column(s) {', '.join(missing)} (header is {','.join(header)}; "
                    f"expected {','.join(CSV_COLUMNS)})"
                )
            reader.fieldnames = [h.strip() for h in header]
            for row in reader:
                line = reader.line_num
                vid = (row.get("vehicle_id") or "").strip()
                if not vid:
                    raise InputError(f"{path}: line {line}: empty vehicle_id")
                try:
                    t, x, y, z = (float(row[c]) for c in ("t", "x", "y", "z"))
                except (TypeError, ValueError):
                    raise InputError(
                        f"{path}: line {line}: t, x, y, z must be numbers, got "
                        f"{[row.get(c) for c in ('t', 'x', 'y', 'z')]}"
                    ) from None
                if not all(math.isfinite(v) for v in (t, x, y, z)):
                    raise InputError(f"{path}: line {line}: non-finite value in t, x, y, z")
                key = round(t, _TIME_DECIMALS)
                per = samples.setdefault(vid, {})
                if key in per:
                    raise InputError(f"{path}: line {line}: second sample of {vid!r} at t = {t:g} s")
                per[key] = (x, y, z)
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not a UTF-8 text file ({exc.reason})") from None
    except csv.Error as exc:
        raise InputError(f"{path}: malformed CSV ({exc})") from None
    if not samples:
        raise InputError(f"{path}: no data rows after the header")
    times = np.array(sorted({t for per in samples.values() for t in per}), dtype=float)
    return list(samples), times, samples


def load_run(run_dir: str | Path, scenario_path: str | Path, mission_path: str | Path) -> RunData:
    """Read and cross-check the run's inputs. Raises InputError."""
    run = Path(run_dir)
    if not run.is_dir():
        raise InputError(f"{run}: run directory not found")
    try:
        scenario = load_scenario(scenario_path)
    except (ConfigError, ValueError) as exc:  # ConfigError is a ValueError
        raise InputError(f"scenario: {exc}") from None
    try:
        mission = load_mission(mission_path)
    except (ConfigError, ValueError) as exc:
        raise InputError(f"mission: {exc}") from None
    task = mission.tasks[0]
    f = task.formation
    targets = {t.id: t for t in scenario.targets}
    if task.target not in targets:
        raise InputError(
            f"{mission_path}: task {task.id!r} orbits target {task.target!r}, which scenario "
            f"{scenario.file} does not define (its targets: {sorted(targets) or 'none'})"
        )
    tgt = targets[task.target]
    warnings: list[str] = []
    m_pos = np.array(mission.target(task.target).position, dtype=float)
    if np.linalg.norm(m_pos - np.array(tgt.position)) > 1e-6:
        warnings.append(
            f"target {tgt.id} is at {tuple(tgt.position)} in the scenario but {tuple(m_pos.tolist())} in "
            "the mission; the scenario (what was simulated) is used"
        )

    file_ids, times, samples = load_trajectories(run / TRAJECTORIES_CSV)
    order = {v.id: i for i, v in enumerate(scenario.vehicles)}
    ids = sorted(file_ids, key=lambda v: (order.get(v, len(order)), v))
    unknown = [v for v in ids if v not in order]
    if unknown:
        warnings.append(f"vehicle(s) {', '.join(unknown)} recorded but not in the scenario")
    never = [v.id for v in scenario.vehicles if v.id not in samples]
    if never:
        warnings.append(f"scenario vehicle(s) {', '.join(never)} have no samples in {TRAJECTORIES_CSV}")

    index = {t: i for i, t in enumerate(times.tolist())}
    pos = np.full((times.size, len(ids), 3), np.nan)
    for j, vid in enumerate(ids):
        per = samples[vid]
        rows = np.fromiter((index[t] for t in per), dtype=np.int64, count=len(per))
        pos[rows, j, :] = np.array(list(per.values()), dtype=float)

    p0 = np.array(tgt.position, dtype=float)
    v0 = np.array(tgt.velocity, dtype=float)
    k = gain_for_radius(f.airspeed, f.radius)
    return RunData(
        run_dir=run,
        scenario_name=scenario.name,
        scenario_file=str(scenario_path),
        mission_id=mission.id,
        mission_file=str(mission_path),
        task_id=task.id,
        target_id=tgt.id,
        ids=tuple(ids),
        times=times,
        positions=pos,
        target_track=p0[None, :] + v0[None, :] * times[:, None],
        target_velocity=(float(v0[0]), float(v0[1]), float(v0[2])),
        airspeed=float(f.airspeed),
        k=float(k),
        rho=float(f.rho),
        desired_radius=float(f.radius),
        predicted_radius=float(predicted_radius(f.airspeed, k)),
        warnings=tuple(warnings),
    )


# ----------------------------------------------------------------------------- numbers
@dataclass(frozen=True)
class Evaluation:
    """The metrics of one run: ``metrics`` for the final formation, ``summary`` the JSON dict."""

    metrics: CircularFormationMetrics
    active_ids: tuple[str, ...]
    removed_ids: tuple[str, ...]
    summary: dict[str, Any] = field(default_factory=dict)


def separation_series(positions: NDArray[np.float64]) -> NDArray[np.float64]:
    """(T,) smallest 3-D distance between any two vehicles present at each sample (NaN if < 2)."""
    n = positions.shape[1]
    if n < 2:
        return np.full(positions.shape[0], np.nan)
    iu, ju = np.triu_indices(n, k=1)
    d = np.linalg.norm(positions[:, iu, :] - positions[:, ju, :], axis=-1)
    out = np.full(d.shape[0], np.nan)
    ok = np.any(np.isfinite(d), axis=1)
    out[ok] = np.nanmin(d[ok], axis=1)
    return out


def _json_float(v: float | None, digits: int = 6) -> float | None:
    """JSON has no NaN or inf: those become null."""
    if v is None or not math.isfinite(v):
        return None
    return round(float(v), digits)


def evaluate(data: RunData, window: float = DEFAULT_WINDOW_S) -> Evaluation:
    """Compute the metrics and the acceptance verdict of a loaded run. Raises InputError."""
    t, p = data.times, data.positions
    present = data.present
    t_end = float(t[-1])
    last_t = np.array([t[np.flatnonzero(present[:, j])[-1]] for j in range(len(data.ids))])
    active = last_t >= t_end - END_TOLERANCE_S
    active_ids = tuple(v for v, a in zip(data.ids, active, strict=True) if a)
    removed_ids = tuple(v for v, a in zip(data.ids, active, strict=True) if not a)
    rows = np.all(present[:, active], axis=1)
    if not np.any(rows):
        raise InputError(
            f"{data.run_dir / TRAJECTORIES_CSV}: the vehicles flying at the end ({', '.join(active_ids)}) "
            "share no sample time"
        )
    n = len(active_ids)
    r_pred = data.predicted_radius
    ideal_gap = 360.0 / n
    m = circular_metrics(
        t[rows],
        p[rows][:, active, :],
        data.target_track[rows, :2],
        predicted_radius=r_pred,
        window=window,
        radius_tol=RADIUS_TOL,
        gap_tol_deg=GAP_TOL * ideal_gap,
    )
    # Separation over the whole run, every vehicle (NaN where absent).
    d_min, t_min, (i, j) = min_separation(t, p)
    pair = [data.ids[i], data.ids[j]] if i >= 0 else None
    sep_threshold = SEPARATION_FRACTION * r_pred

    err = {v: float(e) for v, e in zip(active_ids, m.final_radius_error_pct, strict=True)}
    max_gap_err_pct = 100.0 * m.max_abs_gap_error_deg / ideal_gap
    passed = {
        "radius": bool(all(math.isfinite(e) and abs(e) <= 100.0 * RADIUS_TOL for e in err.values())),
        "gaps": bool(math.isfinite(max_gap_err_pct) and max_gap_err_pct <= 100.0 * GAP_TOL),
        "separation": bool(d_min > sep_threshold),
    }
    order_ids = [active_ids[int(k)] for k in m.gap_order]
    summary: dict[str, Any] = {
        "scenario": data.scenario_name,
        "scenario_file": data.scenario_file,
        "mission": data.mission_id,
        "mission_file": data.mission_file,
        "task": data.task_id,
        "target": data.target_id,
        "target_position_start": [round(float(x), 6) for x in data.target_track[0]],
        "target_velocity": list(data.target_velocity),
        "n": n,
        "vehicles": list(active_ids),
        "removed": list(removed_ids),
        "airspeed": data.airspeed,
        "k": _json_float(data.k, 9),
        "rho": data.rho,
        "desired_radius": data.desired_radius,
        "predicted_radius": _json_float(r_pred),
        "t_start": _json_float(float(t[0])),
        "t_end": _json_float(t_end),
        "samples": int(t.size),
        "window": float(window),
        "tolerances": {
            "radius_pct": 100.0 * RADIUS_TOL,
            "gap_pct": 100.0 * GAP_TOL,
            "gap_deg": _json_float(GAP_TOL * ideal_gap),
            "separation_fraction_of_R": SEPARATION_FRACTION,
        },
        "final_radius": {v: _json_float(float(r)) for v, r in zip(active_ids, m.final_radius, strict=True)},
        "radius_error_pct": {v: _json_float(e) for v, e in err.items()},
        "max_radius_error_pct": _json_float(m.max_abs_radius_error_pct),
        "ideal_gap_deg": _json_float(ideal_gap),
        "gaps_deg": [_json_float(float(g)) for g in m.final_gaps_deg],
        "gap_order": order_ids,
        "max_gap_error_deg": _json_float(m.max_abs_gap_error_deg),
        "max_gap_error_pct": _json_float(max_gap_err_pct),
        "min_separation": _json_float(d_min),
        "min_separation_pair": pair,
        "min_separation_time": _json_float(t_min),
        "separation_threshold": _json_float(sep_threshold),
        "convergence_time": _json_float(m.convergence_time),
        "pass": passed,
        "all_pass": bool(all(passed.values())),
        "warnings": list(data.warnings),
    }
    return Evaluation(metrics=m, active_ids=active_ids, removed_ids=removed_ids, summary=summary)


def analyze(
    run_dir: str | Path,
    scenario_path: str | Path,
    mission_path: str | Path,
    *,
    window: float = DEFAULT_WINDOW_S,
) -> dict[str, Any]:
    """The numbers of one run, as written to ``summary.json``. No files are written.

    Keys: ``n`` (vehicles in the final formation), ``predicted_radius`` (m),
    ``final_radius`` / ``radius_error_pct`` (dicts vehicle id -> m / %),
    ``gaps_deg`` (final gaps CCW from ``gap_order[0]``), ``max_gap_error_pct``
    (% of 360/n), ``min_separation`` (m, every vehicle, whole run),
    ``min_separation_pair`` ([id, id]), ``min_separation_time`` (s),
    ``convergence_time`` (s or None), ``pass`` ({"radius", "gaps",
    "separation"} -> bool), ``all_pass``; plus the run parameters
    (``airspeed``, ``k``, ``rho``, ...), ``removed`` vehicles and ``warnings``.

    Raises InputError for missing or malformed inputs.
    """
    return evaluate(load_run(run_dir, scenario_path, mission_path), window).summary


# ----------------------------------------------------------------------------- report
def _fmt(v: float | None, spec: str, none: str = "-") -> str:
    return none if v is None else format(v, spec)


def _verdict(ok: bool) -> str:
    return "**PASS**" if ok else "**FAIL**"


def render_markdown(ev: Evaluation, figures: Sequence[str] = (TRAJECTORIES_PNG, RADIUS_SEPARATION_PNG)) -> str:
    """The readable report of an evaluation; ``figures`` are linked relative to summary.md."""
    s = ev.summary
    n, r_pred = s["n"], s["predicted_radius"]
    tol = s["tolerances"]
    lines = [
        f"# Circular formation run: {s['scenario']}",
        "",
        (
            f"Bearing-only circular formation (seed 002): scenario `{s['scenario_file']}`, mission "
            f"`{s['mission_file']}` (task `{s['task']}`)."
        ),
        "",
        "## Run parameters",
        "",
        "| parameter | value |",
        "|---|---|",
        f"| scenario | {s['scenario']} |",
        f"| mission / task | {s['mission']} / {s['task']} |",
        (
            f"| target | {s['target']} at {tuple(s['target_position_start'])} m ENU, "
            f"velocity {tuple(s['target_velocity'])} m/s |"
        ),
        f"| vehicles n (final formation) | {n} ({', '.join(s['vehicles'])}) |",
        f"| removed during the run | {', '.join(s['removed']) or 'none'} |",
        f"| airspeed V | {s['airspeed']:g} m/s |",
        f"| gain k = 2V/(pi R) | {s['k']:.5f} 1/s |",
        f"| target-bearing weight rho | {s['rho']:g} |",
        f"| desired radius R | {s['desired_radius']:g} m |",
        f"| predicted radius R_pred = 2V/(pi k) | {r_pred:.2f} m |",
        f"| recording | t = {s['t_start']:g} s to {s['t_end']:g} s, {s['samples']} sample times |",
        f"| final-radius window | last {s['window']:g} s |",
        "",
        "## Verdict",
        "",
    ]
    p = s["pass"]
    errs = s["radius_error_pct"]
    worst = max(errs, key=lambda v: math.inf if errs[v] is None else abs(errs[v]))
    lines += [
        (
            f"- {_verdict(p['radius'])} final radius: max |error| {_fmt(s['max_radius_error_pct'], '.2f')} % "
            f"(worst {worst}: {_fmt(s['final_radius'][worst], '.2f')} m) vs <= {tol['radius_pct']:g} % of "
            f"R_pred = {r_pred:.2f} m"
        ),
        (
            f"- {_verdict(p['gaps'])} angular gaps: max |error| {_fmt(s['max_gap_error_deg'], '.2f')} deg = "
            f"{_fmt(s['max_gap_error_pct'], '.2f')} % vs <= {tol['gap_pct']:g} % of 360/{n} = "
            f"{s['ideal_gap_deg']:.2f} deg"
        ),
        (
            f"- {_verdict(p['separation'])} minimum separation: {_fmt(s['min_separation'], '.2f')} m vs > "
            f"{tol['separation_fraction_of_R']:g} R_pred = {s['separation_threshold']:.2f} m"
        ),
        f"- **{'ALL PASS' if s['all_pass'] else 'FAIL'}**",
        "",
        "## Final radius per vehicle",
        "",
        f"Mean distance from the target over the last {s['window']:g} s, against R_pred = {r_pred:.2f} m.",
        "",
        "| vehicle | final radius (m) | error (%) | within 10 % |",
        "|---|---|---|---|",
    ]
    for v in s["vehicles"]:
        e = s["radius_error_pct"][v]
        ok = e is not None and abs(e) <= tol["radius_pct"]
        lines.append(f"| {v} | {_fmt(s['final_radius'][v], '.2f')} | {_fmt(e, '+.2f')} | {'yes' if ok else 'no'} |")
    lines += [
        "",
        "## Angular gaps (last sample)",
        "",
        f"Counter-clockwise about the target; ideal 360/{n} = {s['ideal_gap_deg']:.2f} deg.",
        "",
        "| from | to | gap (deg) | error (deg) | error (%) |",
        "|---|---|---|---|---|",
    ]
    order = s["gap_order"]
    for m_, g in enumerate(s["gaps_deg"]):
        e = None if g is None else g - s["ideal_gap_deg"]
        e_pct = None if e is None else 100.0 * e / s["ideal_gap_deg"]
        lines.append(
            f"| {order[m_]} | {order[(m_ + 1) % n]} | {_fmt(g, '.2f')} | {_fmt(e, '+.2f')} | {_fmt(e_pct, '+.2f')} |"
        )
    pair = s["min_separation_pair"]
    tc = s["convergence_time"]
    lines += [
        "",
        "## Minimum separation",
        "",
        (
            f"Smallest 3-D distance between any two vehicles over the whole run: "
            f"{_fmt(s['min_separation'], '.2f')} m at t = {_fmt(s['min_separation_time'], '.1f')} s "
            f"({'-'.join(pair) if pair else '-'}); threshold {s['separation_threshold']:.2f} m "
            f"({tol['separation_fraction_of_R']:g} R_pred)."
        ),
        "",
        "## Convergence",
        "",
        (
            f"Converged at t = {tc:.1f} s: from then on every radius stays within {tol['radius_pct']:g} % "
            f"of R_pred and every gap within {tol['gap_deg']:.2f} deg of 360/{n}."
            if tc is not None
            else f"Not converged by the end of the run (t = {s['t_end']:g} s) with radius tolerance "
            f"{tol['radius_pct']:g} % and gap tolerance {tol['gap_deg']:.2f} deg."
        ),
        "",
    ]
    if figures:
        lines += ["## Figures", ""]
        lines += [f"![{Path(fig).stem}]({fig})" for fig in figures]
        lines.append("")
    lines += [
        "## Metrics (circular_metrics)",
        "",
        (
            "The core's own table, for the vehicles flying at the end on the sample times they share "
            "(its separation minimum is therefore among those only; the criterion above uses every vehicle "
            "over the whole run)."
        ),
        "",
        to_markdown(ev.metrics, ids=list(ev.active_ids)).rstrip("\n"),
        "",
    ]
    if s["warnings"]:
        lines += ["## Warnings", ""] + [f"- {w}" for w in s["warnings"]] + [""]
    return "\n".join(lines)


# ----------------------------------------------------------------------------- figures
def _new_figure(**kwargs: Any) -> Any:
    """A matplotlib Figure on the Agg canvas (no pyplot, no global figure state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def plot_trajectories(data: RunData, ev: Evaluation, path: str | Path) -> None:
    """Top view: tracks (start diamond, end star), target (x), predicted circle (dashed)."""
    s = ev.summary
    fig = _new_figure(figsize=(7.5, 7.0), layout="constrained")
    ax = fig.add_subplot()
    colors = [f"C{j % 10}" for j in range(len(data.ids))]
    for j, vid in enumerate(data.ids):
        xy = data.positions[:, j, :2]
        ok = np.all(np.isfinite(xy), axis=1)
        idx = np.flatnonzero(ok)
        label = vid + (" (removed)" if vid in ev.removed_ids else "")
        ax.plot(xy[:, 0], xy[:, 1], lw=0.8, color=colors[j], label=label)
        ax.plot(*xy[idx[0]], marker="D", ms=7, mfc="none", mec=colors[j], ls="none", zorder=5)
        ax.plot(*xy[idx[-1]], marker="*", ms=12, mec="k", mew=0.5, color=colors[j], ls="none", zorder=6)
    c_end = data.target_track[-1, :2]
    if np.any(np.asarray(data.target_velocity[:2]) != 0.0):
        ax.plot(data.target_track[:, 0], data.target_track[:, 1], ":", color="k", lw=1.0, label="target track")
    ax.plot(*c_end, marker="x", ms=10, mew=2, color="k", ls="none", zorder=6, label=f"target {data.target_id}")
    th = np.linspace(0.0, 2.0 * math.pi, 361)
    r = data.predicted_radius
    ax.plot(
        c_end[0] + r * np.cos(th),
        c_end[1] + r * np.sin(th),
        "--",
        color="k",
        lw=1.2,
        zorder=4,
        label=f"R_pred = 2V/(pi k) = {r:.1f} m",
    )
    ax.plot([], [], marker="D", mfc="none", mec="0.3", ls="none", label="start")
    ax.plot([], [], marker="*", ms=10, color="0.3", ls="none", label="end")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_title(
        f"{data.scenario_name}: n = {s['n']}, V = {data.airspeed:g} m/s, k = {data.k:.4f} 1/s, R = {r:.1f} m",
        fontsize=10,
    )
    fig.savefig(path, dpi=120)


def plot_radius_separation(data: RunData, ev: Evaluation, path: str | Path) -> None:
    """Radius about the target vs time (with the R_pred +-10 % band) and minimum separation vs time."""
    s = ev.summary
    t = data.times
    r = radii(data.positions, data.target_track[:, :2])  # NaN where absent
    sep = separation_series(data.positions)
    r_pred = data.predicted_radius
    fig = _new_figure(figsize=(9.0, 7.0), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.axhspan((1 - RADIUS_TOL) * r_pred, (1 + RADIUS_TOL) * r_pred, color="0.85", label="R_pred ± 10 %")
    ax1.axhline(r_pred, ls="--", color="0.3", lw=1.0, label=f"R_pred = {r_pred:.1f} m")
    for j, vid in enumerate(data.ids):
        ax1.plot(t, r[:, j], lw=0.9, color=f"C{j % 10}", label=vid)
    tc = s["convergence_time"]
    if tc is not None:
        for ax in (ax1, ax2):
            ax.axvline(tc, ls=":", color="g", lw=1.0)
        ax1.plot([], [], ls=":", color="g", label=f"converged t = {tc:.1f} s")
    ax1.set_ylabel("radius about target (m)")
    ax1.grid(True, lw=0.3)
    ax1.legend(fontsize=8, loc="upper right", ncol=2)
    ax1.set_title(f"{data.scenario_name}: radius and separation", fontsize=10)
    thr = s["separation_threshold"]
    ax2.plot(t, sep, lw=0.9, color="C0", label="min inter-vehicle separation")
    ax2.axhline(thr, ls="--", color="r", lw=1.0, label=f"0.2 R_pred = {thr:.1f} m")
    if s["min_separation"] is not None:
        pair = "-".join(s["min_separation_pair"])
        ax2.plot(
            s["min_separation_time"],
            s["min_separation"],
            "o",
            color="r",
            ms=5,
            label=f"min {s['min_separation']:.1f} m at {s['min_separation_time']:.1f} s ({pair})",
        )
    ax2.set_ylim(bottom=0.0)
    ax2.set_xlabel("t (s)")
    ax2.set_ylabel("separation (m)")
    ax2.grid(True, lw=0.3)
    ax2.legend(fontsize=8, loc="upper right")
    fig.savefig(path, dpi=120)


# ----------------------------------------------------------------------------- outputs / CLI
def write_outputs(data: RunData, ev: Evaluation, out_dir: str | Path | None = None) -> dict[str, Path]:
    """Write summary.json, summary.md and the two figures; return their paths by name."""
    out = Path(out_dir) if out_dir is not None else data.run_dir
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "json": out / SUMMARY_JSON,
        "markdown": out / SUMMARY_MD,
        "trajectories": out / TRAJECTORIES_PNG,
        "radius_separation": out / RADIUS_SEPARATION_PNG,
    }
    plot_trajectories(data, ev, paths["trajectories"])
    plot_radius_separation(data, ev, paths["radius_separation"])
    paths["json"].write_text(json.dumps(ev.summary, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    paths["markdown"].write_text(render_markdown(ev, (TRAJECTORIES_PNG, RADIUS_SEPARATION_PNG)), encoding="utf-8")
    return paths


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not (math.isfinite(v) and v > 0.0):
        raise argparse.ArgumentTypeError(f"expected a finite value > 0 s, got {text!r}")
    return v


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="analyze_circle.py",
        description=(
            "Analyse a bearing-only circular-formation run: final radii vs R_pred = 2V/(pi k), angular "
            "gaps vs 360/n, minimum separation vs 0.2 R_pred, convergence time (all with 10 % "
            "tolerances). Writes summary.json, summary.md, trajectories.png and radius_separation.png "
            "into the run directory."
        ),
        epilog="Exit status: 0 when the analysis ran (even if criteria fail), 2 for missing or malformed inputs.",
    )
    p.add_argument(
        "--run-dir",
        required=True,
        type=Path,
        help=f"run directory holding {TRAJECTORIES_CSV} (columns {','.join(CSV_COLUMNS)}); outputs go here",
    )
    p.add_argument("--scenario", required=True, type=Path, help="scenario YAML the run flew (targets, vehicles)")
    p.add_argument(
        "--mission",
        required=True,
        type=Path,
        help="mission YAML; its first task's formation gives R, V and rho, and the target id",
    )
    p.add_argument(
        "--window",
        type=_positive_float,
        default=DEFAULT_WINDOW_S,
        help="final averaging window for the radius, s (default: %(default)g)",
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """CLI entry point; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        data = load_run(args.run_dir, args.scenario, args.mission)
        ev = evaluate(data, args.window)
    except InputError as exc:
        msg = " ".join(str(exc).split())
        print(f"analyze_circle: error: {msg}", file=sys.stderr)
        return 2
    paths = write_outputs(data, ev)
    s = ev.summary
    verdict = ", ".join(f"{k} {'PASS' if v else 'FAIL'}" for k, v in s["pass"].items())
    print(
        f"analyze_circle: {s['scenario']} n={s['n']} R_pred={s['predicted_radius']:.1f} m: {verdict} -> "
        f"{'ALL PASS' if s['all_pass'] else 'FAIL'}; report {paths['markdown']}"
    )
    for w in s["warnings"]:
        print(f"analyze_circle: warning: {w}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
