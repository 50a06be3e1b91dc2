rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 467000000000
  files:
  - duration:
      nanoseconds: 467000000000
    message_count: 1398
    path: mavic_pro_bag.mcap
    starting_time:
      nanoseconds_since_epoch: 1501942311000000000
  message_count: 1398
  relative_file_paths:
  - mavic_pro_bag.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1501942311000000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 468
    topic_metadata:
      name: /mavic/gps/fix
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/NavSatFix
      type_description_hash: 
        RIHS01_62223ab3fe210a15976021da7afddc9e200dc9ec75231c1b6a557fc598a65404
  - message_count: 462
    topic_metadata:
      name: /subject/fix
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/NavSatFix
      type_description_hash: 
        RIHS01_62223ab3fe210a15976021da7afddc9e200dc9ec75231c1b6a557fc598a65404
  - message_count: 468
    topic_metadata:
      name: /camera/camera_info
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/CameraInfo
      type_description_hash: 
        RIHS01_b3dfd68ff46c9d56c80fd3bd4ed22c7a4ddce8c8348f2f59c299e73118e7e275
  version: 9
