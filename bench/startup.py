"""Start-up of integrator_node with a cold and a warm numba cache (time to subscribe, output).

The node runs as the installed console script runs it (``ros.entry.integrator_node``), on a
private ROS domain (LOCALHOST discovery), with ``NUMBA_CACHE_DIR`` set to a fresh empty
folder (cold: the first start after an install without ``warm-cache``), then again with
the same folder (warm).  For each start it prints the time from the process start to its
first log line, to the first subscription on ``imu/data`` (as the publishing client sees
it) and to the first ``integrator/odometry`` for IMU messages published at 200 Hz, and
then the cold/warm ratios.  ``--warm-cache`` also times ``python -m double_integrator_ros
warm-cache`` into an empty folder (what an install step costs).

Usage: .venv/bin/python bench/startup.py [--runs 1] [--warm-cache]
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
ENTRY = ('import sys; from double_integrator_ros.ros.entry import integrator_node; '
         'sys.exit(integrator_node())')
DT_NS = 5_000_000
TIMEOUT_S = 300.0


def _env(cache: Path) -> dict[str, str]:
    env = dict(os.environ)
    env.update({'ROS_DOMAIN_ID': str(random.SystemRandom().randint(1, 100)),
                'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'PYTHONUNBUFFERED': '1',
                'NUMBA_CACHE_DIR': str(cache),
                'PYTHONPATH': os.pathsep.join(p for p in (str(REPO), env.get('PYTHONPATH'))
                                              if p)})
    env.pop('ROS_LOCALHOST_ONLY', None)
    return env


def start_once(cache: Path, log: Path) -> dict[str, float]:
    """One start: seconds to the first log line, the first subscription, the first output."""
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Imu

    from double_integrator_ros import msgcodec

    env = _env(cache)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(env['ROS_DOMAIN_ID']))
    node = rclpy.create_node(f'startup_bench_{os.getpid()}', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    got: list[float] = []
    node.create_subscription(Odometry, 'integrator/odometry',
                             lambda m: got.append(time.monotonic()), 10)
    pub = node.create_publisher(Imu, 'imu/data', qos_profile_sensor_data)
    out: dict[str, float] = {}
    t0 = time.monotonic()
    with log.open('wb') as fh:
        proc = subprocess.Popen([sys.executable, '-c', ENTRY], env=env, stdout=fh,
                                stderr=subprocess.STDOUT, cwd=REPO)
    try:
        k = 0
        while not got:
            now = time.monotonic()
            if now - t0 > TIMEOUT_S or proc.poll() is not None:
                raise RuntimeError(f'no output within {TIMEOUT_S} s:\n'
                                   + log.read_text(errors='replace')[-2000:])
            if 'line' not in out and log.stat().st_size:
                out['line'] = now - t0
            if 'subscribed' not in out and pub.get_subscription_count() > 0:
                out['subscribed'] = now - t0
            if 'subscribed' in out:
                k += 1
                pub.publish(msgcodec.encode_imu(1_700_000_000_000_000_000 + k * DT_NS, 'imu',
                                                (0.0, 0.0, 0.0, 1.0), [0.0] * 9,
                                                (0.0, 0.0, 0.0), [0.0] * 9,
                                                (0.0, 0.0, 9.80665), [0.0] * 9))
            ex.spin_once(timeout_sec=DT_NS * 1e-9)
        out['output'] = got[0] - t0
        out.setdefault('line', out['output'])
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=60)
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    out['note'] = float('compiling numba kernels into' in log.read_text(errors='replace'))
    return out


def _fmt(r: dict[str, float]) -> str:
    return (f"first log line {r['line']:6.2f} s, subscribed {r['subscribed']:6.2f} s, first "
            f"output {r['output']:6.2f} s{'  (said it was compiling)' if r['note'] else ''}")


def main(argv: list[str] | None = None) -> int:
    """Run the cold and warm starts and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--runs', type=int, default=1, help='cold + warm pairs')
    ap.add_argument('--warm-cache', action='store_true',
                    help='also time `warm-cache` into an empty folder')
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix='startup_') as tmp:
        root = Path(tmp)
        for i in range(a.runs):
            cache = root / f'numba{i}'
            cold = start_once(cache, root / f'cold{i}.log')
            warm = start_once(cache, root / f'warm{i}.log')
            print(f'cold: {_fmt(cold)}\nwarm: {_fmt(warm)}')
            print(f'cold/warm: subscribed {cold["subscribed"] / warm["subscribed"]:.1f}x, '
                  f'first output {cold["output"] / warm["output"]:.1f}x', flush=True)
        if a.warm_cache:
            env = _env(root / 'numba-warm-cache')
            t = time.monotonic()
            subprocess.run([sys.executable, '-m', 'double_integrator_ros', 'warm-cache',
                            '--quiet'], env=env, check=True)
            cmd_s = time.monotonic() - t
            warm = start_once(root / 'numba-warm-cache', root / 'after.log')
            print(f'warm-cache into an empty folder: {cmd_s:.1f} s; the start after it: '
                  f'{_fmt(warm)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
