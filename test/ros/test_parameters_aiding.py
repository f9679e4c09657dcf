"""gnss_datum as a ROS 2 parameter: [] in a parameter file, a 3-list, the default."""

from __future__ import annotations

from pathlib import Path

import pytest

rclpy = pytest.importorskip('rclpy')

from rclpy.context import Context  # noqa: E402
from rclpy.node import Node  # noqa: E402

from double_integrator_ros.ros.parameters import declare_table  # noqa: E402
from double_integrator_ros.settings import INTEGRATOR_PARAMS, validate  # noqa: E402


@pytest.mark.parametrize(('text', 'want'), [
    (None, None), ('gnss_datum: []', None),
    ('gnss_datum: [37.7, -122.4, 31.6]', (37.7, -122.4, 31.6))])
def test_gnss_datum_declares_and_validates(ros_env, tmp_path: Path, text, want) -> None:
    args = []
    if text is not None:
        p = tmp_path / 'p.yaml'
        p.write_text(f'integrator_node:\n  ros__parameters:\n    {text}\n', encoding='utf-8')
        args = ['--ros-args', '--params-file', str(p)]
    ctx = Context()
    rclpy.init(args=args, context=ctx)
    try:
        node = Node('integrator_node', context=ctx)
        try:
            values = declare_table(node, INTEGRATOR_PARAMS)
            assert validate(values).aiding.gnss.datum == want
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


def test_the_shipped_parameter_file_declares(ros_env) -> None:
    """config/integrator.yaml (with gnss_datum: []) starts a node at the table's defaults."""
    shipped = Path(__file__).resolve().parents[2] / 'config' / 'integrator.yaml'
    ctx = Context()
    rclpy.init(args=['--ros-args', '--params-file', str(shipped)], context=ctx)
    try:
        node = Node('integrator_node', context=ctx)
        try:
            assert validate(declare_table(node, INTEGRATOR_PARAMS)).values == validate().values
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
