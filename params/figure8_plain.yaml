# Add to params/figure8.yaml for the controller before issue 15's defaults: straight-distance
# cost-to-go, no turn primitives, no stall or missed-goal watchdog (comparisons only).
mppi_node:
  ros__parameters:
    mppi:
      primitives: false
    costs:
      waypoints:
        turning_radius: 0.0
    stall:
      enabled: false
    miss:
      enabled: false
