"""Bags to training sequences: reading, the dt grid, local maps, storage and Table I groups.

``extract`` turns ROS 1 / ROS 2 bags into a dataset directory; ``dataset`` opens one
(memory-mapped) and cuts sequences {X_k, U_k, Y_k, O_k} of any horizon; ``groups`` holds the
paper's Table I thresholds. Nothing here imports rclpy.
"""
