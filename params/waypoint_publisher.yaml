# waypoint_publisher: a waypoint file -> latched nav_msgs/Path on `waypoints`. Defaults live in
# piaug_nav/ros/waypoint_publisher.py (WaypointPublisherConfig); README's waypoint_publisher.
waypoint_publisher:
  ros__parameters:
    # relative paths: from the current directory if the file is there, else the package share
    waypoint_file: params/waypoints/example.yaml
    republish_period: 0.0       # s between republications; 0 = once (latched)
