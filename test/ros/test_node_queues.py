"""Every queue of integrator_node is keep-last with a bounded depth (memory under attack).

After 30,000 hostile messages the node's RSS had grown by 57 MB (fast path) and 138 MB
(plain path), in the middleware: it keeps a buffer per queued sample, grown to the largest
sample seen, so what a queue can hold is its depth times the largest message.  The IMU
subscription (``imu_queue_depth``), the reset service (``reset_queue_depth``) and the
parameter services (``parameter_queue_depth``; rclpy's own are 1000 deep) are all
keep-last with the configured depth; ``bench/fuzz_node.py`` prints the growth per 10,000
cases of a long run.
"""

from __future__ import annotations

import pytest

pytest.importorskip('rclpy')

from rclpy.qos import HistoryPolicy  # noqa: E402

PARAMETER_SERVICES = {'describe_parameters', 'get_parameters', 'get_parameter_types',
                      'list_parameters', 'set_parameters', 'set_parameters_atomically'}


@pytest.mark.parametrize('fast', [True, False])
def test_every_queue_is_keep_last_with_its_configured_depth(inproc, fast):
    node = inproc(fast_path=fast, imu_queue_depth=7, reset_queue_depth=8,
                  parameter_queue_depth=9)
    subs = {s.topic_name: s.qos_profile for s in node.subscriptions}
    services = {s.srv_name.rsplit('/', 1)[-1]: s.qos_profile for s in node.services}
    assert {k: (q.history, q.depth) for k, q in subs.items()} == {
        '/imu/data': (HistoryPolicy.KEEP_LAST, 7)}
    assert (services['reset'].history, services['reset'].depth) == (HistoryPolicy.KEEP_LAST, 8)
    assert PARAMETER_SERVICES <= set(services)
    for name in PARAMETER_SERVICES:
        assert (services[name].history, services[name].depth) == (HistoryPolicy.KEEP_LAST, 9)
    for name, q in services.items():        # and nothing else is unbounded or 1000 deep
        assert q.history == HistoryPolicy.KEEP_LAST and q.depth <= 10, (name, q)


def test_the_parameter_services_answer_as_rclpys_do(inproc):
    """They are rclpy's ParameterService callbacks, served with the node's queue depth."""
    from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
    from rclpy.parameter import Parameter

    node = inproc()
    svc = node._parameter_service
    res = svc._get_parameters_callback(GetParameters.Request(names=['epsilon']),
                                       GetParameters.Response())
    assert res.values[0].double_value == node.get_parameter('epsilon').value
    res = svc._set_parameters_callback(
        SetParameters.Request(parameters=[Parameter('epsilon', value=5.0).to_parameter_msg()]),
        SetParameters.Response())
    assert not res.results[0].successful and 'epsilon' in res.results[0].reason
    names = svc._list_parameters_callback(ListParameters.Request(),
                                          ListParameters.Response()).result.names
    assert 'parameter_queue_depth' in names and 'epsilon' in names
