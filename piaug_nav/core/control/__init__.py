"""MPPI control core (no ROS): sampling optimizer, critics, waypoint tracking, validation.

Symbols used throughout (pytorch_mppi convention, defined once):
K samples, T horizon steps, nx = 16 network-state dims, nu = 2 action dims
([throttle, steer]), N waypoints.
"""

# Prefix of MPPIStatus.reason when the stall watchdog fired (status stays OK: the controller
# drives on, with a throttle floor); monitor_node records it as the status column 'stalled'.
STALL_REASON = 'stalled'
# Prefix of MPPIStatus.reason when the missed-goal watchdog fired (status OK; with
# config.MissConfig.factor < 1 the goal is approached again with a lower speed limit);
# monitor_node records it as the status column 'missed'.
MISS_REASON = 'missed goal'
