"""``python -m double_integrator_ros warm-cache``: compile the numba kernels ahead of use.

With an empty cache (the first start after an install) ``integrator_node`` spends ~20 s
compiling before it subscribes, and ``replay`` as long before it reads; this command does
that compilation at install time instead (the Makefile's venv target and ``setup.py
install``/``develop`` run it, so colcon does too).  It compiles what the node and the
replay run - one sample through the node's pipeline, then a replay of a short synthetic
bag with ground truth - into the cache folder of :mod:`double_integrator_ros.jit_cache`
and prints that folder and the time taken; the package folder's caches of older sources
are removed.  Exit status 0, or 1 if compiling failed.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .. import jit_cache

#: The synthetic bag: long enough for the replay's default dead-reckoning horizons.
_SECONDS = 25.0
_RATE_HZ = 100.0


def build_parser() -> argparse.ArgumentParser:
    """The command's flags."""
    p = argparse.ArgumentParser(prog='python -m double_integrator_ros warm-cache',
                                description=__doc__.split('\n')[0])
    p.add_argument('--quiet', action='store_true', help='print nothing but errors')
    return p


def _synthetic_bag(path: Path) -> Path:
    """A still-then-moving IMU (ENU, with orientation) and its odometry ground truth."""
    from ..bag import GroundTruth, write_imu_bag
    from ..msgcodec import ODOMETRY_TYPE, ImuBatch

    t = np.arange(int(_SECONDS * _RATE_HZ)) / _RATE_HZ
    n = t.size
    st = 1_700_000_000_000_000_000 + np.round(t * 1e9).astype(np.int64)
    w = 2 * np.pi * 0.5
    acc = np.zeros((n, 3))
    acc[:, 0] = -0.4 * w * w * np.sin(w * t) * (t > 2.0)
    acc[:, 2] = 9.80665
    q = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    imu = ImuBatch(st, 'imu_link', q, np.zeros(n), np.zeros((n, 3)), acc, ('imu_link',))
    pos = np.zeros((n, 3))
    pos[:, 0] = 0.4 * np.sin(w * t) * (t > 2.0)
    vel = np.zeros((n, 3))
    vel[:, 0] = 0.4 * w * np.cos(w * t) * (t > 2.0)
    k = slice(None, None, 5)
    gt = GroundTruth(st[k], pos[k], q[k], vel[k], 'world', 'base_link', ODOMETRY_TYPE,
                     '/ground_truth/odom')
    return write_imu_bag(path, imu, gt)


def warm() -> None:
    """Compile the node's and the replay's kernels into the cache folder in use."""
    from ..replay import ReplayOptions, replay_bag
    from ..settings import validate

    jit_cache.warm_node(validate({}).pipeline)
    with tempfile.TemporaryDirectory(prefix='warm_cache_') as tmp:
        bag = _synthetic_bag(Path(tmp) / 'bag')
        replay_bag(bag, Path(tmp) / 'out', {}, ReplayOptions(plots=False))
    jit_cache.mark_warm('replay')


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; the exit status."""
    args = build_parser().parse_args(argv)
    say = (lambda text: None) if args.quiet else (lambda text: print(text, flush=True))
    t0 = time.perf_counter()
    say(jit_cache.cold_start_note() if not jit_cache.is_warm('replay')
        else f'numba kernels in {jit_cache.cache_dir()} are warm; checking them...')
    try:
        warm()
    except Exception as err:  # noqa: BLE001 - an install step reports, it does not crash
        print(f'warm-cache: error: compiling the numba kernels failed: '
              f'{type(err).__name__}: {err}', file=sys.stderr)
        return 1
    stale = jit_cache.prune_stale()
    say(f'numba kernels ready in {jit_cache.cache_dir()} ({time.perf_counter() - t0:.1f} s)'
        + (f'; removed {len(stale)} caches of older sources' if stale else ''))
    return 0


if __name__ == '__main__':
    sys.exit(main())
