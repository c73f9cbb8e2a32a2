"""costmap_node as a real process: sweeps in, costmap out; bad clouds logged and skipped."""

from helpers import mapping_scenes as ms
from nav_msgs.msg import OccupancyGrid, Odometry
import numpy as np
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import PointCloud2, PointField

from piaug_nav import msgs

MOUNT = ms.pose(1.2, 0.0, 2.0)  # rig.py lidar mount; the vehicle stands at the odom origin
POST = ms.Box(6.0, 7.0, -1.0, 1.0, 1.2)  # 1.2 m tall, 6..7 m ahead
SCENE = ms.Scene(boxes=(POST,) + ms.ring_of_boxes(12, 20.0, top=2.0))
LIDAR = 'velodyne_1/velodyne_points'


def sweep_message(stamp: float, scene: ms.Scene = SCENE) -> PointCloud2:
    points, times = ms.static_scan(scene, MOUNT, azimuths=900)
    return msgs.arrays_to_pointcloud2(
        {'x': points[:, 0], 'y': points[:, 1], 'z': points[:, 2], 'time': times},
        msgs.make_header(stamp, 'velodyne_1'))


def bad_clouds():
    """Yield (name, cloud, words expected in the log)."""
    yield 'empty', msgs.arrays_to_pointcloud2({'x': np.zeros(0)}), 'only 0 of 0 points'
    nan = np.full(2000, np.nan, np.float32)
    yield 'nan', msgs.arrays_to_pointcloud2({'x': nan, 'y': nan, 'z': nan}), \
        'only 0 of 2000 points'
    xy = msgs.arrays_to_pointcloud2({'x': np.ones(100), 'y': np.ones(100)},
                                    layout=(('x', np.float32), ('y', np.float32)))
    yield 'missing z', xy, "no field 'z'"
    short = sweep_message(1.0)
    short.point_step = 8  # z at offset 8 no longer fits
    yield 'point step', short, 'does not fit point_step'
    odd = sweep_message(1.0)
    odd.fields = [PointField(name='x', offset=0, datatype=77, count=1)] + list(odd.fields[1:])
    yield 'datatype', odd, 'unknown datatype'


def _publisher(ros_client):
    pub = ros_client.node.create_publisher(PointCloud2, LIDAR, qos_profile_sensor_data)
    assert ros_client.spin_until(lambda: pub.get_subscription_count() > 0, 20.0)
    return pub


def _cell(grid: msgs.GridData, x: float, y: float) -> int:
    j = int(np.floor((x - grid.origin_position[0]) / grid.resolution))
    i = int(np.floor((y - grid.origin_position[1]) / grid.resolution))
    return int(grid.cells[i, j])


def _feed(ros_client, pub, received, stamp):
    before = len(received)
    pub.publish(sweep_message(stamp))
    assert ros_client.spin_until(lambda: len(received) > before, 20.0)
    return received[-1]


def test_costmap_matches_the_scene(launch, ros_client):
    node = launch('costmap_node', 'costmap_node', params='params/costmap_node.yaml')
    grids = ros_client.subscribe(OccupancyGrid, 'local_costmap')
    odoms = ros_client.subscribe(Odometry, 'kiss/odometry')
    pub = _publisher(ros_client)
    for k in range(3):
        msg = _feed(ros_client, pub, grids, 100.0 + 0.1 * k)
    assert ros_client.spin_until(lambda: len(odoms) >= 3, 10.0), node.output()
    grid = msgs.occupancy_grid_to_numpy(msg)
    assert grid.frame_id == 'odom' and grid.cells.shape == (240, 240)
    assert grid.resolution == 0.25
    odom = msgs.odometry_to_numpy(odoms[-1])
    assert odom.child_frame_id == 'vehicle'
    np.testing.assert_allclose(odom.position, 0.0, atol=0.02)  # standing still at the origin
    cells = grid.cells
    rows, cols = np.mgrid[0:240, 0:240]
    x = grid.origin_position[0] + (cols + 0.5) * 0.25
    y = grid.origin_position[1] + (rows + 0.5) * 0.25

    def near(b, margin):
        return (x > b.x0 - margin) & (x < b.x1 + margin) & (y > b.y0 - margin) & \
            (y < b.y1 + margin)

    near_box = np.zeros_like(cells, dtype=bool)
    for b in SCENE.boxes:
        near_box |= near(b, 0.3)  # a cell a box reaches into
    lethal, known = cells == 100, cells >= 0
    assert lethal[near(POST, 0.0)].sum() >= 8  # the post's face and top rows
    assert not (lethal & ~near_box).any()  # free ground is never lethal
    free = known & ~near_box
    assert free.sum() > 2000 and (cells[free] == 0).mean() > 0.99
    assert (cells[np.hypot(x - 1.2, y) < 3.0] == -1).all()  # under the lidar: never seen
    assert 'Traceback' not in node.output()


def test_bad_clouds_are_logged_and_skipped(launch, ros_client):
    node = launch('costmap_node', 'costmap_node', params='params/costmap_node.yaml')
    grids = ros_client.subscribe(OccupancyGrid, 'local_costmap')
    pub = _publisher(ros_client)
    for name, cloud, words in bad_clouds():
        pub.publish(cloud)
        assert ros_client.spin_until(lambda: words in node.output() or not node.alive(),
                                     20.0), (name, node.output())
        assert node.alive(), node.output()
    assert not grids
    _feed(ros_client, pub, grids, 200.0)  # still working
    assert node.alive() and 'Traceback' not in node.output()
