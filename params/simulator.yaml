# This project's simulator's odometry conventions (piaug_nav/core/sim: the twist in the child frame,
# the child frame = the vehicle frame), for every node of a closed-loop simulator run
# (launch/sim.launch.py, piaug figure8, the faults experiment). A simulator bag's metadata
# YAML records the same (run.twist_frame, run.heading_offset), so piaug extract / replay /
# inspect take them from there. docs/conventions.md.
/**:
  ros__parameters:
    conventions:
      twist_frame: child
      heading_offset: 0.0
