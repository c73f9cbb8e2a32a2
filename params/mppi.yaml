# mppi_node parameters (defaults live in piaug_nav/core/control/{controller,config}.py; this file
# names the ones a user changes). Swap the dynamics model by changing model_path only.
mppi_node:
  ros__parameters:
    model_path: models/kbm.pt        # or models/piaug.pt
    device: auto                     # auto = cuda when available, else cpu
    control_rate: 10.0               # Hz
    odom_timeout: 0.5                # s; older odometry -> throttle 0, STALE_INPUT
    costmap_timeout: 1.0
    heading_offset: 0.0              # 1.5707963 for TartanDrive bags
    waypoint_file: ''                # '' = waypoints from the waypoints topic
    goal_radius: 0.0                 # > 0 overrides every waypoint's radius
    mppi:
      num_samples: 2048
      horizon: 50
      iterations: 1
      temperature: 0.3
      noise_sigma: [0.5, 0.25]       # throttle, steer
      noise_alpha: 0.5
      max_rate: [0.25, 0.3]          # per step
    costs:
      critics: [waypoints, costmap, speed, smoothness]
      waypoints: {weight: 1.0, lookahead: 4}
      costmap: {weight: 1.0, lethal_penalty: 10000.0}
      speed: {weight: 1.0, target: 5.0, limit: 5.0}
      smoothness: {weight: 1.0}
    topics:
      odometry: odometry/filtered_odom
      steering: ros_talon/current_position
      image: multisense/left/image_rect_color
      maps: local_maps
      costmap: local_costmap
      waypoints: waypoints
      intervention: mux/intervention
      cmd: cmd
