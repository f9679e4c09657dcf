# integrator_node parameters tuned for quadrotor dead reckoning (double_integrator_ros).
#
# Chosen by the replay tool's parameter grid on the bundled ANSFL flights (see
# docs/evaluation.md): tuned on vertical_path22, then checked out of sample on
# horizontal_path11, where the median dead-reckoning position error after 10 / 20 s is
# 4.0 / 13.0 m against 4.4 / 15.1 m for naive double integration and 6.4 / 26 m with the
# paper's parameters (k1 = 0.1).  The small k1 moves the integrator's low corner far below
# the flight's motion, so a cruise is held longer while a slow accelerometer bias is still
# pulled out.  Two flights are thin evidence: re-tune on your own bags with
#   python -m double_integrator_ros replay BAG --out DIR --params-file <this> \
#       --grid-epsilon 0.2,0.3,0.5 --grid-alpha3 0.3,0.5,1 --grid-k1 0.003,0.01,0.1
#
# Use: ros2 run double_integrator_ros integrator_node --ros-args --params-file <this>
# Every other parameter keeps its default (config/integrator.yaml lists them all).
integrator_node:
  ros__parameters:
    epsilon: 0.2      # 1/R of eq. 1
    k1: 0.01          # position pull (eq. 1); eq. 4 needs k2 > epsilon^(3 alpha3) k1/k3
    k2: 0.1
    k3: 1.0
    alpha3: 0.3       # nonlinear integrator (eq. 1); 1 = linear (eq. 5)
    # world_frame is the frame your IMU's orientation refers to: enu (default) or ned
    # (the bundled ANSFL bags are NED: world_frame: ned).
