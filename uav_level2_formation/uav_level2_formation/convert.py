"""Message <-> core conversions of level 2."""

from __future__ import annotations

import math

import numpy as np

from uav_level2_formation.laws.base import GuidanceOutput
from uav_level2_formation.laws.bearing_circular import BearingCircularParams
from uav_team_msgs.msg import FormationSpec, GuidanceCommand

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


def bearing_params(spec: FormationSpec) -> BearingCircularParams:
    """BearingCircularParams of a bearing_circular spec (validated, feasible)."""
    g = gains_of(spec)
    p = BearingCircularParams.from_mapping({**g, "altitude": spec.altitude, "airspeed": spec.airspeed})
    p.check_feasible()
    return p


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
