"""The two mapping pipelines behind costmap_node and map_node, and their configs.

The configs live here (not in the nodes) so that offline tools read the same
``params/costmap_node.yaml`` and ``params/map_node.yaml`` with ``config.load_config``.

Pose sources (``pose_source``; measurements in docs/results/mapping_accuracy.md):
- ``kiss``: KISS-ICP alone, its constant-velocity model; the odom frame is ``initial_pose``.
- ``kiss_ins_prior``: KISS-ICP with the INS motion between sweeps as its prior (initial guess
  and deskew motion); the odom frame is anchored at the first INS pose (the INS frame).
- ``ins``: the INS poses themselves (no registration), sweeps deskewed with the INS twist;
  the costmap is then exactly in the INS odometry frame, the controller's frame.
The INS is the vehicle's GPS/INS odometry (``ins.topic``, fed with :meth:`add_ins`).
"""

import dataclasses
from typing import NamedTuple, Optional, Tuple, Union

import numpy as np

from piaug_nav.core.data.conventions import ConventionsConfig
from piaug_nav.core.mapping import transforms as tf
from piaug_nav.core.mapping.costmap import compute_costmap, CostmapConfig, insert
from piaug_nav.core.mapping.gridmap import GridConfig, make_grid
from piaug_nav.core.mapping.ins import InsConfig, InsSample, InsTrack
from piaug_nav.core.mapping.local_maps import LocalMapConfig, LocalMapper, LocalMaps
from piaug_nav.core.mapping.odometry import (InsOdometry, LidarOdometry, OdometryConfig,
                                             Registered, Skipped)
from piaug_nav.core.rig import CameraConfig, LidarConfig
from piaug_nav.core.validation import InputLimits

_MOUNT = tuple(float(v) for v in LidarConfig().position())
POSE_SOURCES = ('kiss', 'kiss_ins_prior', 'ins')
Odometry = Union[LidarOdometry, InsOdometry]


@dataclasses.dataclass(frozen=True)
class CostmapNodeConfig:
    """Parameters of costmap_node."""

    # kiss | kiss_ins_prior | ins (module docstring). ins: the costmap is in the INS frame, the
    # controller's, and it is the source that meets the accuracy targets on the simulator
    # (docs/results/mapping_accuracy.md); it needs the INS (without it, no costmap update).
    pose_source: str = 'ins'
    # the INS odometry's twist frame and heading offset (auto: detected online, no costmap
    # until then; docs/conventions.md); unused by pose_source kiss
    conventions: ConventionsConfig = ConventionsConfig()
    odometry: OdometryConfig = OdometryConfig()
    ins: InsConfig = InsConfig()
    grid: GridConfig = GridConfig()
    costmap: CostmapConfig = CostmapConfig()
    # Lidar origin in the vehicle frame (m), axes aligned with the vehicle (rig.py).
    lidar_mount: Tuple[float, float, float] = _MOUNT
    # Vehicle pose x, y, z (m), roll, pitch, yaw (rad, REP 103) in odom at the first sweep;
    # roll and pitch from the INS/IMU make the odom frame gravity-aligned.
    initial_pose: Tuple[float, float, float, float, float, float] = (0.0,) * 6
    odom_frame: str = 'odom'
    vehicle_frame: str = 'vehicle'
    lidar_frame: str = ''  # '' = the frame_id of the incoming clouds
    # FPV camera's optical frame (the simulator's image frame_id); its pose is rig.CameraConfig
    camera_frame: str = 'multisense/left_camera_optical_frame'
    publish_tf: bool = True  # odom -> vehicle on /tf, vehicle -> lidar, camera on /tf_static
    publish_registered_points: bool = False  # kiss/registered_points (odom frame), for map_node
    limits: InputLimits = InputLimits()  # input checks (piaug_nav.core.validation), limits.*

    def __post_init__(self) -> None:
        check_pose_source(self.pose_source)


@dataclasses.dataclass(frozen=True)
class MapNodeConfig:
    """Parameters of map_node."""

    odometry: OdometryConfig = OdometryConfig()
    local_maps: LocalMapConfig = LocalMapConfig()
    camera: CameraConfig = CameraConfig()  # intrinsics scaled to the received image width
    lidar_mount: Tuple[float, float, float] = _MOUNT
    initial_pose: Tuple[float, float, float, float, float, float] = (0.0,) * 6
    # true: take costmap_node's kiss/registered_points + kiss/odometry instead of running
    # KISS-ICP again on the raw lidar.
    use_registered_points: bool = False
    max_image_age: float = 0.2  # s; a sweep takes the newest FPV image at or before its end
    odom_frame: str = 'odom'
    limits: InputLimits = InputLimits()  # input checks (piaug_nav.core.validation), limits.*

    def __post_init__(self) -> None:
        if not self.max_image_age >= 0:
            raise ValueError(f'max_image_age must be >= 0 s, got {self.max_image_age}')


