# Parameters of integrator_node (double_integrator_ros), generated from the table in
# double_integrator_ros/settings/integrator.py by `python -m double_integrator_ros.settings`.
# Use: ros2 run double_integrator_ros integrator_node --ros-args --params-file <this>
# The replay tool reads the same file (replay BAG --params <this>).
# Topics (relative, remappable): in imu/data (sensor_msgs/Imu); out
# integrator/odometry, integrator/velocity, integrator/position,
# integrator/acceleration, /diagnostics; service integrator/reset (std_srvs/Trigger).
# Aiding inputs (optional, all off by default): gnss_topic, gnss_velocity_topic,
# baro_topic, odometry_topic, pose_topic (docs/aiding_inputs.md).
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

    # === Aided navigation inputs (every topic '' = off); docs/aiding_inputs.md ===
    # sensor_msgs/NavSatFix topic of this aiding source ('' = off) (the shared bags:
    # /gnss/fix) [string; default ''; read-only: set at start]
    gnss_topic: ''
    # WGS-84 datum of the world frame: [latitude, longitude, ellipsoidal altitude]; [] = the
    # first good fix of the run (or a datum the caller gives) [double[]; deg, deg, m; default
    # []; read-only: set at start]
    gnss_datum: []
    # horizontal GNSS position sigma where the message gives no variance (covariance type 0,
    # or a zero variance) [double; m; (0, 100); default 1.5; read-only: set at start]
    gnss_sigma_h: 1.5
    # vertical GNSS position sigma where the message gives no variance (covariance type 0, or
    # a zero variance) [double; m; (0, 100); default 3.0; read-only: set at start]
    gnss_sigma_v: 3.0
    # how long the measurement was taken before its header stamp (a driver that stamps on
    # reception); at most aiding_history [double; s; [0, 10]; default 0.0; read-only: set at
    # start]
    gnss_delay: 0.0
    # world axes used (the others ignored) [string; one of xyz, xy, z, x, y, xz, yz; default
    # xyz; read-only: set at start]
    gnss_axes: xyz
    # geometry_msgs/TwistWithCovarianceStamped (local ENU) topic of this aiding source ('' =
    # off) (the shared bags: /gnss/vel) [string; default ''; read-only: set at start]
    gnss_velocity_topic: ''
    # GNSS velocity sigma where the message gives no variance (covariance type 0, or a zero
    # variance) [double; m/s; (0, 100); default 0.2; read-only: set at start]
    gnss_velocity_sigma: 0.2
    # how long the measurement was taken before its header stamp (a driver that stamps on
    # reception); at most aiding_history [double; s; [0, 10]; default 0.0; read-only: set at
    # start]
    gnss_velocity_delay: 0.0
    # world axes used (the others ignored) [string; one of xyz, xy, z, x, y, xz, yz; default
    # xyz; read-only: set at start]
    gnss_velocity_axes: xyz
    # sensor_msgs/FluidPressure topic of this aiding source ('' = off) (the shared bags:
    # /baro) [string; default ''; read-only: set at start]
    baro_topic: ''
    # barometric height sigma where the message's variance is 0 (else the variance through the
    # standard atmosphere's dh/dp) [double; m; (0, 100); default 0.5; read-only: set at start]
    baro_sigma: 0.5
    # how long the measurement was taken before its header stamp (a driver that stamps on
    # reception); at most aiding_history [double; s; [0, 10]; default 0.0; read-only: set at
    # start]
    baro_delay: 0.0
    # nav_msgs/Odometry topic of this aiding source ('' = off) (pose in the world frame, twist
    # in the body) [string; default ''; read-only: set at start]
    odometry_topic: ''
    # odometry rows: position (pose.position, world), velocity (twist.linear, body) or both
    # [string; one of position, velocity, both; default velocity; read-only: set at start]
    odometry_use: velocity
    # odometry position sigma where the pose covariance is 0 [double; m; (0, 100); default
    # 0.5; read-only: set at start]
    odometry_sigma_position: 0.5
    # odometry body-velocity sigma where the twist covariance is 0 [double; m/s; (0, 100);
    # default 0.1; read-only: set at start]
    odometry_sigma_velocity: 0.1
    # how long the measurement was taken before its header stamp (a driver that stamps on
    # reception); at most aiding_history [double; s; [0, 10]; default 0.0; read-only: set at
    # start]
    odometry_delay: 0.0
    # position (world) and velocity (body) axes used (the others ignored) [string; one of xyz,
    # xy, z, x, y, xz, yz; default xyz; read-only: set at start]
    odometry_axes: xyz
    # geometry_msgs/PoseWithCovarianceStamped topic of this aiding source ('' = off) (position
    # in the world frame) [string; default ''; read-only: set at start]
    pose_topic: ''
    # pose position sigma where the covariance is 0 [double; m; (0, 100); default 0.1;
    # read-only: set at start]
    pose_sigma: 0.1
    # how long the measurement was taken before its header stamp (a driver that stamps on
    # reception); at most aiding_history [double; s; [0, 10]; default 0.0; read-only: set at
    # start]
    pose_delay: 0.0
    # world axes used (the others ignored) [string; one of xyz, xy, z, x, y, xz, yz; default
    # xyz; read-only: set at start]
    pose_axes: xyz

    # === Aided observer (used when an aiding topic is set) ===
    # crossover time constant of the horizontal channels: below about 3/(2 pi T) Hz the
    # estimate follows the references, above it the IMU [double; s; (0.05, 1000]; default 2.5;
    # read-only: set at start]
    aiding_time_constant_h: 2.5
    # crossover time constant of the vertical channel [double; s; (0.05, 1000]; default 2.5;
    # read-only: set at start]
    aiding_time_constant_v: 2.5
    # time constant of the accelerometer-bias state (slower than the crossover, so that the
    # bias does not absorb short unmodelled accelerations an outage would integrate) [double;
    # s; (0.05, 100000]; default 10.0; read-only: set at start]
    aiding_bias_time_constant: 10.0
    # exponent of the innovation power law (1: the linear observer; < 1 pulls harder on small,
    # softer on large innovations) [double; (0, 1]; default 1.0; read-only: set at start]
    aiding_alpha: 1.0
    # innovation gate (chi-square over the measured axes at the two-sided probability of this
    # many sigmas) [double; sigma; (1, 1e+06]; default 5.0; read-only: set at start]
    aiding_gate_sigma: 5.0
    # a source rejected this long (still sending) resets its axes to its measurement (0: at
    # the first rejection) [double; s; [0, 1e+06]; default 3.0; read-only: set at start]
    aiding_reset_after: 3.0
    # a source without an accepted row this long stops pulling (an outage: the IMU carries on
    # with the learned bias) [double; s; (0.01, 1e+06]; default 1.0; read-only: set at start]
    aiding_timeout: 1.0
    # the estimate is valid (aided) while its horizontal position sigma stays below this
    # [double; m; (0.001, 1e+09]; default 10.0; read-only: set at start]
    aiding_valid_position_sigma: 10.0
    # a velocity reference above this vetoes the stillness detector's zero-velocity updates
    # [double; m/s; [0, 1000]; default 0.5; read-only: set at start]
    aiding_moving_speed: 0.5
    # how long such a velocity vetoes stillness [double; s; [0, 1000]; default 1.0; read-only:
    # set at start]
    aiding_moving_hold: 1.0
    # velocity sigma of the zero-velocity pseudo-measurement [double; m/s; (1e-06, 10];
    # default 0.02; read-only: set at start]
    aiding_zupt_sigma: 0.02
    # interval of the zero-velocity pseudo-measurements while still [double; s; (0.001, 10];
    # default 0.1; read-only: set at start]
    aiding_zupt_period: 0.1
    # world-frame accelerometer bias random walk of the covariance model [double;
    # (m/s^2)/sqrt(s); [0, 10]; default 0.03; read-only: set at start]
    aiding_bias_random_walk: 0.03
    # initial sigma of the bias state [double; m/s^2; [0, 100]; default 0.2; read-only: set at
    # start]
    aiding_bias_sigma_initial: 0.2
    # the bias state is clamped to this per axis [double; m/s^2; [0, 100]; default 2.0;
    # read-only: set at start]
    aiding_max_bias: 2.0
    # how far back a late measurement can still be fused at its time [double; s; [0, 10];
    # default 1.0; read-only: set at start]
    aiding_history: 1.0
    # without an absolute heading, the yaw is aligned to the GNSS course over ground above
    # this horizontal speed [double; m/s; [0, 1000]; default 3.0; read-only: set at start]
    heading_speed: 3.0
    # time constant of that course-over-ground correction [double; s; (0.01, 1e+06]; default
    # 5.0; read-only: set at start]
    heading_time_constant: 5.0
