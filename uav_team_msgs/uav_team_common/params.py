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


def declare(node: Node, params: list[Param] | tuple[Param, ...]) -> dict[str, Any]:
    """Declare every parameter and return {name: value} as set at start-up."""
    out: dict[str, Any] = {}
    for p in params:
        value = node.declare_parameter(p.name, p.default, _descriptor(p)).value
        out[p.name] = value
    return out
