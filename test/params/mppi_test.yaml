# mppi_node for node tests: the lab-constant KBM, small and fast solves.
mppi_node:
  ros__parameters:
    model_path: models/kbm_lab.pt
    device: cpu
    control_rate: 10.0
    odom_timeout: 0.5
    costmap_timeout: 1.0
    goal_radius: 3.0
    mppi:
      num_samples: 128
      horizon: 20
    conventions:                     # the tests' odometry: simulator conventions, given
      twist_frame: child
      heading_offset: 0.0
