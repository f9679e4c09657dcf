"""The ROS-free part of the package imports on a machine with no ROS and no bag libraries.

A fresh interpreter gets a meta-path finder, first in ``sys.meta_path``, that refuses rclpy,
the rosidl runtime, every message package, rosbags and mcap; then it imports every module of
``double_integrator_ros.core`` and ``double_integrator_ros.settings`` (found by walking the
directories, so new modules are covered without editing this test) and ``msgcodec``. Which
layer may import which is checked from the source in ``test_layering.py``.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PKG = 'double_integrator_ros'
BLOCKED = ('rclpy', 'sensor_msgs', 'nav_msgs', 'geometry_msgs', 'std_msgs', 'std_srvs',
           'diagnostic_msgs', 'builtin_interfaces', 'rosbags', 'mcap', 'mcap_ros2')
BLOCKED_PREFIXES = ('rosidl', 'rcl', 'rmw', 'ament_')
ROS_FREE_MODULES = (f'{PKG}.msgcodec',)

_CHILD = r'''
import importlib
import importlib.abc
import json
import sys
import traceback

BLOCKED = set(json.loads(sys.argv[1]))
PREFIXES = tuple(json.loads(sys.argv[2]))
MODULES = json.loads(sys.argv[3])


class NoRos(importlib.abc.MetaPathFinder):
    """Refuse the ROS and bag packages, as on a machine without them."""

    def find_spec(self, fullname, path=None, target=None):
        top = fullname.split('.')[0]
        if top in BLOCKED or top.startswith(PREFIXES):
            raise ImportError(f'{fullname} is blocked: the core must import without ROS')
        return None


preloaded = sorted(m for m in sys.modules if m.split('.')[0] in BLOCKED
                   or m.split('.')[0].startswith(PREFIXES))
sys.meta_path.insert(0, NoRos())
errors = {}
for name in MODULES:
    try:
        importlib.import_module(name)
    except BaseException:
        errors[name] = traceback.format_exc()
leaked = sorted(m for m in sys.modules if m.split('.')[0] in BLOCKED
                or m.split('.')[0].startswith(PREFIXES))
try:
    import rclpy  # noqa: F401  the blocker must work, or this test proves nothing
    blocker_works = False
except ImportError:
    blocker_works = True
print(json.dumps({'errors': errors, 'preloaded': preloaded, 'leaked': leaked,
                  'blocker_works': blocker_works}))
'''


def _core_modules() -> list[str]:
    names = []
    for path in sorted([*(REPO / PKG / 'core').rglob('*.py'),
                        *(REPO / PKG / 'settings').rglob('*.py')]):
        parts = path.relative_to(REPO).with_suffix('').parts
        if parts[-1] == '__init__':
            parts = parts[:-1]
        names.append('.'.join(parts))
    return names


def _run_blocked(modules: list[str]) -> dict:
    proc = subprocess.run(
        [sys.executable, '-c', _CHILD, json.dumps(BLOCKED), json.dumps(BLOCKED_PREFIXES),
         json.dumps(modules)],
        cwd=REPO, capture_output=True, text=True, timeout=300.0)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_core_modules_are_found() -> None:
    modules = _core_modules()
    for name in ('core', 'core.errors', 'core.params', 'core.kernels', 'core.integrator',
                 'core.estimation.config', 'settings', 'settings.table', 'settings.yamlio'):
        assert f'{PKG}.{name}' in modules


@pytest.fixture(scope='module')
def blocked_import() -> dict:
    return _run_blocked([*_core_modules(), *ROS_FREE_MODULES])


def test_blocker_blocks(blocked_import: dict) -> None:
    assert blocked_import['blocker_works']
    assert blocked_import['preloaded'] == [], 'ROS modules imported before the test started'


@pytest.mark.parametrize('module', [*_core_modules(), *ROS_FREE_MODULES])
def test_imports_without_ros(blocked_import: dict, module: str) -> None:
    error = blocked_import['errors'].get(module)
    assert error is None, f'{module} does not import without ROS:\n{error}'


def test_no_ros_module_loaded(blocked_import: dict) -> None:
    assert blocked_import['leaked'] == []
