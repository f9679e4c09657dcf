"""Aided replay throughput vs the raw read rate and the IMU-only replay, one bag, one run.

    .venv/bin/python bench/replay_aided.py [--messages 300000] [--repeat 2]

1. Generates (once; cached in ``bench/_data/``) a rosbag2 MCAP bag of ``--messages`` IMU
   messages at 1 kHz (a tilted, turning IMU with orientation, as ``bench/replay.py``) plus
   GNSS fixes (NavSatFix) and velocities (TwistWithCovarianceStamped) at 10 Hz about a
   datum.
2. Baseline: rosbags' raw read of every message (no decoding).
3. The ``replay`` tool without ground truth, plots or CSV: IMU-only (the aiding topics
   not configured), and aided (``gnss_topic``, ``gnss_velocity_topic``).

Prints messages/s and the ratios aided / raw (goal >= 0.8) and aided / IMU-only.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from replay import DATA, raw_read, replay_cli  # noqa: E402

from double_integrator_ros.bag import encode_imu_batch, write_bag  # noqa: E402
from double_integrator_ros.msgcodec import (  # noqa: E402
    IMU_TYPE,
    NAVSATFIX_TYPE,
    TWIST_COV_STAMPED_TYPE,
    ImuBatch,
)


def make_bag(n: int) -> Path:
    """IMU at 1 kHz with orientation plus 10 Hz GNSS fix and velocity (generated once)."""
    from rosbags.typesys import Stores, get_typestore

    out = DATA / f'imu_gnss_{n}'
    if (out / 'metadata.yaml').is_file():
        return out
    DATA.mkdir(parents=True, exist_ok=True)
    ts = get_typestore(Stores.ROS2_JAZZY)
    T = ts.types
    rng = np.random.default_rng(0)
    t = np.arange(n) * 1e-3
    yaw = 0.2 * np.sin(0.05 * t)
    roll = 0.1 * np.sin(0.3 * t)
    cy, sy, cr, sr = np.cos(yaw / 2), np.sin(yaw / 2), np.cos(roll / 2), np.sin(roll / 2)
    q = np.stack([sr * cy, sr * sy, cr * sy, cr * cy], axis=1)
    acc = 0.3 * rng.standard_normal((n, 3))
    acc[:, 2] += 9.80665
    t0_ns = 1_685_620_800_000_000_000
    stamps = t0_ns + np.arange(n, dtype=np.int64) * 1_000_000
    imu = ImuBatch(stamps, 'imu', q, np.zeros(n), 0.01 * rng.standard_normal((n, 3)), acc,
                   ('imu',))
    g_st = stamps[::100]

    def header(s: int, frame: str) -> object:
        return T['std_msgs/msg/Header'](T['builtin_interfaces/msg/Time'](
            int(s // 10**9), int(s % 10**9)), frame)

    cov = np.diag([2.25, 2.25, 9.0]).reshape(9)
    fixes = [bytes(ts.serialize_cdr(T['sensor_msgs/msg/NavSatFix'](
        header(int(s), 'gnss'), T['sensor_msgs/msg/NavSatStatus'](0, 1),
        47.0 + 1e-6 * rng.standard_normal(), 8.0 + 1e-6 * rng.standard_normal(),
        400.0 + rng.standard_normal(), cov, 2), NAVSATFIX_TYPE)) for s in g_st]
    tw_cov = np.zeros(36)
    tw_cov[[0, 7, 14]] = 0.04
    tw_cov[[21, 28, 35]] = 1e6
    vels = [bytes(ts.serialize_cdr(T['geometry_msgs/msg/TwistWithCovarianceStamped'](
        header(int(s), 'enu'), T['geometry_msgs/msg/TwistWithCovariance'](
            T['geometry_msgs/msg/Twist'](T['geometry_msgs/msg/Vector3'](
                *(0.2 * rng.standard_normal(3))), T['geometry_msgs/msg/Vector3'](0, 0, 0)),
            tw_cov)), TWIST_COV_STAMPED_TYPE)) for s in g_st]
    t_start = time.perf_counter()
    write_bag(out, [('/imu/data', IMU_TYPE, stamps, encode_imu_batch(imu)),
                    ('/gnss/fix', NAVSATFIX_TYPE, g_st, fixes),
                    ('/gnss/vel', TWIST_COV_STAMPED_TYPE, g_st, vels)], 'mcap')
    print(f'generated {out} ({n} IMU + 2 x {len(g_st)} GNSS messages) in '
          f'{time.perf_counter() - t_start:.1f} s')
    return out


def main() -> int:
    """Print the throughputs and ratios."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--messages', type=int, default=300_000)
    p.add_argument('--repeat', type=int, default=2)
    args = p.parse_args()
    bag = make_bag(args.messages)
    out = DATA / 'replay_aided_out'
    aided = ('--param', 'gnss_topic=/gnss/fix', '--param', 'gnss_velocity_topic=/gnss/vel')
    replay_cli(bag, out, *aided)        # warm: numba, imports
    raw, plain, aid = [], [], []
    for _ in range(args.repeat):
        count, dt = raw_read(bag)
        raw.append(dt)
        plain.append(replay_cli(bag, out))
        aid.append(replay_cli(bag, out, *aided))
    r, pl, ai = min(raw), min(plain), min(aid)
    print(f'{count} messages: raw read {count / r:,.0f} msg/s, replay IMU-only '
          f'{count / pl:,.0f} msg/s, replay aided {count / ai:,.0f} msg/s')
    print(f'ratio aided / raw {r / ai:.2f} (goal >= 0.8), IMU-only / raw {r / pl:.2f}, '
          f'aided / IMU-only {pl / ai:.2f}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
