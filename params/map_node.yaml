# map_node: registered lidar points + FPV image -> local RGB and 4-channel height maps.
# Defaults live in piaug_nav/core/mapping/pipeline.py (MapNodeConfig).
map_node:
  ros__parameters:
    odometry:                   # KISS-ICP, used unless use_registered_points
      max_range: 100.0
      min_range: 2.5
      voxel_size: 0.0
      max_points_per_voxel: 20
      deskew: false
      max_num_iterations: 500
      convergence_criterion: 0.0001
      max_num_threads: 0
      initial_threshold: 2.0
      min_motion_th: 0.1
      min_points: 100
    local_maps:                 # TartanDrive window (docs/conventions.md)
      x_min: -2.0
      x_max: 10.0
      y_min: -6.0
      y_max: 6.0
      width: 64
      height: 64
      fine_resolution: 0.09375  # m, accumulation cells
      fine_size: 32.0           # m, side of the rolling accumulation grid
      overhang_height: 2.5      # m above ground; higher points are left out (0 = keep all)
      ground_window: 2.0        # m
      memory: 0.0               # s of history per cell; 0 = all
    camera:                     # MultiSense S21 left, full-resolution intrinsics (rig.py)
      width: 1024
      height: 544
      fx: 477.605
      fy: 477.605
      cx: 499.5
      cy: 252.0
      scale: 0.25               # unused here: intrinsics follow the received image width
      x: 1.6
      y: 0.0
      z: 1.773
      pitch_down: 0.15
    lidar_mount: [1.2, 0.0, 2.0]
    initial_pose: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # x y z roll pitch yaw at the first sweep
    use_registered_points: false  # true: costmap_node's kiss/registered_points + kiss/odometry
    max_image_age: 0.2          # s; a sweep takes the newest image at or before its end
    odom_frame: odom
