# Parameters of sweep_node (double_integrator_ros), generated from the table in
# double_integrator_ros/settings/sweep.py by `sweep_node --print-yaml`; a test keeps
# them equal. Use: ros2 run double_integrator_ros sweep_node --ros-args --params-file
# <this>. It sweeps a running integrator_node: publishes imu/data (sensor_msgs/Imu),
# records integrator/position, integrator/velocity, integrator/acceleration, calls
# integrator/reset and reads/sets the parameters of target_node. Writes sweep.csv,
# bode.png, bode_relative.png, quality.png, samples.csv, summary.json, records.npy.
sweep_node:
  ros__parameters:
    # name of the node under test (its parameter services; topics and the reset service are
    # the relative names imu/data, integrator/*, remappable) [string; default integrator_node;
    # read-only: set at start]
    target_node: integrator_node
    # frequency grid: 'start:step:stop' (inclusive) or a comma list [string; Hz; default
    # '0.5,1,2,5,10'; read-only: set at start]
    freqs: '0.5,1,2,5,10'
    # sine amplitude A_m [double; m/s^2; [1e-09, 10000]; default 1.0; read-only: set at start]
    amplitude: 1.0
    # world axis of the sine (x and y are bit-exact; z adds and removes gravity, exact to
    # float rounding) [string; one of x, y, z; default x; read-only: set at start]
    axis: x
    # sample period in integer ns; the node sees dt = sample_period_ns * 1e-9 s [int; ns;
    # [1000, 1e+09]; default 1000000; read-only: set at start]
    sample_period_ns: 1000000
    # samples per frequency (the offline sweep's n_samples) [int; samples; [16, 1e+08];
    # default 5000; read-only: set at start]
    n_samples: 5000
    # lockstep (next sample when outputs are back, bounded window) or realtime (wall-clock
    # rate) [string; one of lockstep, realtime; default lockstep; read-only: set at start]
    pacing: lockstep
    # lockstep: largest number of samples in flight; keep it below the depth of the node's
    # sensor-data subscription (its imu_queue_depth) to avoid drops [int; samples; [1, 1000];
    # default 1; read-only: set at start]
    window: 1
    # between frequencies: reset (integrator/reset service) or settle (no reset; the steady
    # estimator discards settle_fraction) [string; one of reset, settle; default reset;
    # read-only: set at start]
    between: reset
    # steady or paper (eqs. 14-21), as the offline sweep [string; one of steady, paper;
    # default steady; read-only: set at start]
    estimator: steady
    # start state of each frequency: zero (the node's reset state, which must then be zero on
    # the axis), ideal, periodic (linear only) or auto (the offline sweep's default for the
    # estimator); non-zero starts set the node's initial_* parameters before each reset
    # [string; one of zero, ideal, periodic, auto; default zero; read-only: set at start]
    start: zero
    # steady: harmonics fitted [int; [1, 50]; default 5; read-only: set at start]
    harmonics: 5
    # steady: fraction of each record discarded before the fit; negative selects the offline
    # default (0 for a periodic start, else 0.5) [double; [-1, 0.999]; default -1.0;
    # read-only: set at start]
    settle_fraction: -1.0
    # a frequency without progress for this long (wall clock) ends; its missing outputs count
    # as lost [double; s; [0.05, 600]; default 2.0; read-only: set at start]
    timeout: 2.0
    # lockstep + reset: runs of a frequency with losses repeated [int; [0, 100]; default 2;
    # read-only: set at start]
    retries: 2
    # how long to wait for the node under test [double; s; [0, 3600]; default 30.0; read-only:
    # set at start]
    wait_for_node: 30.0
    # header.frame_id of the published Imu messages; empty: the node's imu_frame if it sets
    # one (it rejects other frames), else 'imu_link' [string; default ''; read-only: set at
    # start]
    frame_id: ''
    # folder for sweep.csv, bode.png, samples.csv, summary.json (created) [string; default
    # sweep_out; read-only: set at start]
    output_dir: sweep_out
    # write bode.png, bode_relative.png and quality.png [bool; default true; read-only: set at
    # start]
    plot: true
