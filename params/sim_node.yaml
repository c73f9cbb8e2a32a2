# sim_node: what the node needs beyond the simulator's parameters (params/sim.yaml, which
# holds SimConfig for the same node). Defaults live in piaug_nav/core/sim/lockstep.py
# (SimNodeConfig). Start it with both files:
#   sim_node --ros-args --params-file params/sim.yaml --params-file params/sim_node.yaml
sim_node:
  ros__parameters:
    mode: lockstep              # lockstep (clock waits for the graph) | realtime
    controller_rate: 10.0       # Hz; lockstep waits for the controller's status at these ticks
    controller_timeout: 10.0    # s (wall) safety timeout for one controller answer
    startup_timeout: 180.0      # s (wall) for the first status (lockstep), a /clock subscriber (realtime)
    discovery_timeout: 20.0     # s (wall) for every node's matched endpoints to equal the graph (lockstep)
    barriers: ['local_costmap:nav_msgs/msg/OccupancyGrid', 'local_maps:piaug_msgs/msg/LocalMaps']
    barrier_timeout: 3.0        # s (wall) for a barrier topic to answer a sweep (10x the first)
    cmd_grace: 1.0              # s (wall) for the /cmd that a status announces
    absent_after: 3             # missed waits in a row: not waited for until it publishes again
    cmd_timeout: 1.0            # s (sim) without /cmd: throttle 0 (drive-by-wire watchdog)
    command_topic: cmd
    status_topic: mppi/status
    start_pose: [0.0, 0.0, 0.0]  # x, y, yaw
    duration: 0.0               # s (sim); 0 = until stopped
    stop_when_done: false       # stop done_hold s after the controller reports DONE
    done_hold: 3.0
    stop_on_collision: false
    truth_file: ''              # ground truth of every integration tick (npz) at exit
    publish_ground_truth: true  # ~/ground_truth (nav_msgs/Odometry) every step
    truth_frame: vehicle_truth  # and on /tf as odom -> truth_frame (needs tf2_msgs)
    republish_clock: 0.2        # s (wall) between /clock repeats while waiting
    poll_period: 0.05           # s (wall) between lockstep polls for timeouts (messages advance it at once)
    odometry_outage: [0.0, 0.0]  # s (sim) window without odometry (fault injection); [0, 0] none
