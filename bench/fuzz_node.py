"""Live-node attack campaign: malformed and adversarial input against a running integrator_node.

The node runs as a subprocess on a private ROS domain (``ROS_AUTOMATIC_DISCOVERY_RANGE=
LOCALHOST``); a client in this process sends, in a seeded random order:

* ``typed``: valid ``sensor_msgs/Imu`` objects with hostile content - huge ``frame_id``
  strings, NaN/Inf anywhere, absurd accelerations, bad quaternions (zero, tiny, huge,
  non-unit), orientation appearing and disappearing;
* ``stamp``: serialized messages with zero, negative, out-of-range-nanosecond,
  duplicate, out-of-order, far-future and jumping-back stamps;
* ``raw``: CDR the decoder must refuse - truncations at random offsets, huge and off-by-one
  string lengths, random bytes, flipped bytes, unknown encapsulations, trailing data,
  invalid UTF-8 and missing NUL terminators;
* ``param``: parameter attacks - out-of-range and non-finite values, wrong types, huge
  strings, wrong array lengths, read-only parameters, and valid changes in between.

Every ``check_every`` cases the node must still answer a parameter get within ``bound_s``
(else a hang is recorded). At the end: the node is alive, answers a parameter get and a
reset within ``bound_s``, publishes finite odometry for a clean burst, its RSS growth is
reported, and SIGTERM stops it with exit status 0. The node's log is scanned for
tracebacks. ``test/ros/test_fuzz_node.py`` runs a CI-sized campaign with these checks. The
cases themselves are in ``bench/_fuzz_cases.py``.

Usage: .venv/bin/python bench/fuzz_node.py [--cases 100000] [--paths fast,plain] [--seed 1]
"""

from __future__ import annotations

import argparse
import math
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

# the attack cases (REFUSE and ACCEPT are also read by test/ros/test_fuzz_node.py)
from _fuzz_cases import (  # noqa: E402, F401
    _NS,
    ACCEPT,
    DT_NS,
    EXTREME,
    KINDS,
    REFUSE,
    T0,
    _imu_bytes,
    cases,
)

NODE = 'integrator_node'
REPO = Path(__file__).resolve().parents[1]
#: The parts of the RSS in /proc/<pid>/status: heap and stacks, shared memory (Fast DDS's
#: shared-memory transport segments), mapped files.
RSS_KINDS = ('RssAnon', 'RssShmem', 'RssFile')
#: Cases per window of the RSS growth report (:meth:`Report.rss_growth_per`).
RSS_WINDOW = 10_000



