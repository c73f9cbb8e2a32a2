"""Bag replay without ROS: reading a bag (``bag``) and scheduling its messages (``player``)."""
