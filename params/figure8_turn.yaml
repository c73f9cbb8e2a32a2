# Since issue 15 these are the controller's defaults (piaug_nav/core/control/config.py); the file
# stays so the earlier commands in docs/results/figure8.md reproduce. params/figure8_plain.yaml
# turns both off (the straight-distance controller of the earlier runs).
# Add to params/figure8.yaml (`piaug figure8 --params params/figure8.yaml params/figure8_turn.yaml`):
# the controller turns back for a missed goal instead of standing next to it. The cost-to-go
# from a rollout's final pose is the shortest forward path of this turning radius to the
# pursued waypoint (the simulated Viking's kinematic minimum is 2.1 m / tan(0.52) = 3.7 m),
# and constant full and half turns are among the samples (piaug_nav/core/control/config.py).
mppi_node:
  ros__parameters:
    mppi:
      primitives: true
    costs:
      waypoints:
        turning_radius: 4.0