@dataclass
class Report:
    """What one campaign against one node found."""

    path: str
    cases: Counter = field(default_factory=Counter)
    send_errors: int = 0
    params_refused: int = 0
    params_accepted: int = 0
    wrongly_accepted: list[str] = field(default_factory=list)
    wrongly_refused: list[str] = field(default_factory=list)
    param_timeouts: int = 0
    #: the parameter requests that got no answer: ``case index: name=value``
    unanswered: list[str] = field(default_factory=list)
    crashed: bool = False
    hangs: list[str] = field(default_factory=list)
    tracebacks: int = 0
    internal_error_lines: int = 0
    diag: dict[str, str] = field(default_factory=dict)
    rss_start_mb: float = math.nan
    rss_end_mb: float = math.nan
    rss_peak_mb: float = math.nan
    rss_trace_mb: list[float] = field(default_factory=list)
    #: (cases sent, RSS in MB) at every check, the first after start-up (0 cases)
    rss_at: list[tuple[int, float]] = field(default_factory=list)
    #: RssAnon / RssShmem / RssFile (MB) after start-up and at the end (/proc/<pid>/status)
    rss_kinds_start: dict[str, float] = field(default_factory=dict)
    rss_kinds_end: dict[str, float] = field(default_factory=dict)
    get_param_s: float | None = None
    reset_s: float | None = None
    burst_sent: int = 0
    burst_answered: int = 0
    burst_finite: bool = False
    sigterm_exit: int | None = None
    sigterm_s: float | None = None
    seconds: float = 0.0
    log: str = ''
    log_tail: str = ''

    @property
    def rss_growth_mb(self) -> float:
        """RSS at the end minus RSS after start-up (MB)."""
        return self.rss_end_mb - self.rss_start_mb

    def rss_growth_per(self, every: int = RSS_WINDOW) -> list[tuple[int, float]]:
        """``(cases at the window's end, RSS growth in MB)`` of each ``every`` cases.

        The growth of the first window is measured from the RSS after start-up; a flattening
        memory shows as shrinking values.
        """
        out = []
        last_n, last_mb = (self.rss_at[0] if self.rss_at else (0, math.nan))
        for n, mb in self.rss_at[1:]:
            if n - last_n >= every:
                out.append((n, mb - last_mb))
                last_n, last_mb = n, mb
        return out

    def lines(self) -> list[str]:
        """The report as text lines."""
        d = self.diag
        sent = sum(self.cases.values()) - self.cases['param'] + self.burst_sent
        seen = sum(int(d.get(k, '0')) for k in ('messages received', 'undecodable messages',
                                                'messages lost (middleware)'))
        out = [f'[{self.path}] {sum(self.cases.values())} cases in {self.seconds:.1f} s: '
               + ', '.join(f'{k} {v}' for k, v in sorted(self.cases.items())),
               f'  crashes {int(self.crashed)}, hangs {len(self.hangs)}, tracebacks '
               f'{self.tracebacks}, internal-error log lines {self.internal_error_lines}, '
               f'send errors {self.send_errors}',
               f'  params: {self.params_refused} refused, {self.params_accepted} accepted, '
               f'{self.param_timeouts} unanswered {self.unanswered}; wrongly accepted: '
               f'{self.wrongly_accepted}, wrongly refused: {self.wrongly_refused}',
               f'  node counted: received {d.get("messages received")}, undecodable '
               f'{d.get("undecodable messages")}, lost {d.get("messages lost (middleware)")}, '
               f'published {d.get("messages published")}, internal errors '
               f'{d.get("internal errors")}; of {sent} messages sent, {sent - seen} not '
               'seen by the node (overwritten in its input queue)',
               f'  RSS start {self.rss_start_mb:.1f} MB, end {self.rss_end_mb:.1f} MB '
               f'(growth {self.rss_growth_mb:+.1f} MB), peak {self.rss_peak_mb:.1f} MB; at the '
               f'checks: {_trace(self.rss_trace_mb)}',
               '  RSS growth by kind: ' + ', '.join(
                   f'{k[3:].lower()} {self.rss_kinds_end.get(k, math.nan) - v:+.1f} MB'
                   for k, v in self.rss_kinds_start.items()),
               f'  RSS growth per {RSS_WINDOW} cases: ' + (', '.join(
                   f'{mb:+.1f} MB (to case {n})' for n, mb in self.rss_growth_per())
                   or f'(fewer than {RSS_WINDOW} cases)'),
               f'  after the attack: get_parameters {_s(self.get_param_s)}, reset '
               f'{_s(self.reset_s)}, clean burst {self.burst_answered}/{self.burst_sent} '
               f'answered, all finite {self.burst_finite}; SIGTERM exit {self.sigterm_exit} '
               f'in {_s(self.sigterm_s)}']
        out += [f'  hang: {h}' for h in self.hangs] + [f'  node log: {self.log}']
        if self.crashed or self.tracebacks:
            out.append('  log tail:\n' + self.log_tail)
        return out


def _trace(values: list[float], n: int = 8) -> str:
    step = max(1, math.ceil(len(values) / n))
    return ' '.join(f'{v:.0f}' for v in values[::step] + values[-1:]) + ' MB'


def _s(v: float | None) -> str:
    return 'no answer' if v is None else f'{v:.3f} s'


# ----------------------------------------------------------------------------- driver
def _rss_mb(pid: int, key: str = 'VmRSS') -> float:
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith(key + ':'):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return math.nan


