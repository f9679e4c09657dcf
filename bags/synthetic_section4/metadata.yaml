rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    command: python bags/make_synthetic.py bags/synthetic_section4
    generator: bags/make_synthetic.py (double_integrator_ros)
    scenario: 'X. Wang, Frequency-Domain Analysis of Nonlinear and Linear Integrators,
      Section IV: a = a03 + delta along world x (ENU)'
    stamp_epoch_offset_ns: '1685620800000000000'
  duration:
    nanoseconds: 40000000000
  files:
  - duration:
      nanoseconds: 40000000000
    message_count: 10002
    path: synthetic_section4_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1685620800000000000
  message_count: 10002
  relative_file_paths:
  - synthetic_section4_0.mcap
  ros_distro: jazzy
  starting_time:
    nanoseconds_since_epoch: 1685620800000000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 8001
    topic_metadata:
      name: /imu/data
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/Imu
      type_description_hash: 
        RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b
  - message_count: 2001
    topic_metadata:
      name: /ground_truth/odom
      offered_qos_profiles: []
      serialization_format: cdr
      type: nav_msgs/msg/Odometry
      type_description_hash: 
        RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0
  version: 9
