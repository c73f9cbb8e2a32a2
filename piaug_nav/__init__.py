"""piaug_nav: PIAug dynamics models, MPPI control and mapping for an off-road ATV.

The core (dynamics, training, mapping, control, sim, data) never imports rclpy;
``piaug_nav.nodes`` is the only place that does.
"""

__version__ = '0.1.0'
