"""MPPI control core (no ROS): sampling optimizer, critics, waypoint tracking, validation.

Symbols used throughout (pytorch_mppi convention, defined once):
K samples, T horizon steps, nx = 16 network-state dims, nu = 2 action dims
([throttle, steer]), N waypoints.
"""
