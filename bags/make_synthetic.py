"""Generate the synthetic Section IV bag (the paper's input as IMU acceleration + truth).

``python bags/make_synthetic.py bags/synthetic_section4`` (defaults: 40 s, IMU 200 Hz,
ground truth 50 Hz) writes a rosbag2 MCAP directory with the package's own writer
(:func:`double_integrator_ros.bag.write_imu_bag`):

* ``/imu/data`` (``sensor_msgs/msg/Imu``, ``frame_id`` ``imu_link``): identity
  orientation (present, covariance 0), specific force (REP-145, ENU world, z up)
  ``f = (a(t), 0, +g)`` with ``a(t) = a03(t) + delta(t)`` the paper's Section IV input:
  ``a03 = -0.1 * 3.14^2 sin(3.14 t)`` plus the noise ``0.1 sin 10t + 0.1 cos 10t +
  0.05 sin 50t + 0.05 cos 50t`` (m/s^2, t in s from the first sample);
* ``/ground_truth/odom`` (``nav_msgs/msg/Odometry``, ``world`` -> ``base_link``,
  identity orientation, so twist body == world): position ``(a01(t), 0, 0)`` and
  velocity ``(a02(t), 0, 0)`` with ``a01 = 0.1 sin(3.14 t)``, ``a02 = 0.314 cos(3.14 t)``
  - the zero-mean integrals of the noise-free reference
  (:func:`double_integrator_ros.core.analysis.signals.paper_scenario`).

Stamps: the fixed placeholder epoch 2023-06-01T12:00:00Z (as the real bags) + t.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from double_integrator_ros.bag import GroundTruth, write_imu_bag
from double_integrator_ros.core.analysis.signals import paper_scenario
from double_integrator_ros.core.frames import specific_force_at_rest
from double_integrator_ros.msgcodec import ODOMETRY_TYPE, ImuBatch

EPOCH_NS = 1_685_620_800_000_000_000  # 2023-06-01T12:00:00Z, placeholder as in the real bags
GRAVITY = 9.80665


def synthetic_section4(duration_s: float = 40.0, imu_rate_hz: float = 200.0,
                       gt_rate_hz: float = 50.0) -> tuple[ImuBatch, GroundTruth]:
    """IMU batch and ground truth of the Section IV scenario (see the module docstring)."""
    sc = paper_scenario(duration_s=duration_s, dt_s=1.0 / imu_rate_hz)
    t = sc.time()
    n = t.size
    stamps = EPOCH_NS + np.round(t * 1e9).astype(np.int64)
    acc = np.zeros((n, 3))
    acc[:, 0] = sc.signal(t)
    acc += specific_force_at_rest('enu', GRAVITY)
    q = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    imu = ImuBatch(stamps, 'imu_link', q, np.zeros(n), np.zeros((n, 3)), acc, ('imu_link',))
    tg = np.arange(0.0, duration_s + 1e-9, 1.0 / gt_rate_hz)
    x1, x2, _ = sc.truth(tg)
    pos = np.zeros((tg.size, 3))
    vel = np.zeros((tg.size, 3))
    pos[:, 0] = x1
    vel[:, 0] = x2
    gstamps = EPOCH_NS + np.round(tg * 1e9).astype(np.int64)
    gt = GroundTruth(gstamps, pos, np.tile([0.0, 0.0, 0.0, 1.0], (tg.size, 1)), vel, 'world',
                     'base_link', ODOMETRY_TYPE, '/ground_truth/odom')
    return imu, gt


def main(argv: Sequence[str] | None = None) -> int:
    """Write the bag; returns the exit code."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('out', type=Path, help='output rosbag2 directory')
    p.add_argument('--duration', type=float, default=40.0, help='length in s (default 40)')
    p.add_argument('--imu-rate', type=float, default=200.0, help='IMU rate in Hz (200)')
    p.add_argument('--gt-rate', type=float, default=50.0, help='ground-truth rate in Hz (50)')
    p.add_argument('--storage', default='mcap', help='mcap (default), sqlite3, ros1, mcapfile')
    p.add_argument('--force', action='store_true', help='replace an existing output')
    args = p.parse_args(argv)
    imu, gt = synthetic_section4(args.duration, args.imu_rate, args.gt_rate)
    custom = {'generator': 'bags/make_synthetic.py (double_integrator_ros)',
              'scenario': 'X. Wang, Frequency-Domain Analysis of Nonlinear and Linear '
                          'Integrators, Section IV: a = a03 + delta along world x (ENU)',
              'command': ' '.join(['python', 'bags/make_synthetic.py', *sys.argv[1:]])
              if argv is None else 'make_synthetic ' + ' '.join(argv),
              'stamp_epoch_offset_ns': str(EPOCH_NS)}
    write_imu_bag(args.out, imu, gt, args.storage, overwrite=args.force, custom_data=custom)
    print(f'wrote {args.out}: {len(imu)} IMU messages, {len(gt)} ground-truth messages')
    return 0


if __name__ == '__main__':
    sys.exit(main())
