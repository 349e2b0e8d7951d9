"""Declare node parameters with descriptors (description, unit, range), read-only unless live.

Every agent declares its parameters through `declare`, so `ros2 param describe`
shows what each one means and out-of-range values are refused by rclpy itself.

Parameters tell the truth about run-time changes: a parameter is **read-only**
(rclpy refuses `ros2 param set` with "Trying to set a read-only parameter") unless
the node lists it as live and applies it. A node opts a parameter in with
``declare(node, PARAMS, live=LIVE)`` (LIVE: a module-level tuple of names, which
scripts/gen_config.py reads to mark the generated config files) and applies it in
``on_set(node, PARAMS, {name: handler})``: each handler gets the checked value and
applies it (or raises ValueError to refuse); every applied change is logged.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

#: What `ros2 param describe` shows as the constraint of each kind.
READ_ONLY_NOTE = "read-only: takes effect at start-up only (-p NAME:=VALUE or --params-file)"
LIVE_NOTE = "live: `ros2 param set` applies it at once (logged)"


@dataclass(frozen=True)
class Param:
    """One parameter: name, default, human description, unit and optional range."""

    name: str
    default: Any
    description: str
    unit: str = ""
    min: float | None = None
    max: float | None = None


def _descriptor(p: Param, read_only: bool) -> ParameterDescriptor:
    text = p.description + (f" [{p.unit}]" if p.unit else "")
    d = ParameterDescriptor(
        description=text, read_only=read_only, additional_constraints=READ_ONLY_NOTE if read_only else LIVE_NOTE
    )
    if p.min is not None or p.max is not None:
        if isinstance(p.default, bool):
            pass
        elif isinstance(p.default, int):
            lo = int(p.min) if p.min is not None else -(2**62)
            hi = int(p.max) if p.max is not None else 2**62
            d.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=0)]
        elif isinstance(p.default, float):
            lo = float(p.min) if p.min is not None else -math.inf
            hi = float(p.max) if p.max is not None else math.inf
            d.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]
    return d


def _checked(p: Param, value: Any) -> Any:
    """The value in the parameter's own type, or ValueError saying what is wrong."""
    want = type(p.default)
    if want is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)  # `-p duration:=60` arrives as an integer
    if type(value) is not want:
        raise ValueError(f"parameter '{p.name}': expected {want.__name__}, got {type(value).__name__} {value!r}")
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"parameter '{p.name}': expected a finite number, got {value}")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        unit = f" {p.unit}" if p.unit else ""
        if p.min is not None and value < p.min:
            raise ValueError(f"parameter '{p.name}': {value}{unit} is below the minimum {p.min}{unit}")
        if p.max is not None and value > p.max:
            raise ValueError(f"parameter '{p.name}': {value}{unit} is above the maximum {p.max}{unit}")
    return value


def declare(node: Node, params: list[Param] | tuple[Param, ...], live: Iterable[str] = ()) -> dict[str, Any]:
    """Declare every parameter and return {name: value} as set at start-up.

    Parameters named in `live` stay writable (the node must apply them: `on_set`);
    every other one is read-only. Raises ValueError naming the parameter for a wrong
    type or an out-of-range value.
    """
    live = set(live)
    unknown = live - {p.name for p in params}
    if unknown:
        raise ValueError(f"live parameters {sorted(unknown)} are not declared")
    out: dict[str, Any] = {}
    for p in params:
        full = _descriptor(p, read_only=p.name not in live)
        # Declare loosely (and writable) first so a wrong type or range is ours to explain
        # (rclpy would raise its own exception), then install the full descriptor.
        loose = ParameterDescriptor(description=full.description, dynamic_typing=True)
        raw = node.declare_parameter(p.name, p.default, loose).value
        value = _checked(p, raw)
        if value is not raw:
            node.set_parameters([Parameter(p.name, value=value)])
        full.type = Parameter.Type.from_parameter_value(value).value
        node.set_descriptor(p.name, full)
        out[p.name] = value
    declared = getattr(node, "_uav_live_params", set())
    node._uav_live_params = declared | live
    return out


def _show(p: Param, v: Any) -> str:
    return f"{v!r}{' ' + p.unit if p.unit else ''}"


def on_set(node: Node, params: list[Param] | tuple[Param, ...], handlers: Mapping[str, Callable[[Any], None]]) -> None:
    """Apply `ros2 param set` of the live parameters: handlers[name](checked value).

    Every live parameter (declared with `declare(..., live=...)`) needs a handler and
    only those have one (RuntimeError otherwise: a parameter that is writable but not
    applied would lie). A handler raises ValueError to refuse a value; the changes of
    one request are applied in order and rolled back if one is refused. Each applied
    change is logged: "parameter 'rate' set to 5.0 Hz (was 10.0 Hz): applied".
    """
    by_name = {p.name: p for p in params}
    live = getattr(node, "_uav_live_params", set()) & set(by_name)
    if set(handlers) != live:
        raise RuntimeError(
            f"{node.get_name()}: live parameters without a handler {sorted(live - set(handlers))}, "
            f"handlers of parameters that are not live {sorted(set(handlers) - live)}"
        )

    def callback(changes: list[Parameter]) -> SetParametersResult:
        mine = [c for c in changes if c.name in handlers]
        try:
            values = [(by_name[c.name], _checked(by_name[c.name], c.value)) for c in mine]
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        done: list[tuple[Param, Any]] = []
        for p, v in values:
            old = node.get_parameter(p.name).value
            try:
                handlers[p.name](v)
            except ValueError as exc:
                for q, was in reversed(done):
                    handlers[q.name](was)
                return SetParametersResult(successful=False, reason=f"parameter '{p.name}': {exc}")
            done.append((p, old))
        for (p, v), (_, old) in zip(values, done, strict=True):
            node.get_logger().info(f"parameter '{p.name}' set to {_show(p, v)} (was {_show(p, old)}): applied")
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(callback)


def set_timer_rate(timer: Any, rate_hz: float) -> None:
    """Give a running rclpy timer the period of `rate_hz` from now on."""
    timer.timer_period_ns = int(round(1e9 / rate_hz))
    timer.reset()


def replaced(config: Any, **changes: Any) -> Any:
    """A copy of a (frozen) dataclass config with `changes`, validated if it can be (ValueError)."""
    import dataclasses

    new = dataclasses.replace(config, **changes)
    check = getattr(new, "validate", None)
    if callable(check):
        check()
    return new
