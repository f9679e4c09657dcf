"""gaitmap's own offline reconstruction of a foot-mounted walk (the half of bench/foot.py
that needs gaitmap).

Imports only numpy, pandas and gaitmap, so it runs in a separate environment
(``bench/requirements-foot.txt``: gaitmap 2.6.0 needs numpy < 2.1, the project pins 2.4):

    GAITMAP_PY bench/foot_gaitmap.py IN.npz OUT.npz

IN.npz holds ``acc_mps2`` (N, 3) (specific force, sensor frame), ``gyr_rad_s`` (N, 3) and
``rate_hz``; OUT.npz gets ``position_m`` (N, 3), gaitmap's positions at every IMU sample
(its output has one sample more, the initial state, which is dropped as the research
prototype did), and ``gaitmap_version``.
"""

from __future__ import annotations

import sys

import numpy as np

COLUMNS = ['acc_x', 'acc_y', 'acc_z', 'gyr_x', 'gyr_y', 'gyr_z']


def reconstruct(acc_mps2: np.ndarray, gyr_rad_s: np.ndarray, rate_hz: float) -> np.ndarray:
    """``RegionLevelTrajectory(trajectory_method=RtsKalman())`` over the whole walk.

    gaitmap's defaults (a forward-backward RTS smoother with its own ZUPT detector), one
    region of interest spanning every sample; input acc in m/s^2, gyro in deg/s, the bag's
    sensor frame.  Returns (N, 3) positions, m, in gaitmap's world frame.
    """
    import pandas as pd
    from gaitmap.trajectory_reconstruction import RegionLevelTrajectory, RtsKalman

    n = int(acc_mps2.shape[0])
    data = pd.DataFrame(np.hstack([acc_mps2, np.rad2deg(gyr_rad_s)]), columns=COLUMNS)
    roi = pd.DataFrame({'start': [0], 'end': [n]}, index=pd.Index([0], name='roi_id'))
    rl = RegionLevelTrajectory(trajectory_method=RtsKalman()).estimate(
        data, regions_of_interest=roi, sampling_rate_hz=float(rate_hz))
    pos = rl.position_.loc[0][['pos_x', 'pos_y', 'pos_z']].to_numpy()
    return np.ascontiguousarray(pos[:n], dtype=np.float64)


def version() -> str:
    """gaitmap's version string."""
    from importlib.metadata import version as v

    return v('gaitmap')


def main(argv: list[str]) -> int:
    """Worker entry point: ``IN.npz OUT.npz``."""
    if len(argv) != 2:
        print('usage: foot_gaitmap.py IN.npz OUT.npz', file=sys.stderr)
        return 2
    d = np.load(argv[0])
    pos = reconstruct(d['acc_mps2'], d['gyr_rad_s'], float(d['rate_hz']))
    np.savez(argv[1], position_m=pos, gaitmap_version=version())
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
