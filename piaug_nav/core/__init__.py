"""The core: dynamics, control, mapping, sim, data, training, evaluation and shared modules.

Imports no ROS package of any kind (rclpy, ``*_msgs``, builtin_interfaces, rosidl_*; rosbags
is fine): tested without ROS (``pytest -m "not ros"``) and enforced by the import-linter
contracts in setup.cfg. See docs/architecture.md.
"""
