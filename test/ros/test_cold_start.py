"""A cold numba cache: integrator_node says what it compiles before it compiles.

It used to print nothing for ~22 s (the first ``ros2 run`` after an install).  The note
names the cache folder; once the node has compiled, the next start is silent about it.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip('rclpy')

REPO = Path(__file__).resolve().parents[2]
ENTRY = ('import sys; from double_integrator_ros.ros.entry import integrator_node; '
         'sys.exit(integrator_node())')
NOTE = 'compiling numba kernels into'
READY = 'integrating imu/data'


def _run_until_ready(env: dict[str, str], log: Path) -> str:
    """Start the node, wait for its start-up line, stop it (SIGTERM, exit 0); its log."""
    with log.open('wb') as fh:
        proc = subprocess.Popen([sys.executable, '-c', ENTRY], env=env, stdout=fh,
                                stderr=subprocess.STDOUT, cwd=REPO)
    try:
        end = time.monotonic() + 300.0
        while READY not in log.read_text(errors='replace'):
            assert proc.poll() is None, log.read_text(errors='replace')[-3000:]
            assert time.monotonic() < end, 'the node did not start within 300 s'
            time.sleep(0.1)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=60) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return log.read_text(errors='replace')


def test_a_cold_start_announces_the_compile_and_a_warm_one_does_not(ros_env, tmp_path):
    cache = tmp_path / 'numba'
    env = {**ros_env, 'NUMBA_CACHE_DIR': str(cache)}
    out = _run_until_ready(env, tmp_path / 'cold.log')
    lines = out.splitlines()
    note = next(i for i, line in enumerate(lines) if NOTE in line)
    assert note == 0, out[:2000]                # the node's first line
    assert f'{NOTE} {cache} (first start after an install, ~20 s' in lines[note]
    assert (cache / 'warm-node').is_file()
    out = _run_until_ready(env, tmp_path / 'warm.log')
    assert NOTE not in out and READY in out
