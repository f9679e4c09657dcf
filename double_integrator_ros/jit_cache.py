"""numba's on-disk cache of the package: where it lives, whether it is warm, warming it.

numba keys a cached function on its own source file only: a function in pipeline.py that
inlines kernels.py would keep the old kernel after kernels.py changed.  The whole cache
folder is therefore keyed by a hash of every module that defines compiled code
(:func:`source_key`), so any edit starts a fresh cache.  The folder (:func:`choose_dir`):

* ``NUMBA_CACHE_DIR`` when the user set it;
* else ``<package>/__numba_cache__/<key>`` when the installed package folder is writable
  (a source tree, a virtualenv, a colcon install tree at build time): the install step
  warms it there (``python -m double_integrator_ros warm-cache``: the Makefile's venv
  target and ``setup.py install``/``develop``, which colcon runs), so the first
  ``ros2 run`` is warm;
* else (a read-only install, e.g. another user's) ``$XDG_CACHE_HOME/double_integrator_ros/
  numba-<key>`` (``~/.cache`` without it), seeded with a copy of the install's warm cache
  when there is one (numba writes into its cache folder, so it cannot use a read-only one).

A cold cache costs ~20 s of compilation at the first start; the node says so before it
compiles (:func:`cold_start_note`).  This module imports only the standard library at
import time (the package's ``__init__`` calls :func:`configure` before numba is loaded).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from collections.abc import Mapping

    from .core.estimation.config import PipelineConfig

PACKAGE_DIR = Path(__file__).resolve().parent
#: The cache folder inside the package folder (one sub-folder per source key).
IN_PACKAGE = '__numba_cache__'
#: Marker files of what has been compiled into a cache folder (``warm-<what>``).
_MARK = 'warm-'


def source_key(version: str, pkg_dir: Path = PACKAGE_DIR,
               environ: Mapping[str, str] = os.environ) -> str:
    """16 hex digits of the package version, its compiled sources and the vecpow switch."""
    digest = hashlib.sha256(version.encode())
    for path in sorted(pkg_dir.rglob('*.py')):
        data = path.read_bytes()
        if b'nb.njit' in data or b'numba' in data:
            digest.update(path.relative_to(pkg_dir).as_posix().encode() + b'\0' + data)
    # the one switch that changes compiled code without changing a source (core.vecpow)
    digest.update(b'vecpow=' + environ.get('DOUBLE_INTEGRATOR_VECTOR_POW', '').encode())
    return digest.hexdigest()[:16]


def _writable(path: Path) -> bool:
    """``path`` (or, not there yet, its nearest existing parent) may be written to."""
    for p in (path, *path.parents):
        if p.exists():
            return p.is_dir() and os.access(p, os.W_OK | os.X_OK)
    return False


def user_dir(key: str, environ: Mapping[str, str] = os.environ) -> Path:
    """The per-user cache folder of a source key (``$XDG_CACHE_HOME`` or ``~/.cache``)."""
    base = Path(environ.get('XDG_CACHE_HOME') or Path.home() / '.cache')
    return base / 'double_integrator_ros' / f'numba-{key}'


def choose_dir(key: str, pkg_dir: Path = PACKAGE_DIR,
               environ: Mapping[str, str] = os.environ) -> Path:
    """The cache folder for ``key``: in the package when writable, else per user (seeded).

    Does not look at ``NUMBA_CACHE_DIR`` (:func:`configure` does).
    """
    here = pkg_dir / IN_PACKAGE / key
    if _writable(here):
        return here
    mine = user_dir(key, environ)
    if here.is_dir() and not mine.exists():
        try:      # the install's warm cache: numba needs a folder it can write to
            shutil.copytree(here, mine)
        except OSError:
            shutil.rmtree(mine, ignore_errors=True)
    return mine


def configure(version: str) -> None:
    """Set ``NUMBA_CACHE_DIR`` for this process (an explicit one from the user wins)."""
    if 'NUMBA_CACHE_DIR' in os.environ:
        return
    os.environ['NUMBA_CACHE_DIR'] = str(choose_dir(source_key(version)))
    if 'numba' in sys.modules:   # imported before us: make it re-read the environment
        from numba.core import config
        config.reload_config()


def cache_dir() -> Path:
    """The cache folder in use (``NUMBA_CACHE_DIR``, set by :func:`configure`)."""
    return Path(os.environ['NUMBA_CACHE_DIR'])


def is_warm(what: str) -> bool:
    """``what`` ('node', 'replay') has been compiled into the cache folder in use."""
    return (cache_dir() / f'{_MARK}{what}').is_file()


def mark_warm(what: str) -> None:
    """Record that ``what`` is compiled (best effort: a read-only folder stays unmarked)."""
    try:
        (cache_dir() / f'{_MARK}{what}').touch()
    except OSError:
        pass


def prune_stale() -> list[Path]:
    """Remove the package folder's caches of other source keys (old versions of the code).

    Only the in-package folder is pruned (never a ``NUMBA_CACHE_DIR`` of the user's); the
    folders removed are returned.
    """
    here = cache_dir()
    if here.parent != PACKAGE_DIR / IN_PACKAGE:
        return []
    stale = [p for p in here.parent.iterdir() if p.is_dir() and p != here]
    for p in stale:
        shutil.rmtree(p, ignore_errors=True)
    return stale


def cold_start_note() -> str:
    """The line a start with a cold cache logs before it compiles."""
    return (f'compiling numba kernels into {cache_dir()} (first start after an install, '
            '~20 s; `python -m double_integrator_ros warm-cache` does it ahead)...')


def warm_node(config: PipelineConfig) -> None:
    """Compile (or load) the node's per-sample kernels: one sample on a throwaway pipeline.

    The node calls it before it subscribes, so that the first IMU message is not held up
    by the JIT; marks the cache warm for 'node'.
    """
    from .core.estimation.pipeline import ImuPipeline

    ImuPipeline(config).process_one(1, 0.0, 0.0, 9.80665, 0.0, 0.0, 0.0, 1.0, True, True)
    mark_warm('node')
