"""Declare a core parameter schema on a node and read it back as a flat dict."""

from typing import Any, Dict, List

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node

from twolink_ros.core.params import ParamSpec, with_defaults


def _descriptor(spec: ParamSpec) -> ParameterDescriptor:
    desc = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
    # Numbers are typed dynamically so YAML `5` and `5.0` both work; the core's
    # dataclasses validate and coerce. Scalar ranges still show in `ros2 param describe`.
    if isinstance(spec.default, (int, float)) and not isinstance(spec.default, bool):
        desc.dynamic_typing = True
        if spec.minimum is not None or spec.maximum is not None:
            lo = spec.minimum if spec.minimum is not None else -1e300
            hi = spec.maximum if spec.maximum is not None else 1e300
            if isinstance(spec.default, int):
                desc.integer_range = [IntegerRange(from_value=int(max(lo, -2**62)),
                                                   to_value=int(min(hi, 2**62)))]
            else:
                desc.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                                to_value=float(hi))]
    elif isinstance(spec.default, list):
        desc.dynamic_typing = True
    return desc


def declare(node: Node, schema: List[ParamSpec], section: str) -> Dict[str, Any]:
    """Declare every entry of ``schema`` on ``node``; return the values as a flat dict."""
    for spec in schema:
        node.declare_parameter(spec.name, spec.default, _descriptor(spec))
    return with_defaults(schema, current(node, schema), section)


def current(node: Node, schema: List[ParamSpec]) -> Dict[str, Any]:
    """Read the current values of the schema's parameters."""
    return {spec.name: plain(node.get_parameter(spec.name).value) for spec in schema}


def plain(value):
    """Return a parameter value as plain Python (lists, not arrays)."""
    # Array parameters come back as array.array or numpy; the core wants lists.
    if hasattr(value, 'tolist'):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return list(value)
    return value
