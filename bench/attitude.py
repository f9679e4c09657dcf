"""Streaming cost of core.attitude.AttitudeEstimator.update, next to baselines.

Run: .venv/bin/python bench/attitude.py
Prints microseconds per update and ratios against baselines measured in the same run:
a bare Python loop doing the same argument packing as ``update`` (unpack gyro and accel,
convert to deg/s and g, build the tuples, unpack a 4-element result) with no filter call, and
imufusion's ``update_no_magnetometer`` + ``get_quaternion`` on pre-packed arguments, same
settings (what any
Python caller of the library pays). Issue 12's budget: the node's whole callback with
stillness and estimated orientation on stays <= 2x 9.9 us.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import imufusion
import numpy as np

from double_integrator_ros.core.estimation.attitude import AttitudeEstimator

DEG = 180.0 / math.pi


def best_of(fn: Callable[[], None], n: int, repeats: int = 7) -> float:
    """Best time per item (s) over ``repeats`` runs of ``fn`` (which handles n items)."""
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def main() -> None:
    n, rate_hz = 20000, 200.0
    t = np.arange(n) / rate_hz
    gyro = np.column_stack([0.8 * np.sin(t), 0.5 * np.cos(1.3 * t), 2.0 * np.sin(0.4 * t)])
    acc = np.column_stack([0.3 * np.sin(3 * t), 0.2 * np.cos(2 * t), 9.81 + 0.5 * np.sin(t)])
    gyro_rows = [tuple(r) for r in gyro.tolist()]
    acc_rows = [tuple(r) for r in acc.tolist()]
    dt = 1.0 / rate_hz
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    inv_g = 1.0 / 9.80665

    def bare() -> None:
        for g3, a3 in zip(gyro_rows, acc_rows, strict=True):
            gx, gy, gz = g3
            ax, ay, az = a3
            if not math.isfinite(gx + gy + gz + ax + ay + az):
                raise ValueError
            _ = ((gx * DEG, gy * DEG, gz * DEG), (ax * inv_g, ay * inv_g, az * inv_g))
            w, x, y, z = quat.tolist()
            _ = (x, y, z, w)

    packed = [((gx * DEG, gy * DEG, gz * DEG), (ax * inv_g, ay * inv_g, az * inv_g))
              for (gx, gy, gz), (ax, ay, az) in zip(gyro_rows, acc_rows, strict=True)]

    def library() -> None:
        ahrs = imufusion.Ahrs()
        ahrs.set_settings(imufusion.AhrsSettings(
            sample_rate=rate_hz, convention=imufusion.CONVENTION_NWU, gain=0.5,
            gyroscope_range=2000.0, acceleration_rejection=10.0, magnetic_rejection=0.0,
            rejection_timeout=5.0))  # the estimator's settings
        ahrs.skip_startup()
        ahrs.set_sample_period(dt)
        for g3, a3 in packed:
            ahrs.update_no_magnetometer(g3, a3)
            ahrs.get_quaternion()

    def estimator() -> None:
        est = AttitudeEstimator('enu', sample_rate_hz=rate_hz)
        for g3, a3 in zip(gyro_rows, acc_rows, strict=True):
            est.update(dt, g3, a3)

    def estimator_numpy_rows() -> None:
        est = AttitudeEstimator('enu', sample_rate_hz=rate_hz)
        for k in range(n):
            est.update(dt, gyro[k], acc[k])

    floor = best_of(bare, n)
    lib = best_of(library, n)
    print(f'baseline: bare loop, same argument packing  {floor * 1e6:6.3f} us/update')
    print(f'baseline: imufusion update + get_quaternion {lib * 1e6:6.3f} us/update '
          f'= {lib / floor:5.1f}x bare loop')
    for name, fn in (('AttitudeEstimator.update (tuples)     ', estimator),
                     ('AttitudeEstimator.update (numpy rows) ', estimator_numpy_rows)):
        cost = best_of(fn, n)
        print(f'{name} {cost * 1e6:6.3f} us/update = {cost / floor:5.1f}x bare loop, '
              f'{cost / lib:4.2f}x the library call alone')


if __name__ == '__main__':
    main()
