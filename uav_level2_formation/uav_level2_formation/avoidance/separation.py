"""Separation safety filter for a heading-rate command (obstacle avoidance core).

Sits between the formation law and vehicle control (ARCHITECTURE.md §5,
obstacle_avoidance_agent): it keeps the formation's turn-rate command
untouched while the airspace is clear and overrides it, turning away, when a
neighbour threatens the safety radius.  Seed 002 notes its law "does not
ensure collision avoidance between the agents when new agents are added";
this filter is the project's answer for the heading-rate laws.

Threat test (vectorised over the M neighbours, constant-velocity prediction
in 3-D, relative position ``r = p_j - p_own``, relative velocity
``v = v_j - v_own``):

* time of closest approach ``t_cpa = -(r . v) / |v|^2`` (0 if ``|v| = 0``);
* the window ``[0, lookahead]``: ``t_c = clip(t_cpa, 0, lookahead)``, and
  ``d_min = |r + v t_c|``, the smallest predicted distance in the window;
* neighbour j is a **threat** if it is inside the safety radius now
  (``|r| < R_s``, reason ``"inside_safety_radius"``) or its predicted
  closest approach inside the look-ahead is inside it (``d_min < R_s``,
  reason ``"predicted_conflict"``).

If there is no threat the command is returned **unchanged** (the very same
object, bit-identical) with ``None``.

Otherwise the most threatening neighbour is the one with the smallest
``d_min`` (ties: earliest ``t_c``).  The avoidance turn is at the limit and
away from its bearing: with ``beta`` its horizontal bearing relative to the
heading in (-pi, pi], ``omega_avoid = -sign(beta) * omega_max``; a neighbour
within ``head_on_deg`` of dead ahead or dead astern gets a right turn
(``-omega_max``), the rules-of-the-air head-on convention, so two vehicles
running the same filter turn apart instead of into each other.

Blend: ``omega_safe = (1 - w) * omega_cmd + w * omega_avoid``, clipped to
``[-omega_max, omega_max]``, with

* ``w = 1`` when the neighbour is inside the safety radius now;
* for a predicted conflict, ``w = clip((1 - t_c / lookahead) * margin *
  omega_req / omega_max, 0, 1)`` where ``omega_req = 2 (R_s - d_min) /
  (V t_c^2)`` is the turn rate that, held from now, moves this vehicle
  sideways by the missing clearance ``R_s - d_min`` by the time of closest
  approach (small-angle arc: lateral offset ``V omega t^2 / 2``), and
  ``margin`` (default 2) covers the approximation and a non-cooperating
  neighbour.

So the weight is 0 at both edges of the predicted-conflict region
(``d_min -> R_s`` and ``t_c -> lookahead``: continuous with pass-through
there), grows smoothly as the encounter gets nearer and deeper, reaches a
full turn at the limit once there is just enough time left to clear, and is
1 inside ``R_s``.  Because ``|omega_cmd| <= omega_max`` after clipping, the
blended command never turns towards the threat faster than the formation
command did.  The filter does not guarantee ``R_s``: a neighbour that turns
into this vehicle, or a conflict first seen inside the look-ahead with less
time than needed, can still close below it (the performance measurement
reports separation minima).

Neighbour rows containing NaN (stale / unknown) are ignored.  Pure numpy:
no rclpy, no global state, no I/O.

:class:`BlendFilter` is this filter behind the safety-filter protocol
(avoidance/base.py, registered as ``"blend"``): the neighbours only (it does
not see obstacles), with the agent's ``lookahead``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from uav_team_common.geometry import wrap_pi_f as _wrap_pi

from .base import FilterInput, FilterOutput

__all__ = ["BlendFilter", "SeparationIntervention", "filter_heading_rate"]

REASON_INSIDE: str = "inside_safety_radius"
REASON_PREDICTED: str = "predicted_conflict"


@dataclass(frozen=True)
class SeparationIntervention:
    """Why and how the filter changed the command.

    Attributes:
        neighbor_index: row of the most threatening neighbour in the inputs.
        distance: its current distance, m (3-D).
        time_to_cpa: time to its closest approach, s (unclipped; <= 0 when
            already diverging).
        miss_distance: smallest predicted distance within the look-ahead, m.
        bearing: its horizontal bearing relative to the own heading, rad in (-pi, pi].
        weight: blend weight w in [0, 1] of the avoidance turn.
        omega_cmd: the incoming command, rad/s.
        omega_safe: the returned command, rad/s.
        reason: ``"inside_safety_radius"`` or ``"predicted_conflict"``.
    """

    neighbor_index: int
    distance: float
    time_to_cpa: float
    miss_distance: float
    bearing: float
    weight: float
    omega_cmd: float
    omega_safe: float
    reason: str


def filter_heading_rate(
    own_position: ArrayLike,
    own_velocity: ArrayLike,
    own_yaw: float,
    omega_cmd: float,
    neighbor_positions: ArrayLike,
    neighbor_velocities: ArrayLike,
    safety_radius: float,
    omega_max: float,
    *,
    lookahead: float = 5.0,
    head_on_deg: float = 2.0,
    margin: float = 2.0,
) -> tuple[float, SeparationIntervention | None]:
    """Return ``(omega_safe, intervention)`` for one vehicle (see module docstring).

    Args:
        own_position: (3,) m ENU.  own_velocity: (3,) m/s ENU.
        own_yaw: heading, rad ENU (CCW from +x).
        omega_cmd: formation turn-rate command, rad/s.
        neighbor_positions: (M, 3) m.  neighbor_velocities: (M, 3) m/s.
            (2-D inputs (2,)/(M, 2) are accepted and treated as z = 0.)
        safety_radius: R_s, m (> 0).
        omega_max: turn-rate limit, rad/s (> 0, finite).
        lookahead: prediction horizon for closest approach, s (>= 0; 0 =
            react only to neighbours already inside R_s).  Default 5 s, about
            the time a 15 m/s MAV needs for a half turn at 0.65 rad/s.
        head_on_deg: half-width of the dead-ahead / dead-astern cone where
            the turn is always to the right, degrees (>= 0).
        margin: safety factor on the required turn rate of a predicted
            conflict (>= 1 recommended; > 0).

    Returns:
        ``(omega_cmd, None)`` -- the same object -- when no neighbour is a
        threat; otherwise the filtered command and a
        :class:`SeparationIntervention`.
    """
    if not (math.isfinite(safety_radius) and safety_radius > 0.0):
        raise ValueError(f"safety_radius must be finite and > 0 m, got {safety_radius!r}")
    if not (math.isfinite(omega_max) and omega_max > 0.0):
        raise ValueError(f"omega_max must be finite and > 0 rad/s, got {omega_max!r}")
    if not (math.isfinite(lookahead) and lookahead >= 0.0):
        raise ValueError(f"lookahead must be finite and >= 0 s, got {lookahead!r}")
    if not (math.isfinite(margin) and margin > 0.0):
        raise ValueError(f"margin must be finite and > 0, got {margin!r}")
    if not (math.isfinite(head_on_deg) and 0.0 <= head_on_deg < 90.0):
        raise ValueError(f"head_on_deg must be in [0, 90) degrees, got {head_on_deg!r}")

    p0 = _as3(np.asarray(own_position, dtype=float).reshape(1, -1))[0]
    v0 = _as3(np.asarray(own_velocity, dtype=float).reshape(1, -1))[0]
    pj = _as3(np.atleast_2d(np.asarray(neighbor_positions, dtype=float)))
    vj = _as3(np.atleast_2d(np.asarray(neighbor_velocities, dtype=float)))
    if pj.size == 0:
        return omega_cmd, None
    if pj.shape != vj.shape:
        raise ValueError(f"neighbor_positions {pj.shape} and neighbor_velocities {vj.shape} must match")

    r = pj - p0
    v = vj - v0
    valid = np.all(np.isfinite(r), axis=1) & np.all(np.isfinite(v), axis=1)
    r = np.where(valid[:, None], r, 0.0)
    v = np.where(valid[:, None], v, 0.0)
    dist = np.linalg.norm(r, axis=1)
    vv = np.einsum("ij,ij->i", v, v)
    rv = np.einsum("ij,ij->i", r, v)
    with np.errstate(invalid="ignore", divide="ignore"):
        t_cpa = np.where(vv > 1e-12, -rv / np.where(vv > 1e-12, vv, 1.0), 0.0)
    t_c = np.clip(t_cpa, 0.0, lookahead)
    d_min = np.linalg.norm(r + v * t_c[:, None], axis=1)

    inside = valid & (dist < safety_radius)
    predicted = valid & (d_min < safety_radius)
    threat = inside | predicted
    if not np.any(threat):
        return omega_cmd, None

    # Most threatening: smallest predicted distance, then earliest closest approach.
    order = np.lexsort((np.where(threat, t_c, np.inf), np.where(threat, d_min, np.inf)))
    j = int(order[0])

    beta = float(_wrap_pi(math.atan2(r[j, 1], r[j, 0]) - own_yaw))
    cone = math.radians(head_on_deg)
    if abs(beta) <= cone or abs(beta) >= math.pi - cone or r[j, 0] == r[j, 1] == 0.0:
        turn = -1.0  # head-on / dead astern / coincident: turn right
    else:
        turn = -math.copysign(1.0, beta)  # away from the neighbour's side
    omega_avoid = turn * omega_max

    if inside[j]:
        w, reason = 1.0, REASON_INSIDE
    else:
        reason = REASON_PREDICTED
        tc = float(t_c[j])
        speed = max(float(np.hypot(v0[0], v0[1])), 1.0)
        if lookahead <= 0.0 or tc <= 1e-6:
            w = 1.0
        else:
            omega_req = 2.0 * (safety_radius - float(d_min[j])) / (speed * tc * tc)
            w = (1.0 - tc / lookahead) * margin * omega_req / omega_max
    w = min(max(w, 0.0), 1.0)
    cmd = min(max(float(omega_cmd), -omega_max), omega_max)
    omega_safe = min(max((1.0 - w) * cmd + w * omega_avoid, -omega_max), omega_max)

    return omega_safe, SeparationIntervention(
        neighbor_index=j,
        distance=float(dist[j]),
        time_to_cpa=float(t_cpa[j]),
        miss_distance=float(d_min[j]),
        bearing=beta,
        weight=w,
        omega_cmd=float(omega_cmd),
        omega_safe=float(omega_safe),
        reason=reason,
    )


class BlendFilter:
    """:func:`filter_heading_rate` as a :class:`~uav_level2_formation.avoidance.base.SafetyFilter`.

    Neighbours only (obstacles are not its business); ``lookahead`` from the
    agent parameters (a missing one: the function's default).
    """

    name = "blend"
    parameters: tuple[str, ...] = ("lookahead",)

    def filter(self, inp: FilterInput) -> FilterOutput:
        kwargs = {"lookahead": float(inp.params["lookahead"])} if "lookahead" in inp.params else {}
        omega, why = filter_heading_rate(
            inp.position,
            inp.velocity,
            inp.yaw,
            inp.omega_cmd,
            inp.neighbor_positions,
            inp.neighbor_velocities,
            inp.safety_radius,
            inp.omega_max,
            **kwargs,
        )
        if why is None:
            return FilterOutput(inp.omega_cmd)
        reason = (
            f"{why.reason}: {inp.neighbor_ids[why.neighbor_index]} at {why.distance:.1f} m, "
            f"predicted miss {why.miss_distance:.1f} m in {max(why.time_to_cpa, 0.0):.1f} s"
        )
        return FilterOutput(float(omega), True, reason, why)


def _as3(a: np.ndarray) -> np.ndarray:
    """(M, 2|3) -> (M, 3), padding z = 0."""
    if a.size == 0:
        return np.zeros((0, 3))
    if a.ndim != 2 or a.shape[1] not in (2, 3):
        raise ValueError(f"expected (M, 2) or (M, 3) positions/velocities, got shape {a.shape}")
    if a.shape[1] == 2:
        a = np.hstack([a, np.zeros((a.shape[0], 1))])
    return a
