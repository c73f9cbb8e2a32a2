# mppi_node: the parameters a user changes. Every default (and its meaning) lives once in
# piaug_nav/core/control/{controller,config}.py (ControllerConfig, MPPIConfig, CostConfig,
# StallConfig, MissConfig) and piaug_nav/core/data/conventions.py (ConventionsConfig).
mppi_node:
  ros__parameters:
    model_path: models/kbm.pt        # the dynamics model: models/piaug.pt swaps KBM for PIAug
    device: auto                     # auto = cuda when available, else cpu
    control_rate: 10.0               # Hz; must be 1 / the model file's dt (checked at start-up)
    # conventions.{twist_frame, heading_offset}: auto (the default) = detected from the first
    # moving odometry window, STALE_INPUT until then; params/tartandrive.yaml and
    # params/simulator.yaml set them per dataset (docs/conventions.md)
    waypoint_file: ''                # '' = waypoints from the waypoints topic
    goal_radius: 0.0                 # > 0 overrides every waypoint's radius
    mppi:
      num_samples: 2048              # K sampled action sequences: the compute budget
