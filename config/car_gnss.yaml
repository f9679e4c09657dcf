# integrator_node parameters for a car with a GNSS receiver (fix and velocity at ~10 Hz)
# and a phone-class IMU without orientation: the aided observer with a fast crossover and a
# fast bias pole (T = Tb = 1 s, ArduPilot's triple pole), the heading aligned to the GNSS
# course over ground.
#
# Chosen on the comma2k19 highway drive (../shared/bags/comma2k19/highway_280_seg40), and
# so NOT a held-out figure: horizontal position RMS 0.43 m against the reference (the
# fixes' own 0.44 m), velocity 0.088 m/s (the receiver's 0.12 m/s), no zero-velocity
# update while driving. With the flight-tuned defaults (T = 2.5 s, Tb = 10 s) the same
# drive gives about 0.7 m: a phone AHRS's tilt error changes within seconds, and a slow
# bias state cannot follow it. Over a 10 s GNSS outage this setting drifts more than naive
# integration from the last aided state (the fast bias extrapolates the last tilt error).
#   python -m double_integrator_ros replay ../shared/bags/comma2k19/highway_280_seg40 \
#       --out out/car --params-file config/car_gnss.yaml
#
# Use: ros2 run double_integrator_ros integrator_node --ros-args --params-file <this>
/**:
  ros__parameters:
    gnss_topic: /gnss/fix
    gnss_velocity_topic: /gnss/vel
    aiding_time_constant_h: 1.0
    aiding_time_constant_v: 1.0
    aiding_bias_time_constant: 1.0
