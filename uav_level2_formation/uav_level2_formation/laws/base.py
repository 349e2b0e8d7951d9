"""The one interface shared by the formation laws (ARCHITECTURE.md §5, §6).

Every formation law -- bearing-only circular (seed 002, §6.3), the
differential-game pursuit (seed 000, §6.1) and the 4th-order consensus
(seed 001, §6.2) -- maps

    own state + neighbour table + bearings + spec parameters -> guidance command

through :class:`FormationLaw`.  The formation control agent picks one by the
``law`` name of its task's FormationSpec with :func:`get_law`, and asks it for
its spec check (``prepare``, see :class:`PreparesSpec`) through
``formation_setup.prepare``.

A new law is one module with a class that has a ``name`` and ``compute(inp:
LawInput, params) -> GuidanceOutput`` -- and optionally ``prepare(spec:
SpecView, vehicle_id) -> Prepared`` (its spec check; without one the generic
check of ``formation_setup.generic_prepare`` applies), ``required_gains``
(gains the generic check insists on) and ``uses_bearings`` (the agent then
feeds it the bearings and sends nothing without fresh ones) -- plus its
registration: a line in ``_LAWS`` below (``"name": ".module:Class"``,
resolved lazily by :func:`get_law`), or a call ``register_law("name",
Class)`` at run time (a test registers a toy law that way).

The types are frozen dataclasses (read-only float arrays in LawInput and
GuidanceOutput); no rclpy, no global state but the registry, no I/O.  Units:
SI, ENU map frame, yaw CCW from +x wrapped to (-pi, pi], bearings CCW from
the vehicle's heading in [0, 2*pi).
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable, Mapping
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
    "PreparesSpec",
    "SpecView",
    "Neighbors",
    "Prepared",
    "member_index",
    "available_laws",
    "get_law",
    "register_law",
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


Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class SpecView:
    """The FormationSpec message as plain data (uav_team_msgs/FormationSpec; ``convert.spec_view``).

    ``gains`` maps FormationSpec.gain_names to gain_values; the other fields are the message's.
    """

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
    """A spec accepted for one vehicle: the law to fly and how to get its parameters.

    Attributes:
        spec: the accepted spec.
        law: the law instance that flies it.
        period: s, the rate the law must run at (consensus: its dt); 0 = the agent's rate.
        params_at: ``(t, neighbours, own (2, 2) higher derivatives) -> spec_params`` of
            ``law.compute``; may raise LookupError (e.g. the leader is not in the table: no command).
        summary: one line for the agent's log.
    """

    spec: SpecView
    law: FormationLaw
    period: float
    params_at: Callable[[float, Neighbors, np.ndarray], Any]
    summary: str


def member_index(spec: SpecView, vehicle_id: str) -> int:
    """Index of ``vehicle_id`` in ``spec.members``; ValueError when it is not a member."""
    if vehicle_id not in spec.members:
        raise ValueError(
            f"vehicle {vehicle_id!r} is not a member of formation '{spec.formation_id}' ({list(spec.members)})"
        )
    return spec.members.index(vehicle_id)


@runtime_checkable
class FormationLaw(Protocol):
    """A formation law: map from :class:`LawInput` to :class:`GuidanceOutput`.

    ``spec_params`` is what the spec check's ``Prepared.params_at`` gives: the
    law's own frozen parameter dataclass, or (generic check) the
    :class:`SpecView` itself, whose gains the law converts and validates.

    Optional members (not part of the protocol's isinstance check):
        prepare(spec, vehicle_id) -> Prepared: the law's spec check
            (:class:`PreparesSpec`); without it ``formation_setup.generic_prepare``.
        required_gains: tuple of gain names the generic check requires.
        uses_bearings: True when the law needs the bearings (the agent then
            passes them, selected by the spec's members and target, and sends
            nothing while they are stale).
    An instance is made per accepted spec (:func:`get_law`).
    """

    name: str

    def compute(self, inp: LawInput, spec_params: Any) -> GuidanceOutput:
        """Return the guidance command for one vehicle at one instant."""
        ...


@runtime_checkable
class PreparesSpec(Protocol):
    """A law with its own spec check: the gains and fields a FormationSpec must carry for it."""

    def prepare(self, spec: SpecView, vehicle_id: str) -> Prepared:
        """Validate ``spec`` for ``vehicle_id`` (ValueError with the reason) and return it prepared, with ``law=self``."""
        ...


#: A registration: ``".module:Class"`` (relative to this package) or ``"package.module:Class"``,
#: resolved when the law is first asked for, or the class / factory itself.
Target = str | Callable[[], FormationLaw]

# name -> target. The names level 3 plans are FormationSpec.LAW_* (and the vocabulary's Law enum);
# level 2 flies any registered name a spec carries.
_LAWS: dict[str, Target] = {
    "bearing_circular": ".bearing_circular:BearingCircularLaw",
    "consensus_4th_order": ".consensus:ConsensusLaw",
    "differential_game": ".differential_game:DifferentialGameLaw",
}


def available_laws() -> tuple[str, ...]:
    """Names accepted by :func:`get_law` (the registered ones), sorted."""
    return tuple(sorted(_LAWS))


def register_law(name: str, target: Target, *, replace: bool = False) -> None:
    """Register the law ``target`` (see :data:`Target`) under ``name`` (the FormationSpec.law that selects it).

    Raises:
        ValueError: an empty name, a string target that is not 'module:Class', or a name already
            registered to another target (unless ``replace``).
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"a formation law needs a non-empty name, got {name!r}")
    if isinstance(target, str) and ":" not in target:
        raise ValueError(f"formation law target must be 'module:Class', got {target!r}")
    old = _LAWS.get(name)
    if old is not None and old != target and not replace:
        raise ValueError(f"formation law {name!r} is already registered ({old!r}); pass replace=True to replace it")
    _LAWS[name] = target


def get_law(name: str) -> FormationLaw:
    """Return a new instance of the law called ``name`` (e.g. FormationSpec.law).

    Raises:
        ValueError: unknown name (the message lists the known ones).
        TypeError: the registered target does not make a :class:`FormationLaw`.
    """
    try:
        target = _LAWS[name]
    except KeyError:
        raise ValueError(f"unknown formation law {name!r}; known laws: {', '.join(available_laws())}") from None
    if isinstance(target, str):
        module_name, attr = target.split(":")
        module = importlib.import_module(module_name, package=__package__)
        factory = getattr(module, attr)
    else:
        factory = target
    law = factory()
    if not isinstance(law, FormationLaw):
        raise TypeError(f"formation law {name!r} ({target!r}) lacks name or compute()")
    return law
