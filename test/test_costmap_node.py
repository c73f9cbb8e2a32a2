"""costmap_node as a real process: sweeps (+ INS) in, costmap out; bad input logged, skipped."""

from helpers import mapping_scenes as ms
from nav_msgs.msg import OccupancyGrid, Odometry
import numpy as np
import pytest
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import PointCloud2, PointField

from piaug_nav.core.mapping import transforms as tf
from piaug_nav.ros import msgs

MOUNT = ms.pose(1.2, 0.0, 2.0)  # rig.py lidar mount; the vehicle stands at the odom origin
POST = ms.Box(6.0, 7.0, -1.0, 1.0, 1.2)  # 1.2 m tall, 6..7 m ahead
SCENE = ms.Scene(boxes=(POST,) + ms.ring_of_boxes(12, 20.0, top=2.0))
LIDAR = 'velodyne_1/velodyne_points'
INS = 'odometry/filtered_odom'
KISS = ['-p', 'pose_source:=kiss']
# The INS below is the simulator's (twist in the child frame, offset 0), and it stands still:
# nothing to detect the conventions from, so they are given (params/simulator.yaml).
SIM = ['--params-file', 'params/simulator.yaml']
HERE = ms.pose(20.0, -5.0, 1.0, 0.7)  # where the INS puts the vehicle (odom frame)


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


def _publisher(ros_client, msg_type=PointCloud2, topic=LIDAR, qos=qos_profile_sensor_data):
    pub = ros_client.node.create_publisher(msg_type, topic, qos)
    assert ros_client.spin_until(lambda: pub.get_subscription_count() > 0, 20.0)
    # The node may match this publisher a moment after we see its subscription; a best-effort
    # message sent before that is lost.
    ros_client.spin_for(0.5)
    return pub


def ins_message(stamp: float, pose: np.ndarray = HERE) -> Odometry:
    position, quaternion = tf.pose_to_arrays(pose)
    return msgs.numpy_to_odometry(msgs.OdometryData(stamp, position, quaternion, np.zeros(3),
                                                    np.zeros(3), 'odom', 'vehicle'))


def _feed_ins(ros_client, pub, stamp: float) -> None:
    """Publish a standing vehicle's INS at 50 Hz around a sweep starting at ``stamp``."""
    for t in np.arange(stamp - 0.1, stamp + 0.13, 0.02):
        pub.publish(ins_message(t))
    ros_client.spin_for(0.3)


def _feed(ros_client, pub, received, stamp, node=None):
    before = len(received)
    pub.publish(sweep_message(stamp))
    assert ros_client.spin_until(lambda: len(received) > before, 20.0), \
        node.output() if node else 'no costmap'
    return received[-1]


def test_costmap_matches_the_scene(launch, ros_client):
    node = launch('costmap_node', 'costmap_node', params='params/costmap_node.yaml',
                  ros_args=KISS)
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
    node = launch('costmap_node', 'costmap_node', params='params/costmap_node.yaml',
                  ros_args=KISS)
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


def _cells_in_vehicle_frame(grid: msgs.GridData, vehicle: np.ndarray):
    """Return the x, y (vehicle frame) of every cell centre of an odom-frame grid."""
    rows, cols = np.mgrid[0:grid.cells.shape[0], 0:grid.cells.shape[1]]
    xy = np.stack([grid.origin_position[0] + (cols + 0.5) * grid.resolution,
                   grid.origin_position[1] + (rows + 0.5) * grid.resolution,
                   np.zeros(cols.shape)], axis=-1).reshape(-1, 3)
    local = tf.transform_points(tf.invert(vehicle), xy)
    return local[:, 0].reshape(rows.shape), local[:, 1].reshape(rows.shape)


def test_costmap_in_the_ins_frame(launch, ros_client):
    """pose_source ins (the default): the costmap and kiss/odometry sit where the INS says."""
    node = launch('costmap_node', 'costmap_node', params='params/costmap_node.yaml',
                  ros_args=SIM)
    grids = ros_client.subscribe(OccupancyGrid, 'local_costmap')
    odoms = ros_client.subscribe(Odometry, 'kiss/odometry')
    pub, ins_pub = _publisher(ros_client), _publisher(ros_client, Odometry, INS, 10)
    for k in range(2):
        _feed_ins(ros_client, ins_pub, 100.0 + 0.1 * k)
        msg = _feed(ros_client, pub, grids, 100.0 + 0.1 * k, node)
    assert ros_client.spin_until(lambda: len(odoms) >= 2, 10.0), node.output()
    odom = msgs.odometry_to_numpy(odoms[-1])
    np.testing.assert_allclose(tf.arrays_to_pose(odom.position, odom.quaternion), HERE,
                               atol=1e-6)
    grid = msgs.occupancy_grid_to_numpy(msg)
    x, y = _cells_in_vehicle_frame(grid, HERE)
    lethal = grid.cells == 100
    on_post = (x > POST.x0) & (x < POST.x1) & (y > POST.y0) & (y < POST.y1)
    assert lethal[on_post].sum() >= 8
    near_box = np.zeros_like(lethal)
    for b in SCENE.boxes:
        near_box |= (x > b.x0 - 0.4) & (x < b.x1 + 0.4) & (y > b.y0 - 0.4) & (y < b.y1 + 0.4)
    assert lethal.sum() > 20 and not (lethal & ~near_box).any()
    assert 'Traceback' not in node.output()


