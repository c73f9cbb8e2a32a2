"""rclpy nodes: the only part of piaug_nav that imports rclpy. Each converts, calls, publishes."""
