"""A SIGTERM or SIGINT at any moment of integrator_node's life ends it: exit 0, no traceback.

The node used to install nothing before ``rclpy.init`` (1.5-2 s of imports first): a
SIGTERM then killed it (status -15), and one during the node's construction or its numba
warm-up left rclpy's handler to shut the context down under it (a traceback, status 1).
The handler is now the first thing the console entry point does (before rclpy, numpy and
numba are imported), so every signal after the interpreter has started the entry point
ends the node cleanly.  Only one that arrives while the interpreter itself is still
starting (before any line of the package runs) meets the kernel's default action.

The processes run the entry point as the installed console script does
(``setup.py``: ``integrator_node = double_integrator_ros.ros.entry:integrator_node``).
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip('rclpy')

from sensor_msgs.msg import Imu  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
#: What the console script generated from setup.py's entry point runs.
ENTRY = ('import sys; from double_integrator_ros.ros.entry import integrator_node; '
         'sys.exit(integrator_node())')
#: Signals caught by a process (``/proc/<pid>/status``): the handler is installed.
_CAUGHT = 'SigCgt:'


def _start(env: dict[str, str], log: Path, extra_env: dict[str, str] | None = None
           ) -> subprocess.Popen[bytes]:
    with log.open('wb') as fh:
        return subprocess.Popen([sys.executable, '-c', ENTRY], env={**env, **(extra_env or {})},
                                stdout=fh, stderr=subprocess.STDOUT, cwd=REPO)


def _catches(pid: int, signum: int) -> bool:
    """True once the process has a handler for ``signum`` (Linux /proc)."""
    try:
        text = Path(f'/proc/{pid}/status').read_text()
    except OSError:
        return False
    mask = next(int(line.split()[1], 16) for line in text.splitlines()
                if line.startswith(_CAUGHT))
    return bool(mask >> (signum - 1) & 1)


def _wait_until(pred, proc: subprocess.Popen[bytes], log: Path, what: str,
                timeout: float = 120.0) -> None:
    end = time.monotonic() + timeout
    while not pred():
        assert proc.poll() is None, f'exited ({proc.returncode}) before {what}:\n' + \
            log.read_text(errors='replace')[-3000:]
        assert time.monotonic() < end, f'no {what} within {timeout} s'
        time.sleep(0.002)


def _finish(proc: subprocess.Popen[bytes], log: Path) -> tuple[int, str]:
    try:
        proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        pytest.fail('the node did not end within 60 s of the signal:\n'
                    + log.read_text(errors='replace')[-3000:])
    return proc.returncode, log.read_text(errors='replace')


@pytest.mark.skipif(not Path('/proc/self/status').is_file(), reason='needs Linux /proc')
@pytest.mark.parametrize(('signum', 'delay_s'), [
    (signal.SIGTERM, 0.0), (signal.SIGTERM, 0.01), (signal.SIGTERM, 0.1),
    (signal.SIGTERM, 0.3), (signal.SIGTERM, 0.7), (signal.SIGTERM, 1.2),
    (signal.SIGTERM, 1.8), (signal.SIGTERM, 2.5), (signal.SIGINT, 0.0),
    (signal.SIGINT, 1.0), (signal.SIGINT, 2.0)])
def test_a_signal_during_start_up_ends_the_node_with_0(ros_env, tmp_path, signum, delay_s):
    """``delay_s`` after the handler exists: imports, rclpy.init, construction, warm-up.

    The handler is there once SIGTERM is caught (the interpreter catches SIGINT from its
    own start, raising KeyboardInterrupt; the entry point replaces both, SIGTERM last).
    """
    log = tmp_path / 'node.log'
    proc = _start(ros_env, log)
    _wait_until(lambda: _catches(proc.pid, signal.SIGTERM), proc, log, 'signal handler')
    time.sleep(delay_s)
    proc.send_signal(signum)
    code, out = _finish(proc, log)
    assert code == 0, out[-3000:]
    assert 'Traceback' not in out and 'Error' not in out, out[-3000:]


def test_a_signal_right_after_exec_is_not_lost(ros_env, tmp_path):
    """Sent at once: the interpreter may not have run the entry point yet (default action)."""
    for k in range(3):
        log = tmp_path / f'node{k}.log'
        proc = _start(ros_env, log)
        proc.send_signal(signal.SIGTERM)
        code, out = _finish(proc, log)
        assert code in (0, -signal.SIGTERM), out[-3000:]
        assert 'Traceback' not in out, out[-3000:]


def test_a_signal_after_the_first_subscription_ends_the_node_with_0(ros_env, tmp_path, ros):
    for fast in ('true', 'false'):
        log = tmp_path / f'node-{fast}.log'
        with log.open('wb') as fh:
            proc = subprocess.Popen([sys.executable, '-c', ENTRY, '--ros-args', '-p',
                                     f'fast_path:={fast}'], env=ros_env, stdout=fh,
                                    stderr=subprocess.STDOUT, cwd=REPO)
        pub = ros.node.create_publisher(Imu, 'imu/data', 10)
        ros.wait_matched(pub, 1, 120.0)
        proc.send_signal(signal.SIGTERM)
        code, out = _finish(proc, log)
        ros.node.destroy_publisher(pub)
        assert code == 0 and 'Traceback' not in out, out[-3000:]


def test_a_signal_during_a_cold_numba_compile_ends_it_at_once(ros_env, tmp_path):
    """An empty numba cache: the ~20 s compile is announced first, and a signal ends it."""
    log = tmp_path / 'cold.log'
    cache = tmp_path / 'numba'
    proc = _start(ros_env, log, {'NUMBA_CACHE_DIR': str(cache)})
    _wait_until(lambda: 'compiling numba kernels into' in log.read_text(errors='replace'),
                proc, log, 'the cold-start note')
    time.sleep(1.0)                      # inside the compile
    assert proc.poll() is None
    proc.send_signal(signal.SIGTERM)
    code, out = _finish(proc, log)
    assert code == 0 and 'Traceback' not in out, out[-3000:]
    assert str(cache) in out
    assert 'integrating imu/data' not in out        # it ended inside the compile
