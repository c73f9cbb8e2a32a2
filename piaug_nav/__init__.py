"""piaug_nav: PIAug dynamics models, MPPI control and mapping for an off-road ATV.

Three layers (docs/architecture.md): ``core`` (no ROS), ``ros`` (the nodes and the message
conversions) and ``tools`` (CLI, experiments, benchmarks); the contracts in setup.cfg hold them.
"""

__version__ = '0.1.0'
