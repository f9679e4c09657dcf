"""Benchmark: CPU per IMU message and end-to-end latency of integrator_node vs bare echoes.

Subjects, each its own process on a private ROS domain (LOCALHOST discovery), all measured
in the same run:

* ``echo-plain``: bare rclpy subscriber, default executor, deserialised Imu, republishes
  the message object (one output);
* ``echo-fast``: bare rclpy subscriber, raw subscription + EventsExecutor, republishes
  the received bytes (one output) - the fastest an rclpy node can be;
* ``node-fast``: integrator_node (default: raw + msgcodec + EventsExecutor); the driver
  subscribes to integrator/odometry only, so the node publishes that topic only;
* ``node-fast-q5``: node-fast with ``imu_queue_depth:=5`` (qos_profile_sensor_data exactly,
  the echoes' input queue; the node's default depth is 50);
* ``node-fast-all4``: the same with the driver subscribed to all four outputs (the node
  encodes and publishes four messages per IMU message);
* ``node-plain``: integrator_node with fast_path:=false.

The driver publishes Imu at 200 Hz, 1 kHz and 5 kHz (stamp = wall clock at send), and
receives the subject's output (echo topic, or integrator/odometry) on a raw subscription.
CPU per message = the subject's CPU time (all threads, /proc/<pid>/task/*/schedstat, ns)
over the window, minus its idle CPU rate measured just before, divided by the messages it
answered. Latency = receipt time - header stamp. Loss = 1 - answered / sent.

First, in a separate process, the callbacks' own CPU per message without DDS receive
(``inprocess``: node vs echo callbacks on the same pre-encoded messages, best of 5), then
(``aided``) the IMU callback of a node with GNSS and barometer configured against the
IMU-only callback, as a ratio in the same run (goal: at most 2x).

Usage: .venv/bin/python bench/node.py [--seconds 3] [--rates 200,1000,5000]
       .venv/bin/python bench/node.py aided [--imu-hz 1000] [--gnss-hz 10] [--baro-hz 50]
"""

from __future__ import annotations

import argparse
import math
import os
import random
import signal
import struct
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve()
STAMP = struct.Struct('<iI')


# ----------------------------------------------------------------------------- echo
def run_echo(mode: str) -> int:
    """A bare echo subscriber: imu/data -> echo/imu."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from sensor_msgs.msg import Imu

    from double_integrator_ros.ros.spin import spin

    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                     reliability=ReliabilityPolicy.RELIABLE)
    rclpy.init()
    node = rclpy.create_node(f'echo_{mode}')
    pub = node.create_publisher(Imu, 'echo/imu', qos)
    try:
        # the node's own executor and spin loop (ros/spin.py), for the same overheads
        node.create_subscription(Imu, 'imu/data', pub.publish, qos_profile_sensor_data,
                                 raw=mode != 'plain')
        spin(node, events=mode != 'plain')
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


# ----------------------------------------------------------------------------- driver
def cpu_ns(pid: int) -> int:
    """CPU time of every thread of ``pid`` in ns."""
    total = 0
    for task in Path(f'/proc/{pid}/task').iterdir():
        try:
            total += int((task / 'schedstat').read_text().split()[0])
        except (OSError, ValueError, IndexError):
            pass
    return total


class Driver:
    """Publisher of paced Imu messages and raw receiver of one output topic."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.experimental import EventsExecutor
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import Imu

        from double_integrator_ros.msgcodec import ImuEncoder

        rclpy.init()
        self.rclpy = rclpy
        self.node = rclpy.create_node('bench_driver')
        self.pub = self.node.create_publisher(Imu, 'imu/data', qos_profile_sensor_data)
        self.enc = ImuEncoder('imu_link')
        self.Imu = Imu
        self.rx: list[tuple[int, int]] = []
        self.lock = threading.Lock()
        self.ex = EventsExecutor()
        self.ex.add_node(self.node)
        self.subs: list[object] = []
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop and self.rclpy.ok():
            self.ex.spin_once(timeout_sec=0.05)

    def listen(self, topic: str, msg_type: object,
               extra: tuple[tuple[str, object], ...] = ()) -> None:
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                         reliability=ReliabilityPolicy.RELIABLE)
        for s in self.subs:
            self.node.destroy_subscription(s)
        self.subs = [self.node.create_subscription(msg_type, topic, self._on_rx, qos,
                                                   raw=True)]
        self.subs += [self.node.create_subscription(t, name, self._on_extra, qos, raw=True)
                      for name, t in extra]

    def _on_extra(self, buf: bytes) -> None:
        pass

    def _on_rx(self, buf: bytes) -> None:
        now = time.time_ns()
        sec, nsec = STAMP.unpack_from(buf, 4)
        self.rx.append((now, sec * 1_000_000_000 + nsec))

    def wait_matched(self, timeout: float = 60.0) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.pub.get_subscription_count() >= 1 and self.node.count_publishers(
                    self.subs[0].topic_name) >= 1:
                time.sleep(0.5)
                return
            time.sleep(0.05)
        msg = 'subject did not appear on the graph'
        raise RuntimeError(msg)

    def run(self, rate_hz: float, seconds: float) -> tuple[int, list[tuple[int, int]]]:
        """Publish at ``rate_hz`` for ``seconds``; return (sent, [(rx_ns, stamp_ns)])."""
        self.rx = []
        n = int(rate_hz * seconds)
        period = 1e9 / rate_hz
        cov = [0.0] * 9
        t_start = time.perf_counter_ns()
        for k in range(n):
            target = t_start + k * period
            while time.perf_counter_ns() < target:
                pass
            stamp = time.time_ns()
            ax = 0.5 * math.sin(2e-9 * math.pi * stamp)
            self.pub.publish(self.enc.encode(stamp, (0.0, 0.0, 0.0, 1.0), cov, (0.0, 0.0, 0.0),
                                             cov, (ax, 0.0, 9.80665), cov))
        time.sleep(0.5)      # let the last answers arrive
        return n, list(self.rx)

    def close(self) -> None:
        self._stop = True
        self._thread.join(timeout=2)
        self.node.destroy_node()
        self.rclpy.try_shutdown()


