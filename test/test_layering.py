"""The layering of the package, read from the source with ``ast`` (issue 11).

* ``core/`` imports only ``core/``, the standard library and the numerical stack
  (:data:`CORE_THIRD_PARTY`);
* every other layer imports only layers below it (:data:`FORBIDDEN`): ``msgcodec/``,
  ``bag/`` and ``settings/`` sit on the core, ``replay/`` and ``plots/`` on those,
  ``fleet/`` on the replay, ``ros/`` beside them, ``cli/`` on top.

Every import counts, function-local ones included; relative imports are resolved against
the importing module. ``test_core_no_ros.py`` checks at run time that these layers import
without ROS.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PKG = 'double_integrator_ros'
#: Third-party packages the core may import (llvmlite: numba's code generator, vecpow.py;
#: imufusion: x-io's Fusion AHRS, ROS-free C, core.attitude; filterpy: the field's Kalman
#: filter, pure Python on numpy/scipy, the Kalman baseline core.evaluation.kalman_baseline;
#: pymap3d: pure-Python geodesy, core.aiding.geodesy).
CORE_THIRD_PARTY = frozenset({'numpy', 'scipy', 'numba', 'llvmlite', 'imufusion', 'filterpy',
                              'pymap3d'})
#: Known exceptions, (module, imported top-level package) -> why; each one is a debt.
CORE_EXCEPTIONS: dict[tuple[str, str], str] = {}


def _module_name(path: Path) -> str:
    parts = path.relative_to(REPO).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def imports_of(source: str, module: str, is_package: bool = False) -> list[tuple[int, str]]:
    """``(line, absolute module name)`` of every import in ``source`` of ``module``."""
    package = module if is_package else module.rpartition('.')[0]
    found: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                found.append((node.lineno, node.module or ''))
                continue
            parts = package.split('.')
            base = '.'.join(parts[:len(parts) - (node.level - 1)])
            if node.module:
                found.append((node.lineno, f'{base}.{node.module}'))
            else:       # from .. import msgcodec: the names are modules (or attributes)
                found += [(node.lineno, f'{base}.{alias.name}') for alias in node.names]
    return found


def _files(*rel: str) -> list[Path]:
    out: list[Path] = []
    for r in rel:
        p = REPO / PKG / r
        out += sorted(p.rglob('*.py')) if p.is_dir() else [p]
    return out


def _is_under(name: str, layer: str) -> bool:
    return name == f'{PKG}.{layer}' or name.startswith(f'{PKG}.{layer}.')


def core_violations(source: str, module: str, is_package: bool = False) -> list[str]:
    """Imports of a core module that leave the core or the numerical stack."""
    bad = []
    for line, name in imports_of(source, module, is_package):
        top = name.split('.')[0]
        if top == PKG:
            ok = _is_under(name, 'core')
        else:
            ok = (top in CORE_THIRD_PARTY or top in sys.stdlib_module_names
                  or top == '__future__' or (module, top) in CORE_EXCEPTIONS)
        if not ok:
            bad.append(f'{module}:{line} imports {name}')
    return bad


def layer_violations(source: str, module: str, forbidden: tuple[str, ...],
                     is_package: bool = False) -> list[str]:
    """Imports of ``module`` of any of the package layers ``forbidden``."""
    return [f'{module}:{line} imports {name}'
            for line, name in imports_of(source, module, is_package)
            if any(_is_under(name, layer) for layer in forbidden)]


def _check(paths: list[Path], check) -> list[str]:
    bad: list[str] = []
    for path in paths:
        bad += check(path.read_text(encoding='utf-8'), _module_name(path),
                     path.name == '__init__.py')
    return bad


def test_core_imports_only_core_and_the_numerical_stack() -> None:
    files = _files('core')
    assert len(files) > 10
    assert _check(files, core_violations) == []


#: Layer -> the package layers it must never import (besides the core rule above). The
#: order of the layers, bottom up: core; msgcodec, bag, settings, csvio; replay, plots;
#: fleet; ros; cli (front ends map flags onto the layers below them).
FORBIDDEN: dict[str, tuple[str, ...]] = {
    'msgcodec': ('bag', 'settings', 'replay', 'fleet', 'plots', 'ros', 'cli'),
    'bag': ('settings', 'replay', 'fleet', 'plots', 'ros', 'cli'),
    'settings': ('bag', 'replay', 'fleet', 'plots', 'ros', 'cli'),
    'replay': ('fleet', 'ros', 'cli'),
    'plots': ('bag', 'replay', 'fleet', 'ros', 'cli'),
    'fleet': ('ros', 'cli'),
    'ros': ('replay', 'fleet', 'cli'),
}


@pytest.mark.parametrize('layer', sorted(FORBIDDEN))
def test_layers_do_not_import_upwards(layer: str) -> None:
    files = _files(layer)
    assert files, layer
    forbidden = FORBIDDEN[layer]
    assert _check(files, lambda s, m, p: layer_violations(s, m, forbidden, p)) == []


@pytest.mark.parametrize(('source', 'module', 'bad'), [
    ('from ..settings import validate\n', f'{PKG}.core.pipeline', True),
    ('from .. import msgcodec\n', f'{PKG}.core.kernels', True),
    (f'import {PKG}.cli.replay\n', f'{PKG}.core.kernels', True),
    ('def f():\n    import rclpy\n', f'{PKG}.core.kernels', True),
    ('import yaml\n', f'{PKG}.core.kernels', True),
    ('from . import kernels\nfrom .config import PipelineConfig\nimport numpy as np\n'
     'import scipy.signal\nfrom numba import types\nimport math\n', f'{PKG}.core.pipeline',
     False),
    (f'from {PKG}.core.errors import ConfigError\n', f'{PKG}.core.params', False),
    ('from .errors import ConfigError\n', f'{PKG}.core', False),      # core/__init__.py
])
def test_the_core_check_catches_upward_imports(source: str, module: str, bad: bool) -> None:
    is_package = module == f'{PKG}.core'
    assert bool(core_violations(source, module, is_package)) is bad


def test_the_layer_check_resolves_relative_imports() -> None:
    src = 'from ..ros.parameters import descriptor\nfrom ..core.errors import ConfigError\n'
    assert layer_violations(src, f'{PKG}.settings.table', ('ros', 'cli', 'bag')) == [
        f'{PKG}.settings.table:1 imports {PKG}.ros.parameters']
    assert layer_violations('from ..cli import replay\n', f'{PKG}.bag.reader',
                            ('ros', 'cli')) == [f'{PKG}.bag.reader:1 imports {PKG}.cli']
