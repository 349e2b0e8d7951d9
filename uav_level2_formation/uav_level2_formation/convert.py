"""Message <-> core conversions of level 2."""

from __future__ import annotations

import math

import numpy as np

from uav_level2_formation.formation_setup import Neighbors, SpecView
from uav_level2_formation.laws.base import GuidanceOutput
from uav_team_msgs.msg import FormationSpec, GuidanceCommand, NeighborTable

_MODES = {
    "heading_rate": GuidanceCommand.MODE_HEADING_RATE,
    "acceleration": GuidanceCommand.MODE_ACCELERATION,
    "velocity": GuidanceCommand.MODE_VELOCITY,
}


def gains_of(spec: FormationSpec) -> dict[str, float]:
    """The spec's gains as a mapping; raises ValueError on malformed gains."""
    if len(spec.gain_names) != len(spec.gain_values):
        raise ValueError(
            f"gain_names ({len(spec.gain_names)}) and gain_values ({len(spec.gain_values)}) differ in length"
        )
    if len(set(spec.gain_names)) != len(spec.gain_names):
        raise ValueError(f"duplicate gain names in {list(spec.gain_names)}")
    out = {str(n): float(v) for n, v in zip(spec.gain_names, spec.gain_values, strict=True)}
    bad = [n for n, v in out.items() if not math.isfinite(v)]
    if bad:
        raise ValueError(f"non-finite gains: {bad}")
    return out


def spec_view(spec: FormationSpec) -> SpecView:
    """The message as plain data for `formation_setup.prepare` (ValueError on malformed gains)."""
    return SpecView(
        law=spec.law,
        formation_id=spec.formation_id,
        members=tuple(spec.members),
        leader=spec.leader,
        target_id=spec.target_id,
        adjacency=tuple(float(a) for a in spec.adjacency),
        adjacency_size=int(spec.adjacency_size),
        offsets=tuple((o.x, o.y, o.z) for o in spec.offsets),
        center=(spec.center.x, spec.center.y, spec.center.z),
        has_center=spec.has_center,
        gains=gains_of(spec),
        dt=float(spec.dt),
        altitude=float(spec.altitude),
        airspeed=float(spec.airspeed),
        leader_connected_option=spec.leader_connected_option,
    )


def neighbors_of(table: NeighborTable | None) -> Neighbors:
    if table is None:
        return Neighbors()
    ok = [
        n
        for n in table.neighbors
        if all(
            math.isfinite(v)
            for v in (n.position.x, n.position.y, n.position.z, n.velocity.x, n.velocity.y, n.velocity.z)
        )
    ]
    return Neighbors(
        ids=tuple(n.vehicle_id for n in ok),
        positions=np.array([(n.position.x, n.position.y, n.position.z) for n in ok]).reshape(-1, 3),
        velocities=np.array([(n.velocity.x, n.velocity.y, n.velocity.z) for n in ok]).reshape(-1, 3),
    )


def guidance_msg(out: GuidanceOutput, vehicle_id: str, stamp) -> GuidanceCommand:
    m = GuidanceCommand()
    m.header.stamp = stamp
    m.header.frame_id = "map"
    m.vehicle_id = vehicle_id
    m.mode = _MODES[out.mode]
    nan = float("nan")
    acc = out.acceleration if out.mode == "acceleration" else np.full(3, nan)
    vel = out.velocity if out.mode == "velocity" else np.full(3, nan)
    m.acceleration.x, m.acceleration.y, m.acceleration.z = (float(x) for x in acc)
    m.velocity.x, m.velocity.y, m.velocity.z = (float(x) for x in vel)
    m.heading = nan
    m.heading_rate = float(out.heading_rate) if out.mode == "heading_rate" else nan
    m.altitude = float(out.altitude)
    m.airspeed = float(out.airspeed)
    m.law = out.law
    return m
