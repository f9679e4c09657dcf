"""double_integrator_ros: nonlinear and linear double integrators for ROS 2 Jazzy.

The numerical core (:mod:`double_integrator_ros.core`) imports numpy, scipy and numba only;
``ros/`` holds the rclpy adapters, ``bag/`` the rosbag2/MCAP I/O and ``cli/`` the command
line front ends.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

__version__ = '0.1.0'


def _numba_cache_dir() -> None:
    """Point numba's on-disk cache at a folder keyed by the package's compiled sources.

    numba keys a cached function on its own source file only: a function in pipeline.py
    that inlines kernels.py would keep the old kernel after kernels.py changed.  Keying the
    whole cache folder by a hash of every module that defines compiled code makes any edit
    start a fresh cache, and also keeps caches out of read-only install trees.  An explicit
    NUMBA_CACHE_DIR from the user wins.
    """
    if 'NUMBA_CACHE_DIR' in os.environ:
        return
    here = Path(__file__).resolve().parent
    digest = hashlib.sha256(__version__.encode())
    for path in sorted(here.rglob('*.py')):
        data = path.read_bytes()
        if b'nb.njit' in data or b'numba' in data:
            digest.update(path.relative_to(here).as_posix().encode() + b'\0' + data)
    # the one switch that changes compiled code without changing a source (core.vecpow)
    digest.update(b'vecpow=' + os.environ.get('DOUBLE_INTEGRATOR_VECTOR_POW', '').encode())
    base = Path(os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache')
    os.environ['NUMBA_CACHE_DIR'] = str(base / 'double_integrator_ros' / 'numba'
                                        / digest.hexdigest()[:16])
    if 'numba' in sys.modules:   # imported before us: make it re-read the environment
        from numba.core import config
        config.reload_config()


_numba_cache_dir()
