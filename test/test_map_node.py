"""map_node as a real process: sweeps + FPV image in, local maps matching the scene out."""

from helpers import mapping_scenes as ms
from nav_msgs.msg import Odometry
import numpy as np
from piaug_msgs.msg import LocalMaps
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image, PointCloud2
from test_costmap_node import bad_clouds, MOUNT, POST, SCENE, sweep_message

from piaug_nav.core.mapping import transforms as tf
from piaug_nav.core.mapping.local_maps import LocalMapConfig
from piaug_nav.ros import msgs

WINDOW = LocalMapConfig()


def _image(stamp: float) -> Image:
    img = np.zeros((136, 256, 3), np.uint8)
    img[:, :128] = (0, 0, 200)  # bgr8: left half of the view red, right half blue
    img[:, 128:] = (100, 0, 0)
    return msgs.numpy_to_image(img, 'bgr8', msgs.make_header(stamp, 'camera'))


def _publishers(ros_client, topics):
    pubs = [ros_client.node.create_publisher(tp, name, qos) for tp, name, qos in topics]
    assert ros_client.spin_until(lambda: all(p.get_subscription_count() > 0 for p in pubs), 20)
    # The node may match these publishers a moment after we see its subscriptions; a
    # best-effort message sent before that is lost (as in test_costmap_node._publisher).
    ros_client.spin_for(0.5)
    return pubs


def _window_xy():
    rows, cols = np.mgrid[0:64, 0:64]
    return WINDOW.x_min + (cols + 0.5) * WINDOW.resolution, \
        WINDOW.y_min + (rows + 0.5) * WINDOW.resolution


def _check_maps(msg: LocalMaps, coloured: bool = True) -> None:
    maps = msgs.local_maps_to_numpy(msg)
    assert maps.frame_id == 'odom' and maps.valid.shape == (64, 64)
    np.testing.assert_allclose(maps.origin_position, [-2.0, -6.0, 0.0], atol=0.02)
    x, y = _window_xy()
    valid = maps.valid == 1
    post = valid & (x > POST.x0 + 0.1) & (x < POST.x1 - 0.1) & (y > POST.y0 + 0.1) & \
        (y < POST.y1 - 0.1)
    ground = valid & ((x < POST.x0 - 0.3) | (np.abs(y) > 1.3))
    assert post.sum() >= 4 and ground.sum() > 300
    high = maps.heights[1]
    np.testing.assert_allclose(high[post], POST.top, atol=0.03)  # the post's top: 1.2 m
    assert np.abs(maps.heights[2][ground]).max() < 0.03  # flat ground at the vehicle's z
    assert (maps.heights[:, ~valid] == 0).all() and (maps.rgb[~valid] == 0).all()
    if coloured:
        ahead = ground & (x > 5.0) & (x < 9.0)
        left, right = ahead & (y > 0.5) & (y < 2.0), ahead & (y < -0.5) & (y > -2.0)
        # A sweep that came before any image is not coloured: its cells may stay black.
        coloured = maps.rgb.any(axis=-1)
        left, right = left & coloured, right & coloured
        assert left.sum() > 10 and right.sum() > 10
        assert (maps.rgb[left] == [200, 0, 0]).all() and (maps.rgb[right] == [0, 0, 100]).all()


def _raw_node(launch, ros_client):
    """Start map_node on raw sweeps; return it, its maps and the cloud and image publishers."""
    node = launch('map_node', 'map_node', params='params/map_node.yaml')
    got = ros_client.subscribe(LocalMaps, 'local_maps')
    cloud_pub, image_pub = _publishers(ros_client, [
        (PointCloud2, 'velodyne_1/velodyne_points', qos_profile_sensor_data),
        (Image, 'multisense/left/image_rect_color', qos_profile_sensor_data)])
    return node, got, cloud_pub, image_pub


def test_local_maps_from_raw_sweeps_and_image(launch, ros_client):
    node, got, cloud_pub, image_pub = _raw_node(launch, ros_client)
    for k in range(3):
        stamp = 50.0 + 0.1 * k
        image_pub.publish(_image(stamp + 0.1))
        ros_client.spin_for(0.1)
        cloud_pub.publish(sweep_message(stamp))
        assert ros_client.spin_until(lambda: len(got) > k, 20.0), node.output()
    _check_maps(got[-1])
    assert got[-1].header.stamp.sec == 50  # stamp + max(times): end of the 3rd sweep, 50.3 s
    for name, cloud, words in bad_clouds():
        cloud_pub.publish(cloud)
        assert ros_client.spin_until(lambda: words in node.output() or not node.alive(),
                                     20.0), (name, node.output())
    image_pub.publish(msgs.numpy_to_image(np.zeros((4, 4), np.uint16), 'mono16'))
    assert ros_client.spin_until(lambda: 'skipped an image' in node.output(), 20.0)
    before = len(got)
    cloud_pub.publish(sweep_message(60.0))  # far from any image: maps, but not coloured
    assert ros_client.spin_until(lambda: len(got) > before, 20.0), node.output()
    assert 'no FPV image within' in node.output() and node.alive()
    _check_maps(got[-1])
    assert 'Traceback' not in node.output()


