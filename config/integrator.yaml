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
    # pass band) [double; (0, 1); default 0.2]
    epsilon: 0.2
    # gain k1 of eq. 1 (> 0, eq. 4) [double; (0, inf); default 0.1]
    k1: 0.1
    # gain k2 of eq. 1; eq. 4 needs k2 > epsilon^(3 alpha3) k1 / k3 [double; (0, inf); default
    # 0.1]
    k2: 0.1
    # gain k3 of eq. 1 (> 0, eq. 4) [double; (0, inf); default 1.0]
    k3: 1.0
    # exponent alpha3 of eq. 3 in (0, 1]; 1 selects the linear integrator of eq. 5 [double;
    # (0, 1]; default 0.3]
    alpha3: 0.3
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
    # use the IMU orientation when present (orientation_covariance[0] != -1); false treats
    # every message as having no orientation [bool; default true; read-only: set at start]
    use_orientation: true
    # without orientation: refuse (reject the message, throttled diagnostic; never integrate
    # raw gravity) or estimate (estimate a gravity/bias vector over an initial still period
    # and integrate in the fixed sensor frame; valid only if the sensor does not rotate)
    # [string; one of refuse, estimate; default refuse; read-only: set at start]
    no_orientation: refuse
    # no_orientation=estimate: length of the initial still period over which the gravity/bias
    # vector is averaged [double; s; (0, 600]; default 1.0; read-only: set at start]
    still_period: 1.0
    # no_orientation=estimate: largest per-axis standard deviation of the specific force
    # accepted as "still"; a noisier period is discarded and collection restarts [double;
    # m/s^2; (0, 100]; default 0.5; read-only: set at start]
    still_max_std: 0.5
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
    # raw (serialized) subscription decoded by msgcodec, pre-encoded raw publishing and the
    # EventsExecutor; false: deserialised messages and the default executor [bool; default
    # true; read-only: set at start]
    fast_path: true
