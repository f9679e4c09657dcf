# integrator_node parameters of the paper's Section IV (X. Wang, "Frequency-Domain Analysis
# of Nonlinear and Linear Integrators", Section IV "Computational analysis and
# simulations"): R = 1/epsilon = 5, k1 = k2 = 0.1, k3 = 1, alpha3 = 0.3.  These are also the
# core's own defaults (core.params.IntegratorParams), which the paper reproduction
# (`figures`, `simulate`) and the core tests use; the node's defaults are the tuned
# general-purpose setting instead (docs/evaluation.md, "Tuning across bags").
#
# Stillness off and the orientation from the message: the synthetic Section IV bag
# (bags/synthetic_section4) is a smooth, vibration-free sinusoid, which no IMU-only
# stillness detector can tell from rest (with stillness on, the detector holds that bag at
# rest for 7980 of its 8000 samples and the zero-velocity updates wipe the motion out).
# Everything that replays that bag uses this file:
#   python -m double_integrator_ros replay bags/synthetic_section4 --out out/section4 \
#       --params-file config/paper.yaml
# The paper also starts the integrator at x2(0) = 1 (the truth is 0.314 m/s): add
# --param "initial_velocity=[1.0, 0.0, 0.0]" for that.  The paper integrates with explicit
# Euler at h = 1 ms (--param method=euler); the node's implicit step is kept here, as the
# replay of this bag always used it (docs/paper_reproduction.md: where the two differ).
#
# Use: ros2 run double_integrator_ros integrator_node --ros-args --params-file <this>
# Every other parameter keeps its default (config/integrator.yaml lists them all).
integrator_node:
  ros__parameters:
    epsilon: 0.2                  # 1/R of eq. 1, R = 5
    k1: 0.1
    k2: 0.1                       # eq. 4: k2 > epsilon^(3 alpha3) k1 / k3
    k3: 1.0
    alpha3: 0.3                   # nonlinear integrator (eq. 1); 1 = linear (eq. 5)
    stillness: false              # no zero-velocity updates, no bias estimate
    orientation_source: message   # the IMU message's orientation (the bag carries one)
