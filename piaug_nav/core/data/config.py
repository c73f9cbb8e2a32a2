"""Extraction parameters (node ``extract`` of ``params/extract.yaml``); defaults live here.

Topic names, time alignment, the dataset conventions (``conventions.*``: twist frame, heading
offset, Talon conversion; ``auto`` = detected from the bag, ``data/conventions.py``) and the
local-map source are parameters, so the same code reads TartanDrive bags and this project's
simulator bags (docs/conventions.md).
Alignment methods (``grid.align``): ``hold`` = latest message at or before the grid time,
``lab`` = the TartanDrive converter's rule (first message after the previous grid time,
forward filled; TARTANDRIVE.md §1.4), ``interpolate`` = linear between the two neighbours
(quaternions: normalised lerp). ``max_age`` (s) is the oldest a held value may be, or the
widest gap an interpolation may bridge; older grid steps are invalid and no sequence uses them.
"""

import dataclasses

from piaug_nav.core.data.conventions import ConventionsConfig

METHODS = ('hold', 'lab', 'interpolate')
MAP_SOURCES = ('auto', 'lidar', 'topic', 'none')
REGISTRATIONS = ('odometry', 'kiss_icp')
# Why a bag's own map topics (TartanDrive /local_height_map + /local_rgb_map) are refused as
# observations: a model trained on them would see other inputs than map_node gives it.
TOPIC_MAPS_DIFFER = (
    "maps.source topic is refused: the bag's own maps differ from map_node's run-time maps "
    '(docs/conventions.md): min = max = mean = the one height layer and std = 0 instead of '
    "four statistics, heights absolute instead of relative to the vehicle origin's z, and the "
    'window as published instead of x [-2, 10] m, y [-6, 6] m yaw-aligned at 0.1875 m; use '
    "maps.source lidar (map_node's mapping core on the bag's lidar and camera)")


def _check_stream(stream, name: str) -> None:
    if stream.method not in METHODS:
        raise ValueError(f'{name}.method must be one of {", ".join(METHODS)}')
    if stream.max_age <= 0:
        raise ValueError(f'{name}.max_age must be positive')


@dataclasses.dataclass(frozen=True)
class OdometryStream:
    """nav_msgs/Odometry: the state (pose, twist)."""

    topic: str = '/odometry/filtered_odom'
    method: str = 'interpolate'
    max_age: float = 0.2  # s; TartanDrive odometry is 50 Hz (often sparser in bags)


@dataclasses.dataclass(frozen=True)
class SteeringStream:
    """std_msgs/Float32 Talon steering feedback; sparse on TartanDrive, so interpolated."""

    topic: str = '/ros_talon/current_position'
    method: str = 'interpolate'
    max_age: float = 1.0  # s; the lab extracted it at 0.16 s and interpolated


@dataclasses.dataclass(frozen=True)
class CmdStream:
    """geometry_msgs/TwistStamped /cmd: the action [throttle, steer] (zero-order hold)."""

    topic: str = '/cmd'
    method: str = 'hold'
    max_age: float = 0.5


@dataclasses.dataclass(frozen=True)
class ImageStream:
    """sensor_msgs/Image FPV (rgb8, bgr8, rgba8, bgra8 or mono8)."""

    topic: str = '/multisense/left/image_rect_color'
    method: str = 'hold'
    max_age: float = 0.3


@dataclasses.dataclass(frozen=True)
class MapsConfig:
    """Where the 7-channel local maps come from.

    ``lidar``: the mapping core of map_node (``MapPipeline``, params from
    ``map_node_params``) on the lidar and the FPV image, registered with the bag's odometry
    (``odometry``, deskewed per point) or with its own KISS-ICP (``kiss_icp``, as map_node
    does on raw sweeps). ``topic``: the bag's own maps (TartanDrive ``/local_height_map``
    grid_map_msgs/GridMap + ``/local_rgb_map`` Image) are refused (``TOPIC_MAPS_DIFFER``
    says what differs from the run-time maps). ``auto``: ``lidar``. ``none``: no maps.
    """

    source: str = 'auto'
    registration: str = 'odometry'
    lidar_topic: str = '/velodyne_1/velodyne_points'
    map_node_params: str = 'params/map_node.yaml'  # '' = MapNodeConfig defaults
    height_map_topic: str = '/local_height_map'
    rgb_map_topic: str = '/local_rgb_map'
    height_layer: str = 'height'  # used for min, max and mean when the map has no such layers
    empty_value: float = 1.0e6  # |height| at or above this is an empty cell (TartanDrive)
    flip: bool = False  # reverse rows and columns of bag maps (striest converter's [::-1, ::-1])
    method: str = 'hold'
    max_age: float = 0.3


@dataclasses.dataclass(frozen=True)
class ExtractConfig:
    """All extraction parameters."""

    dt: float = 0.1  # s, the grid
    horizon: int = 20  # T of the sequence list written with the dataset (any T can be cut)
    stride: int = 1  # grid steps between sequence starts in that list
    val_fraction: float = 0.15  # the last share of every bag's grid is the validation split
    # twist frame, heading offset (auto = detected per bag), Talon conversion; a simulator
    # bag's metadata YAML (<stem>.yaml beside it, run.heading_offset / run.twist_frame)
    # overrides them when use_sim_metadata
    conventions: ConventionsConfig = ConventionsConfig()
    use_sim_metadata: bool = True
    smooth_position: int = 0  # N of the lab's (2N + 1)-tap moving average on x, y, z; 0 = off
    reorder_window: float = 0.5  # s; images and sweeps are put in stamp order within this
    odometry: OdometryStream = OdometryStream()
    steering: SteeringStream = SteeringStream()
    cmd: CmdStream = CmdStream()
    image: ImageStream = ImageStream()
    maps: MapsConfig = MapsConfig()

    def __post_init__(self) -> None:
        if self.dt <= 0 or self.horizon < 1 or self.stride < 1:
            raise ValueError('dt must be positive, horizon and stride at least 1')
        if not 0 <= self.val_fraction < 1:
            raise ValueError('val_fraction must be in [0, 1)')
        if self.smooth_position < 0 or self.reorder_window < 0:
            raise ValueError('smooth_position and reorder_window must be >= 0')
        for name in ('odometry', 'steering', 'cmd', 'image', 'maps'):
            _check_stream(getattr(self, name), name)
        if self.maps.source not in MAP_SOURCES:
            raise ValueError(f'maps.source must be one of {", ".join(MAP_SOURCES)}')
        if self.maps.source == 'topic':
            raise ValueError(TOPIC_MAPS_DIFFER)
        if self.maps.registration not in REGISTRATIONS:
            raise ValueError(f'maps.registration must be one of {", ".join(REGISTRATIONS)}')
