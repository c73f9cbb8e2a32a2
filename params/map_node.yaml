# map_node: registered lidar points + FPV image -> local RGB and 4-channel height maps.
# What a user sets for a vehicle (the rig) and a dataset (the local-map window); every other
# parameter (KISS-ICP, accumulation grid, image age) keeps its default, which lives once in
# piaug_nav/core/mapping/pipeline.py (MapNodeConfig); the README's map_node table lists the
# main ones.
map_node:
  ros__parameters:
    local_maps:                 # TartanDrive window (docs/conventions.md)
      x_min: -2.0
      x_max: 10.0
      y_min: -6.0
      y_max: 6.0
      width: 64
      height: 64
    camera:                     # MultiSense S21 left, full-resolution intrinsics (rig.py)
      width: 1024
      height: 544
      fx: 477.605
      fy: 477.605
      cx: 499.5
      cy: 252.0
      x: 1.6
      y: 0.0
      z: 1.773
      pitch_down: 0.15
    lidar_mount: [1.2, 0.0, 2.0]
    initial_pose: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # x y z roll pitch yaw at the first sweep
    use_registered_points: false  # true: costmap_node's kiss/registered_points + kiss/odometry
    odom_frame: odom
