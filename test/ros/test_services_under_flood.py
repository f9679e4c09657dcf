"""Parameter and reset requests are answered while the node's IMU input overflows.

A flooder process publishes IMU messages as fast as it can, more than the node takes
(the plain path takes ~1.5-3 kHz on this machine); meanwhile the test client sends
parameter gets, valid and refused sets (one of 1 MB) and resets, one after the other.
Every request must be answered (within 10 s each: a hang guard, not a speed figure) and
the node must have seen fewer messages than were sent (its input queue overflowed).
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
NODE = 'integrator_node'
REQUESTS = 60
FLOOD = r'''
import signal, sys
from double_integrator_ros import msgcodec
import rclpy
from rclpy.qos import qos_profile_sensor_data
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import Imu

stop = []
signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
node = rclpy.create_node('flooder')
pub = node.create_publisher(Imu, 'imu/data', qos_profile_sensor_data)
enc = msgcodec.ImuEncoder('imu_link')
cov = [0.0] * 9
k = 0
print('flooding', flush=True)
while not stop:
    k += 1
    pub.publish(enc.encode(1_700_000_000_000_000_000 + k * 1_000_000, (0.0, 0.0, 0.0, 1.0),
                           cov, (0.0, 0.0, 0.0), cov, (0.0, 0.0, 9.80665), cov))
print(f'sent {k}', flush=True)
node.destroy_node()
rclpy.try_shutdown()
'''


def _flooder(env: dict[str, str], log: Path) -> subprocess.Popen[bytes]:
    with log.open('wb') as fh:
        proc = subprocess.Popen([sys.executable, '-c', FLOOD], env=env, stdout=fh,
                                stderr=subprocess.STDOUT, cwd=REPO)
    end = time.monotonic() + 120.0
    while 'flooding' not in log.read_text(errors='replace'):
        assert proc.poll() is None and time.monotonic() < end, log.read_text()
        time.sleep(0.05)
    return proc


@pytest.mark.parametrize('fast', [False, True], ids=['plain', 'fast'])
def test_requests_are_answered_while_the_input_overflows(launch, ros, ros_env, tmp_path,
                                                         fast):
    launch(NODE, {'fast_path': fast, 'diagnostics_period': 0.5, 'log_throttle': 5.0})
    diag = ros.collect(DiagnosticArray, '/diagnostics')
    ros.wait_for(lambda: ros.node.count_subscribers('imu/data') > 0, 120.0, 'the node')
    log = tmp_path / 'flood.log'
    flood = _flooder(ros_env, log)
    try:
        ros.wait_for(lambda: any(float({kv.key: kv.value for kv in m.status[0].values}
                                       ['input rate [Hz]']) > 0 for m in diag), 60.0,
                     'the flood to reach the node')
        answered = 0
        for i in range(REQUESTS):
            kind = i % 4
            if kind == 0:
                assert ros.get_parameters(NODE, 'epsilon') == [0.1]
            elif kind == 1:
                (res,) = ros.set_parameters(NODE, log_throttle=5.0 + i)
                assert res.successful, res.reason
            elif kind == 2:
                (res,) = ros.set_parameters(NODE, method='x' * 1_000_000)
                assert not res.successful
            else:
                assert ros.call(Trigger, 'integrator/reset', Trigger.Request()).success
            answered += 1       # ros.call fails the test after 10 s without an answer
        assert answered == REQUESTS
        ros.spin_for(1.2)       # the diagnostics of the last periods
    finally:
        flood.send_signal(signal.SIGTERM)
        flood.wait(timeout=60)
    sent = int(log.read_text().split('sent ')[-1].split()[0])
    last = {kv.key: kv.value for kv in diag[-1].status[0].values}
    seen = sum(int(last[k]) for k in ('messages received', 'undecodable messages',
                                       'messages lost (middleware)'))
    if not fast:     # the plain path cannot take what one flooder sends
        assert seen < sent, (seen, sent)
    print(f'{"fast" if fast else "plain"}: {REQUESTS} requests answered; the node saw '
          f'{seen} of {sent} messages sent')


@pytest.mark.parametrize('fast', [False, True], ids=['plain', 'fast'])
def test_a_parameter_burst_within_the_queue_depth_is_answered(launch, ros, fast):
    """``parameter_queue_depth`` calls at once are all answered (rclpy's default is 1000;
    the node's 10 bounds memory, and a client that fires more at once raises it)."""
    from rcl_interfaces.srv import GetParameters
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    n = 40
    launch(NODE, {'fast_path': fast, 'parameter_queue_depth': n})
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=n,
                     reliability=ReliabilityPolicy.RELIABLE)
    cli = ros.node.create_client(GetParameters, f'/{NODE}/get_parameters', qos_profile=qos)
    ros.wait_for(cli.service_is_ready, 45.0, 'get_parameters')
    futures = [cli.call_async(GetParameters.Request(names=['parameter_queue_depth']))
               for _ in range(n)]
    ros.wait_for(lambda: all(f.done() for f in futures), 60.0, f'{n} answers')
    assert [f.result().values[0].integer_value for f in futures] == [n] * n
