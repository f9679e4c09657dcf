"""Stillness detector and bias estimator on the shipped bags, and their cost.

Run: .venv/bin/python bench/stillness.py [BAGS_DIR]   (default /work/shared/bags)
Per bag: samples, rate, fraction detected still, smallest window margin (> 1 = rejected;
the ANSFL flights must never be still), and for the bias estimator (attitude from the
messages, or from core.attitude where the messages have none) the share of still samples
per status and the last accepted bias. Then the detector's cost per sample inside a compiled
loop and per call from Python, against a compiled no-op call with the same arguments.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numba as nb
import numpy as np

from double_integrator_ros.bag.reader import read_imu
from double_integrator_ros.core import bias as B
from double_integrator_ros.core import stillness as S
from double_integrator_ros.core.attitude import AttitudeEstimator


@nb.njit(cache=True)
def _noop(state: np.ndarray, dt: float, ax: float, ay: float, az: float, wx: float, wy: float,
          wz: float) -> bool:
    state[0] = dt + ax
    return False


def _quats(imu, world: str) -> np.ndarray:
    if imu.has_orientation.all():
        return imu.orientation_xyzw
    est = AttitudeEstimator(world)
    dt = np.diff(imu.stamp_ns, prepend=imu.stamp_ns[0]) * 1e-9
    return np.array([est.update(float(d), g, a) for d, g, a in zip(
        dt.tolist(), imu.angular_velocity_rad_s.tolist(), imu.linear_acceleration_mps2.tolist(),
        strict=True)])


def main() -> None:
    root = Path(sys.argv[1] if len(sys.argv) > 1 else '/work/shared/bags')
    print(f'{"bag":40s} {"n":>6s} {"Hz":>6s} {"still":>6s} {"margin":>7s}  bias statuses '
          '(share of still samples) / last accepted bias m/s^2')
    for bag in sorted(p.parent for p in root.glob('*/*/metadata.yaml')):
        imu = read_imu(bag)
        dt = np.diff(imu.stamp_ns, prepend=imu.stamp_ns[0]) * 1e-9
        res = S.detect_still(dt, imu.linear_acceleration_mps2, imu.angular_velocity_rad_s)
        line = (f'{bag.parent.name + "/" + bag.name:40s} {len(dt):6d} '
                f'{1.0 / np.median(dt[1:]):6.1f} {res.still.mean():6.3f} '
                f'{np.nanmin(res.margin):7.3f}')
        if res.still.any():
            world = 'ned' if 'px4' in bag.parent.name else 'enu'
            rest_z = 9.80665 if world == 'enu' else -9.80665
            est, status = B.estimate_bias(res.still, dt, _quats(imu, world),
                                          imu.linear_acceleration_mps2, rest_z)
            shares = ', '.join(f'{B.BIAS_STATUS_NAMES[c]} {np.mean(status[res.still] == c):.2f}'
                               for c in sorted(B.BIAS_STATUS_NAMES))
            line += f'  {shares} / {np.round(est[-1], 3).tolist()}'
        print(line)

    n = 200_000
    rng = np.random.default_rng(0)
    acc = rng.normal(0.0, 0.1, (n, 3)) + [0.0, 0.0, 9.81]
    gyr = rng.normal(0.0, 0.05, (n, 3))
    dts = np.full(n, 0.005)
    S.detect_still(dts[:10], acc[:10], gyr[:10])
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        S.detect_still(dts, acc, gyr)
        best = min(best, (time.perf_counter() - t0) / n)
    state = S.new_detector_state(S.StillnessParams())
    rows = [(0.005, *a, *g) for a, g in zip(acc[:20000].tolist(), gyr[:20000].tolist(),
                                              strict=True)]
    calls = {}
    for name, fn in (('noop', _noop), ('detector', S.detector_update)):
        fn(state, *rows[0])
        calls[name] = math.inf
        for _ in range(5):
            t0 = time.perf_counter()
            for r in rows:
                fn(state, *r)
            calls[name] = min(calls[name], (time.perf_counter() - t0) / len(rows))
    print(f'detector in a compiled loop (detect_still): {best * 1e9:6.1f} ns/sample')
    print(f'detector_update called from Python:         {calls["detector"] * 1e6:6.2f} us/call '
          f'= {calls["detector"] / calls["noop"]:4.2f}x a compiled no-op call '
          f'({calls["noop"] * 1e6:.2f} us)')


if __name__ == '__main__':
    main()