SUBJECTS = {
    'echo-plain': ([sys.executable, str(HERE), 'echo', 'plain'], 'echo/imu', 'imu'),
    'echo-fast': ([sys.executable, str(HERE), 'echo', 'fast'], 'echo/imu', 'imu'),
    'node-fast': ([str(Path(sys.executable).parent / 'integrator_node'), '--ros-args',
                   '-p', 'fast_path:=true', '-p', 'max_gap:=5.0'], 'integrator/odometry',
                  'odom'),
    'node-fast-q5': ([str(Path(sys.executable).parent / 'integrator_node'), '--ros-args',
                      '-p', 'fast_path:=true', '-p', 'max_gap:=5.0', '-p', 'imu_queue_depth:=5'],
                     'integrator/odometry', 'odom'),
    'node-fast-all4': ([str(Path(sys.executable).parent / 'integrator_node'), '--ros-args',
                        '-p', 'fast_path:=true', '-p', 'max_gap:=5.0'], 'integrator/odometry',
                       'odom+3'),
    'node-plain': ([str(Path(sys.executable).parent / 'integrator_node'), '--ros-args',
                    '-p', 'fast_path:=false', '-p', 'max_gap:=5.0'], 'integrator/odometry',
                   'odom'),
}


def bench(seconds: float, rates: list[float], subjects: list[str], repeats: int) -> int:
    domain = random.SystemRandom().randint(1, 100)
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    from geometry_msgs.msg import PointStamped, Vector3Stamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu

    vectors = (('integrator/velocity', Vector3Stamped), ('integrator/position', PointStamped),
               ('integrator/acceleration', Vector3Stamped))
    types = {'imu': Imu, 'odom': Odometry, 'odom+3': Odometry}
    driver = Driver()
    rows = []
    try:
        for rep in range(repeats):
            for name in subjects:
                rows += run_subject(driver, name, rates, seconds, types, vectors, rep)
    finally:
        driver.close()
    # best of the repeats per metric (machine load only ever makes a number worse)
    best: dict[tuple[str, float], tuple[float, float, float, float]] = {}
    for name, rate, sent, got, per_msg, _idle, lat50, lat99 in rows:
        loss = 1 - got / sent
        old = best.get((name, rate), (math.inf, math.inf, math.inf, math.inf))
        best[(name, rate)] = (min(old[0], per_msg), min(old[1], loss), min(old[2], lat50),
                              min(old[3], lat99))
    print(f'\nbest of {repeats} run(s) per metric; ratios vs echo-fast at the same rate:')
    print(f'{"subject":<15}{"rate":>7}  {"CPU/msg us":>10} {"x":>6}  {"loss":>7}  '
          f'{"lat50 us":>9} {"x":>6}  {"lat99 us":>9}')
    for rate in rates:
        b = best.get(('echo-fast', rate))
        for name in subjects:
            r = best[(name, rate)]
            xc = r[0] / b[0] if b else math.nan
            xl = r[2] / b[2] if b else math.nan
            print(f'{name:<15}{rate:>7.0f}  {r[0]:>10.1f} {xc:>6.2f}  {r[1]:>7.2%}  '
                  f'{r[2]:>9.0f} {xl:>6.2f}  {r[3]:>9.0f}')
    return 0


