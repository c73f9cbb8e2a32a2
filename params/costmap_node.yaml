# costmap_node: vehicle poses (INS / KISS-ICP) -> rolling height grid -> lethal-height costmap.
# What a user sets for a vehicle and a run; every other parameter (KISS-ICP, grid, costmap
# thresholds, INS timing) keeps its default, which lives once in
# piaug_nav/core/mapping/pipeline.py (CostmapNodeConfig); the README's costmap_node table
# lists the main ones. Offline tools read this file too (piaug bench mapping,
# python -m piaug_nav.tools.harness.mapping_evaluate).
costmap_node:
  ros__parameters:
    # ins: INS poses, costmap in the INS (controller's) frame; kiss_ins_prior: KISS-ICP with the
    # INS motion as prior, anchored at the first INS pose; kiss: KISS-ICP alone, from
    # initial_pose (docs/results/mapping_accuracy.md)
    pose_source: ins
    # conventions.{twist_frame, heading_offset} of the INS odometry: auto (the default) =
    # detected online (no costmap until then); params/tartandrive.yaml / simulator.yaml
    ins:
      topic: odometry/filtered_odom   # the vehicle's GPS/INS odometry (ins, kiss_ins_prior)
    lidar_mount: [1.2, 0.0, 2.0]        # lidar in the vehicle frame (piaug_nav/core/rig.py)
    initial_pose: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # pose_source kiss: x y z roll pitch yaw, 1st sweep
    odom_frame: odom
    vehicle_frame: vehicle
    lidar_frame: ''             # '' = the clouds' frame_id
    camera_frame: multisense/left_camera_optical_frame  # vehicle -> camera on /tf_static
    publish_tf: true            # needs tf2_msgs (make setup builds it where pip lacks it)
    publish_registered_points: false  # kiss/registered_points for map_node
