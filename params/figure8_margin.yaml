# Add to params/figure8.yaml (comparisons only): plans count a waypoint reached inside half of
# its goal radius instead of at its edge, a margin for the model's error at speed; the
# mission still counts the whole radius (costs.waypoints.reach_fraction, default 1). Measured
# no better than the default at the 1 m and 4 m figure-8 (docs/results/figure8.md).
mppi_node:
  ros__parameters:
    costs:
      waypoints:
        reach_fraction: 0.5
