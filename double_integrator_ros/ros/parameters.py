"""A parameter table (:class:`~double_integrator_ros.settings.ParamTable`) as ROS 2 parameters.

Every entry is declared once with a ``ParameterDescriptor`` (description with unit and
default, ``FloatingPointRange``/``IntegerRange`` where both bounds are finite, the other
constraints as text, read-only flag). Strict bounds, choices, frame ids and combinations
(eq. 4) are checked by the node's ``validate`` in its on-set callback.
"""

from __future__ import annotations

from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType as PT  # noqa: N817
from rclpy.node import Node

from ..settings import ParamSpec, ParamTable

_ROS_TYPES = {'double': PT.PARAMETER_DOUBLE, 'int': PT.PARAMETER_INTEGER,
              'bool': PT.PARAMETER_BOOL, 'string': PT.PARAMETER_STRING,
              'double[]': PT.PARAMETER_DOUBLE_ARRAY}


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ROS descriptor of one table entry."""
    unit = f' [{spec.unit}]' if spec.unit not in ('', '1') else ''
    d = ParameterDescriptor(
        name=spec.name, description=f'{spec.description}{unit} (default {spec.default!r})',
        additional_constraints=spec.constraints_text(), read_only=spec.read_only,
        dynamic_typing=spec.dynamic_typing)
    if not spec.dynamic_typing:
        d.type = _ROS_TYPES[spec.type]
    if spec.low is not None and spec.high is not None:
        if spec.type == 'double':
            d.floating_point_range = [FloatingPointRange(
                from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
        elif spec.type == 'int':
            d.integer_range = [IntegerRange(
                from_value=int(spec.low), to_value=int(spec.high), step=0)]
    return d


def declare_table(node: Node, table: ParamTable) -> dict[str, Any]:
    """Declare every parameter of ``table`` on ``node``; return the values it starts with."""
    for spec in table:
        node.declare_parameter(spec.name, spec.default_value(), descriptor(spec))
    return current_values(node, table)


def current_values(node: Node, table: ParamTable) -> dict[str, Any]:
    """The node's current values of the parameters of ``table`` (arrays as lists)."""
    out: dict[str, Any] = {}
    for spec in table:
        value = node.get_parameter(spec.name).value
        # an untyped [] in a parameter file is NOT_SET (None): the table maps it to []
        out[spec.name] = list(value) if spec.type == 'double[]' and value is not None else value
    return out
