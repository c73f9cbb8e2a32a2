# Add to params/figure8.yaml for the missed-goal slow-down trial of 2026-12-25 (off by default:
# docs/results/figure8_miss_trial_2026-12-25): each miss multiplies the speed limit by 0.6,
# down to 3 m/s, until the missed goal is reached.
mppi_node:
  ros__parameters:
    miss:
      factor: 0.6
      min_speed: 3.0
