# bag_replay_node: a ROS 1 (TartanDrive) or ROS 2 bag onto ROS 2 topics, with /clock.
# What a user sets for a replay; every other parameter (clock period, lateness, latched
# topics, queue depth, stats period) keeps its default, which lives once in
# piaug_nav/core/replay/bag.py (ReplayConfig) and is described in the README's bag_replay_node
# section.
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
    stats_file: ''              # JSON stats at exit; '' = none
