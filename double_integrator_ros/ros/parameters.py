"""The parameter table of :mod:`double_integrator_ros.settings` as ROS 2 parameters.

Every entry is declared once with a ``ParameterDescriptor`` (description with unit,
range and default, ``FloatingPointRange`` where both bounds are finite, read-only flag).
Strict bounds, choices and combinations (eq. 4) are checked by
:func:`double_integrator_ros.settings.validate` in the node's on-set callback.
"""

from __future__ import annotations

from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType as PT  # noqa: N817
from rclpy.node import Node

from ..settings import PARAMS, ParamSpec

_ROS_TYPES = {'double': PT.PARAMETER_DOUBLE, 'int': PT.PARAMETER_INTEGER,
              'bool': PT.PARAMETER_BOOL, 'string': PT.PARAMETER_STRING,
              'double[]': PT.PARAMETER_DOUBLE_ARRAY}


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ROS descriptor of one table entry."""
    unit = f' [{spec.unit}]' if spec.unit not in ('', '1') else ''
    rng = spec.range_text()
    d = ParameterDescriptor(
        name=spec.name, type=_ROS_TYPES[spec.type],
        description=f'{spec.description}{unit} (default {spec.default!r})',
        additional_constraints=rng, read_only=spec.read_only)
    if spec.low is not None and spec.high is not None:
        if spec.type == 'double':
            d.floating_point_range = [FloatingPointRange(
                from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
        elif spec.type == 'int':
            d.integer_range = [IntegerRange(
                from_value=int(spec.low), to_value=int(spec.high), step=0)]
    return d


def _ros_default(spec: ParamSpec) -> Any:
    if spec.type == 'double[]':
        return [float(v) for v in spec.default]
    if spec.type == 'double':
        return float(spec.default)
    return spec.default


def declare_table(node: Node) -> dict[str, Any]:
    """Declare every table parameter on ``node``; return the values it starts with."""
    for spec in PARAMS:
        node.declare_parameter(spec.name, _ros_default(spec), descriptor(spec))
    return current_values(node)


def current_values(node: Node) -> dict[str, Any]:
    """The node's current values of the table parameters (arrays as lists)."""
    out: dict[str, Any] = {}
    for spec in PARAMS:
        value = node.get_parameter(spec.name).value
        out[spec.name] = list(value) if spec.type == 'double[]' else value
    return out
