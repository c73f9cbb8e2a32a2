"""TartanDrive / ROS 2 bag replay without ROS: reading, scheduling, the replay report."""
