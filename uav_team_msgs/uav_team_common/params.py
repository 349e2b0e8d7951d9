"""Declare node parameters with descriptors (description, unit, range).

Every agent declares its parameters through `declare`, so `ros2 param describe`
shows what each one means and out-of-range values are refused by rclpy itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter


@dataclass(frozen=True)
class Param:
    """One parameter: name, default, human description, unit and optional range."""

    name: str
    default: Any
    description: str
    unit: str = ""
    min: float | None = None
    max: float | None = None
    read_only: bool = False


def _descriptor(p: Param) -> ParameterDescriptor:
    text = p.description + (f" [{p.unit}]" if p.unit else "")
    d = ParameterDescriptor(description=text, read_only=p.read_only)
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


def declare(node: Node, params: list[Param] | tuple[Param, ...]) -> dict[str, Any]:
    """Declare every parameter and return {name: value} as set at start-up.

    Raises ValueError naming the parameter for a wrong type or an out-of-range value.
    """
    out: dict[str, Any] = {}
    for p in params:
        full = _descriptor(p)
        # Declare loosely first so a wrong type or range is ours to explain (rclpy would
        # raise its own exception), then install the full descriptor for introspection.
        loose = ParameterDescriptor(description=full.description, read_only=p.read_only, dynamic_typing=True)
        raw = node.declare_parameter(p.name, p.default, loose).value
        value = _checked(p, raw)
        if value is not raw:
            node.set_parameters([Parameter(p.name, value=value)])
        full.type = Parameter.Type.from_parameter_value(value).value
        node.set_descriptor(p.name, full)
        out[p.name] = value
    return out
