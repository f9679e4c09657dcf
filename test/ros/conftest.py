"""Helpers for cross-process ROS 2 tests: random domain, installed executables, a client.

* ``ros_env`` - a random ``ROS_DOMAIN_ID`` (1..100) with ``ROS_AUTOMATIC_DISCOVERY_RANGE=
  LOCALHOST``, set in this process and returned as the environment for child processes.
* ``launch`` - start an installed executable (``.venv/bin/<name>``, else
  ``python -m <module>``) with ``--ros-args``; stopped with SIGINT at teardown, which must
  give exit status 0 (clean shutdown is part of every test).
* ``ros`` - a :class:`RosClient`: an rclpy node in its own context on the same domain with
  helpers to publish, collect, wait (bounded), call services and set parameters.
* ``inproc`` - a factory of in-process ``IntegratorNode``s (callbacks fed directly).
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

rclpy = pytest.importorskip('rclpy')

from rcl_interfaces.srv import (  # noqa: E402
    GetParameters,
    SetParameters,
    SetParametersAtomically,
)
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter, parameter_value_to_python  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

BIN = Path(sys.executable).parent
MODULES = {'integrator_node': 'double_integrator_ros.ros.integrator_node',
           'sweep_node': 'double_integrator_ros.ros.sweep_node'}
COLLECT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000,
                         reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture
def ros_env(monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    domain = str(random.SystemRandom().randint(1, 100))
    monkeypatch.setenv('ROS_DOMAIN_ID', domain)
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.delenv('ROS_LOCALHOST_ONLY', raising=False)
    env = dict(os.environ)
    env['PYTHONUNBUFFERED'] = '1'
    env['RCUTILS_LOGGING_BUFFERED_STREAM'] = '0'
    return env


class RosProcess:
    """A child process running an executable on the test's domain (logs in files)."""

    def __init__(self, name: str, ros_args: list[str], env: dict[str, str], log_dir: Path,
                 extra_args: list[str] | None = None) -> None:
        exe = BIN / name
        cmd = [str(exe)] if exe.exists() else [sys.executable, '-m', MODULES[name]]
        cmd += list(extra_args or [])
        if ros_args:
            cmd += ['--ros-args', *ros_args]
        self.name = name
        self.cmd = cmd
        self.log = log_dir / f'{name}-{time.monotonic_ns()}.log'
        self._fh = self.log.open('wb')
        self.proc = subprocess.Popen(cmd, env=env, stdout=self._fh, stderr=subprocess.STDOUT)

    def output(self) -> str:
        """Everything the process printed so far."""
        if not self._fh.closed:
            self._fh.flush()
        return self.log.read_text(encoding='utf-8', errors='replace')

    def stop(self, timeout: float = 15.0) -> int:
        """SIGINT, wait (bounded), return the exit status (kill if it hangs: -9)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
                self._fh.close()
                return -9
        self._fh.close()
        return self.proc.returncode


@pytest.fixture
def launch(ros_env: dict[str, str], tmp_path: Path) -> Iterator[Callable[..., RosProcess]]:
    procs: list[RosProcess] = []

    def start(name: str, params: dict[str, Any] | None = None, *,
              ros_args: list[str] | None = None, args: list[str] | None = None) -> RosProcess:
        ra = list(ros_args or [])
        for key, value in (params or {}).items():
            if isinstance(value, bool):
                text = 'true' if value else 'false'
            elif isinstance(value, (list, tuple)):
                text = '[' + ','.join(repr(float(v)) for v in value) + ']'
            elif isinstance(value, str):
                text = value if value else "''"
            else:
                text = repr(value)
            ra += ['-p', f'{key}:={text}']
        p = RosProcess(name, ra, ros_env, tmp_path, args)
        procs.append(p)
        return p

    yield start
    failures = []
    for p in procs:
        code = p.stop()
        if code != 0:
            failures.append(f'{p.name} exited with {code}:\n{p.output()[-3000:]}')
    assert not failures, '\n'.join(failures)


class RosClient:
    """A test-side rclpy node in its own context, spun only inside the helpers."""

    def __init__(self, domain_id: int) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(f'test_client_{os.getpid()}', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def close(self) -> None:
        """Destroy the node and shut the context down."""
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def spin_for(self, seconds: float) -> None:
        """Process callbacks for ``seconds``."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.02, max(end - time.monotonic(), 0)))

    def wait_for(self, predicate: Callable[[], bool], timeout: float = 10.0,
                 what: str = 'condition') -> None:
        """Spin until ``predicate()`` is true; fail the test after ``timeout`` s."""
        end = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > end:
                pytest.fail(f'timed out after {timeout} s waiting for {what}')
            self.executor.spin_once(timeout_sec=0.02)

    def collect(self, msg_type: Any, topic: str, qos: QoSProfile = COLLECT_QOS,
                raw: bool = False) -> list[Any]:
        """Subscribe and return the list the messages are appended to."""
        box: list[Any] = []
        self.node.create_subscription(msg_type, topic, box.append, qos, raw=raw)
        return box

    def wait_matched(self, publisher: Any, n: int = 1, timeout: float = 45.0) -> None:
        """Wait until ``publisher`` has ``n`` matched subscriptions."""
        self.wait_for(lambda: publisher.get_subscription_count() >= n, timeout,
                      f'{n} subscriber(s) on {publisher.topic_name}')

    def wait_publishers(self, topic: str, n: int = 1, timeout: float = 45.0) -> None:
        """Wait until ``topic`` has ``n`` publishers (discovery)."""
        self.wait_for(lambda: self.node.count_publishers(topic) >= n, timeout,
                      f'{n} publisher(s) on {topic}')

    def call(self, srv_type: Any, name: str, request: Any, timeout: float = 10.0) -> Any:
        """Call a service (waiting for it) and return the response."""
        cli = self.node.create_client(srv_type, name)
        self.wait_for(cli.service_is_ready, timeout, f'service {name}')
        fut = cli.call_async(request)
        self.wait_for(fut.done, timeout, f'response of {name}')
        self.node.destroy_client(cli)
        return fut.result()

    def set_parameters(self, node_name: str, **values: Any) -> list[Any]:
        """Set parameters of a remote node one by one; return the SetParametersResult list."""
        req = SetParameters.Request()
        req.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        return list(self.call(SetParameters, f'/{node_name}/set_parameters', req).results)

    def set_parameters_atomically(self, node_name: str, **values: Any) -> Any:
        """Set parameters of a remote node all or none; return the one SetParametersResult."""
        req = SetParametersAtomically.Request()
        req.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        return self.call(SetParametersAtomically, f'/{node_name}/set_parameters_atomically',
                         req).result

    def get_parameters(self, node_name: str, *names: str) -> list[Any]:
        """Get parameter values of a remote node (Python values)."""
        req = GetParameters.Request()
        req.names = list(names)
        res = self.call(GetParameters, f'/{node_name}/get_parameters', req)
        return [parameter_value_to_python(v) for v in res.values]


@pytest.fixture
def ros(ros_env: dict[str, str]) -> Iterator[RosClient]:
    client = RosClient(int(ros_env['ROS_DOMAIN_ID']))
    yield client
    client.close()


@pytest.fixture
def inproc(ros_env):
    """A factory of in-process nodes (callbacks fed directly, no DDS round trips)."""
    import rclpy
    from rclpy.parameter import Parameter

    from double_integrator_ros.ros.integrator_node import IntegratorNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(ros_env['ROS_DOMAIN_ID']))
    nodes = []

    def make(**params):
        params = {'log_throttle': 60.0, 'fast_path': True,
                  'orientation_source': 'message'} | params
        node = IntegratorNode(context=ctx, parameter_overrides=[
            Parameter(k, value=v) for k, v in params.items()])
        nodes.append(node)
        return node

    try:
        yield make
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)