def test_missing_and_bad_ins_are_logged_and_survived(launch, ros_client):
    node = launch('costmap_node', 'costmap_node', params='params/costmap_node.yaml',
                  ros_args=SIM)
    grids = ros_client.subscribe(OccupancyGrid, 'local_costmap')
    pub, ins_pub = _publisher(ros_client), _publisher(ros_client, Odometry, INS, 10)
    pub.publish(sweep_message(300.0))  # no INS yet
    words = 'no INS pose for the sweep: no INS odometry received yet'
    assert ros_client.spin_until(lambda: words in node.output(), 20.0), node.output()
    nan = ins_message(299.0)
    nan.pose.pose.position.x = float('nan')
    flat = ins_message(299.0)
    flat.pose.pose.orientation.w = 0.0
    for bad, words in ((nan, 'non-finite'), (flat, 'is not a unit quaternion')):
        ins_pub.publish(bad)
        assert ros_client.spin_until(lambda: words in node.output(), 20.0), node.output()
    _feed_ins(ros_client, ins_pub, 300.0)
    ins_pub.publish(ins_message(300.0))  # older than the newest: rejected
    assert ros_client.spin_until(lambda: 'is not newer than' in node.output(), 20.0)
    pub.publish(sweep_message(300.5))  # 0.4 s after the newest INS message
    assert ros_client.spin_until(lambda: 'older than the sweep' in node.output(), 20.0)
    assert not grids and node.alive()
    _feed(ros_client, pub, grids, 300.0, node)  # this sweep's INS is there: a costmap
    assert node.alive() and 'Traceback' not in node.output()


def test_kiss_ins_prior_starts_at_the_ins_pose(launch, ros_client):
    node = launch('costmap_node', 'costmap_node', params='params/costmap_node.yaml',
                  ros_args=SIM + ['-p', 'pose_source:=kiss_ins_prior'])
    grids = ros_client.subscribe(OccupancyGrid, 'local_costmap')
    odoms = ros_client.subscribe(Odometry, 'kiss/odometry')
    pub, ins_pub = _publisher(ros_client), _publisher(ros_client, Odometry, INS, 10)
    for k in range(3):
        _feed_ins(ros_client, ins_pub, 400.0 + 0.1 * k)
        _feed(ros_client, pub, grids, 400.0 + 0.1 * k, node)
    assert ros_client.spin_until(lambda: len(odoms) >= 3, 10.0), node.output()
    odom = msgs.odometry_to_numpy(odoms[-1])
    pose = tf.arrays_to_pose(odom.position, odom.quaternion)
    np.testing.assert_allclose(pose[:3, 3], HERE[:3, 3], atol=0.02)
    assert abs(tf.yaw_of(tf.invert(HERE) @ pose)) < 0.002
    pub.publish(sweep_message(402.0))  # 1.7 s past the INS: KISS-ICP's own model
    assert ros_client.spin_until(lambda: 'constant-velocity model' in node.output(), 20.0)
    assert node.alive() and 'Traceback' not in node.output()


def test_a_sweep_that_arrives_before_its_ins_waits_for_it(launch, ros_client):
    """The cloud can come before the odometry of the same moment (lockstep, replay)."""
    node = launch('costmap_node', 'costmap_node', params='params/costmap_node.yaml',
                  ros_args=SIM)
    grids = ros_client.subscribe(OccupancyGrid, 'local_costmap')
    pub, ins_pub = _publisher(ros_client), _publisher(ros_client, Odometry, INS, 10)
    for t in np.arange(199.9, 200.0, 0.02):  # INS only up to the sweep's start
        ins_pub.publish(ins_message(t))
    ros_client.spin_for(0.3)
    pub.publish(sweep_message(200.0))  # its points run to 0.1 s after the newest INS
    ros_client.spin_for(1.0)
    assert not grids and 'older than the sweep' not in node.output()
    for t in np.arange(200.0, 200.13, 0.02):  # the INS of the sweep arrives late
        ins_pub.publish(ins_message(t))
    assert ros_client.spin_until(lambda: len(grids) == 1, 20.0), node.output()
    assert node.alive() and 'Traceback' not in node.output()


