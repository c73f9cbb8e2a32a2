waypoint_publisher:
  ros__parameters:
    waypoint_file: params/waypoints/example.yaml
    republish_period: 0.0
