"""double_integrator_ros: nonlinear and linear double integrators for ROS 2 Jazzy.

The numerical core (:mod:`double_integrator_ros.core`) imports numpy, scipy and numba only;
``ros/`` holds the rclpy adapters, ``bag/`` the rosbag2/MCAP I/O and ``cli/`` the command
line front ends.
"""

__version__ = '0.1.0'
