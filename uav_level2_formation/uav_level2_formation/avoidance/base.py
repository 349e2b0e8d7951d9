"""The one interface shared by the safety filters of obstacle avoidance (ARCHITECTURE.md §5).

A safety filter sits between formation control and vehicle control: it maps

    own state + the guidance command + neighbour and obstacle tracks + limits -> the filtered command

through :class:`SafetyFilter`, and says whether it changed the command and why.
The obstacle avoidance agent picks one by its ``method`` parameter with
:func:`get_filter`; the names it accepts are :func:`available_filters`.

A new filter is one module with a class that has a ``name``, the names of the
agent parameters it reads (``parameters``) and ``filter(inp: FilterInput) ->
FilterOutput``, plus its registration: a line in ``_FILTERS`` below
(``"name": ".module:Class"``, resolved lazily by :func:`get_filter`), or a
call ``register_filter("name", Class)`` at run time (a test registers a toy
filter that way).

Today's filters: ``"predictive"`` (predictive.py, :class:`PredictiveFilter`)
and ``"blend"`` (separation.py, :class:`BlendFilter`).

The types are frozen dataclasses holding read-only float arrays; no rclpy, no
I/O.  A filter instance is made once per agent and may keep state between
calls.  Units: SI, ENU map frame, yaw CCW from +x, turn rates CCW positive.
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
    "FilterInput",
    "FilterOutput",
    "SafetyFilter",
    "available_filters",
    "get_filter",
    "register_filter",
]


def _frozen(value: ArrayLike, shape: tuple[int, ...], name: str) -> NDArray[np.float64]:
    """Copy to a read-only float array of ``shape`` (a flat or (M, 3) input is reshaped), or ValueError."""
    a = np.array(value, dtype=float)
    want = "(" + ", ".join(str(n) for n in shape) + ("," if len(shape) == 1 else "") + ")"
    try:
        b = a.reshape((-1, *shape[1:]))
    except ValueError:
        raise ValueError(f"{name} must have shape {want}, got {a.shape}") from None
    if b.shape != shape:
        raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    b.setflags(write=False)
    return b


def _no_rows() -> NDArray[np.float64]:
    return np.zeros((0, 3))


def _no_values() -> NDArray[np.float64]:
    return np.zeros(0)


@dataclass(frozen=True)
class FilterInput:
    """Everything a safety filter may use at one instant (one guidance command).

    Own state:
        position: (3,) m.  velocity: (3,) m/s ground velocity.
        yaw: heading, rad.  speed: airspeed (ground speed when unknown), m/s.
        turn_rate: current course rate, rad/s (the coordinated-turn rate of
            the attitude, else estimated from successive velocities; NaN =
            unknown).

    The command to filter:
        omega_cmd: the guidance (formation) turn-rate command, rad/s.

    Neighbours (other vehicles: the team's own reports, then what the detector
    sees of the rest; M rows, may be empty; rows with NaN are to be ignored):
        neighbor_ids: M ids.  neighbor_positions: (M, 3) m, predicted to ``t``.
        neighbor_velocities: (M, 3) m/s.
        neighbor_turn_rates: (M,) rad/s, as the neighbour reported it, else
            estimated; NaN = unknown (none given: all unknown).

    Obstacles (confirmed obstacle / unknown tracks of local situation
    awareness; K rows, may be empty):
        obstacle_ids: K ids.  obstacle_positions: (K, 3) m.
        obstacle_velocities: (K, 3) m/s.  obstacle_radii: (K,) m.

    Limits:
        omega_max: turn-rate limit, rad/s (from the bank limit and the speed).
        safety_radius: keep other vehicles outside this distance, m.
        obstacle_clearance: keep obstacles this far outside their radius, m.
        params: the agent's parameters by name, as they are now (read-only
            mapping): the filter-specific ones (``horizon``, ``lookahead``,
            ...) are read from here; a filter names those it reads in its
            ``parameters``.

    t: time of the instant, s.
    """

    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    yaw: float
    speed: float
    omega_cmd: float
    omega_max: float
    turn_rate: float = math.nan
    neighbor_ids: tuple[str, ...] = ()
    neighbor_positions: NDArray[np.float64] = field(default_factory=_no_rows)
    neighbor_velocities: NDArray[np.float64] = field(default_factory=_no_rows)
    neighbor_turn_rates: NDArray[np.float64] = field(default_factory=_no_values)
    obstacle_ids: tuple[str, ...] = ()
    obstacle_positions: NDArray[np.float64] = field(default_factory=_no_rows)
    obstacle_velocities: NDArray[np.float64] = field(default_factory=_no_rows)
    obstacle_radii: NDArray[np.float64] = field(default_factory=_no_values)
    safety_radius: float = 40.0
    obstacle_clearance: float = 10.0
    params: Mapping[str, Any] = field(default_factory=dict)
    t: float = 0.0

    def __post_init__(self) -> None:
        s = object.__setattr__
        s(self, "position", _frozen(self.position, (3,), "position"))
        s(self, "velocity", _frozen(self.velocity, (3,), "velocity"))
        ids = tuple(str(i) for i in self.neighbor_ids)
        s(self, "neighbor_ids", ids)
        m = len(ids)
        s(self, "neighbor_positions", _frozen(self.neighbor_positions, (m, 3), "neighbor_positions"))
        s(self, "neighbor_velocities", _frozen(self.neighbor_velocities, (m, 3), "neighbor_velocities"))
        rates = self.neighbor_turn_rates
        rates = np.full(m, math.nan) if np.size(rates) == 0 else rates  # none given: all unknown
        s(self, "neighbor_turn_rates", _frozen(rates, (m,), "neighbor_turn_rates"))
        oids = tuple(str(i) for i in self.obstacle_ids)
        s(self, "obstacle_ids", oids)
        k = len(oids)
        s(self, "obstacle_positions", _frozen(self.obstacle_positions, (k, 3), "obstacle_positions"))
        s(self, "obstacle_velocities", _frozen(self.obstacle_velocities, (k, 3), "obstacle_velocities"))
        s(self, "obstacle_radii", _frozen(self.obstacle_radii, (k,), "obstacle_radii"))
        for name in ("yaw", "speed", "omega_cmd", "omega_max", "turn_rate", "safety_radius", "obstacle_clearance", "t"):
            s(self, name, float(getattr(self, name)))
        s(self, "params", MappingProxyType(dict(self.params)))


@dataclass(frozen=True)
class FilterOutput:
    """What a safety filter made of one command.

    Attributes:
        heading_rate: the filtered turn-rate command, rad/s (the command itself
            when it did not intervene).
        intervened: whether it changed the command (the agent counts these).
        reason: why, in a few words with the threat's id, for the log and
            GuidanceCommand.reason ("" when it did not intervene).
        record: the filter's own record of the decision (e.g. predictive.py's
            :class:`~uav_level2_formation.avoidance.predictive.Intervention`),
            for tests and analysis; None when it did not intervene.
    """

    heading_rate: float
    intervened: bool = False
    reason: str = ""
    record: Any = None


@runtime_checkable
class SafetyFilter(Protocol):
    """A safety filter: from :class:`FilterInput` to :class:`FilterOutput`.

    ``parameters``: the names of the agent parameters it reads from
    ``FilterInput.params`` (the agent refuses a filter that reads one it does
    not declare, and logs their values at start).
    """

    name: str
    parameters: tuple[str, ...]

    def filter(self, inp: FilterInput) -> FilterOutput:
        """Return the filtered command for one vehicle at one instant."""
        ...


#: A registration: ``".module:Class"`` (relative to this package) or ``"package.module:Class"``,
#: resolved when the filter is first asked for, or the class / factory itself.
Target = str | Callable[[], SafetyFilter]

# name -> target, in registration order (the agent's default first).
_FILTERS: dict[str, Target] = {
    "predictive": ".predictive:PredictiveFilter",
    "blend": ".separation:BlendFilter",
}


def available_filters() -> tuple[str, ...]:
    """Names accepted by :func:`get_filter`, in registration order."""
    return tuple(_FILTERS)


def register_filter(name: str, target: Target, *, replace: bool = False) -> None:
    """Register the filter ``target`` (see :data:`Target`) under ``name``.

    Raises:
        ValueError: an empty name, or a name already registered to another
            target (unless ``replace``).
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"a safety filter needs a non-empty name, got {name!r}")
    if isinstance(target, str) and ":" not in target:
        raise ValueError(f"safety filter target must be 'module:Class', got {target!r}")
    old = _FILTERS.get(name)
    if old is not None and old != target and not replace:
        raise ValueError(f"safety filter {name!r} is already registered ({old!r}); pass replace=True to replace it")
    _FILTERS[name] = target


def get_filter(name: str) -> SafetyFilter:
    """Return a new instance of the filter called ``name`` (the agent's ``method``).

    Raises:
        ValueError: unknown name (the message lists the known ones).
        TypeError: the registered target does not make a :class:`SafetyFilter`.
    """
    try:
        target = _FILTERS[name]
    except KeyError:
        raise ValueError(f"unknown safety filter {name!r}; known filters: {', '.join(available_filters())}") from None
    if isinstance(target, str):
        module_name, attr = target.split(":")
        module = importlib.import_module(module_name, package=__package__)
        factory = getattr(module, attr)
    else:
        factory = target
    flt = factory()
    if not isinstance(flt, SafetyFilter):
        raise TypeError(f"safety filter {name!r} ({target!r}) lacks name, parameters or filter()")
    return flt
