"""ament_python build of double_integrator_ros (``colcon build``, or ``pip install -e .``).

The layout is the ament_python template's: the package marker in the ament resource index,
``package.xml`` and the configuration files under ``share/double_integrator_ros``, and the
executables under ``lib/double_integrator_ros`` (``setup.cfg``), where ``ros2 run`` looks.
``install`` and ``develop`` (what colcon runs) then compile the numba kernels into the
installed package, so that the first start is not a 20 s compile (``warm-cache``).
"""

import os
import subprocess
import sys
from glob import glob

from setuptools import find_packages, setup
from setuptools.command.develop import develop
from setuptools.command.install import install

package_name = 'double_integrator_ros'


def _warm_cache(lib_dir):
    """Compile the numba kernels into the installed package (``python -m ... warm-cache``).

    Without it the first start after an install compiles for ~20 s.  Best effort: a build
    without the runtime dependencies leaves that to the first start.
    ``DOUBLE_INTEGRATOR_NO_WARM_CACHE=1`` skips it.
    """
    if os.environ.get('DOUBLE_INTEGRATOR_NO_WARM_CACHE'):
        return
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(p for p in (lib_dir, env.get('PYTHONPATH')) if p)
    env.pop('NUMBA_CACHE_DIR', None)        # the installed package's own cache folder
    # run from lib_dir (``-m`` puts the working directory first on sys.path; setup.py runs
    # in the source tree, whose copy must not shadow the installed one)
    cmd = [sys.executable, '-m', package_name, 'warm-cache']
    if subprocess.run(cmd, env=env, cwd=lib_dir, check=False).returncode:
        print(f'{package_name}: the numba kernels were not compiled at install time; the '
              'first start compiles them', file=sys.stderr)


class InstallAndWarm(install):
    """``setup.py install`` (colcon build), then the numba kernels compiled into it."""

    def run(self):
        """Install, then warm the cache."""
        super().run()
        _warm_cache(self.install_lib)


class DevelopAndWarm(develop):
    """``setup.py develop`` (colcon build --symlink-install), then the numba kernels."""

    def run(self):
        """Link the sources, then warm the cache (not when uninstalling)."""
        super().run()
        if not self.uninstall:
            _warm_cache(os.path.dirname(os.path.abspath(__file__)))

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench', 'bench.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', sorted(glob('config/*.yaml'))),
    ],
    # Runtime dependencies come from package.xml (rosdep) or requirements.txt (pip); listing
    # them here would let pip replace the system's numpy/scipy on a native ROS install.
    install_requires=['setuptools'],
    zip_safe=True,
    cmdclass={'install': InstallAndWarm, 'develop': DevelopAndWarm},
    maintainer='double_integrator_ros maintainers',
    maintainer_email='maintainers@double-integrator-ros.invalid',
    description='Nonlinear and linear double integrators for IMU velocity/position estimation',
    license='Apache-2.0',
    python_requires='>=3.11',
    # `tests_require` is deprecated by setuptools; the test extra is the current spelling.
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'integrator_node = double_integrator_ros.ros.entry:integrator_node',
            'sweep_node = double_integrator_ros.ros.sweep_node:main',
            'replay = double_integrator_ros.cli.replay:main',
            'sweep = double_integrator_ros.cli.sweep:main',
            'figures = double_integrator_ros.cli.figures:main',
            'simulate = double_integrator_ros.cli.simulate:main',
            'tune = double_integrator_ros.cli.tune:main',
            'tune-bags = double_integrator_ros.cli.tune_bags:main',
        ],
    },
)
