# integrator_node parameters for quadrotor dead reckoning (double_integrator_ros).
#
# Chosen by cross-validated tuning over the 11 ANSFL quadrotor flights and the PX4 board at
# rest (docs/evaluation.md, "Tuning across bags"), objective `worst` (each bag against
# issue 12's goals: median dead-reckoning error after 5 s and 10 s <= 1.05x naive's on a
# flight, velocity RMS <= 0.05 m/s and drift <= 0.1 m at rest; the worst bag counts):
#   python -m double_integrator_ros tune-bags shared/bags/ansfl_quadrotor shared/bags/px4_rest \
#     --out out/tune_quad --param stillness=true --grid epsilon=0.1,0.2,0.5 --grid alpha3=0.3,1 \
#     --grid k1=1e-6,1e-4,0.01 --grid k2=1e-3,0.01,0.1 --workers 1
# Held out (leave one bag out), every flight meets the goal: DR error at the worse of 5 s
# and 10 s within 0.998-1.009x naive's (score 0.950-0.961; 1 = the goal), the rest log
# 0.0995 (0.05 m/s, 0.1 m = 1); the paper's parameters fail on all 11 flights (1.14-2.70).
# Plainly: on flights this integrator is naive double integration with a very slow leak
# (k1, k2 tiny, linear alpha3 = 1); the flights cruise at 2-4 m/s, which no band-pass
# integrator holds.  The gain at rest (before take-off) comes from the stillness stages:
# zero-velocity updates and the sensor-frame accelerometer bias.  Tuned on the quadrotor
# bags alone the cross-validation picks the same setting as on all 14 bags, so these are
# also the node's defaults; they are written out here so the file keeps its meaning if the
# defaults move.
#
# Use: ros2 run double_integrator_ros integrator_node --ros-args --params-file <this>
# Every other parameter keeps its default (config/integrator.yaml lists them all).
integrator_node:
  ros__parameters:
    epsilon: 0.1      # 1/R of eq. 1
    k1: 1.0e-6        # position pull (eq. 1); eq. 4 needs k2 > epsilon^(3 alpha3) k1/k3
    k2: 1.0e-3
    k3: 1.0
    alpha3: 1.0       # linear integrator (eq. 5)
    stillness: true   # zero-velocity updates and the bias estimate while the vehicle stands
    # world_frame is the frame your IMU's orientation refers to: enu (default) or ned
    # (the bundled ANSFL bags are NED: world_frame: ned).
