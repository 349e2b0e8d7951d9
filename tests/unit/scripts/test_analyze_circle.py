"""scripts/analyze_circle.py: the offline verdict of a circular-formation run (seed 002)."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

_SCRIPTS = Path(__file__).resolve().parents[3] / "scripts"
if str(_SCRIPTS) not in sys.path:
    sys.path.insert(0, str(_SCRIPTS))

import analyze_circle

IDS = [f"uav{i}" for i in range(1, 6)]
V, R = 15.0, 100.0

SCENARIO = """\
name: ring5
origin: {lat: 47.0, lon: 8.0, alt: 400.0}
duration: 120.0
targets:
  - {id: t1, position: [0.0, 0.0, 0.0]}
vehicles:
"""
MISSION = """\
mission_id: orbit_t1
vehicles: [uav1, uav2, uav3, uav4, uav5]
targets:
  - {id: %(target)s, position: [0.0, 0.0, 0.0]}
tasks:
  - id: orbit
    type: track_target
    target: %(target)s
    formation: {law: bearing_circular, radius: 100.0, rho: 2.0, altitude: 100.0, airspeed: 15.0, max_bank_deg: 30.0}
"""


def _inputs(tmp_path: Path, target: str = "t1") -> tuple[Path, Path]:
    scen = tmp_path / "scenario.yaml"
    vehicles = "".join(
        f"  - {{id: {v}, model: zagi_mav, position: [{200.0 * (i + 1)}, 0.0, 100.0], yaw: 0.0, airspeed: 15.0}}\n"
        for i, v in enumerate(IDS)
    )
    scen.write_text(SCENARIO + vehicles)
    mis = tmp_path / "mission.yaml"
    mis.write_text(MISSION % {"target": target})
    return scen, mis


def _write_ring(run: Path, radii: dict[str, float] | None = None, stop: dict[str, float] | None = None) -> Path:
    """5 vehicles CCW on a circle about (0, 0) at V = 15 m/s, evenly spaced, 10 Hz for 120 s."""
    run.mkdir(parents=True, exist_ok=True)
    t = np.round(np.arange(0.0, 120.0 + 1e-9, 0.1), 6)
    lines = ["t,vehicle_id,x,y,z,yaw,airspeed"]
    for ti in t:
        for i, v in enumerate(IDS):
            if stop and v in stop and ti > stop[v]:
                continue
            r = (radii or {}).get(v, R)
            a = V / R * ti + 2.0 * math.pi * i / len(IDS)
            lines.append(f"{ti:.1f},{v},{r * math.cos(a):.6f},{r * math.sin(a):.6f},100.0,{a + math.pi / 2:.6f},15.0")
    (run / "trajectories.csv").write_text("\n".join(lines) + "\n")
    return run


def test_perfect_ring_passes_every_criterion_with_exact_numbers(tmp_path: Path) -> None:
    scen, mis = _inputs(tmp_path)
    run = _write_ring(tmp_path / "run")
    assert analyze_circle.main(["--run-dir", str(run), "--scenario", str(scen), "--mission", str(mis)]) == 0

    s = json.loads((run / "summary.json").read_text())
    assert s == analyze_circle.analyze(run, scen, mis)
    assert s["n"] == 5 and s["removed"] == []
    assert s["predicted_radius"] == pytest.approx(R, rel=1e-9)  # 2V/(pi k) with k = 2V/(pi R)
    assert s["k"] == pytest.approx(2 * V / (math.pi * R), rel=1e-6)
    assert set(s["final_radius"]) == set(IDS)
    for v in IDS:
        assert s["final_radius"][v] == pytest.approx(R, abs=1e-4)
        assert abs(s["radius_error_pct"][v]) < 1e-4
    assert s["gaps_deg"] == pytest.approx([72.0] * 5, abs=1e-4)
    assert s["max_gap_error_pct"] < 1e-4
    assert s["min_separation"] == pytest.approx(2 * R * math.sin(math.pi / 5), abs=1e-4)
    assert len(s["min_separation_pair"]) == 2 and set(s["min_separation_pair"]) <= set(IDS)
    assert 0.0 <= s["min_separation_time"] <= 120.0
    assert s["convergence_time"] == 0.0
    assert s["pass"] == {"radius": True, "gaps": True, "separation": True} and s["all_pass"] is True

    md = (run / "summary.md").read_text()
    assert "](trajectories.png)" in md and "](radius_separation.png)" in md
    assert md.count("**PASS**") == 3 and "**FAIL**" not in md
    for png in ("trajectories.png", "radius_separation.png"):
        assert (run / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_one_vehicle_at_130_m_fails_only_the_radius_criterion(tmp_path: Path) -> None:
    scen, mis = _inputs(tmp_path)
    run = _write_ring(tmp_path / "run", radii={"uav3": 130.0})
    assert analyze_circle.main(["--run-dir", str(run), "--scenario", str(scen), "--mission", str(mis)]) == 0

    s = json.loads((run / "summary.json").read_text())
    assert s["radius_error_pct"]["uav3"] == pytest.approx(30.0, abs=1e-3)
    assert s["pass"] == {"radius": False, "gaps": True, "separation": True}
    assert s["all_pass"] is False
    assert s["convergence_time"] is None  # never within 10 % of R_pred
    assert "**FAIL** final radius" in (run / "summary.md").read_text()


def test_missing_samples_are_aligned_on_t_and_a_removed_vehicle_leaves_the_final_formation(
    tmp_path: Path,
) -> None:
    scen, mis = _inputs(tmp_path)
    run = _write_ring(tmp_path / "run", stop={"uav5": 50.0})
    lines = (run / "trajectories.csv").read_text().splitlines()
    del lines[1:40:3]  # drop some samples of other vehicles at the start
    (run / "trajectories.csv").write_text("\n".join(lines) + "\n")

    s = analyze_circle.analyze(run, scen, mis)
    assert s["n"] == 4 and s["removed"] == ["uav5"] and set(s["final_radius"]) == set(IDS[:4])
    assert s["pass"]["radius"] and not s["pass"]["gaps"]  # 4 left at 72 deg spacing, not yet re-spaced
    assert s["min_separation"] == pytest.approx(2 * R * math.sin(math.pi / 5), abs=1e-4)


@pytest.mark.parametrize(
    ("csv_text", "target", "fragment"),
    [
        ("t,vehicle_id,x,z,yaw,airspeed\n0.0,uav1,1,2,0,15\n", "t1", "missing column"),
        ("", "t1", "empty file"),
        ("t,vehicle_id,x,y,z,yaw,airspeed\n", "t1", "no data rows"),
        ("t,vehicle_id,x,y,z,yaw,airspeed\n0.0,uav1,abc,0,100,0,15\n", "t1", "must be numbers"),
        ("t,vehicle_id,x,y,z,yaw,airspeed\n0.0,uav1,100,0,100,0,15\n", "t9", "does not define"),
    ],
)
def test_malformed_inputs_exit_2_with_a_one_line_message(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], csv_text: str, target: str, fragment: str
) -> None:
    scen, mis = _inputs(tmp_path, target=target)
    run = tmp_path / "run"
    run.mkdir()
    (run / "trajectories.csv").write_text(csv_text)
    assert analyze_circle.main(["--run-dir", str(run), "--scenario", str(scen), "--mission", str(mis)]) == 2
    err = capsys.readouterr().err
    assert fragment in err and err.count("\n") == 1 and err.startswith("analyze_circle: error:")
    assert not (run / "summary.json").exists()


def test_missing_run_directory_exits_2(tmp_path: Path) -> None:
    scen, mis = _inputs(tmp_path)
    args = ["--run-dir", str(tmp_path / "nope"), "--scenario", str(scen), "--mission", str(mis)]
    assert analyze_circle.main(args) == 2
