# TartanDrive's dataset conventions, taken by every node and tool after its own params file:
#   ros2 launch piaug_nav replay.launch.py bag:=run.bag      (launch files pass it)
#   piaug replay run.bag                                     (it passes it; a simulator bag's
#                                                             metadata sets its own instead)
#   piaug extract td/*.bag --out ds --params params/extract.yaml params/tartandrive.yaml
#   piaug inspect run.bag                                    (reads the topics from here)
# Twist frame and heading offset are `auto`: detected from the data (docs/conventions.md) and
# logged with their residuals; an undecidable bag is refused (extract) or waited on (nodes).
# Nobody could say for certain which frame /odometry/filtered_odom's twist is in, hence auto;
# the heading offset is expected to come out +pi/2 (vehicle heading = odometry yaw + pi/2,
# TARTANDRIVE.md §1.5). Give numbers here only for data that cannot decide them.
/**:
  ros__parameters:
    conventions:
      twist_frame: auto           # auto | child | world
      heading_offset: auto        # auto | rad
      talon_to_delta: -0.001261683796622407  # rad per Talon unit: (30/415) * (-pi/180)
# The dataset's topics, in each consumer's own names.
extract:
  ros__parameters:
    odometry: {topic: /odometry/filtered_odom}
    steering: {topic: /ros_talon/current_position}
    cmd: {topic: /cmd}
    image: {topic: /multisense/left/image_rect_color}
    maps:
      lidar_topic: /velodyne_1/velodyne_points
      height_map_topic: /local_height_map
      rgb_map_topic: /local_rgb_map
mppi_node:
  ros__parameters:
    topics:
      odometry: odometry/filtered_odom
      steering: ros_talon/current_position
      image: multisense/left/image_rect_color
costmap_node:
  ros__parameters:
    ins: {topic: odometry/filtered_odom}
