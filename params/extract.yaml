# piaug extract: bags -> sequences (piaug_nav/core/data/config.py holds the defaults and says what
# each means). Alignment per stream: hold (latest at or before the grid time), lab (the
# TartanDrive converter: first message after the previous grid time, forward filled) or
# interpolate; max_age (s) is the oldest a held value may be / the widest gap interpolated.
extract:
  ros__parameters:
    dt: 0.1                       # s, the grid (TartanDrive spec dt)
    horizon: 20                   # T of the sequence list written (loaders cut any T)
    stride: 1                     # grid steps between sequence starts in that list
    val_fraction: 0.15            # last 15 % of every bag's grid = validation split
    conventions:                  # the dataset's (docs/conventions.md); TartanDrive bags:
      twist_frame: auto           #   add params/tartandrive.yaml. auto = detected per bag
      heading_offset: auto        #   (logged with residuals; undecidable bag = refused)
      talon_to_delta: -0.001261683796622407  # rad per Talon unit, (30/415) * (-pi/180)
    use_sim_metadata: true        # a simulator bag's <stem>.yaml sets its own (child, 0)
    smooth_position: 0            # lab: 2 (5-tap moving average of x, y, z); 0 = off
    reorder_window: 0.5           # s, images and sweeps are put in stamp order within this
    odometry:
      topic: /odometry/filtered_odom
      method: interpolate
      max_age: 0.2
    steering:                     # Talon units, delta = pos * (30/415) * (-pi/180)
      topic: /ros_talon/current_position
      method: interpolate
      max_age: 1.0
    cmd:                          # TwistStamped: linear.x throttle, angular.z steer
      topic: /cmd
      method: hold
      max_age: 0.5
    image:                        # FPV, resized to 128 x 128 (INTER_AREA), stored uint8
      topic: /multisense/left/image_rect_color
      method: hold
      max_age: 0.3
    maps:
      source: auto                # auto | lidar | topic | none
      registration: odometry      # lidar points placed with the bag odometry, or kiss_icp
      lidar_topic: /velodyne_1/velodyne_points
      map_node_params: params/map_node.yaml   # the mapping core's parameters (map_node's)
      height_map_topic: /local_height_map     # TartanDrive's own maps (source topic)
      rgb_map_topic: /local_rgb_map
      height_layer: height
      empty_value: 1000000.0
      flip: false
      method: hold
      max_age: 0.3