def test_a_sweep_is_coloured_by_the_newest_image_before_its_end(launch, ros_client):
    """Not by a newer image that came first: the extract's choice, and the same every run."""
    node, got, cloud_pub, image_pub = _raw_node(launch, ros_client)
    green = msgs.numpy_to_image(np.full((136, 256, 3), (0, 150, 0), np.uint8), 'bgr8',
                                msgs.make_header(90.1, 'camera'))
    for image in (_image(89.95), _image(90.0), green):  # the sweep ends at 90.0999
        image_pub.publish(image)
        ros_client.spin_for(0.1)
    cloud_pub.publish(sweep_message(90.0))
    assert ros_client.spin_until(lambda: got, 20.0), node.output()
    _check_maps(got[-1])  # red and blue: the image of 90.0, not the green one of 90.1
    assert not (msgs.local_maps_to_numpy(got[-1]).rgb == [0, 150, 0]).all(axis=-1).any()
    assert 'Traceback' not in node.output()


def test_local_maps_from_registered_points(launch, ros_client):
    node = launch('map_node', 'map_node', params='params/map_node.yaml',
                  ros_args=['-p', 'use_registered_points:=true', '-p', 'camera.scale:=0.5'])
    got = ros_client.subscribe(LocalMaps, 'local_maps')
    cloud_pub, odom_pub = _publishers(ros_client, [
        (PointCloud2, 'kiss/registered_points', qos_profile_sensor_data),
        (Odometry, 'kiss/odometry', 10)])
    points, _ = ms.static_scan(SCENE, MOUNT, azimuths=900)
    world = ms.sensor_to_world(points.astype(float), MOUNT).astype(np.float32)
    far = np.linalg.norm(points, axis=1) > 2.5
    header = msgs.make_header(70.0, 'odom')
    position, quaternion = tf.pose_to_arrays(np.eye(4))
    odom_pub.publish(msgs.numpy_to_odometry(msgs.OdometryData(
        70.0, position, quaternion, np.zeros(3), np.zeros(3), 'odom', 'vehicle')))
    columns = {'x': world[far, 0], 'y': world[far, 1], 'z': world[far, 2]}
    # the same points in another frame are not mapped as if they were in odom
    cloud_pub.publish(msgs.arrays_to_pointcloud2(columns, msgs.make_header(70.0, 'velodyne_1'),
                                                 layout=msgs.VELODYNE_FIELDS[:3]))
    assert ros_client.spin_until(
        lambda: "not odom_frame: 'velodyne_1', odom_frame is 'odom'" in node.output(), 20.0), \
        node.output()
    assert not got
    cloud_pub.publish(msgs.arrays_to_pointcloud2(columns, header,
                                                 layout=msgs.VELODYNE_FIELDS[:3]))
    assert ros_client.spin_until(lambda: got, 20.0), node.output()
    _check_maps(got[-1], coloured=False)
    assert msgs.stamp_to_sec(got[-1].header.stamp) == 70.0
    # a parameter with no effect here is said, once (the maps are those of any scale)
    assert node.output().count('camera.scale 0.5 ignored') == 1, node.output()


def test_a_stream_of_large_images_keeps_its_reader_and_a_pause_gives_it_back(launch,
                                                                             ros_client):
    """11 MB images at 5 Hz (a 12 MP camera) keep their reader; a pause gives it back.

    Re-creating the reader while they flow would only lose messages (the next one allocates
    the same buffer); once they stop, it is re-created (``core.memory.LargeMessagePolicy``).
    """
    node = launch('map_node', 'map_node', params='params/map_node.yaml')
    image_pub, = _publishers(ros_client, [
        (Image, 'multisense/left/image_rect_color', qos_profile_sensor_data)])
    big = msgs.numpy_to_image(np.full((1500, 2500, 3), 90, np.uint8), 'bgr8',
                              msgs.make_header(80.0, 'camera'))
    for _ in range(20):  # 4 s: three or four of the node's 1 Hz memory ticks
        image_pub.publish(big)
        ros_client.spin_for(0.2)
        assert 'reader re-created' not in node.output(), node.output()
    assert ros_client.spin_until(lambda: 'reader re-created' in node.output(), 5.0), \
        node.output()
    assert 'a 11 MB message, none since' in node.output(), node.output()
    assert node.alive() and 'Traceback' not in node.output()
