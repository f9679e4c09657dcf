"""Packaging: the colcon build, what ``ros2 run`` would do, and package.xml against the code.

The colcon tests build the package into a temporary workspace with the venv's colcon, the
venv standing in for the ROS 2 underlay (``AMENT_PREFIX_PATH``), take the environment the
generated ``install/local_setup.sh`` gives, and then look executables up the way ``ros2 run``
does (``ament_index_python.get_package_prefix`` + ``lib/<package>/<executable>``).
"""

from __future__ import annotations

import ast
import dataclasses
import json
import os
import random
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

REPO = Path(__file__).resolve().parents[1]
PKG = 'double_integrator_ros'
EXECUTABLES = ('integrator_node', 'sweep_node', 'replay', 'sweep', 'figures', 'simulate', 'tune',
               'tune-bags')
# config files other roles' issues promise; every config/*.yaml is checked as well
REQUIRED_CONFIG = ('integrator.yaml', 'paper.yaml', 'quadrotor.yaml')
BUILD_TIMEOUT_S = 600.0
# several engineers' runs share this machine; a seeded `random` could give them one domain
_DOMAIN_RNG = random.SystemRandom()
HELP_TIMEOUT_S = 60.0

# import name -> rosdep key (package.xml exec_depend) for everything the package may import
ROSDEP_KEYS = {
    'rclpy': 'rclpy',
    'sensor_msgs': 'sensor_msgs',
    'nav_msgs': 'nav_msgs',
    'geometry_msgs': 'geometry_msgs',
    'std_msgs': 'std_msgs',
    'std_srvs': 'std_srvs',
    'diagnostic_msgs': 'diagnostic_msgs',
    'builtin_interfaces': 'builtin_interfaces',
    'rcl_interfaces': 'rcl_interfaces',
    'rosgraph_msgs': 'rosgraph_msgs',
    'ament_index_python': 'ament_index_python',
    'numpy': 'python3-numpy',
    'scipy': 'python3-scipy',
    'numba': 'python3-numba',
    'llvmlite': 'python3-llvmlite',
    'matplotlib': 'python3-matplotlib',
    'tqdm': 'python3-tqdm',
}
# imports without a rosdep key, installed with pip: import name -> pip distribution (the
# ones the package imports must be named in a package.xml comment and pinned)
PIP_ONLY = {'rosbags': 'rosbags', 'mcap': 'mcap', 'mcap_ros2': 'mcap-ros2-support',
            'apsw': 'apsw', 'ruamel': 'ruamel.yaml', 'lz4': 'lz4', 'zstandard': 'zstandard',
            'imufusion': 'imufusion', 'distributed': 'distributed', 'filterpy': 'filterpy',
            'pymap3d': 'pymap3d'}
# import name -> distribution pinned in requirements.txt (the venv path)
PIP_NAMES = {
    'rclpy': 'ros-jazzy-rclpy',
    'numpy': 'numpy',
    'scipy': 'scipy',
    'numba': 'numba',
    'llvmlite': 'llvmlite',
    'matplotlib': 'matplotlib',
    'tqdm': 'tqdm',
    **PIP_ONLY,
}
# message/interface packages come with ros-jazzy-common-interfaces (or with rclpy itself)
PIP_NAMES.update({name: 'ros-jazzy-common-interfaces' for name in (
    'sensor_msgs', 'nav_msgs', 'geometry_msgs', 'std_msgs', 'std_srvs', 'diagnostic_msgs')})
PIP_NAMES.update({name: 'ros-jazzy-rclpy' for name in (
    'builtin_interfaces', 'rcl_interfaces', 'rosgraph_msgs', 'ament_index_python')})


# --------------------------------------------------------------------------------------------
# package.xml and requirements.txt against the imports (fast, no build)


