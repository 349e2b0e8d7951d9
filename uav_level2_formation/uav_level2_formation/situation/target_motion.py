"""The velocity of the formation's target from the local situation's tracks (issue 13, deliverable 2).

The bearing law flies in the target's frame when it knows the target's ground velocity
(`laws.bearing_circular.target_frame_commands`); without it, a ring about a target moving at
|v| lags it by about 2|v|(rho + n_i)/(k rho) (docs/bearing_law.md). Bearings carry no range, so the
velocity comes from the local situation awareness agent's tracker (`local/situation`: filtered
position and velocity of every detection, with covariance). This module picks the track that is the
target seen in the bearing, and refuses one that is not physically plausible:

- class TARGET, updated within `max_age` s;
- its line of sight from the own position within `max_angle` of the target bearing (heading-relative
  bearing + own heading: the same line, to the resolution of the sensor and the track);
- finite velocity with a 1-sigma per axis of at most `max_sigma` m/s and a speed of at most
  `max_speed` m/s.

Among several, the one closest in angle. None when there is none: the law then flies the
static-target form, as before. Pure Python: no rclpy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from uav_team_common.geometry import wrap_pi_f
from uav_team_common.vocabulary import DetectionClass


@dataclass(frozen=True)
class TrackView:
    """What this module reads of a uav_team_msgs/ObstacleTrack."""

    object_class: int
    x: float
    y: float
    vx: float
    vy: float
    var_vx: float  # m^2/s^2 (covariance[10] of the 4x4 [x, y, vx, vy])
    var_vy: float  # covariance[15]
    age: float  # s


@dataclass(frozen=True)
class TargetMotionConfig:
    max_age: float = 2.0
    max_angle: float = math.radians(10.0)
    max_sigma: float = 2.0
    max_speed: float = 30.0


def target_velocity(
    tracks: Sequence[TrackView],
    own_xy: tuple[float, float],
    own_yaw: float,
    target_bearing: float | None,
    cfg: TargetMotionConfig = TargetMotionConfig(),  # noqa: B008 (frozen)
) -> tuple[float, float] | None:
    """(vx, vy) m/s ENU of the target seen at `target_bearing` (rad, heading-relative), or None."""
    if target_bearing is None or not math.isfinite(target_bearing) or not math.isfinite(own_yaw):
        return None
    los = own_yaw + target_bearing
    best: tuple[float, tuple[float, float]] | None = None
    for t in tracks:
        if t.object_class != DetectionClass.TARGET or not (0.0 <= t.age <= cfg.max_age):
            continue
        vals = (t.x, t.y, t.vx, t.vy, t.var_vx, t.var_vy)
        if not all(math.isfinite(v) for v in vals):
            continue
        if t.var_vx < 0.0 or t.var_vy < 0.0 or max(t.var_vx, t.var_vy) > cfg.max_sigma**2:
            continue
        if math.hypot(t.vx, t.vy) > cfg.max_speed:
            continue
        dx, dy = t.x - own_xy[0], t.y - own_xy[1]
        if math.hypot(dx, dy) < 1e-6:
            continue
        off = abs(wrap_pi_f(math.atan2(dy, dx) - los))
        if off <= cfg.max_angle and (best is None or off < best[0]):
            best = (off, (t.vx, t.vy))
    return None if best is None else best[1]
