# sim_node: what the node needs beyond the simulator's parameters (params/sim.yaml, the
# simulator's SimConfig for the same node). What a user sets for a run; every other parameter
# (lockstep timeouts and barriers, clock repeats, fault injection) keeps its default, which
# lives once in piaug_nav/core/sim/lockstep.py (SimNodeConfig) and is described in the README's
# sim_node section. Start it with both files:
#   sim_node --ros-args --params-file params/sim.yaml --params-file params/sim_node.yaml
sim_node:
  ros__parameters:
    mode: lockstep              # lockstep (clock waits for the graph) | realtime
    controller_rate: 10.0       # Hz; lockstep waits for the controller's status at these ticks
    command_topic: cmd
    status_topic: mppi/status
    start_pose: [0.0, 0.0, 0.0]  # x, y, yaw
    duration: 0.0               # s (sim); 0 = until stopped
    stop_when_done: false       # stop done_hold s after the controller reports DONE
    truth_file: ''              # ground truth of every integration tick (npz) at exit
