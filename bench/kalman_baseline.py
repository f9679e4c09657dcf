"""Cost of the loosely coupled Kalman baseline (filterpy), to show it needs no fast path.

Run: .venv/bin/python bench/kalman_baseline.py [--seconds 60] [--rate 100] [--gnss-rate 10]

A synthetic run (a sine-sum track, a 0.1 m/s^2 accelerometer bias, position and velocity
rows at ``--gnss-rate``) goes through ``kalman_baseline``; printed: its best-of-3 wall time,
the time per IMU sample, the bag seconds it processes per wall second (how much faster than
real time), and the ratio to the naive trapezoid integration of the same samples
(``baselines.naive_integration``, scipy) measured in the same run.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from double_integrator_ros.core.aiding.measurements import Kind, Measurements, SourceId
from double_integrator_ros.core.evaluation.baselines import naive_integration
from double_integrator_ros.core.evaluation.kalman_baseline import kalman_baseline


def best_of(fn, repeat: int = 3) -> float:
    """Best wall time of ``repeat`` calls, s."""
    best = float('inf')
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    """Time the filter on one synthetic run and print the ratios."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=60.0)
    ap.add_argument('--rate', type=float, default=100.0, help='IMU rate, Hz')
    ap.add_argument('--gnss-rate', type=float, default=10.0, help='position/velocity rate, Hz')
    args = ap.parse_args()
    n = int(args.seconds * args.rate) + 1
    t = np.round(np.arange(n) * (1e9 / args.rate)).astype(np.int64)
    ts = t * 1e-9
    p = np.stack([np.sin(0.3 * ts), np.cos(0.2 * ts), 0.1 * ts], axis=1)
    v = np.stack([0.3 * np.cos(0.3 * ts), -0.2 * np.sin(0.2 * ts), 0.1 + 0 * ts], axis=1)
    a = np.stack([-0.09 * np.sin(0.3 * ts), -0.04 * np.cos(0.2 * ts), 0 * ts], axis=1) + 0.1
    step = max(1, int(round(args.rate / args.gnss_rate)))
    meas = Measurements.concatenate([
        Measurements.rows(t[::step], SourceId.GNSS, Kind.POSITION, p[::step], 0.5),
        Measurements.rows(t[::step], SourceId.GNSS_VELOCITY, Kind.VELOCITY, v[::step], 0.1)])
    kf = best_of(lambda: kalman_baseline(t, a, meas))
    naive = best_of(lambda: naive_integration(ts, a))
    print(f'{n} IMU samples ({args.seconds:g} s at {args.rate:g} Hz), {len(meas)} rows')
    print(f'kalman_baseline (filterpy): {kf:.3f} s, {kf / n * 1e6:.1f} us per sample, '
          f'{args.seconds / kf:.0f}x real time')
    print(f'naive_integration (scipy):  {naive * 1e3:.2f} ms; kalman / naive = {kf / naive:.0f}')


if __name__ == '__main__':
    main()
