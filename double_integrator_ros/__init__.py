"""double_integrator_ros: nonlinear and linear double integrators for ROS 2 Jazzy.

The numerical core (:mod:`double_integrator_ros.core`) imports numpy, scipy and numba only;
``ros/`` holds the rclpy adapters, ``bag/`` the rosbag2/MCAP I/O and ``cli/`` the command
line front ends.  numba's cache folder is chosen here, before numba is imported
(:mod:`.jit_cache`: keyed by a hash of the compiled sources, in the package folder when
it is writable, else per user).
"""

from __future__ import annotations

from . import jit_cache

__version__ = '0.1.0'

jit_cache.configure(__version__)
