# Parameters of integrator_node (double_integrator_ros), generated from the table in
# double_integrator_ros/settings/integrator.py by `python -m double_integrator_ros.settings`.
# Use: ros2 run double_integrator_ros integrator_node --ros-args --params-file <this>
# The replay tool reads the same file (replay BAG --params <this>).
# Topics (relative, remappable): in imu/data (sensor_msgs/Imu); out
# integrator/odometry, integrator/velocity, integrator/position,
# integrator/acceleration, /diagnostics; service integrator/reset (std_srvs/Trigger).
integrator_node:
  ros__parameters:

    # === Integrator (paper eqs. 1, 3, 4, 5, 7); changes apply at run time, state kept ===
    # epsilon = 1/R of eq. 1: time scale of the integrator (smaller = faster tracking, wider
    # pass band) [double; (0, 1); default 0.1]
    epsilon: 0.1
    # gain k1 of eq. 1 (> 0, eq. 4) [double; (0, inf); default 1e-06]
    k1: 1e-06
    # gain k2 of eq. 1; eq. 4 needs k2 > epsilon^(3 alpha3) k1 / k3 [double; (0, inf); default
    # 0.001]
    k2: 0.001
    # gain k3 of eq. 1 (> 0, eq. 4) [double; (0, inf); default 1.0]
    k3: 1.0
    # exponent alpha3 of eq. 3 in (0, 1]; 1 selects the linear integrator of eq. 5 [double;
    # (0, 1]; default 1.0]
    alpha3: 1.0
    # discretisation: implicit (backward Euler, unconditionally stable), euler (forward Euler,
    # the paper's recursion; needs max_step < 2 epsilon^4 / k3), exact (zero-order hold,
    # linear alpha3 = 1 only) [string; one of implicit, euler, exact; default implicit]
    method: implicit
    # longest integration substep; a sample interval is split into substeps no longer than
    # this [double; s; [1e-06, 1]; default 0.001]
    max_step: 0.001

    # === Frames and gravity (REP-103, REP-105, REP-145) ===
    # axes convention of the IMU orientation reference and of all world-frame outputs
    # (REP-103): enu (z up) or ned (z down) [string; one of enu, ned; default enu; read-only:
    # set at start]
    world_frame: enu
    # magnitude of gravity removed from the world-frame specific force (REP-145: the IMU
    # reports specific force including gravity) [double; m/s^2; (0, 100]; default 9.80665]
    gravity: 9.80665
    # expected header.frame_id of the IMU messages; messages from another frame are rejected
    # (empty: accept any) [string; default '']
    imu_frame: ''
    # frame_id of every output (REP-105 odom: the world frame the estimate lives in) [string;
    # default odom]
    odom_frame: odom
    # child_frame_id of integrator/odometry (the body frame of twist.linear, REP-105) [string;
    # default base_link]
    base_frame: base_link

    # === Input checks and automatic restarts ===
    # a stamp gap longer than this restarts the estimate instead of integrating across it; a
    # stamp this much older than the last one is a time jump backwards (bag loop, use_sim_time
    # restart) and also restarts, a smaller step back is out of order and rejected [double; s;
    # (0, 3600]; default 0.5]
    max_gap: 0.5
    # depth of the imu/data subscription queue: qos_profile_sensor_data (best effort,
    # volatile) with this depth (5 = the profile as is); a deeper queue rides out scheduling
    # hiccups at high IMU rates (cf. robot_localization imu0_queue_size) [int; messages; [1,
    # 10000]; default 50; read-only: set at start]
    imu_queue_depth: 50
    # messages whose specific-force magnitude exceeds this are rejected as absurd [double;
    # m/s^2; (0, 1e+06]; default 200.0]
    max_accel: 200.0

    # === Orientation: from the message or estimated (imufusion AHRS) ===
    # where the orientation comes from: message (the IMU message's; a message without one,
    # orientation_covariance[0] == -1 or a zero quaternion, is refused), estimate (imufusion
    # AHRS on angular_velocity + linear_acceleration, the message's ignored; heading starts at
    # 0) or auto (the message's when present, else estimated) [string; one of message,
    # estimate, auto; default auto]
    orientation_source: auto
    # AHRS (imufusion) gain: weight of the accelerometer in the attitude [double; (0, 10];
    # default 0.5]
    ahrs_gain: 0.5
    # AHRS: accelerometer samples further than this from the estimated gravity direction are
    # not used (0: off; needed on a foot) [double; deg; [0, 90]; default 10.0]
    ahrs_accel_rejection: 10.0
    # AHRS: after this long of rejected samples the filter re-initialises on the accelerometer
    # [double; s; (0, 600]; default 5.0]
    ahrs_rejection_timeout: 5.0

    # === Stillness detector, zero-velocity updates, sensor-frame accelerometer bias ===
    # run the stillness detector: while still, zero-velocity updates (x1 = x2 = x3 = 0,
    # position held) and the sensor-frame accelerometer bias estimate [bool; default true]
    stillness: true
    # detector window ending at the current sample (0.1 s: no detection in flight) [double; s;
    # (0.001, 10]; default 0.1]
    still_window: 0.1
    # still needs std(|a|) over the window below this [double; m/s^2; (0, 1]; default 0.3]
    still_accel_std_max: 0.3
    # still needs mean(|w|) over the window below this [double; rad/s; (0, 2]; default 0.75]
    still_gyro_max: 0.75
    # still needs |mean(|a|) - gravity| over the window below this [double; m/s^2; (0, 2];
    # default 0.5]
    still_gravity_tol: 0.5
    # still needs the mean over the window of |R(q) a + g_vec| (the gravity-removed world
    # acceleration, with the orientation in use) below this: a steady horizontal acceleration
    # barely changes |a| but fails this test [double; m/s^2; (0, 2]; default 0.6]
    still_world_accel_max: 0.6
    # a still run gives a bias estimate once it lasts this long [double; s; [0, 60]; default
    # 0.05]
    bias_min_still: 0.05
    # a still run whose mean residual (the bias estimate) exceeds this is refused for the rest
    # of the run: its estimate is withdrawn, the previous one stays (WARN on /diagnostics,
    # counted) [double; m/s^2; (0, 5]; default 1.0]
    bias_max: 1.0
    # a still run whose residual std on some axis exceeds this is refused as not still (e.g. a
    # vibrating table), like bias_max [double; m/s^2; (0, 2]; default 0.5]
    bias_max_std: 0.5
    # at each still onset correct the position by -v_end T / 2, as a Kalman zero-velocity
    # update does: T = still_window (window), T = the time since the last still sample
    # (segment: best end point and height on the foot bags, worse horizontal error), or none
    # [string; one of window, segment, none; default window]
    zupt_position_correction: window

    # === Covariance model of the odometry: velocity / position variance since the last zero-velocity update ===
    # accelerometer white-noise density N of the covariance model [double; (m/s^2)/sqrt(Hz);
    # [0, 10]; default 0.01]
    accel_noise_density: 0.01
    # bias standard deviation of the covariance model before any accepted bias estimate
    # (uncalibrated) [double; m/s^2; [0, 100]; default 0.2]
    bias_sigma: 0.2
    # bias standard deviation of the covariance model after an accepted bias estimate [double;
    # m/s^2; [0, 100]; default 0.01]
    bias_sigma_calibrated: 0.01
    # velocity standard deviation right after a zero-velocity update [double; m/s; [0, 100];
    # default 0.02]
    velocity_sigma_zupt: 0.02
    # velocity standard deviation of initial_velocity at a start or restart, until the first
    # zero-velocity update (the node may start on a moving platform) [double; m/s; [0, 1000];
    # default 3.0]
    velocity_sigma_initial: 3.0
    # attitude (tilt) error of the covariance model: g * tilt_sigma of acceleration error
    # [double; rad; [0, 3.14159]; default 0.035]
    tilt_sigma: 0.035
    # velocity / position error per unit of velocity change / displacement since the last
    # zero-velocity update (scale factor, misalignment, attitude error under motion) [double;
    # [0, 10]; default 0.1]
    dynamic_error_fraction: 0.1

    # === Initial state (at start and after every restart) ===
    # initial x1 per world axis (x, y, z) at the first sample after a (re)start [double[]; m;
    # default [0.0, 0.0, 0.0]]
    initial_position: [0.0, 0.0, 0.0]
    # initial x2 per world axis (x, y, z) [double[]; m/s; default [0.0, 0.0, 0.0]]
    initial_velocity: [0.0, 0.0, 0.0]
    # initial x3 (tracked acceleration) per world axis (x, y, z) [double[]; m/s^2; default
    # [0.0, 0.0, 0.0]]
    initial_acceleration: [0.0, 0.0, 0.0]

    # === Outputs ===
    # publish integrator/odometry [bool; default true]
    publish_odometry: true
    # publish integrator/velocity, integrator/position and integrator/acceleration [bool;
    # default true]
    publish_vectors: true
    # period of the /diagnostics status [double; s; [0.01, 3600]; default 1.0]
    diagnostics_period: 1.0
    # minimum time between two log lines about the same bad-input class [double; s; [0, 3600];
    # default 5.0]
    log_throttle: 5.0
    # depth of the integrator/reset service queues (reliable, keep last; 10 =
    # qos_profile_services_default): a burst of more calls than this loses the excess in the
    # middleware, so a client sending many at once needs this depth (and as deep a queue of
    # its own) [int; requests; [1, 10000]; default 10; read-only: set at start]
    reset_queue_depth: 10
    # depth of the request queues of the node's parameter services (reliable, keep last;
    # rclpy's default is 1000): the middleware keeps a buffer per queued request, grown to the
    # largest request seen, so this bounds the memory hostile 1 MB requests can hold; a burst
    # of more calls than this at once loses the excess [int; requests; [1, 10000]; default 10;
    # read-only: set at start]
    parameter_queue_depth: 10
    # raw (serialized) subscription decoded by msgcodec, pre-encoded raw publishing and the
    # EventsExecutor; false: deserialised messages and the default executor [bool; default
    # true; read-only: set at start]
    fast_path: true
