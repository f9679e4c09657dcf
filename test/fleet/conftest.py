"""Small bags for the fleet-tuning tests: two short moving flights and one board at rest.

Written once per session (about 1 s): 12 s of sinusoidal motion at 50 Hz with a seeded
accelerometer bias and noise, truth at 10 Hz, in three storages (rosbag2 MCAP folder, ROS 1
``.bag``, bare ``.mcap``) under two "platform" folders, and an 8 s stationary bag (truth
p = v = 0, as ``/work/shared/bags/px4_rest``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from double_integrator_ros.bag import GroundTruth, write_imu_bag
from double_integrator_ros.msgcodec import ODOMETRY_TYPE, ImuBatch

T0_NS = 1_685_620_800_000_000_000
G = 9.80665


def _bag(path: Path, seed: int, duration_s: float, amp: float, storage: str) -> Path:
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, 0.02)
    w = np.array([0.9, 1.3, 0.7])
    phase = rng.uniform(0, 2 * np.pi, 3)
    acc = -amp * w ** 2 * np.sin(w * t[:, None] + phase)
    meas = acc + [0.0, 0.0, G] + rng.normal(0.0, 0.05, (t.size, 3)) + rng.normal(0, 0.05, 3)
    n = t.size
    q = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    stamps = (T0_NS + np.round(t * 1e9)).astype(np.int64)
    imu = ImuBatch(stamps, 'imu_link', q, np.zeros(n), np.zeros((n, 3)), meas, ('imu_link',))
    tg = np.arange(0.0, duration_s, 0.1)
    pos = amp * np.sin(w * tg[:, None] + phase)
    vel = amp * w * np.cos(w * tg[:, None] + phase)
    if amp == 0.0:
        pos = np.zeros_like(pos)
        vel = np.zeros_like(vel)
    gt = GroundTruth((T0_NS + np.round(tg * 1e9)).astype(np.int64), pos,
                     np.tile([0.0, 0.0, 0.0, 1.0], (tg.size, 1)), vel, 'odom', 'base_link',
                     ODOMETRY_TYPE)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_imu_bag(path, imu, gt, storage=storage)


@pytest.fixture(scope='session')
def fleet_bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """``{'root', 'fly1', 'fly2', 'rest'}``: three small bags under one root folder."""
    root = tmp_path_factory.mktemp('fleet')
    out = {'root': root,
           'fly1': _bag(root / 'quad' / 'fly1', 1, 12.0, 1.0, 'mcap'),
           'fly2': _bag(root / 'quad' / 'fly2.bag', 2, 12.0, 1.5, 'ros1'),
           'rest': _bag(root / 'board' / 'rest.mcap', 3, 8.0, 0.0, 'mcapfile')}
    return out


@pytest.fixture(scope='session')
def warm(fleet_bags: dict[str, Path]) -> None:
    """Score once in this process so forked workers start with the compiled kernels."""
    from double_integrator_ros.fleet.bagdata import load_bag, score

    score(load_bag(fleet_bags['fly1']), {})