def check_pose_source(name: str) -> None:
    """Raise ValueError unless ``name`` is one of :data:`POSE_SOURCES`."""
    if name not in POSE_SOURCES:
        raise ValueError(f'pose_source must be one of {", ".join(POSE_SOURCES)}, got {name!r}')


def pose_from_values(values: Tuple[float, ...]) -> np.ndarray:
    """Return the 4x4 pose of (x, y, z, roll, pitch, yaw), R = Rz(yaw) Ry(pitch) Rx(roll)."""
    x, y, z, roll, pitch, yaw = (float(v) for v in values)
    cp, sp, cr, sr = np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return tf.make_pose(tf.rot_z(yaw) @ ry @ rx, (x, y, z))


def make_odometry(config: OdometryConfig, mount: Tuple[float, float, float],
                  initial_pose: Tuple[float, ...], pose_source: str = 'kiss',
                  ins: Optional[InsTrack] = None) -> Odometry:
    """Return the odometry of a pose source for a lidar at ``mount`` (module docstring)."""
    mount_pose = tf.make_pose(translation=mount)
    if pose_source == 'ins':
        return InsOdometry(config, mount_pose, ins)
    return LidarOdometry(config, mount_pose, pose_from_values(initial_pose),
                         ins if pose_source == 'kiss_ins_prior' else None)


def near_points(registered: Registered, max_range: float) -> np.ndarray:
    """Return the registered points within ``max_range`` m of the lidar (0 = all)."""
    if max_range <= 0:
        return registered.points
    offset = registered.points - registered.sensor_pose[:3, 3]
    return registered.points[np.einsum('ij,ij->i', offset, offset) <= max_range ** 2]


class Costmap(NamedTuple):
    """A costmap in the odom frame: cells (H, W) int8, row = y, column = x."""

    cells: np.ndarray
    origin: np.ndarray  # (2,) x, y of the corner of cell (0, 0)
    resolution: float
    stamp: float


class CostmapPipeline:
    """KISS-ICP odometry -> rolling height grid -> lethal-height costmap, one sweep at a time."""

    def __init__(self, config: CostmapNodeConfig = CostmapNodeConfig()) -> None:
        self.config = config
        self.ins = InsTrack(config.ins) if config.pose_source != 'kiss' else None
        self.odometry = make_odometry(config.odometry, config.lidar_mount, config.initial_pose,
                                      config.pose_source, self.ins)
        self.grid = make_grid(config.grid)

    def add_ins(self, sample: InsSample) -> str:
        """Add an INS sample (vehicle frame); return '' or why it was rejected."""
        return self.ins.add(sample) if self.ins is not None else ''

    def update_grid(self, registered: Registered) -> None:
        """Roll the grid to the vehicle and add the registered points."""
        pose, cfg = registered.vehicle_pose, self.config.costmap
        if self.config.grid.memory > 0:
            self.grid.tick(registered.stamp)
        self.grid.recentre(pose[0, 3], pose[1, 3])
        insert(self.grid, near_points(registered, cfg.max_point_range), None, cfg.ground_window,
               cfg.overhang_height)

    def costmap(self, stamp: float) -> Costmap:
        """Return the costmap of the grid as it is now."""
        stats = self.grid.stats()
        return Costmap(compute_costmap(stats, self.config.costmap), stats.origin,
                       stats.resolution, stamp)

    def process(self, points: np.ndarray, times: Optional[np.ndarray],
                stamp: float) -> Union[Tuple[Registered, Costmap], Skipped]:
        """Register a sweep, add it to the grid and return (registration, costmap)."""
        registered = self.odometry.register(points, times, stamp)
        if isinstance(registered, Skipped):
            return registered
        self.update_grid(registered)
        return registered, self.costmap(registered.stamp)


class MapPipeline:
    """Registered sweeps (own KISS-ICP or given) + FPV images -> local maps."""

    def __init__(self, config: MapNodeConfig = MapNodeConfig()) -> None:
        self.config = config
        self.odometry = make_odometry(config.odometry, config.lidar_mount, config.initial_pose)
        self.mapper = LocalMapper(config.local_maps, config.camera)

    def add(self, points_odom: np.ndarray, vehicle_pose: np.ndarray, stamp: float,
            image: Optional[np.ndarray] = None) -> LocalMaps:
        """Add a registered sweep (coloured by ``image``) and return the local maps."""
        self.mapper.update(points_odom, vehicle_pose, image, stamp)
        return self.mapper.extract(vehicle_pose, stamp)

    def process(self, points: np.ndarray, times: Optional[np.ndarray], stamp: float,
                image: Optional[np.ndarray] = None) -> Union[LocalMaps, Skipped]:
        """Register a raw sweep with the pipeline's own odometry, then :meth:`add` it."""
        registered = self.odometry.register(points, times, stamp)
        if isinstance(registered, Skipped):
            return registered
        return self.add(registered.points, registered.vehicle_pose, registered.stamp, image)
