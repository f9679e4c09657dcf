<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>double_integrator_ros</name>
  <version>0.1.0</version>
  <description>
    Nonlinear and linear double integrators (X. Wang, "Frequency-Domain Analysis of Nonlinear
    and Linear Integrators"): velocity and position estimates from IMU acceleration, a live
    rclpy node, an offline rosbag2/MCAP replay and evaluation tool, and frequency-sweep
    analysis (offline and end to end over ROS 2).
  </description>
  <maintainer email="maintainers@double-integrator-ros.invalid">double_integrator_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <!-- numba's own code generator: core/vecpow.py calls glibc's vector pow through it -->
  <exec_depend>python3-llvmlite</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- Not in rosdep, installed with pip at the versions pinned in requirements.txt: the bag
       code (double_integrator_ros/bag) imports rosbags and, directly, its dependencies apsw,
       ruamel.yaml and lz4, and zstandard for zstd-compressed MCAP chunks; ruamel.yaml is
       also the one YAML library of the parameter files (double_integrator_ros/settings):
         pip install rosbags zstandard
       The core's attitude estimator for IMUs without orientation (core/attitude.py) imports
       imufusion (x-io Technologies' AHRS, C with Python bindings), also pip-only:
         pip install imufusion
       The aided evaluation's loosely coupled Kalman-filter baseline
       (core/evaluation/kalman_baseline.py) imports filterpy (KalmanFilter, pure Python on
       numpy and scipy), also pip-only:
         pip install filterpy
       The aided navigation's GNSS conversion (core/aiding/geodesy.py: WGS-84 geodetic ->
       local ENU/NED) imports pymap3d (pure Python; rosdep has no python3-pymap3d key,
       only the pip key pymap3d-pip), also pip-only:
         pip install pymap3d
       tune-bags (double_integrator_ros/fleet/executors.py) imports distributed (Dask's
       cluster client, with dask) for its optional Dask scheduler:
         pip install "dask[distributed]"
       test/test_package.py checks that every import of the package is declared here. -->

  <!-- No ament_copyright / ament_flake8 / ament_pep257: nothing ran them. The linter is
       ruff, run by the test suite (test/test_lint.py) with the flake8 + pep257 equivalent
       rules of pyproject.toml [tool.ruff]. -->
  <test_depend>python3-pytest</test_depend>
  <!-- test/core/test_trajectory.py compares alignment, APE and TUM files with evo (pip only,
       pinned in requirements.txt; the test is skipped without it): pip install evo -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
