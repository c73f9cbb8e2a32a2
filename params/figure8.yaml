# The closed-loop figure-8 experiment (paper V-D, Table III) on the simulator.
# Section figure8: the experiment (piaug_nav/tools/experiments/figure8.py, Figure8Config).
# The other sections override the nodes' own params files for this experiment only.
figure8:
  ros__parameters:
    goal_radius: 4.0            # m (paper: 4 and 1)
    max_speed: 5.0              # m/s, speed critic target and limit (paper: up to 5 m/s)
    runs: 3
    seed: 0                     # run k: simulator seed seed + k, MPPI seed k
    lobe_radius: 10.0           # m
    spacing: 10.0               # m between waypoints (paper: 10 m)
    waypoints: 0                # first N waypoints only; 0 = the whole course
    time_limit: 60.0            # s (sim) per run
    wall_limit: 3600.0          # s (wall) per run (2048 PIAug samples on 2 shared cores)
    startup_timeout: 600.0      # s (wall) for the nodes to come up
    corridor: 5.0               # m from the course line that counts as on the course
    mode: lockstep
    # MPPI samples: the paper's 2048 (lockstep: the result does not depend on CPU speed);
    # `--samples 512` is the variant whose solve fits the 100 ms tick on 2 CPU cores.
    num_samples: 2048
costmap_node:
  ros__parameters:
    publish_registered_points: true   # map_node reuses costmap_node's registration
    publish_tf: true                  # TF for viewers and --record (tf2_msgs: make setup)
    # The INS poses (costmap_node's default since the INS pose source was finished; it was
    # pinned to kiss here until then). With kiss, KISS-ICP drifted up to 5 m and 0.27 rad on
    # the featureless start disc at 5 m/s and smeared the trees 30-40 m away into the course
    # as lethal cells (620 at 23.7 s): the KBM 4 m run stopped before Goal 9 (NO_PLAN, plan
    # failed validation: lethal) in two runs; with ins the same run succeeds (docs/results/
    # figure8.md, 2026-12-17).
    pose_source: ins
    costmap:
      # 0.5 m (the default) marks 4-5 % of the free, flat course area lethal: KISS-ICP drifts
      # on the simulator's featureless start disc (docs/results/mapping_accuracy.md) and a run
      # stalled at the first lobe; the course has no obstacle within 30 m. 1.0 m: none.
      lethal_height: 1.0
map_node:
  ros__parameters:
    use_registered_points: true
sim_node:
  ros__parameters:
    # Lockstep safety timeouts (wall): a 2048-sample PIAug solve or a sweep's mapping can take
    # several seconds on busy shared cores; past these the clock would go on without them.
    controller_timeout: 60.0
    barrier_timeout: 30.0
    startup_timeout: 600.0
    imu:
      enabled: false            # no node uses the IMU; the vehicle and other sensors are unchanged
    wheel_rpm:
      enabled: false            # custom type, not published by sim_node anyway
    # The sensor resolution the shipped models were trained with (make models:
    # piaug_nav/core/data/sim_params.py): same vehicle, world and noise; 16 x 360 lidar rays and a
    # 128 x 68 camera instead of 32 x 1800 and 256 x 136. It also halves a run's wall time.
    lidar_rig:
      beams: 16
    lidar:
      azimuth_steps: 360
    camera_rig:
      scale: 0.125
