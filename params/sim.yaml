# Simulator parameters (node sim_node). Every default, and where each value comes from, lives
# once in piaug_nav/core/sim/config.py (SimConfig); docs/simulator.md describes the model.
# sim_node's own parameters are in params/sim_node.yaml.
sim_node:
  ros__parameters:
    seed: 0                       # the world and the sensor noise; change it for another run
