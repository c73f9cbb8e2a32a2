"""The ROS edge: the rclpy nodes and every message <-> numpy conversion (``msgs``).

Each node converts, calls the core, publishes. Nodes import the core and the shared helpers
(``common``, ``params``, ``msgs``), never another node and never the tools.
"""
