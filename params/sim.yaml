# Simulator parameters (node sim_node), the defaults of piaug_nav/core/sim/config.py,
# which says where each value comes from; docs/simulator.md describes the model.
sim_node:
  ros__parameters:
    seed: 0
    start_time: 1700000000.0
    integration_dt: 0.01
    control_rate_hz: 20.0
    vehicle:
      mass: 850.0
      wheelbase: 2.1
      cg_to_rear: 0.945
      cg_height: 0.6
      track: 1.3
      yaw_inertia: 850.0
      wheel_radius: 0.3175
      cornering_stiffness_front: 5.5
      cornering_stiffness_rear: 7.0
      pacejka_c: 1.4
      pacejka_e: 0.0
      slip_min_speed: 1.0
      max_power: 20000.0
      max_drive_force: 5000.0
      front_drive_split: 0.5
      engine_brake: 100.0
      max_brake_force: 6000.0
      front_brake_split: 0.6
      throttle_engage: 0.1
      drag_area: 2.0
      air_density: 1.2
      rolling_sign_speed: 0.2
      pitch_lag: 0.1
      throttle_delay: 0.5
      throttle_lag: 0.2
      steer_gain: -0.52
      max_steer: 0.52
      steer_rate: 0.4
      steer_lag: 0.25
    world:
      seed: -1
      size: 300.0
      resolution: 0.25
      max_slope: 0.3
      hill_wavelength: [40.0, 120.0]
      hilly_fraction: 0.55
      flat_radius: 40.0
      roughness: 0.02
      surface_share: [0.45, 0.3, 0.1, 0.15]
      friction: [0.55, 0.7, 0.35, 0.6]
      rolling_resistance: [0.07, 0.05, 0.15, 0.035]
      colors: [70, 112, 45, 122, 96, 66, 74, 58, 44, 140, 134, 124]
      reflectivity: [0.35, 0.25, 0.1, 0.3]
      patch_wavelength: 40.0
      trees_per_hectare: 10.0
      tree_cluster_share: 0.7
      rocks_per_hectare: 6.0
      clear_radius: 30.0
      min_spacing: 3.0
    camera_rig:
      width: 1024
      height: 544
      fx: 477.605
      fy: 477.605
      cx: 499.5
      cy: 252.0
      scale: 0.25
      x: 1.6
      y: 0.0
      z: 1.773
      pitch_down: 0.15
    lidar_rig:
      x: 1.2
      y: 0.0
      z: 2.0
      beams: 32
      vertical_min_deg: -25.0
      vertical_max_deg: 15.0
      rate_hz: 10.0
      max_range: 100.0
    lidar:
      enabled: true
      topic: /velodyne_1/velodyne_points
      frame_id: velodyne_1
      azimuth_steps: 1800
      min_range: 1.0
      range_noise: 0.02
      dropout: 0.02
      intensity_noise: 5.0
    camera:
      enabled: true
      topic: /multisense/left/image_rect_color
      frame_id: multisense/left_camera_optical_frame
      rate_hz: 10.0
      max_range: 150.0
      fog_distance: 250.0
      sun_azimuth: 0.8
      sun_elevation: 0.9
      pixel_noise: 2.0
    odom:
      enabled: true
      topic: /odometry/filtered_odom
      frame_id: odom
      child_frame_id: vehicle
      rate_hz: 50.0
      heading_offset: 0.0
      position_noise: 0.02
      position_drift: 0.05
      drift_time: 30.0
      attitude_noise: 0.003
      velocity_noise: 0.03
      rate_noise: 0.005
    imu:
      enabled: true
      topic: /multisense/imu/imu_data
      frame_id: multisense/imu
      rate_hz: 200.0
      accel_noise: 0.05
      gyro_noise: 0.003
      accel_bias: 0.05
      gyro_bias: 0.002
    steer_feedback:
      enabled: true
      topic: /ros_talon/current_position
      rate_hz: 20.0
      noise: 1.0
    wheel_rpm:
      enabled: true
      topic: /wheel_rpm
      rate_hz: 50.0
      noise: 1.0
      longitudinal_stiffness: 10.0
    driver:
      profile: balanced
      throttle_noise: 0.04
      steer_noise: 0.06
      noise_time: 1.0
      speed_gain: 0.15
      speed_integral: 0.05
      lookahead_time: 0.9
      lookahead_min: 4.0
      obstacle_clearance: 3.0
      figure8_speed: 5.0
    cmd_topic: /cmd
