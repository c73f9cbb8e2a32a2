# reach_fraction 1 is the default again (costs.waypoints.reach_fraction, piaug_nav/core/control/
# config.py); this file stays so that the 2026-12-23 command in docs/results/figure8.md
# reproduces. It was the comparison to the margin then under test (params/figure8_margin.yaml):
# plans count a waypoint reached at its whole goal radius, as the mission does.
mppi_node:
  ros__parameters:
    costs:
      waypoints:
        reach_fraction: 1.0