def test_a_sweep_is_placed_by_interpolation_whichever_message_comes_first(launch, ros_client):
    """A cloud ending within max_extrapolation of the newest INS waits for the INS after it.

    Its pose is interpolated, never the newest twist held, so the costmap does not depend on
    which of the two messages came first (lockstep runs repeat exactly).
    """
    node = launch('costmap_node', 'costmap_node', params='params/costmap_node.yaml',
                  ros_args=SIM + ['-p', 'ins.smoothing:=0.0'])
    poses = ros_client.subscribe(Odometry, 'kiss/odometry')
    pub, ins_pub = _publisher(ros_client), _publisher(ros_client, Odometry, INS, 10)

    def moving(t):  # 1 m/s along x with a zero reported twist: a held twist would stand still
        return ins_message(t, ms.pose(20.0 + (t - 199.9), -5.0, 1.0, 0.7))

    end = 200.0 + float(ms.static_scan(SCENE, MOUNT, azimuths=900)[1].max())
    assert 0.06 < end - 200.0 < 0.2
    stamps = np.arange(199.9, end + 0.05, 0.02)
    early = stamps < end - 0.02  # the newest INS 0.02-0.04 s before the sweep's end
    for t in stamps[early]:
        ins_pub.publish(moving(t))
    ros_client.spin_for(0.3)
    pub.publish(sweep_message(200.0))
    ros_client.spin_for(1.0)
    assert not poses, 'the sweep was placed by extrapolation instead of waiting'
    for t in stamps[~early]:
        ins_pub.publish(moving(t))
    assert ros_client.spin_until(lambda: len(poses) == 1, 20.0), node.output()
    got = poses[0].pose.pose.position
    assert got.x == pytest.approx(20.0 + (end - 199.9), abs=1e-3)
    assert (got.y, got.z) == (pytest.approx(-5.0, abs=1e-6), pytest.approx(1.0, abs=1e-6))
    assert node.alive() and 'Traceback' not in node.output()


def _private_mb(pid: int) -> float:
    """Return the process's private resident memory (RssAnon, MB)."""
    for line in open(f'/proc/{pid}/status'):
        if line.startswith('RssAnon:'):
            return int(line.split()[1]) / 1024.0
    raise AssertionError('no RssAnon')


def test_a_60_mb_cloud_is_given_back_and_the_node_goes_on(launch, ros_client):
    """Fast DDS keeps a reader's buffer at its largest sample, even one it never delivers.

    A best-effort 60 MB cloud does not fit the 32 MiB shared-memory segment: it goes out in
    UDP fragments, no callback runs for it, and the reader held about 60 MB from then on
    (private memory 58 -> 116 MB before ``LargeMessages``). The node re-creates the reader and
    still maps the sweeps sent after it.
    """
    node = launch('costmap_node', 'costmap_node', params='params/costmap_node.yaml',
                  ros_args=KISS)
    grids = ros_client.subscribe(OccupancyGrid, 'local_costmap')
    pub = _publisher(ros_client)
    _feed(ros_client, pub, grids, 300.0, node)
    ros_client.spin_for(2.0)  # let the first sweep's allocations settle
    before = _private_mb(node.popen.pid)
    n = 60_000_000 // 22  # the velodyne layout: 22 bytes per point
    xyz = np.random.default_rng(0).uniform(-50, 50, (n, 3)).astype(np.float32)
    pub.publish(msgs.arrays_to_pointcloud2(
        {'x': xyz[:, 0], 'y': xyz[:, 1], 'z': xyz[:, 2], 'time': np.zeros(n, np.float32)},
        msgs.make_header(300.1, 'velodyne_1')))
    del xyz
    assert ros_client.spin_until(lambda: 'reader re-created' in node.output(), 20.0), \
        node.output()
    ros_client.spin_for(1.5)  # the trim follows the re-creation in the same tick
    grown = _private_mb(node.popen.pid) - before
    assert grown < 20.0, (grown, node.output())  # 58 MB without the re-creation
    assert ros_client.spin_until(lambda: pub.get_subscription_count() > 0, 10.0)
    ros_client.spin_for(0.5)  # the new reader matches this publisher
    _feed(ros_client, pub, grids, 300.2, node)
    assert node.alive() and 'Traceback' not in node.output()
