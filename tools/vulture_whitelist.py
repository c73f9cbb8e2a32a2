"""Names vulture reports as unused that are used (``make test`` runs vulture with this file).

Each is part of a documented layout or data record, or is read by something vulture cannot
see. Never executed: vulture only reads the names.
"""

from piaug_nav.core.control import config as control_config
from piaug_nav.core.dynamics import state
from piaug_nav.core.replay import player
from piaug_nav.core.sim import messages, vehicle
from piaug_nav.ros import entry, msgs

_ = (
    # the nodes' console scripts (setup.py entry_points)
    entry.waypoint_publisher, entry.costmap_node, entry.map_node, entry.bag_replay_node,
    entry.sim_node, entry.monitor_node, entry.recorder_node,
    # the state layouts of conventions.md, named once (indices used as literals elsewhere)
    state.KBM_DIM, state.P, state.KX, state.KY, state.KPSI, state.KV, state.KDELTA,
    vehicle.X, vehicle.Y,
    # fields of records written to reports and bags (read by name through asdict/_asdict)
    control_config.CostConfig.smoothness, player.TopicStats.total_late,
    messages.WheelRpm.front_left, messages.WheelRpm.front_right, messages.WheelRpm.rear_right,
    vehicle.Forces.slip_front, vehicle.Forces.slip_rear,
    # a ROS message field, set for the subscribers
    msgs.OccupancyGrid().info.map_load_time,
)
# called by name: pytest's hooks, module markers and autouse fixtures in test/, the launch
# files' entry point
_ = (_.pytest_ignore_collect, _.pytest_collection_modifyitems, _.pytestmark, _._handlers_back,
     _.generate_launch_description)
