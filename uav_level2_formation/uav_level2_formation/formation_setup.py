"""From a FormationSpec to the law and parameters one vehicle flies (pure, no rclpy).

`SpecView` is the FormationSpec message as plain data; `prepare` validates it
for one vehicle and returns a `Prepared` formation whose `params_at` gives the
law parameters at time t from the neighbour table. A spec that cannot be flown
raises ValueError saying why (the agent then keeps its previous formation).

`prepare` checks what every spec needs (finite gains, a registered law), then
asks the law named by `spec.law` (laws/base.py's registry, `get_law`) for its
spec check, the law's `prepare(spec, vehicle_id)`; a law without one gets
`generic_prepare`.

Spec conventions per law (gain names in FormationSpec.gain_names; each law's
`prepare` is the check):
- bearing_circular (laws/bearing_circular.py): gains k, rho, omega_max and
  optionally ground_frame (1 = the wind-compensated ground-track form, default;
  0 = the seed's eq. (3) on heading-relative bearings) and wind_rho_gain (the
  wind schedule of rho, 0 = off); altitude, airspeed; target_id / has_center
  select the target bearing (seed 002; laws/bearing_circular.py, "Wind").
- differential_game (laws/differential_game.py): gains F (m/s^2), k_drag (1/s)
  and optionally any other DifferentialGameParams field (horizon,
  terminal_threshold, linear_gain, safety_radius, ...). The slot is the
  leader's position + this member's offset when `leader` is set (leader from
  the neighbour table); otherwise member i of n rides a circle about `center`
  with gains slot_radius (m) and slot_rate (rad/s) at phase 2*pi*i/n (seed
  000's circular-trajectory experiments).
- consensus_4th_order (laws/consensus.py): adjacency over members + leader
  (leader last), gains beta0..beta3, dt, offsets per member,
  leader_connected_option (seed 001); validated (Routh-Hurwitz and sampled
  spectral radius) before it is accepted.
- any other registered law without a `prepare`: `generic_prepare`.
"""

from __future__ import annotations

import math
from dataclasses import replace
from types import MappingProxyType

from uav_level2_formation.laws.base import (
    FormationLaw,
    Neighbors,
    Prepared,
    PreparesSpec,
    SpecView,
    Vec3,
    available_laws,
    get_law,
    member_index,
)

__all__ = ["Neighbors", "Prepared", "SpecView", "Vec3", "generic_prepare", "prepare"]


def generic_prepare(spec: SpecView, vehicle_id: str, law: FormationLaw) -> Prepared:
    """The spec check of a law that has none of its own: what every spec needs.

    - the gains are finite (checked by :func:`prepare` for every law);
    - when the spec lists members, ``vehicle_id`` is one of them (no members: every vehicle flies it);
    - every gain named in the law's optional ``required_gains`` is given.

    The law runs at the agent's rate, and its ``spec_params`` is the spec itself (a :class:`SpecView`
    with read-only gains): the law reads the gains and fields it needs (and refuses bad values with
    ValueError in ``compute``: the agent then logs it and sends nothing).
    """
    if spec.members:
        member_index(spec, vehicle_id)
    missing = [g for g in getattr(law, "required_gains", ()) if g not in spec.gains]
    if missing:
        raise ValueError(f"{spec.law} needs gain(s) {missing}")
    view = replace(spec, gains=MappingProxyType(dict(spec.gains)))
    gains = ", ".join(f"{k}={v:g}" for k, v in view.gains.items()) or "none"
    return Prepared(view, law, 0.0, lambda t, nb, own: view, f"gains {gains} (generic spec check)")


def prepare(spec: SpecView, vehicle_id: str) -> Prepared:
    """Validate `spec` for `vehicle_id`; ValueError with the reason if it cannot be flown."""
    bad = [k for k, v in spec.gains.items() if not math.isfinite(v)]
    if bad:
        raise ValueError(f"non-finite gains: {bad}")
    try:
        law = get_law(spec.law)
    except ValueError:
        raise ValueError(f"unknown formation law '{spec.law}' (known: {', '.join(available_laws())})") from None
    except TypeError as exc:  # a broken registration: refuse the spec, do not take the agent down
        raise ValueError(str(exc)) from None
    if isinstance(law, PreparesSpec):
        prepared = law.prepare(spec, vehicle_id)
        if not isinstance(prepared, Prepared):
            raise ValueError(f"formation law {spec.law!r}: prepare() returned {type(prepared).__name__}, not Prepared")
        return prepared
    return generic_prepare(spec, vehicle_id, law)