def _imported_top_level(root: Path) -> dict[str, list[str]]:
    """Top-level names of the absolute imports under ``root``, each with the files using it."""
    found: dict[str, list[str]] = {}
    for path in sorted(root.rglob('*.py')):
        tree = ast.parse(path.read_text(encoding='utf-8'), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split('.')[0]
                files = found.setdefault(top, [])
                if str(path.relative_to(REPO)) not in files:
                    files.append(str(path.relative_to(REPO)))
    return found


def _third_party_imports() -> dict[str, list[str]]:
    imports = _imported_top_level(REPO / PKG)
    return {name: files for name, files in imports.items()
            if name not in sys.stdlib_module_names and name not in (PKG, '__future__')}


def _requirements() -> dict[str, str]:
    pins: dict[str, str] = {}
    for line in (REPO / 'requirements.txt').read_text(encoding='utf-8').splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        match = re.fullmatch(r'([A-Za-z0-9_.\-]+)(\[[^\]]*\])?==(\S+)', line)
        assert match, f'requirements.txt: every line must be pinned as name==version: {line!r}'
        pins[match.group(1).lower().replace('_', '-')] = match.group(3)
    return pins


def test_package_xml_is_format_3_and_matches_setup_py() -> None:
    pkg = parse_package(str(REPO / 'package.xml'))  # catkin_pkg validates the manifest
    assert pkg.package_format == 3
    assert pkg.name == PKG
    assert pkg.get_build_type() == 'ament_python'
    setup_text = (REPO / 'setup.py').read_text(encoding='utf-8')
    version = re.search(r"version='([^']+)'", setup_text)
    assert version and version.group(1) == pkg.version
    init_text = (REPO / PKG / '__init__.py').read_text(encoding='utf-8')
    assert f"__version__ = '{pkg.version}'" in init_text
    assert (REPO / 'resource' / PKG).is_file()


def test_every_import_has_a_dependency() -> None:
    imports = _third_party_imports()
    unknown = {name: files for name, files in imports.items()
               if name not in ROSDEP_KEYS and name not in PIP_ONLY}
    assert not unknown, (
        f'imports with no known rosdep key or pip name (add them to ROSDEP_KEYS or PIP_ONLY in '
        f'{Path(__file__).name} and to package.xml / requirements.txt): {unknown}')
    pkg = parse_package(str(REPO / 'package.xml'))
    exec_depends = {dep.name for dep in pkg.exec_depends}
    missing = {ROSDEP_KEYS[name]: files for name, files in imports.items()
               if name in ROSDEP_KEYS and ROSDEP_KEYS[name] not in exec_depends}
    assert not missing, f'package.xml lacks <exec_depend> for (key: importing files) {missing}'


def test_every_exec_depend_is_used() -> None:
    imports = _third_party_imports()
    used = {ROSDEP_KEYS[name] for name in imports if name in ROSDEP_KEYS}
    pkg = parse_package(str(REPO / 'package.xml'))
    unused = sorted(dep.name for dep in pkg.exec_depends if dep.name not in used)
    assert not unused, f'package.xml declares <exec_depend> that no module imports: {unused}'


def test_pip_only_dependencies_are_documented_and_pinned() -> None:
    xml_text = (REPO / 'package.xml').read_text(encoding='utf-8')
    comments = ' '.join(re.findall(r'<!--(.*?)-->', xml_text, flags=re.DOTALL))
    pins = _requirements()
    for name in _third_party_imports():
        if name in PIP_ONLY:
            dist = PIP_ONLY[name]
            assert dist in comments, f'package.xml must say in a comment that {dist} is pip-only'
            assert dist.lower() in pins, f'requirements.txt lacks a pin for {dist}'


def test_every_import_is_pinned_in_requirements() -> None:
    pins = _requirements()
    imports = _third_party_imports()
    missing = {PIP_NAMES[name]: files for name, files in imports.items()
               if name in PIP_NAMES and PIP_NAMES[name].lower() not in pins}
    assert not missing, f'requirements.txt lacks pins for (distribution: files) {missing}'


# --------------------------------------------------------------------------------------------
# colcon build into a temporary workspace


@dataclasses.dataclass(frozen=True)
class ColconInstall:
    """A finished colcon build: its install base, build output and the sourced environment."""

    install_base: Path
    output: str
    env: dict[str, str]


def _underlay_env() -> dict[str, str]:
    """The environment of a shell that sourced the underlay (here: the venv) and nothing else.

    ``PYTHON*`` goes too: this machine sets PYTHONDONTWRITEBYTECODE, which a ROS system does
    not, and with it distutils warns "byte-compiling is disabled" for every build.
    """
    env = {key: value for key, value in os.environ.items()
           if not key.startswith(('COLCON_', 'AMENT_', 'ROS_', 'PYTHON'))}
    venv_bin = str(Path(sys.executable).parent)
    env['PATH'] = os.pathsep.join([venv_bin, env.get('PATH', '')])
    env['AMENT_PREFIX_PATH'] = sys.prefix
    return env


def _sourced_env(setup_script: Path, env: dict[str, str]) -> dict[str, str]:
    """Environment after ``. setup_script`` in a POSIX shell started with ``env``."""
    out = subprocess.run(
        ['sh', '-c', '. "$1" && env -0', 'sh', str(setup_script)],
        env=env, capture_output=True, check=True, timeout=60.0)
    pairs = (item.split('=', 1) for item in out.stdout.decode().split('\0') if '=' in item)
    return dict(pairs)


def _colcon_build(ws: Path, *extra: str) -> ColconInstall:
    colcon = shutil.which('colcon', path=str(Path(sys.executable).parent))
    assert colcon, f'colcon is not installed next to {sys.executable} (requirements.txt)'
    env = _underlay_env()
    cmd = [colcon, '--log-base', str(ws / 'log'), 'build', *extra,
           '--base-paths', str(REPO), '--packages-select', PKG,
           '--build-base', str(ws / 'build'), '--install-base', str(ws / 'install')]
    proc = subprocess.run(cmd, cwd=ws, env=env, capture_output=True, text=True,
                          timeout=BUILD_TIMEOUT_S)
    output = proc.stdout + proc.stderr
    assert proc.returncode == 0, f'colcon build failed ({proc.returncode}):\n{output}'
    install = ws / 'install'
    return ColconInstall(install, output, _sourced_env(install / 'local_setup.sh', env))


@pytest.fixture(scope='module')
def colcon_install(tmp_path_factory: pytest.TempPathFactory) -> ColconInstall:
    return _colcon_build(tmp_path_factory.mktemp('colcon_ws'))


@pytest.fixture(scope='module')
def colcon_symlink_install(tmp_path_factory: pytest.TempPathFactory) -> ColconInstall:
    """``colcon build --symlink-install``, the developers' build (setup.py develop)."""
    return _colcon_build(tmp_path_factory.mktemp('colcon_symlink_ws'), '--symlink-install')


def _build_warnings(build: ColconInstall) -> list[str]:
    # The one expected warning is colcon's about the underlay: the venv is a valid ament
    # prefix (share/ament_index) but has no local_setup.* script, unlike /opt/ros/jazzy.
    underlay = (f"The path '{sys.prefix}' in the environment variable AMENT_PREFIX_PATH "
                "doesn't contain any 'local_setup.*' files.")
    # file operations name files (a module may be called warnings.py); everything else that
    # says warning/deprecated is setuptools, distutils or colcon complaining about the package
    listing = ('copying ', 'creating ', 'byte-compiling ', 'writing ', 'Installing ')
    return [line for line in build.output.splitlines()
            if re.search(r'warn|deprecat', line, flags=re.IGNORECASE)
            and not line.startswith(listing) and not line.endswith(underlay)]


def test_colcon_build_is_warning_free(colcon_install: ColconInstall) -> None:
    warnings = _build_warnings(colcon_install)
    assert not warnings, 'colcon build printed warnings:\n' + '\n'.join(warnings)


def test_colcon_symlink_install(colcon_symlink_install: ColconInstall) -> None:
    warnings = _build_warnings(colcon_symlink_install)
    assert not warnings, 'colcon build --symlink-install printed warnings:\n' + '\n'.join(
        warnings)
    found = _ros2_run_lookup(colcon_symlink_install)
    missing = sorted(set(EXECUTABLES) - set(found))
    assert not missing, f'not executable under lib/{PKG} (symlink install): {missing}'
    proc = subprocess.run(
        [sys.executable, '-c', f'import {PKG}; print({PKG}.__file__)'],
        env=colcon_symlink_install.env, cwd=colcon_symlink_install.install_base,
        capture_output=True, text=True, timeout=HELP_TIMEOUT_S, check=True)
    # colcon links the sources into build/; the module must resolve to this source tree
    assert Path(proc.stdout.strip()).resolve().is_relative_to(REPO), proc.stdout


def test_installed_layout(colcon_install: ColconInstall) -> None:
    prefix = colcon_install.install_base / PKG
    marker = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / PKG
    assert marker.is_file(), f'no ament index marker at {marker}'
    share = prefix / 'share' / PKG
    assert (share / 'package.xml').read_bytes() == (REPO / 'package.xml').read_bytes()
    sources = sorted((REPO / 'config').glob('*.yaml'))
    names = [path.name for path in sources]
    for name in REQUIRED_CONFIG:
        assert name in names, f'config/{name} is missing from the source tree'
    for path in sources:
        installed = share / 'config' / path.name
        assert installed.is_file(), f'{path.name} is not installed to {installed.parent}'
        assert installed.read_bytes() == path.read_bytes()


def test_every_module_is_installed(colcon_install: ColconInstall) -> None:
    # find_packages() silently skips a directory without __init__.py
    site = next((colcon_install.install_base / PKG / 'lib').glob('python3*/site-packages'))
    sources = {path.relative_to(REPO) for path in (REPO / PKG).rglob('*.py')}
    installed = {path.relative_to(site) for path in (site / PKG).rglob('*.py')}
    assert sorted(map(str, sources - installed)) == []


def test_the_install_step_compiles_the_numba_kernels(colcon_install: ColconInstall) -> None:
    """``setup.py install`` ran warm-cache: the first ``ros2 run`` is not a 20 s compile."""
    site = next((colcon_install.install_base / PKG / 'lib').glob('python3*/site-packages'))
    caches = sorted((site / PKG / '__numba_cache__').glob('*'))
    assert len(caches) == 1, caches
    assert (caches[0] / 'warm-node').is_file() and (caches[0] / 'warm-replay').is_file()
    proc = subprocess.run(
        [sys.executable, '-c', f'import {PKG}, os; print(os.environ["NUMBA_CACHE_DIR"])'],
        env={k: v for k, v in colcon_install.env.items() if k != 'NUMBA_CACHE_DIR'},
        cwd=colcon_install.install_base, capture_output=True, text=True,
        timeout=HELP_TIMEOUT_S, check=True)
    assert proc.stdout.strip() == str(caches[0])


def test_install_env_imports_the_installed_package(colcon_install: ColconInstall) -> None:
    proc = subprocess.run(
        [sys.executable, '-c', f'import {PKG}; print({PKG}.__file__)'],
        env=colcon_install.env, cwd=colcon_install.install_base, capture_output=True,
        text=True, timeout=HELP_TIMEOUT_S, check=True)
    assert Path(proc.stdout.strip()).is_relative_to(colcon_install.install_base)


# ros2pkg's get_executable_paths(): every executable file below <prefix>/lib/<package>,
# skipping dot-directories; ros2 run then wants exactly one match for the basename.
_ROS2_RUN_LOOKUP = f"""
import json, os
from ament_index_python.packages import get_package_prefix
base = os.path.join(get_package_prefix({PKG!r}), 'lib', {PKG!r})
found = {{}}
for dirpath, dirnames, filenames in os.walk(base):
    dirnames[:] = sorted(d for d in dirnames if not d.startswith('.'))
    for filename in sorted(filenames):
        path = os.path.join(dirpath, filename)
        if os.access(path, os.X_OK):
            found.setdefault(filename, []).append(path)
print(json.dumps(found))
"""


def _ros2_run_lookup(build: ColconInstall) -> dict[str, list[str]]:
    proc = subprocess.run([sys.executable, '-c', _ROS2_RUN_LOOKUP], env=build.env,
                          cwd=build.install_base, capture_output=True, text=True,
                          timeout=HELP_TIMEOUT_S)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


@pytest.fixture(scope='module')
def ros2_run_executables(colcon_install: ColconInstall) -> dict[str, list[str]]:
    """``ros2 run``'s view: executable name -> the paths ros2pkg finds for it."""
    return _ros2_run_lookup(colcon_install)


def test_ros2_run_finds_every_executable_once(
        ros2_run_executables: dict[str, list[str]]) -> None:
    missing = sorted(set(EXECUTABLES) - set(ros2_run_executables))
    assert not missing, f'not executable under lib/{PKG}: {missing}'
    ambiguous = {name: paths for name, paths in ros2_run_executables.items() if len(paths) > 1}
    assert not ambiguous, f'ros2 run would refuse (multiple executables): {ambiguous}'


@pytest.mark.parametrize('exe', EXECUTABLES)
def test_executable_answers_help(colcon_install: ColconInstall,
                                 ros2_run_executables: dict[str, list[str]], exe: str) -> None:
    assert exe in ros2_run_executables, f'ros2 run would not find {exe}'
    env = dict(colcon_install.env, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=str(_DOMAIN_RNG.randint(1, 100)))
    # ros2 run executes the file itself (its shebang names the build's interpreter)
    try:
        proc = subprocess.run([ros2_run_executables[exe][0], '--help'], env=env,
                              cwd=colcon_install.install_base, capture_output=True, text=True,
                              timeout=HELP_TIMEOUT_S)
    except subprocess.TimeoutExpired as err:  # run() has killed it
        pytest.fail(f'{exe} --help was still running after {HELP_TIMEOUT_S:g} s (killed): it '
                    f'does not parse --help before starting work\nstdout:\n{err.stdout!r}')
    assert proc.returncode == 0, (
        f'{exe} --help exited {proc.returncode}\nstdout:\n{proc.stdout}\nstderr:\n{proc.stderr}')
    assert 'usage' in proc.stdout.lower(), f'{exe} --help printed no usage:\n{proc.stdout}'


def test_module_entry_point_answers_help(colcon_install: ColconInstall) -> None:
    proc = subprocess.run([sys.executable, '-m', PKG, '--help'], env=colcon_install.env,
                          cwd=colcon_install.install_base, capture_output=True, text=True,
                          timeout=HELP_TIMEOUT_S)
    assert proc.returncode == 0, proc.stderr
    for name in EXECUTABLES:
        if not name.endswith('_node'):
            assert name in proc.stdout
