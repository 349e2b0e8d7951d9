"""From a FormationSpec to the law and parameters one vehicle flies (pure, no rclpy).

`SpecView` is the FormationSpec message as plain data; `prepare` validates it
for one vehicle and returns a `Prepared` formation whose `params_at` gives the
law parameters at time t from the neighbour table. A spec that cannot be flown
raises ValueError saying why (the agent then keeps its previous formation).

Spec conventions per law (gain names in FormationSpec.gain_names):
- bearing_circular: gains k, rho, omega_max and optionally ground_frame (1 =
  the wind-compensated ground-track form, default; 0 = the seed's eq. (3) on
  heading-relative bearings) and wind_rho_gain (the wind schedule of rho, 0 =
  off); altitude, airspeed; target_id / has_center select the target bearing
  (seed 002; laws/bearing_circular.py, "Wind").
- differential_game: gains F (m/s^2), k_drag (1/s) and optionally any other
  DifferentialGameParams field (horizon, terminal_threshold, linear_gain,
  safety_radius, ...). The slot is the leader's position + this member's offset
  when `leader` is set (leader from the neighbour table); otherwise member i
  of n rides a circle about `center` with gains slot_radius (m) and slot_rate
  (rad/s) at phase 2*pi*i/n (seed 000's circular-trajectory experiments).
- consensus_4th_order: adjacency over members + leader (leader last), gains
  beta0..beta3, dt, offsets per member, leader_connected_option (seed 001);
  validated (Routh-Hurwitz and sampled spectral radius) before it is accepted.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uav_level2_formation.laws.base import FormationLaw, get_law
from uav_level2_formation.laws.bearing_circular import BearingCircularParams
from uav_level2_formation.laws.consensus import ConsensusAgentParams, ConsensusParams
from uav_level2_formation.laws.differential_game import DifferentialGameParams, DifferentialGameSpec

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class SpecView:
    law: str
    formation_id: str = ""
    members: tuple[str, ...] = ()
    leader: str = ""
    target_id: str = ""
    adjacency: tuple[float, ...] = ()
    adjacency_size: int = 0
    offsets: tuple[Vec3, ...] = ()
    center: Vec3 = (0.0, 0.0, 0.0)
    has_center: bool = False
    gains: Mapping[str, float] = field(default_factory=dict)
    dt: float = 0.0
    altitude: float = math.nan
    airspeed: float = math.nan
    leader_connected_option: bool = False


@dataclass(frozen=True)
class Neighbors:
    """Neighbour states as the law sees them (from comm/neighbors)."""

    ids: tuple[str, ...] = ()
    positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    velocities: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    def get(self, vid: str) -> tuple[np.ndarray, np.ndarray] | None:
        if vid not in self.ids:
            return None
        k = self.ids.index(vid)
        return self.positions[k], self.velocities[k]


@dataclass(frozen=True)
class Prepared:
    spec: SpecView
    law: FormationLaw
    period: float  # s, rate the law must run at (consensus: its dt); 0 = the agent's rate
    params_at: Callable[[float, Neighbors, np.ndarray], Any]  # (t, neighbours, own (2,2) higher derivatives)
    summary: str


def _member_index(spec: SpecView, vehicle_id: str) -> int:
    if vehicle_id not in spec.members:
        raise ValueError(
            f"vehicle {vehicle_id!r} is not a member of formation '{spec.formation_id}' ({list(spec.members)})"
        )
    return spec.members.index(vehicle_id)


def _prepare_bearing(spec: SpecView, vehicle_id: str) -> Prepared:
    p = BearingCircularParams.from_mapping({**spec.gains, "altitude": spec.altitude, "airspeed": spec.airspeed})
    p.check_feasible()
    form = f"ground-track form, wind rho gain {p.wind_rho_gain:g}" if p.ground_frame else "heading form (seed literal)"
    summary = f"k={p.k:.4f}, rho={p.rho:g}, predicted R={p.predicted_radius:.1f} m about '{spec.target_id}', {form}"
    return Prepared(spec, get_law(spec.law), 0.0, lambda t, nb, own: p, summary)


def _prepare_game(spec: SpecView, vehicle_id: str) -> Prepared:
    slot_keys = ("slot_radius", "slot_rate")
    law_gains = {k: v for k, v in spec.gains.items() if k not in slot_keys}
    if "F" not in law_gains:
        raise ValueError("differential_game spec needs gain 'F' (acceleration bound, m/s^2)")
    params = DifferentialGameParams.from_mapping(law_gains)
    i = _member_index(spec, vehicle_id)
    if spec.leader:
        if len(spec.offsets) != len(spec.members):
            raise ValueError(f"{len(spec.offsets)} offsets for {len(spec.members)} members")
        off = np.array(spec.offsets[i], dtype=float)

        def at(t: float, nb: Neighbors, own: np.ndarray) -> DifferentialGameSpec:
            lead = nb.get(spec.leader)
            if lead is None:
                raise LookupError(f"leader '{spec.leader}' is not in the neighbour table")
            return DifferentialGameSpec(params, lead[0] + off, lead[1])

        return Prepared(spec, get_law(spec.law), 0.0, at, f"F={params.F:g}, slot = {spec.leader} + {tuple(off)}")
    r, w = spec.gains.get("slot_radius", math.nan), spec.gains.get("slot_rate", math.nan)
    if not (math.isfinite(r) and r > 0 and math.isfinite(w)):
        raise ValueError("differential_game without a leader needs gains slot_radius > 0 (m) and slot_rate (rad/s)")
    reach = params.reachability_circle(r, w)
    phase = 2.0 * math.pi * i / max(len(spec.members), 1)
    c = np.array(spec.center, dtype=float)
    alt = spec.altitude if math.isfinite(spec.altitude) else c[2]

    def circle(t: float, nb: Neighbors, own: np.ndarray) -> DifferentialGameSpec:
        a = phase + w * t
        pos = np.array([c[0] + r * math.cos(a), c[1] + r * math.sin(a), alt])
        vel = np.array([-r * w * math.sin(a), r * w * math.cos(a), 0.0])
        acc = np.array([-r * w * w * math.cos(a), -r * w * w * math.sin(a), 0.0])
        return DifferentialGameSpec(params, pos, vel, acc)

    verdict = "reachable" if reach.reachable else f"NOT reachable ({reach.reason})"
    return Prepared(spec, get_law(spec.law), 0.0, circle, f"F={params.F:g}, circle r={r:g} m w={w:g} rad/s: {verdict}")


def _prepare_consensus(spec: SpecView, vehicle_id: str) -> Prepared:
    if not spec.leader:
        raise ValueError("consensus_4th_order needs a leader (agent N+1)")
    n = len(spec.members) + 1
    if spec.adjacency_size != n or len(spec.adjacency) != n * n:
        raise ValueError(
            f"adjacency must be {n} x {n} over members + leader, got size {spec.adjacency_size} with {len(spec.adjacency)} entries"
        )
    betas = [spec.gains.get(f"beta{k}", math.nan) for k in range(4)]
    if not all(math.isfinite(b) for b in betas):
        raise ValueError("consensus_4th_order needs gains beta0, beta1, beta2, beta3")
    if len(spec.offsets) not in (len(spec.members), n):
        raise ValueError(f"{len(spec.offsets)} offsets for {len(spec.members)} members")
    params = ConsensusParams.from_mapping(
        {
            "adjacency": list(spec.adjacency),
            "adjacency_size": n,
            "beta": betas,
            "dt": spec.dt,
            "offsets": [list(o[:2]) for o in spec.offsets],
            "leader_connected_option": spec.leader_connected_option,
            "members": list(spec.members),
            "leader": spec.leader,
            "altitude": spec.altitude,
        }
    )
    val = params.validation
    if not val.ok:
        raise ValueError(f"consensus spec rejected: {val.message()}")
    _member_index(spec, vehicle_id)

    def at(t: float, nb: Neighbors, own: np.ndarray) -> ConsensusAgentParams:
        return ConsensusAgentParams(spec=params, self_id=vehicle_id, own_higher=own)

    summary = f"beta={betas}, dt={spec.dt:g} s, {val.message()}"
    return Prepared(spec, get_law(spec.law), spec.dt, at, summary)


_PREPARE = {
    "bearing_circular": _prepare_bearing,
    "differential_game": _prepare_game,
    "consensus_4th_order": _prepare_consensus,
}


def prepare(spec: SpecView, vehicle_id: str) -> Prepared:
    """Validate `spec` for `vehicle_id`; ValueError with the reason if it cannot be flown."""
    bad = [k for k, v in spec.gains.items() if not math.isfinite(v)]
    if bad:
        raise ValueError(f"non-finite gains: {bad}")
    f = _PREPARE.get(spec.law)
    if f is None:
        raise ValueError(f"unknown formation law '{spec.law}' (known: {', '.join(_PREPARE)})")
    return f(spec, vehicle_id)