class _Client:
    """The attacking side: an rclpy node in its own context."""

    def __init__(self, domain: int) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import Imu

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(f'fuzz_client_{os.getpid()}', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._clients: dict[str, Any] = {}
        self.pub = self.node.create_publisher(Imu, 'imu/data', qos_profile_sensor_data)
        self.odom: list[Any] = []
        self.diag: list[Any] = []
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000,
                         reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(Odometry, 'integrator/odometry', self.odom.append, qos)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diag.append, qos)

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def wait(self, predicate: Callable[[], bool], timeout: float) -> bool:
        end = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > end:
                return False
            self.executor.spin_once(timeout_sec=0.01)
        return True

    def call(self, srv_type: Any, name: str, request: Any, timeout: float) -> Any:
        """Call a service; the response, or None after ``timeout`` s."""
        cli = self._clients.get(name)
        if cli is None:
            cli = self._clients[name] = self.node.create_client(srv_type, name)
        if not self.wait(cli.service_is_ready, timeout):
            return None
        fut = cli.call_async(request)
        if self.wait(fut.done, timeout):
            return fut.result()
        cli.remove_pending_request(fut)
        return None

    def get_param(self, name: str, timeout: float) -> tuple[Any, float | None]:
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python

        t = time.monotonic()
        res = self.call(GetParameters, f'/{NODE}/get_parameters',
                        GetParameters.Request(names=[name]), timeout)
        if res is None:
            return None, None
        return parameter_value_to_python(res.values[0]), time.monotonic() - t

    def set_param(self, name: str, value: Any, timeout: float) -> Any:
        """SetParametersResult, or None without an answer (or a value rclpy cannot send)."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        try:
            msg = Parameter(name, value=value).to_parameter_msg()
        except (TypeError, ValueError):
            return None
        res = self.call(SetParameters, f'/{NODE}/set_parameters',
                        SetParameters.Request(parameters=[msg]), timeout)
        return None if res is None else res.results[0]


#: Parameters the node is started with (besides ``fast_path``).
START_PARAMS = {'diagnostics_period': 0.5, 'log_throttle': 1.0}


#: The node as its console script runs it (setup.py: ros.entry.integrator_node).
_ENTRY = ('import sys; from double_integrator_ros.ros.entry import integrator_node; '
          'sys.exit(integrator_node())')


def _node_cmd(fast: bool, extra: tuple[str, ...] = ()) -> list[str]:
    cmd = [sys.executable, '-c', _ENTRY, '--ros-args', '-p', f'fast_path:={str(fast).lower()}']
    for k, v in START_PARAMS.items():
        cmd += ['-p', f'{k}:={v!r}']
    for assignment in extra:
        cmd += ['-p', assignment]
    return cmd


def run_campaign(n_cases: int, fast: bool, seed: int = 1, env: dict[str, str] | None = None,
                 log_dir: Path | None = None, huge: int = 4096, extreme: bool = False,
                 check_every: int = 500, bound_s: float = 10.0, burst: int = 100,
                 rate_hz: float = 2000.0, kinds: frozenset[str] = KINDS,
                 node_params: tuple[str, ...] = ()) -> Report:
    """Start a node, attack it with ``n_cases`` cases, check it, stop it; the report.

    ``node_params``: extra ``NAME:=VALUE`` start parameters of the node.
    """
    from std_srvs.srv import Trigger

    from double_integrator_ros.settings import INTEGRATOR_PARAMS

    env = dict(os.environ if env is None else env)
    env.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 100)))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_LOCALHOST_ONLY', None)
    env['PYTHONUNBUFFERED'] = '1'
    log_dir = Path(tempfile.mkdtemp(prefix='fuzz_node_')) if log_dir is None else log_dir
    log = log_dir / f'node-{"fast" if fast else "plain"}-{seed}.log'
    report = Report(path='fast' if fast else 'plain', log=str(log))
    start = time.monotonic()
    with log.open('wb') as fh:
        proc = subprocess.Popen(_node_cmd(fast, node_params), env=env, stdout=fh,
                                stderr=subprocess.STDOUT, cwd=REPO)
    client = _Client(int(env['ROS_DOMAIN_ID']))
    try:
        _attack(client, proc, report, cases(random.Random(seed), n_cases, huge, extreme,
                                            kinds=kinds), check_every, bound_s, rate_hz)
        if proc.poll() is None:
            # restore the start values, then the final checks
            start_values = INTEGRATOR_PARAMS.defaults() | START_PARAMS
            for name in sorted({k for k, _ in ACCEPT + EXTREME}):
                client.set_param(name, start_values[name], bound_s)
            _value, report.get_param_s = client.get_param('epsilon', bound_s)
            t = time.monotonic()
            res = client.call(Trigger, 'integrator/reset', Trigger.Request(), bound_s)
            report.reset_s = None if res is None else time.monotonic() - t
            _final_burst(client, report, burst, bound_s)
            client.wait(lambda: False, 1.2)          # one more diagnostics period
            report.rss_end_mb = _rss_mb(proc.pid)
            report.rss_kinds_end = {k: _rss_mb(proc.pid, k) for k in RSS_KINDS}
            report.rss_peak_mb = _rss_mb(proc.pid, 'VmHWM')
    finally:
        if client.diag:
            report.diag = {kv.key: kv.value for kv in client.diag[-1].status[0].values}
        client.close()
        if proc.poll() is None:
            t = time.monotonic()
            proc.send_signal(signal.SIGTERM)
            try:
                report.sigterm_exit = proc.wait(timeout=bound_s)
                report.sigterm_s = time.monotonic() - t
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        else:
            report.crashed = True
        text = log.read_text(encoding='utf-8', errors='replace')
        report.tracebacks = text.count('Traceback')
        report.internal_error_lines = text.count('internal error')
        report.log_tail = text[-3000:]
        report.seconds = time.monotonic() - start
    return report


def _attack(client: _Client, proc: subprocess.Popen, report: Report,
            attacks: Iterator[tuple[str, Any]], check_every: int, bound_s: float,
            rate_hz: float) -> None:
    if not client.wait(lambda: client.pub.get_subscription_count() > 0, 120.0):
        report.hangs.append('the node never subscribed to imu/data (120 s)')
        return
    client.wait(lambda: False, 1.5)                  # let discovery settle on both sides
    value, _ = client.get_param('epsilon', 30.0)
    report.rss_start_mb = _rss_mb(proc.pid)
    report.rss_kinds_start = {k: _rss_mb(proc.pid, k) for k in RSS_KINDS}
    report.rss_at.append((0, report.rss_start_mb))
    if value is None:
        report.hangs.append('no parameter answer after start-up (30 s)')
    period = 1.0 / rate_hz
    next_send = time.monotonic()
    for i, (kind, payload) in enumerate(attacks):
        report.cases[kind] += 1
        if kind == 'param':
            name, val, refuse = payload
            res = client.set_param(name, val, bound_s)
            if res is None:
                report.param_timeouts += 1
                report.unanswered.append(f'{i}: {name}={_short(val)}')
            elif res.successful:
                report.params_accepted += 1
                if refuse:
                    report.wrongly_accepted.append(f'{name}={_short(val)}')
            else:
                report.params_refused += 1
                if refuse is False:
                    report.wrongly_refused.append(f'{name}={_short(val)}: {res.reason}')
        else:
            try:
                client.pub.publish(payload)
            except Exception:  # noqa: BLE001 - a payload rclpy refuses to send is counted
                report.send_errors += 1
        next_send += period
        delay = next_send - time.monotonic()
        if delay > 0:
            client.executor.spin_once(timeout_sec=delay)
        if (i + 1) % check_every == 0:
            if proc.poll() is not None:
                return
            t = time.monotonic()
            if client.get_param('epsilon', bound_s)[0] is None:
                report.hangs.append(f'no parameter answer within {bound_s} s after case {i}')
            report.rss_trace_mb.append(_rss_mb(proc.pid))
            report.rss_at.append((i + 1, report.rss_trace_mb[-1]))
            next_send += time.monotonic() - t


def _short(v: Any) -> str:
    text = repr(v)
    return text if len(text) < 40 else f'{text[:30]}... ({len(text)} chars)'


def _final_burst(client: _Client, report: Report, n: int, bound_s: float) -> None:
    """Lockstep clean messages after the reset: each must give a finite odometry."""
    n0 = len(client.odom)
    stamp = T0 + 10**6 * _NS
    for k in range(n):
        client.pub.publish(_imu_bytes(stamp + k * DT_NS, f=(0.1, 0.0, 9.80665)))
        report.burst_sent += 1
        client.wait(lambda k=k: len(client.odom) - n0 > k, min(bound_s, 2.0))
    got = client.odom[n0:]
    report.burst_answered = len(got)
    report.burst_finite = bool(got) and all(
        math.isfinite(v) for m in got for v in (
            m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z,
            m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.linear.z))


def main(argv: list[str] | None = None) -> int:
    """Run the campaign on each path and print the reports (exit 1 on any finding)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--cases', type=int, default=100_000, help='attack cases per path')
    ap.add_argument('--paths', default='fast,plain', help='fast, plain or both')
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--huge', type=int, default=1_000_000,
                    help='longest hostile frame_id (characters)')
    ap.add_argument('--rate', type=float, default=2000.0, help='send rate (messages/s)')
    ap.add_argument('--kinds', default=','.join(sorted(KINDS)),
                    help='attack categories to send (the others become good messages)')
    ap.add_argument('--extreme', action='store_true',
                    help='also send the in-range parameter values of issue 14 items 2 and 8')
    ap.add_argument('--node-param', action='append', default=[], metavar='NAME:=VALUE',
                    help='an extra start parameter of the node (repeatable)')
    ns = ap.parse_args(argv)
    bad = 0
    for path in ns.paths.split(','):
        rep = run_campaign(ns.cases, path == 'fast', ns.seed, huge=ns.huge,
                           extreme=ns.extreme, rate_hz=ns.rate,
                           kinds=frozenset(ns.kinds.split(',')),
                           node_params=tuple(ns.node_param))
        print('\n'.join(rep.lines()), flush=True)
        bad += (rep.crashed or bool(rep.hangs) or rep.tracebacks > 0 or
                rep.sigterm_exit != 0 or not rep.burst_finite or bool(rep.wrongly_accepted)
                or bool(rep.wrongly_refused))
    return 1 if bad else 0


if __name__ == '__main__':
    sys.exit(main())
