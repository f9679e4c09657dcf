"""ament_python build of double_integrator_ros (``colcon build``, or ``pip install -e .``).

The layout is the ament_python template's: the package marker in the ament resource index,
``package.xml`` and the configuration files under ``share/double_integrator_ros``, and the
executables under ``lib/double_integrator_ros`` (``setup.cfg``), where ``ros2 run`` looks.
"""

from glob import glob

from setuptools import find_packages, setup

package_name = 'double_integrator_ros'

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
