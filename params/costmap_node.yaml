# costmap_node: vehicle poses (INS / KISS-ICP) -> rolling height grid -> lethal-height costmap.
# Defaults live in piaug_nav/core/mapping/pipeline.py (CostmapNodeConfig); offline tools read this
# file too (piaug bench mapping, python -m piaug_nav.tools.harness.mapping_evaluate).
costmap_node:
  ros__parameters:
    # ins: INS poses, costmap in the INS (controller's) frame; kiss_ins_prior: KISS-ICP with the
    # INS motion as prior, anchored at the first INS pose; kiss: KISS-ICP alone, from
    # initial_pose (docs/results/mapping_accuracy.md)
    pose_source: ins
    # conventions.{twist_frame, heading_offset} of the INS odometry: auto (the default) =
    # detected online (no costmap until then); params/tartandrive.yaml / simulator.yaml
    ins:                        # the vehicle's GPS/INS odometry (ins, kiss_ins_prior)
      topic: odometry/filtered_odom
      max_gap: 0.25             # s; no interpolation across a longer gap
      max_extrapolation: 0.05   # s past the newest INS message
      history: 3.0              # s kept
      wait: 1.0                 # s; kiss_ins_prior: wait for a first INS pose, then initial_pose
      deskew: true              # deskew sweeps with the INS pose of every firing time
      smoothing: 0.2            # s; complementary filter of the INS pose with its twist (0 = off)
      max_correction: 0.2       # m; kiss_ins_prior: farther from the INS prediction = rejected
      max_rotation_correction: 0.0175  # rad (1 deg), the same gate in rotation (0 = no gate)
      sweep_wait: 0.25          # s; a sweep ending up to this after the newest INS waits for it
      pending_sweeps: 3         # at most this many sweeps wait for the INS
      interpolate: true         # a sweep waits for the INS after its last point (no extrapolation)
    odometry:
      max_range: 100.0          # m
      min_range: 2.5            # m; nearer returns (the vehicle itself) are dropped
      voxel_size: 0.0           # m; 0 = max_range / 100 (KISS-ICP)
      max_points_per_voxel: 20
      deskew: false             # true: with the clouds' `time` field (see mapping_accuracy.md)
      max_num_iterations: 500
      convergence_criterion: 0.0001
      max_num_threads: 0        # 0 = automatic
      initial_threshold: 2.0    # m
      min_motion_th: 0.1        # m
      min_points: 100           # fewer finite points in range: the sweep is skipped
    grid:
      size: 60.0                # m, side of the rolling grid around the vehicle
      resolution: 0.25          # m
      recentre_distance: 0.0    # m; 0 = size / 10
      memory: 0.0               # s of history per cell (memory..2 memory); 0 = all
    costmap:
      lethal_height: 0.5        # m above ground: lethal (100)
      traversable_cost: 20      # cost just below lethal_height (0 on flat ground)
      ground_window: 2.0        # m, opening window of the ground estimate
      overhang_height: 2.5      # m above ground; higher points are ignored (0 = keep all)
      min_points: 1             # fewer points in a cell: unknown (-1)
      max_point_range: 0.0      # m from the lidar; farther points stay out of the grid (0 = all)
    lidar_mount: [1.2, 0.0, 2.0]        # lidar in the vehicle frame (piaug_nav/core/rig.py)
    initial_pose: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # pose_source kiss: x y z roll pitch yaw, 1st sweep
    odom_frame: odom
    vehicle_frame: vehicle
    lidar_frame: ''             # '' = the clouds' frame_id
    camera_frame: multisense/left_camera_optical_frame  # vehicle -> camera on /tf_static
    publish_tf: true            # needs tf2_msgs (make setup builds it where pip lacks it)
    publish_registered_points: false  # kiss/registered_points for map_node
