"""numba's cache folder (jit_cache): in the package when writable, else per user; warm-cache.

With an empty cache the first ``integrator_node`` after an install printed nothing for
~22 s; the compilation now happens at install time (``python -m double_integrator_ros
warm-cache``), into a folder the install can carry, and a cold start says what it does.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from double_integrator_ros import __version__, jit_cache

REPO = Path(__file__).resolve().parents[1]


def _fake_package(root: Path) -> Path:
    pkg = root / 'site' / 'double_integrator_ros'
    (pkg / 'core').mkdir(parents=True)
    (pkg / 'core' / 'k.py').write_text('import numba as nb\n@nb.njit\ndef f(): pass\n')
    return pkg


def test_the_key_follows_the_compiled_sources(tmp_path: Path) -> None:
    pkg = _fake_package(tmp_path)
    key = jit_cache.source_key('1', pkg, {})
    (pkg / 'plain.py').write_text('x = 1\n')                 # no compiled code: same key
    assert jit_cache.source_key('1', pkg, {}) == key
    (pkg / 'core' / 'k.py').write_text('import numba as nb\n@nb.njit\ndef f(): return 1\n')
    assert jit_cache.source_key('1', pkg, {}) != key
    assert jit_cache.source_key('1', pkg, {'DOUBLE_INTEGRATOR_VECTOR_POW': 'libm'}) != \
        jit_cache.source_key('1', pkg, {})


def test_a_writable_package_keeps_its_cache(tmp_path: Path) -> None:
    pkg = _fake_package(tmp_path)
    env = {'XDG_CACHE_HOME': str(tmp_path / 'xdg')}
    assert jit_cache.choose_dir('abc', pkg, env) == pkg / '__numba_cache__' / 'abc'


def test_a_read_only_package_uses_the_user_cache_seeded_from_the_install(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pkg = _fake_package(tmp_path)
    warm = pkg / '__numba_cache__' / 'abc'
    (warm / 'core_123').mkdir(parents=True)
    (warm / 'core_123' / 'k.f-2.py311.nbi').write_bytes(b'index')
    (warm / 'warm-node').touch()
    real_access = os.access
    # root may write anywhere: make the package folder read-only for os.access
    monkeypatch.setattr(jit_cache.os, 'access', lambda p, mode: (
        False if str(p).startswith(str(pkg)) else real_access(p, mode)))
    env = {'XDG_CACHE_HOME': str(tmp_path / 'xdg')}
    got = jit_cache.choose_dir('abc', pkg, env)
    assert got == tmp_path / 'xdg' / 'double_integrator_ros' / 'numba-abc'
    assert (got / 'core_123' / 'k.f-2.py311.nbi').read_bytes() == b'index'
    assert (got / 'warm-node').is_file()
    # no install cache to seed from: an empty per-user folder (numba fills it)
    assert jit_cache.choose_dir('other', pkg, env) == got.with_name('numba-other')
    assert not got.with_name('numba-other').exists()


def test_only_the_package_folders_stale_caches_are_pruned(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    pkg = _fake_package(tmp_path)
    root = pkg / '__numba_cache__'
    for key in ('old1', 'old2', 'now'):
        (root / key).mkdir(parents=True)
    monkeypatch.setattr(jit_cache, 'PACKAGE_DIR', pkg)
    monkeypatch.setenv('NUMBA_CACHE_DIR', str(root / 'now'))
    assert sorted(p.name for p in jit_cache.prune_stale()) == ['old1', 'old2']
    assert [p.name for p in root.iterdir()] == ['now']
    monkeypatch.setenv('NUMBA_CACHE_DIR', str(tmp_path / 'mine' / 'x'))   # the user's
    (tmp_path / 'mine' / 'y').mkdir(parents=True)
    assert jit_cache.prune_stale() == [] and (tmp_path / 'mine' / 'y').is_dir()


def _run(code: str, env: dict[str, str]) -> str:
    return subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                          text=True, check=True, cwd=REPO).stdout.strip()


def test_the_package_sets_numba_cache_dir_unless_the_user_did(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k != 'NUMBA_CACHE_DIR'}
    env['PYTHONPATH'] = str(REPO)
    code = 'import double_integrator_ros, numba.core.config as c; print(c.CACHE_DIR)'
    key = jit_cache.source_key(__version__)
    assert _run(code, env) == str(REPO / 'double_integrator_ros' / '__numba_cache__' / key)
    assert _run(code, {**env, 'NUMBA_CACHE_DIR': str(tmp_path)}) == str(tmp_path)


def test_warm_cache_compiles_the_node_and_the_replay(tmp_path: Path) -> None:
    """Into an empty folder: the note first (before compiling), then both marked warm."""
    cache = tmp_path / 'numba'
    env = {**os.environ, 'PYTHONPATH': str(REPO), 'NUMBA_CACHE_DIR': str(cache)}
    r = subprocess.run([sys.executable, '-m', 'double_integrator_ros', 'warm-cache'],
                       env=env, capture_output=True, text=True, timeout=900, check=False)
    assert r.returncode == 0, r.stderr
    first, *_, last = r.stdout.strip().splitlines()
    assert first.startswith(f'compiling numba kernels into {cache} (first start after an '
                            'install, ~20 s'), first
    assert last.startswith(f'numba kernels ready in {cache} ('), last
    assert (cache / 'warm-node').is_file() and (cache / 'warm-replay').is_file()
    names = {p.name.split('-')[0] for p in cache.rglob('*.nbi')}
    assert {'pipeline_kernels.process_one', 'pipeline_kernels.process_batch',
            'lanes.run_lanes'} <= names, sorted(names)
    # a second run finds it warm (loads, does not compile: no timing asserted here)
    r = subprocess.run([sys.executable, '-m', 'double_integrator_ros', 'warm-cache'],
                       env=env, capture_output=True, text=True, timeout=900, check=False)
    assert r.returncode == 0 and r.stdout.startswith(f'numba kernels in {cache} are warm')
