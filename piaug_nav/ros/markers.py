"""Viewer topics (RViz, Foxglove), published only while someone subscribes.

- ``PlanMarkers`` (mppi_node): visualization_msgs/MarkerArray on ``mppi/markers``: namespace
  ``plan`` (the chosen plan, blue), ``rollouts`` (the ``VizConfig.rollouts`` lowest-cost
  sampled rollouts, green = cheapest .. red = dearest of them), ``waypoints`` (every
  waypoint as a sphere, reached ones grey, the pursued one yellow) and ``goal_circles`` (each
  waypoint's goal circle; the pursued one thicker and yellow). Every array starts with a
  DELETEALL so nothing stale stays in the viewer. Rollouts are kept by MPPI only while the
  topic has a subscriber (``before_step``), so an unwatched controller does no extra work.
- ``LocalMapGrids`` (map_node): each height layer of the local maps as a nav_msgs/OccupancyGrid
  on ``local_maps/<min|max|mean|std>`` (``VizConfig`` ranges mapped to 0..100, unobserved -1)
  and their colour as sensor_msgs/Image on ``local_maps/rgb``.
"""

from typing import Optional

from geometry_msgs.msg import Point
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from piaug_nav.core import viz
from piaug_nav.core.viz import VizConfig
from piaug_nav.ros import msgs

QOS = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
PLAN_COLOUR = (0.1, 0.4, 1.0, 1.0)
ACTIVE_COLOUR = (1.0, 0.85, 0.0, 1.0)
WAYPOINT_COLOUR = (0.2, 0.8, 1.0, 0.9)
REACHED_COLOUR = (0.5, 0.5, 0.5, 0.6)


def _rgba(c) -> ColorRGBA:
    return ColorRGBA(r=float(c[0]), g=float(c[1]), b=float(c[2]), a=float(c[3]))


def _points(xyz) -> list:
    return [Point(x=float(p[0]), y=float(p[1]), z=float(p[2]) if len(p) > 2 else 0.0)
            for p in xyz]


def _marker(header: Header, ns: str, ident: int, kind: int, width: float, colour) -> Marker:
    m = Marker(header=header, ns=ns, id=ident, type=kind, action=Marker.ADD)
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = float(width)
    m.color = _rgba(colour)
    return m


def plan_markers(header: Header, plan_xyz, samples_xyz=None, sample_costs=None,
                 waypoints=None, radii=None, active: int = -1,
                 cfg: VizConfig = VizConfig()) -> MarkerArray:
    """Return the MarkerArray of a plan (T, 3), rollouts (n, T, 3) + costs, waypoints (M, 2+)."""
    out = MarkerArray(markers=[Marker(header=header, action=Marker.DELETEALL)])
    if plan_xyz is not None and len(plan_xyz):
        m = _marker(header, 'plan', 0, Marker.LINE_STRIP, 2 * cfg.line_width, PLAN_COLOUR)
        m.points = _points(plan_xyz)
        out.markers.append(m)
    if samples_xyz is not None and len(samples_xyz):
        colours = viz.cost_colours(sample_costs)
        for i, (states, colour) in enumerate(zip(samples_xyz, colours)):
            m = _marker(header, 'rollouts', i, Marker.LINE_STRIP, cfg.line_width / 2, colour)
            m.points = _points(states)
            out.markers.append(m)
    if waypoints is not None and len(waypoints):
        spheres = _marker(header, 'waypoints', 0, Marker.SPHERE_LIST, 0.6, WAYPOINT_COLOUR)
        spheres.points = _points(waypoints)
        spheres.colors = [_rgba(ACTIVE_COLOUR if i == active else
                                REACHED_COLOUR if i < active or active < 0 else
                                WAYPOINT_COLOUR) for i in range(len(waypoints))]
        out.markers.append(spheres)
        for i, (xy, r) in enumerate(zip(waypoints, radii)):
            is_active = i == active
            m = _marker(header, 'goal_circles', i, Marker.LINE_STRIP,
                        cfg.line_width * (3 if is_active else 1),
                        ACTIVE_COLOUR if is_active else
                        REACHED_COLOUR if i < active or active < 0 else WAYPOINT_COLOUR)
            m.points = _points(viz.circle(xy, float(r), cfg.circle_points))
            out.markers.append(m)
    return out


class PlanMarkers:
    """mppi_node's ``mppi/markers``; call ``before_step`` then ``publish`` every control tick."""

    def __init__(self, node: Node, controller, cfg: VizConfig = VizConfig(),
                 topic: str = 'mppi/markers') -> None:
        self.controller, self.cfg = controller, cfg
        self.pub = node.create_publisher(MarkerArray, topic, QOS)
        self.base_samples = controller.mppi.keep_samples  # what the node asked for itself
        self.watched = False

    def before_step(self) -> None:
        """Keep the rollouts for the markers only while the topic has a subscriber."""
        self.watched = self.pub.get_subscription_count() > 0
        self.controller.mppi.keep_samples = (max(self.base_samples, self.cfg.rollouts)
                                             if self.watched else self.base_samples)

    def publish(self, decision, header: Header) -> None:
        """Publish the markers of this step's decision (nothing when unwatched)."""
        if not self.watched:
            return
        from piaug_nav.core.dynamics.state import state_to_pose
        plan = decision.plan
        plan_xyz = samples = costs = None
        if plan is not None:
            plan_xyz = state_to_pose(plan.states)[0].numpy()
            if plan.samples is not None:
                n = self.cfg.rollouts
                samples = state_to_pose(plan.samples[:n])[0].numpy()
                costs = (plan.sample_costs[:n].numpy() if plan.sample_costs is not None
                         else [0.0] * len(samples))
        mission = self.controller.mission
        wps = radii = None
        active = -1
        if mission is not None:
            wps, radii = mission.positions, mission.radius
            active = mission.index if not mission.done else -1
        self.pub.publish(plan_markers(header, plan_xyz, samples, costs, wps, radii, active,
                                      self.cfg))


class LocalMapGrids:
    """map_node's viewer topics of its local maps (only while subscribed)."""

    def __init__(self, node: Node, cfg: VizConfig = VizConfig(),
                 prefix: str = 'local_maps') -> None:
        from nav_msgs.msg import OccupancyGrid
        from sensor_msgs.msg import Image
        self.cfg = cfg
        self.layers = {name: node.create_publisher(OccupancyGrid, f'{prefix}/{name}', QOS)
                       for name in viz.LAYERS}
        self.rgb = node.create_publisher(Image, f'{prefix}/rgb', QOS)

    def publish(self, maps, frame_id: str, pose: Optional[tuple] = None) -> None:
        """Publish core local maps ``maps`` (piaug_nav.core.mapping.local_maps.LocalMaps)."""
        watched = {n: p for n, p in self.layers.items() if p.get_subscription_count() > 0}
        if not watched and self.rgb.get_subscription_count() == 0:
            return
        from piaug_nav.core.mapping import transforms as tf
        position, quaternion = pose or tf.pose_to_arrays(maps.origin_pose)
        for name, pub in watched.items():
            i = viz.LAYERS.index(name)
            cells = viz.height_cells(maps.heights[i], maps.valid,
                                     self.cfg.std_range if name == 'std'
                                     else self.cfg.height_range)
            pub.publish(msgs.numpy_to_occupancy_grid(msgs.GridData(
                cells, maps.resolution, position, quaternion, frame_id, maps.stamp)))
        if self.rgb.get_subscription_count() > 0:
            self.rgb.publish(msgs.numpy_to_image(maps.rgb, 'rgb8',
                                                 msgs.make_header(maps.stamp, frame_id)))