def run_subject(driver: Driver, name: str, rates: list[float], seconds: float,
                types: dict, vectors: tuple, rep: int) -> list[tuple]:
    """Start one subject, measure it at every rate, stop it (SIGINT)."""
    cmd, topic, kind = SUBJECTS[name]
    proc = subprocess.Popen(cmd, env=dict(os.environ), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    rows = []
    try:
        driver.listen(topic, types[kind], vectors if kind == 'odom+3' else ())
        driver.wait_matched()
        # warm-up until the subject answers (numba cache load, discovery of every reader)
        end = time.monotonic() + 60.0
        while time.monotonic() < end:
            sent, rx = driver.run(200.0, 1.0)
            if len(rx) >= 0.95 * sent:
                break

        def idle_rate() -> float:
            c, w = cpu_ns(proc.pid), time.perf_counter_ns()
            time.sleep(1.0)
            return (cpu_ns(proc.pid) - c) / (time.perf_counter_ns() - w)

        for rate in rates:
            time.sleep(0.5)
            idle = idle_rate()
            c0, w0 = cpu_ns(proc.pid), time.perf_counter_ns()
            sent, rx = driver.run(rate, seconds)
            cpu = cpu_ns(proc.pid) - c0
            wall = time.perf_counter_ns() - w0
            idle = min(idle, idle_rate())   # background CPU before/after, the lower
            got = len(rx)
            lat = np.array([r - s for r, s in rx], dtype=float) * 1e-3
            per_msg = (cpu - idle * wall) / max(got, 1) * 1e-3
            row = (name, rate, sent, got, per_msg, idle,
                   float(np.median(lat)) if got else math.nan,
                   float(np.percentile(lat, 99)) if got else math.nan)
            rows.append(row)
            print(f'[{rep}] {name:<14} {rate:>6.0f} Hz  sent {sent:>6}  answered {got:>6}  '
                  f'loss {1 - got / sent:6.2%}  CPU/msg {per_msg:7.1f} us  (idle {idle:5.1%})'
                  f'  latency median {row[6]:7.0f} us  p99 {row[7]:8.0f} us', flush=True)
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
    return rows


def inprocess(n: int = 3000, repeats: int = 5) -> None:
    """Callback CPU per message in one process (no DDS receive), best of ``repeats``.

    The node's raw callback (decode + pipeline + encode + publish_raw of 1 or 4 outputs)
    and its plain callback (deserialise + message objects) against the bare echo callbacks
    (publish the received bytes; deserialise + publish the object), alternated in each
    repeat so that machine load hits all alike.
    """
    os.environ['ROS_DOMAIN_ID'] = str(random.SystemRandom().randint(1, 100))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Imu

    from double_integrator_ros.msgcodec import ImuEncoder
    from double_integrator_ros.ros.integrator_node import IntegratorNode

    rclpy.init()
    node = IntegratorNode()
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                     reliability=ReliabilityPolicy.RELIABLE)
    echo_pub = node.create_publisher(Imu, 'echo/imu', qos)
    enc = ImuEncoder('imu_link')
    cov = [0.0] * 9
    t0 = time.time_ns()
    bufs = [enc.encode(t0 + k * 1_000_000, (0.0, 0.0, 0.0, 1.0), cov, (0.0, 0.0, 0.0), cov,
                       (0.5 * math.sin(0.01 * k), 0.0, 9.80665), cov) for k in range(n)]
    # a raw IMU (no orientation: covariance[0] = -1, zero quaternion), turning: AHRS estimate
    raw_imu = [enc.encode(t0 + k * 1_000_000, (0.0, 0.0, 0.0, 0.0), [-1.0] + cov[1:],
                          (0.0, 0.0, 1.0), cov, (0.5 * math.sin(0.01 * k), 0.0, 9.80665), cov)
               for k in range(n)]
    default = node._cfg.pipeline
    no_still = replace(default, stillness=False)

    def run(fn: object, data: list, cfg: object = default) -> float:
        node._pipeline.configure(cfg)
        node._pipeline.reset()
        c = time.process_time_ns()
        for b in data:
            fn(b)  # type: ignore[operator]
        return (time.process_time_ns() - c) / len(data) * 1e-3

    def node_raw(want: tuple[bool, ...]) -> object:
        def f(b: bytes) -> None:
            node._imu.on_raw(b)
        node._out.want = want
        return f

    def plain_echo(b: bytes) -> None:
        echo_pub.publish(deserialize_message(b, Imu))

    def node_plain(b: bytes) -> None:
        node._imu.on_cdr(b)         # rclpy's deserialiser + the plain callback

    one = (True, False, False, False)
    cases = {'echo-fast (publish bytes)': lambda: (echo_pub.publish, bufs),
             'node raw, 1 output, stillness off': lambda: (node_raw(one), bufs, no_still),
             'node raw, 1 output': lambda: (node_raw(one), bufs),
             'node raw, 1 output, AHRS + stillness': lambda: (node_raw(one), raw_imu),
             'node raw, 4 outputs': lambda: (node_raw((True, True, True, True)), bufs),
             'echo-plain (deserialise+publish)': lambda: (plain_echo, bufs),
             'node plain, 4 outputs': lambda: (node_plain, bufs)}
    best = {k: math.inf for k in cases}
    for _ in range(repeats):
        for name, make in cases.items():
            fn, data, *cfg = make()
            if name == 'node plain, 4 outputs':
                node._out.fast_path = False
                node._out.want = (True, True, True, True)
            else:
                node._out.fast_path = True
            best[name] = min(best[name], run(fn, data, *cfg))
    base = best['echo-fast (publish bytes)']
    ref = best['node raw, 1 output, stillness off']
    print(f'in-process callback CPU per message (best of {repeats} x {n}; no subscribers):')
    for name, us in best.items():
        print(f'  {name:<38} {us:7.1f} us   x{us / base:.2f} of echo-fast   '
              f'x{us / ref:.2f} of stillness off')
    node.destroy_node()
    rclpy.try_shutdown()


