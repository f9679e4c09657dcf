"""A parameter table (:class:`~double_integrator_ros.settings.ParamTable`) as ROS 2 parameters.

Every entry is declared once with a ``ParameterDescriptor`` (description with unit and
default, ``FloatingPointRange``/``IntegerRange`` where both bounds are finite, the other
constraints as text, read-only flag). Strict bounds, choices, frame ids and combinations
(eq. 4) are checked by the node's ``validate`` in its on-set callback.
:func:`start_parameter_services` serves them with queues of a chosen depth.
"""

from __future__ import annotations

import weakref
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType as PT  # noqa: N817
from rcl_interfaces.srv import (
    DescribeParameters,
    GetParameters,
    GetParameterTypes,
    ListParameters,
    SetParameters,
    SetParametersAtomically,
)
from rclpy.node import Node
from rclpy.parameter_service import ParameterService
from rclpy.qos import HistoryPolicy, QoSProfile, qos_profile_parameters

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


#: The six parameter services of every rclpy node and the callbacks of rclpy's
#: ``ParameterService`` that answer them.
_PARAMETER_SERVICES = (
    ('describe_parameters', DescribeParameters, '_describe_parameters_callback'),
    ('get_parameters', GetParameters, '_get_parameters_callback'),
    ('get_parameter_types', GetParameterTypes, '_get_parameter_types_callback'),
    ('list_parameters', ListParameters, '_list_parameters_callback'),
    ('set_parameters', SetParameters, '_set_parameters_callback'),
    ('set_parameters_atomically', SetParametersAtomically,
     '_set_parameters_atomically_callback'),
)


def start_parameter_services(node: Node, depth: int) -> None:
    """The parameter services of rclpy on ``node``, with reliable keep-last ``depth`` queues.

    rclpy's own (``Node(start_parameter_services=True)``) use ``qos_profile_parameters``,
    keep-last 1000: the middleware keeps a buffer per request it holds, grown to the
    largest request seen, so 1 MB requests (an attack) grew the node's memory by tens of MB
    (bench/fuzz_node.py).  The node is created with ``start_parameter_services=False`` and
    calls this instead; the answers are rclpy's (``ParameterService``'s callbacks).
    """
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                     reliability=qos_profile_parameters.reliability,
                     durability=qos_profile_parameters.durability)
    service = ParameterService.__new__(ParameterService)   # its callbacks, not its QoS
    service._node_weak_ref = weakref.ref(node)
    for name, srv_type, callback in _PARAMETER_SERVICES:
        node.create_service(srv_type, f'{node.get_name()}/{name}', getattr(service, callback),
                            qos_profile=qos)
    node._parameter_service = service
