# Add to params/figure8.yaml for the controller before the reach margin (comparisons only):
# plans count a waypoint reached at its whole goal radius, as the mission does, so the
# cheapest ones graze the circle's edge (costs.waypoints.reach_fraction, default 0.5).
mppi_node:
  ros__parameters:
    costs:
      waypoints:
        reach_fraction: 1.0