def aided(n: int = 5000, repeats: int = 5, imu_hz: float = 1000.0, gnss_hz: float = 10.0,
          baro_hz: float = 50.0) -> dict[str, float]:
    """The IMU callback with GNSS and barometer configured against the IMU-only callback.

    Two nodes in one process, the same pre-encoded IMU messages (``imu_hz`` stamps, message
    orientation, stillness on: the defaults), odometry subscribed (1 output) and all four;
    the aided node also takes a NavSatFix every ``imu_hz / gnss_hz`` and a FluidPressure
    every ``imu_hz / baro_hz`` IMU messages through its raw reference callbacks.  The IMU
    callback's CPU (its rows fused inside it, ``AidedPipeline.process_one``) is timed apart
    from the reference callbacks' (decode + convert + queue); best of ``repeats``, the cases
    alternated.  Returns the figures (us per IMU message, per reference message, ratios).
    """
    os.environ['ROS_DOMAIN_ID'] = str(random.SystemRandom().randint(1, 100))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import FluidPressure, NavSatFix
    from std_srvs.srv import Trigger

    from double_integrator_ros.msgcodec import ImuEncoder
    from double_integrator_ros.ros.aiding_input import SOURCES
    from double_integrator_ros.ros.integrator_node import IntegratorNode

    rclpy.init()
    plain = IntegratorNode()
    node = IntegratorNode(parameter_overrides=[Parameter('gnss_topic', value='gnss/fix'),
                                               Parameter('baro_topic', value='baro')])
    enc = ImuEncoder('imu_link')
    cov = [0.0] * 9
    dt = int(round(1e9 / imu_hz))
    t0 = time.time_ns()
    bufs = [enc.encode(t0 + k * dt, (0.0, 0.0, 0.0, 1.0), cov, (0.0, 0.0, 0.0), cov,
                       (0.5 * math.sin(0.01 * k), 0.0, 9.80665), cov) for k in range(n)]
    every_g, every_b = int(round(imu_hz / gnss_hz)), int(round(imu_hz / baro_hz))
    refs: dict[int, list[tuple[object, bytes]]] = {}
    on_fix = node._aiding._callback(SOURCES['gnss'], True)
    on_baro = node._aiding._callback(SOURCES['baro'], True)
    for k in range(n):
        if k % every_g == 0:
            m = NavSatFix()
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(t0 + k * dt, 1_000_000_000)
            m.status.status = 0
            m.latitude, m.longitude, m.altitude = 45.0, 7.0 + 1e-8 * k, 300.0
            refs.setdefault(k, []).append((on_fix, serialize_message(m)))
        if k % every_b == 0:
            b = FluidPressure()
            b.header.stamp.sec, b.header.stamp.nanosec = divmod(t0 + k * dt, 1_000_000_000)
            b.fluid_pressure = 101000.0 - 1e-3 * k
            refs.setdefault(k, []).append((on_baro, serialize_message(b)))
    n_refs = sum(len(v) for v in refs.values())

    def run(subject: IntegratorNode, want: tuple[bool, ...], with_refs: bool
            ) -> tuple[float, float]:
        subject._on_reset(Trigger.Request(), Trigger.Response())
        subject._out.want = want
        imu = subject._imu.on_raw
        t_imu = t_ref = 0
        for k, b in enumerate(bufs):
            if with_refs and k in refs:
                c = time.process_time_ns()
                for cb, buf in refs[k]:
                    cb(buf)  # type: ignore[operator]
                t_ref += time.process_time_ns() - c
            c = time.process_time_ns()
            imu(b)
            t_imu += time.process_time_ns() - c
        return t_imu / n * 1e-3, t_ref / max(n_refs, 1) * 1e-3

    one, four = (True, False, False, False), (True, True, True, True)
    cases = {'IMU only, 1 output': (plain, one, False),
             'aided, 1 output': (node, one, True),
             'aided, 1 output, no reference messages': (node, one, False),
             'IMU only, 4 outputs': (plain, four, False),
             'aided, 4 outputs': (node, four, True)}
    best = {k: (math.inf, math.inf) for k in cases}
    for _ in range(repeats):
        for name, args in cases.items():
            imu_us, ref_us = run(*args)
            best[name] = (min(best[name][0], imu_us), min(best[name][1], ref_us))
    counts = node._aided.counters()
    print(f'IMU callback CPU per message, aided (gnss {gnss_hz:g} Hz + baro {baro_hz:g} Hz) '
          f'vs IMU only, IMU {imu_hz:g} Hz (best of {repeats} x {n}; rows fused: '
          f'gnss {counts["gnss_accepted"]}, baro {counts["baro_accepted"]} accepted):')
    out: dict[str, float] = {}
    for outputs in ('1 output', '4 outputs'):
        base, _ = best[f'IMU only, {outputs}']
        imu_us, ref_us = best[f'aided, {outputs}']
        per_imu_all = imu_us + ref_us * n_refs / n
        print(f'  {outputs}: IMU only {base:6.1f} us; aided {imu_us:6.1f} us = '
              f'x{imu_us / base:.2f}  (goal <= x2); reference callback {ref_us:6.1f} us per '
              f'message; all callbacks per IMU message {per_imu_all:6.1f} us = '
              f'x{per_imu_all / base:.2f}')
        out[f'ratio {outputs}'] = imu_us / base
        out[f'ratio all callbacks {outputs}'] = per_imu_all / base
    base = best['IMU only, 1 output'][0]
    bare = best['aided, 1 output, no reference messages'][0]
    rows = (best['aided, 1 output'][0] - bare) * n / max(n_refs, 1)
    print(f'  of which: the aided pipeline without reference messages {bare:6.1f} us = '
          f'x{bare / base:.2f}; each reference row fused costs the IMU callback {rows:6.1f} us '
          f'(x{rows / base:.1f} of an IMU-only callback)')
    out['ratio no references'] = bare / base
    plain.destroy_node()
    node.destroy_node()
    rclpy.try_shutdown()
    return out


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if args and args[0] == 'inprocess':
        inprocess()
        return 0
    if args and args[0] == 'aided':
        aap = argparse.ArgumentParser(description=aided.__doc__.splitlines()[0])
        aap.add_argument('--imu-hz', type=float, default=1000.0)
        aap.add_argument('--gnss-hz', type=float, default=10.0)
        aap.add_argument('--baro-hz', type=float, default=50.0)
        aap.add_argument('--messages', type=int, default=5000)
        aap.add_argument('--repeats', type=int, default=5)
        a = aap.parse_args(args[1:])
        aided(a.messages, a.repeats, a.imu_hz, a.gnss_hz, a.baro_hz)
        return 0
    if args and args[0] == 'echo':
        return run_echo(args[1])
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=3.0, help='measurement window per rate')
    ap.add_argument('--rates', default='200,1000,5000', help='comma-separated rates in Hz')
    ap.add_argument('--subjects', default=','.join(SUBJECTS), help='subset of subjects')
    ap.add_argument('--repeats', type=int, default=2, help='runs of every subject (best kept)')
    ap.add_argument('--no-inprocess', action='store_true',
                    help='skip the in-process callback cost measurements (IMU only, aided)')
    ns = ap.parse_args(args)
    if not ns.no_inprocess:
        subprocess.run([sys.executable, str(HERE), 'inprocess'], check=True)
        subprocess.run([sys.executable, str(HERE), 'aided'], check=True)
    return bench(ns.seconds, [float(r) for r in ns.rates.split(',')], ns.subjects.split(','),
                 ns.repeats)


if __name__ == '__main__':
    sys.exit(main())
