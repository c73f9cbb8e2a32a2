# bag_replay_node: a ROS 1 (TartanDrive) or ROS 2 bag onto ROS 2 topics, with /clock.
# Defaults live in piaug_nav/core/replay/bag.py (ReplayConfig).
bag_replay_node:
  ros__parameters:
    bag: ''                     # ROS 1 .bag file or ROS 2 bag directory (required)
    rate: 1.0                   # playback speed factor
    start_offset: 0.0           # s after the first message
    duration: 0.0               # s of bag time; 0 = to the end
    loop: false
    include: ['']               # topics to play; [''] = all
    exclude: ['']
    remap: ['/cmd:=/recorded/cmd']  # the recorded command never shares the controller's /cmd
    clock: true                 # publish /clock for use_sim_time
    clock_period: 0.01          # s of bag time between /clock messages
    late_tolerance: 0.05        # s; later than this after its due time = late (counted)
    drop_late: false            # true: drop late messages (counted) instead of publishing
    latched: ['/tf_static', '/waypoints']
    queue_depth: 10
    stats_period: 1.0           # s between ~/stats (JSON) and the behind-schedule warning
    stats_file: ''              # JSON stats at exit; '' = none
    wait_for_subscribers: 0.0   # s to wait for a subscriber on every topic before playing
    exit_when_done: true
