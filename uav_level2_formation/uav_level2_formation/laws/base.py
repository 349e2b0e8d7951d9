"""The one interface shared by the formation laws (ARCHITECTURE.md §5, §6).

Every formation law -- bearing-only circular (seed 002, §6.3), the
differential-game pursuit (seed 000, §6.1) and the 4th-order consensus
(seed 001, §6.2) -- maps

    own state + neighbour table + bearings + spec parameters -> guidance command

through :class:`FormationLaw`.  The formation control agent picks one by the
``law`` name of its task's FormationSpec with :func:`get_law`.

All types are frozen dataclasses holding read-only float arrays; no rclpy,
no global state, no I/O.  Units: SI, ENU map frame, yaw CCW from +x wrapped
to (-pi, pi], bearings CCW from the vehicle's heading in [0, 2*pi).
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "GUIDANCE_MODES",
    "LawInput",
    "GuidanceOutput",
    "FormationLaw",
    "available_laws",
    "get_law",
]

#: Modes of a GuidanceCommand, i.e. which field of :class:`GuidanceOutput` is the command.
GUIDANCE_MODES: tuple[str, ...] = ("heading_rate", "acceleration", "velocity")


def _frozen_array(value: ArrayLike, shape: tuple[int | None, ...], name: str) -> NDArray[np.float64]:
    """Copy to a read-only float array and check its shape (None = any length)."""
    a = np.array(value, dtype=float)
    if a.ndim != len(shape) or any(s is not None and a.shape[k] != s for k, s in enumerate(shape)):
        want = "(" + ", ".join("M" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
        raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    a.setflags(write=False)
    return a


def _empty(*shape: int) -> NDArray[np.float64]:
    return np.zeros(shape, dtype=float)


@dataclass(frozen=True)
class LawInput:
    """Everything a formation law may use at one control instant.

    Own state:
        position: (3,) m, ENU map frame.
        velocity: (3,) m/s, ENU (ground velocity).
        yaw: heading, rad, ENU, CCW from +x, in (-pi, pi].
        speed: airspeed, m/s.

    Neighbour table (communication; M rows, may be empty):
        neighbor_ids: tuple of M vehicle ids.
        neighbor_positions: (M, 3) m.  neighbor_velocities: (M, 3) m/s.

    Bearings (sensing; seed 002 eq. (3) inputs):
        target_bearing: ``alpha_i`` in [0, 2*pi), or None when there is no
            target (or it is not seen).  NaN is treated like None.
        bearings: (K,) ``alpha_ij`` in [0, 2*pi) to the other vehicles; NaN =
            not seen.  Ordered like ``bearing_ids``.
        bearing_ids: ids of the bearings.  ``None`` (default) means "the same
            order as ``neighbor_ids``", and then K must equal M.  Pass explicit
            ids (K of them) when the bearings do not follow the neighbour
            table, e.g. bearings from the sensor with an empty table: a
            bearing-only law needs no identities (seed 002).

    Target motion (optional):
        target_velocity: (2,) m/s ENU ground velocity of the target, or None
            (unknown: a law flies the static-target form).  From the local
            situation's target track (situation/target_motion.py).

    t: time of the instant, s.
    """

    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    yaw: float
    speed: float
    neighbor_ids: tuple[str, ...] = ()
    neighbor_positions: NDArray[np.float64] = field(default_factory=lambda: _empty(0, 3))
    neighbor_velocities: NDArray[np.float64] = field(default_factory=lambda: _empty(0, 3))
    target_bearing: float | None = None
    bearings: NDArray[np.float64] = field(default_factory=lambda: _empty(0))
    bearing_ids: tuple[str, ...] | None = None
    t: float = 0.0
    target_velocity: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        s = object.__setattr__
        s(self, "position", _frozen_array(self.position, (3,), "position"))
        s(self, "velocity", _frozen_array(self.velocity, (3,), "velocity"))
        ids = tuple(str(i) for i in self.neighbor_ids)
        s(self, "neighbor_ids", ids)
        m = len(ids)
        s(
            self,
            "neighbor_positions",
            _frozen_array(np.reshape(self.neighbor_positions, (-1, 3)), (m, 3), "neighbor_positions"),
        )
        s(
            self,
            "neighbor_velocities",
            _frozen_array(np.reshape(self.neighbor_velocities, (-1, 3)), (m, 3), "neighbor_velocities"),
        )
        b = _frozen_array(np.reshape(self.bearings, (-1,)), (None,), "bearings")
        s(self, "bearings", b)
        if self.bearing_ids is None:
            if b.shape[0] != m:
                raise ValueError(
                    f"bearings has {b.shape[0]} entries but there are {m} neighbours; "
                    "pass bearing_ids when bearings are not in neighbour-table order"
                )
        else:
            bids = tuple(str(i) for i in self.bearing_ids)
            if len(bids) != b.shape[0]:
                raise ValueError(f"bearing_ids has {len(bids)} ids but bearings has {b.shape[0]} entries")
            s(self, "bearing_ids", bids)
        tb = self.target_bearing
        s(self, "target_bearing", None if tb is None or not math.isfinite(float(tb)) else float(tb))
        tv = self.target_velocity
        if tv is not None:
            vx, vy = (float(v) for v in tv)
            s(self, "target_velocity", (vx, vy) if math.isfinite(vx) and math.isfinite(vy) else None)
        for name in ("yaw", "speed", "t"):
            v = float(getattr(self, name))
            if not math.isfinite(v):
                raise ValueError(f"{name} must be finite, got {v!r}")
            s(self, name, v)


@dataclass(frozen=True)
class GuidanceOutput:
    """A guidance command (maps to uav_team_msgs/GuidanceCommand).

    Attributes:
        mode: one of :data:`GUIDANCE_MODES`; says which field is the command.
        heading_rate: commanded turn rate, rad/s (CCW positive); mode 'heading_rate'.
        acceleration: (3,) desired acceleration, m/s^2 ENU; mode 'acceleration'.
        velocity: (3,) desired velocity, m/s ENU; mode 'velocity'.
        altitude: altitude to hold, m (NaN = hold the current one).
        airspeed: airspeed to hold, m/s (NaN = hold the current one).
        law: name of the law that produced it.
        diagnostics: read-only mapping of extra values for logging (floats, ints, bools, str).
    Fields not selected by ``mode`` are zero.
    """

    mode: str
    law: str
    heading_rate: float = 0.0
    acceleration: NDArray[np.float64] = field(default_factory=lambda: _empty(3))
    velocity: NDArray[np.float64] = field(default_factory=lambda: _empty(3))
    altitude: float = math.nan
    airspeed: float = math.nan
    diagnostics: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.mode not in GUIDANCE_MODES:
            raise ValueError(f"mode must be one of {GUIDANCE_MODES}, got {self.mode!r}")
        s = object.__setattr__
        s(self, "acceleration", _frozen_array(self.acceleration, (3,), "acceleration"))
        s(self, "velocity", _frozen_array(self.velocity, (3,), "velocity"))
        for name in ("heading_rate", "altitude", "airspeed"):
            s(self, name, float(getattr(self, name)))
        if self.mode == "heading_rate" and not math.isfinite(self.heading_rate):
            raise ValueError(f"heading_rate must be finite in mode 'heading_rate', got {self.heading_rate!r}")
        s(self, "diagnostics", MappingProxyType(dict(self.diagnostics)))


@runtime_checkable
class FormationLaw(Protocol):
    """A formation law: stateless map from :class:`LawInput` to :class:`GuidanceOutput`.

    ``spec_params`` is the law's own frozen parameter dataclass, or a mapping
    of the FormationSpec gains that the law converts (and validates) itself.
    """

    name: str

    def compute(self, inp: LawInput, spec_params: Any) -> GuidanceOutput:
        """Return the guidance command for one vehicle at one instant."""
        ...


# name -> "module:attribute", resolved lazily (modules relative to this package).
# Add the differential-game and consensus laws here when they land.
_LAWS: Mapping[str, str] = MappingProxyType(
    {
        "bearing_circular": ".bearing_circular:BearingCircularLaw",
        "consensus_4th_order": ".consensus:ConsensusLaw",
        "differential_game": ".differential_game:DifferentialGameLaw",
    }
)


def available_laws() -> tuple[str, ...]:
    """Names accepted by :func:`get_law`."""
    return tuple(sorted(_LAWS))


def get_law(name: str) -> FormationLaw:
    """Return a new instance of the law called ``name`` (e.g. FormationSpec.law).

    Raises:
        ValueError: unknown name (the message lists the known ones).
    """
    try:
        target = _LAWS[name]
    except KeyError:
        raise ValueError(f"unknown formation law {name!r}; known laws: {', '.join(available_laws())}") from None
    module_name, attr = target.split(":")
    module = importlib.import_module(module_name, package=__package__)
    law = getattr(module, attr)()
    return law
