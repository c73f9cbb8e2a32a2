"""Mapping core (paper IV): lidar odometry, height grid, costmap and the network's local maps.

No rclpy here (the nodes in ``piaug_nav.ros`` convert messages and call this):
- :mod:`odometry`: ``LidarOdometry.register`` (KISS-ICP, deskewed, bad sweeps skipped);
- :mod:`gridmap`: ``HeightGrid`` (rolling per-cell min / max / mean / std);
- :mod:`costmap`: ``estimate_ground`` and ``compute_costmap`` (lethal height threshold);
- :mod:`local_maps`: ``LocalMapper`` (RGB + 4 height channels, vehicle-centred window);
- :mod:`pipeline`: the two node pipelines and their config dataclasses;
- :mod:`evaluate`: accuracy against simulator ground truth (``python -m``).
"""
