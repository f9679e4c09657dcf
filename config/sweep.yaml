# Parameters of sweep_node (double_integrator_ros), generated from SPECS in
# double_integrator_ros/ros/sweep_node.py (render_yaml); a test keeps them equal.
# Use: ros2 run double_integrator_ros sweep_node --ros-args --params-file <this>
# It sweeps a running integrator_node: publishes imu/data (sensor_msgs/Imu), records
# integrator/position, integrator/velocity, integrator/acceleration, calls
# integrator/reset and reads/sets the parameters of target_node. Writes sweep.csv,
# bode.png, bode_relative.png, quality.png, samples.csv, summary.json, records.npy.
sweep_node:
  ros__parameters:
    # name of the node under test (its parameter services; topics and the reset service are the
    # relative names imu/data, integrator/*, remappable) [default 'integrator_node']
    target_node: 'integrator_node'
    # frequency grid in Hz: 'start:step:stop' (inclusive) or a comma list [default
    # '0.5,1,2,5,10']
    freqs: '0.5,1,2,5,10'
    # sine amplitude A_m in m/s^2 [default 1.0]
    amplitude: 1.0
    # world axis of the sine (x and y are bit-exact; z adds and removes gravity, exact to float
    # rounding) (one of x, y, z) [default 'x']
    axis: 'x'
    # sample period in integer ns; the node sees dt = sample_period_ns * 1e-9 s [default 1000000]
    sample_period_ns: 1000000
    # samples per frequency (the offline sweep's n_samples) [default 5000]
    n_samples: 5000
    # lockstep (next sample when outputs are back, bounded window) or realtime (wall-clock rate)
    # (one of lockstep, realtime) [default 'lockstep']
    pacing: 'lockstep'
    # lockstep: largest number of samples in flight; keep it below the depth of the node's
    # sensor-data subscription (its imu_queue_depth) to avoid drops [default 1]
    window: 1
    # between frequencies: reset (integrator/reset service) or settle (no reset; the steady
    # estimator discards settle_fraction) (one of reset, settle) [default 'reset']
    between: 'reset'
    # steady or paper (eqs. 14-21), as the offline sweep (one of steady, paper) [default
    # 'steady']
    estimator: 'steady'
    # start state of each frequency: zero (the node's reset state, which must then be zero on the
    # axis), ideal, periodic (linear only) or auto (the offline sweep's default for the
    # estimator); non-zero starts set the node's initial_* parameters before each reset (one of
    # zero, ideal, periodic, auto) [default 'zero']
    start: 'zero'
    # steady: harmonics fitted [default 5]
    harmonics: 5
    # steady: fraction of each record discarded before the fit; negative selects the offline
    # default (0 for a periodic start, else 0.5) [default -1.0]
    settle_fraction: -1.0
    # a frequency without progress for this long (s, wall clock) ends; its missing outputs count
    # as lost [default 2.0]
    timeout: 2.0
    # lockstep + reset: runs of a frequency with losses repeated [default 2]
    retries: 2
    # how long to wait for the node under test (s) [default 30.0]
    wait_for_node: 30.0
    # header.frame_id of the published Imu messages; empty: the node's imu_frame if it sets one
    # (it rejects other frames), else 'imu_link' [default '']
    frame_id: ''
    # folder for sweep.csv, bode.png, samples.csv, summary.json (created) [default 'sweep_out']
    output_dir: 'sweep_out'
    # write bode.png [default True]
    plot: true
