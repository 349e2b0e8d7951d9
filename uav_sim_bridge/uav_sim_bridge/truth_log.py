"""Full-precision log of a run's ground truth and GPS fixes (numpy, no rclpy).

sim_bridge fills one `TruthLog` at the ground-truth and GPS rates when
`record_dir` is set and writes it as `ground_truth.npz` beside the rounded
`trajectories.csv`: every number is the float64 the simulator computed, so two
runs can be compared bit for bit (`np.array_equal`). Long format, one row per
(sample time, vehicle), in the order the simulator steps its vehicles:

| array | shape | content |
|---|---|---|
| `truth_t` | (R,) | s, sim time of the sample |
| `truth_vehicle` | (R,) | vehicle id |
| `truth_position`, `truth_velocity` | (R, 3) | m, m/s, ENU map frame |
| `truth_rpy`, `truth_body_rates` | (R, 3) | rad (REP 103 roll, pitch, yaw), rad/s FLU |
| `truth_airspeed` | (R,) | m/s |
| `truth_lla` | (R, 3) | deg, deg, m (WGS-84 height) |
| `gps_t`, `gps_vehicle` | (G,) | s, vehicle id of each GPS fix |
| `gps_fix` | (G,) | bool, False while the GPS is lost |
| `gps_lla`, `gps_position` | (G, 3) | the fix (deg, deg, m) and in the map frame (m ENU); NaN without a fix |
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uav_sim_bridge.models.gps import GpsFix
from uav_sim_bridge.models.types import AircraftState

TRUTH_FIELDS = ("position", "velocity", "rpy", "body_rates")


class TruthLog:
    """Appends samples; `arrays()` / `save()` give the table of the module doc."""

    def __init__(self) -> None:
        self._truth_t: list[float] = []
        self._truth_vid: list[str] = []
        self._truth: list[np.ndarray] = []  # one (13,) row: position, velocity, rpy, body_rates, airspeed
        self._truth_lla: list[tuple[float, float, float]] = []
        self._gps_t: list[float] = []
        self._gps_vid: list[str] = []
        self._gps_fix: list[bool] = []
        self._gps: list[tuple[float, ...]] = []

    def __len__(self) -> int:
        return len(self._truth_t)

    def add_states(self, t: float, states: dict[str, AircraftState]) -> None:
        for vid, s in states.items():
            self._truth_t.append(float(t))
            self._truth_vid.append(vid)
            self._truth.append(np.concatenate((s.position, s.velocity, s.rpy, s.body_rates, (s.airspeed,))))
            self._truth_lla.append((float(s.lat), float(s.lon), float(s.alt_msl)))

    def add_fix(self, t: float, vehicle_id: str, fix: GpsFix) -> None:
        self._gps_t.append(float(t))
        self._gps_vid.append(vehicle_id)
        self._gps_fix.append(bool(fix.fix))
        self._gps.append((float(fix.lat), float(fix.lon), float(fix.alt), *(float(x) for x in fix.position)))

    def arrays(self) -> dict[str, np.ndarray]:
        truth = np.array(self._truth, dtype=float).reshape(-1, 13)
        gps = np.array(self._gps, dtype=float).reshape(-1, 6)
        out = {
            "truth_t": np.array(self._truth_t, dtype=float),
            "truth_vehicle": np.array(self._truth_vid, dtype=str),
            "truth_airspeed": truth[:, 12].copy(),
            "truth_lla": np.array(self._truth_lla, dtype=float).reshape(-1, 3),
            "gps_t": np.array(self._gps_t, dtype=float),
            "gps_vehicle": np.array(self._gps_vid, dtype=str),
            "gps_fix": np.array(self._gps_fix, dtype=bool),
            "gps_lla": gps[:, :3].copy(),
            "gps_position": gps[:, 3:].copy(),
        }
        for i, name in enumerate(TRUTH_FIELDS):
            out[f"truth_{name}"] = truth[:, 3 * i : 3 * i + 3].copy()
        return out

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        np.savez(path, **self.arrays())
        return path


def load_truth_log(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of a `ground_truth.npz` written by `TruthLog.save`."""
    with np.load(Path(path), allow_pickle=False) as z:
        return {k: z[k] for k in z.files}
