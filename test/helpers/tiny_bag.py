"""Write tiny TartanDrive-format bags with hand-made, known signals (rosbags, no ROS runtime).

Time t is in seconds after ``START`` (a multiple of 0.1 s). Signals, with deliberate stamp
offsets so that alignment matters:
- odometry 50 Hz at t = 0.02 j + 0.005: p = (2 t, 0.5 t, 0.3), yaw = 0.1 t, level; twist in
  the child frame linear (2, 0.1, 0), angular (0, 0, 0.1);
- steering feedback 10 Hz at t = 0.1 j + 0.037 (Float32, no header): -100 + 20 t Talon units;
- /cmd 20 Hz at t = 0.05 j: throttle 0.01 j, steer -0.5;
- FPV 10 Hz at t = 0.1 j + 0.02: 32 x 24 rgb8 filled with (j, 2 j, 3 j);
- lidar 10 Hz at t = 0.1 j: flat ground at odom z = GROUND_Z around the vehicle, seen from
  the lidar mount;
- /wheel_rpm (the custom racepak type, declared in the bag) and /extra (unused) 10 Hz.
"""

import math
import pathlib

import numpy as np
from rosbags.typesys import get_types_from_msg, get_typestore, Stores

START_NS = 1_700_000_000 * 10 ** 9
GROUND_Z = 0.5
MOUNT = (1.2, 0.0, 2.0)  # params/map_node.yaml lidar_mount
WHEEL = 'racepak/msg/rp_wheel_encoders'
WHEEL_DEF = 'float32 front_left\nfloat32 front_right\nfloat32 rear_left\nfloat32 rear_right\n'


def position(t):
    """Return the odometry position at t (s)."""
    return np.array([2.0 * t, 0.5 * t, 0.3])


def yaw(t):
    """Return the odometry yaw at t (s)."""
    return 0.1 * t


def talon(t):
    """Return the steering feedback (Talon units) at t (s)."""
    return -100.0 + 20.0 * t


def _store(fmt):
    store = get_typestore(Stores.ROS1_NOETIC if fmt == 'ros1' else Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(WHEEL_DEF, WHEEL))
    return store


class _Messages:
    def __init__(self, store, ros1):
        self.t, self.ros1 = store.types, ros1

    def header(self, ns, frame=''):
        stamp = self.t['builtin_interfaces/msg/Time'](sec=ns // 10 ** 9, nanosec=ns % 10 ** 9)
        if self.ros1:
            return self.t['std_msgs/msg/Header'](seq=0, stamp=stamp, frame_id=frame)
        return self.t['std_msgs/msg/Header'](stamp=stamp, frame_id=frame)

    def vec(self, x, y, z):
        return self.t['geometry_msgs/msg/Vector3'](x=float(x), y=float(y), z=float(z))

    def odometry(self, ns, t):
        t_ = self.t
        p = position(t)
        half = 0.5 * yaw(t)
        quaternion = t_['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=math.sin(half),
                                                        w=math.cos(half))
        pose = t_['geometry_msgs/msg/Pose'](
            position=t_['geometry_msgs/msg/Point'](x=p[0], y=p[1], z=p[2]),
            orientation=quaternion)
        twist = t_['geometry_msgs/msg/Twist'](linear=self.vec(2.0, 0.1, 0.0),
                                              angular=self.vec(0.0, 0.0, 0.1))
        covariance = np.zeros(36)
        return t_['nav_msgs/msg/Odometry'](
            header=self.header(ns, 'odom'), child_frame_id='vehicle',
            pose=t_['geometry_msgs/msg/PoseWithCovariance'](pose=pose, covariance=covariance),
            twist=t_['geometry_msgs/msg/TwistWithCovariance'](twist=twist,
                                                              covariance=covariance))

    def cmd(self, ns, j):
        twist = self.t['geometry_msgs/msg/Twist'](linear=self.vec(0.01 * j, 0, 0),
                                                  angular=self.vec(0, 0, -0.5))
        return self.t['geometry_msgs/msg/TwistStamped'](header=self.header(ns), twist=twist)

    def image(self, ns, j):
        pixels = np.empty((24, 32, 3), np.uint8)
        pixels[...] = np.array([j, 2 * j, 3 * j]) % 256
        return self.t['sensor_msgs/msg/Image'](header=self.header(ns, 'camera'), height=24,
                                               width=32, encoding='rgb8', is_bigendian=0,
                                               step=96, data=pixels.reshape(-1))

    def cloud(self, ns, t):
        xs, ys = np.meshgrid(np.arange(-4.0, 12.0, 0.25), np.arange(-8.0, 8.0, 0.25))
        rel = np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, GROUND_Z)], axis=1)
        rel[:, :2] += 0.1 * (t % 0.25)  # the points shift a little from sweep to sweep
        rel[:, 2] -= position(t)[2]  # odom points around the vehicle, then into the lidar frame
        c, s = math.cos(yaw(t)), math.sin(yaw(t))
        vehicle = np.stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1],
                            rel[:, 2]], axis=1)
        lidar = (vehicle - np.array(MOUNT)).astype(np.float32)
        data = np.zeros(len(lidar), dtype=[('x', '<f4'), ('y', '<f4'), ('z', '<f4'),
                                           ('time', '<f4')])
        data['x'], data['y'], data['z'] = lidar[:, 0], lidar[:, 1], lidar[:, 2]
        field = self.t['sensor_msgs/msg/PointField']
        fields = [field(name=n, offset=4 * i, datatype=7, count=1)
                  for i, n in enumerate(('x', 'y', 'z', 'time'))]
        return self.t['sensor_msgs/msg/PointCloud2'](
            header=self.header(ns, 'lidar'), height=1, width=len(data), fields=fields,
            is_bigendian=False, point_step=16, row_step=16 * len(data),
            data=np.frombuffer(data.tobytes(), np.uint8), is_dense=True)


def _schedule(duration):
    """Return (ns, topic, kind, index, t) of every message, in time order."""
    out = []

    def add(period, offset, topic, kind):
        j = 0
        while offset + period * j <= duration + 1e-9:
            ns = START_NS + int(round((offset + period * j) * 1e9))
            out.append((ns, topic, kind, j, (ns - START_NS) * 1e-9))
            j += 1
    add(0.02, 0.005, '/odometry/filtered_odom', 'odometry')
    add(0.1, 0.037, '/ros_talon/current_position', 'steering')
    add(0.05, 0.0, '/cmd', 'cmd')
    add(0.1, 0.02, '/multisense/left/image_rect_color', 'image')
    add(0.1, 0.0, '/velodyne_1/velodyne_points', 'cloud')
    add(0.1, 0.0, '/wheel_rpm', 'wheel')
    add(0.1, 0.0, '/extra', 'extra')
    return sorted(out, key=lambda m: (m[0], m[1]))


TYPES = {'odometry': 'nav_msgs/msg/Odometry', 'steering': 'std_msgs/msg/Float32',
         'cmd': 'geometry_msgs/msg/TwistStamped', 'image': 'sensor_msgs/msg/Image',
         'cloud': 'sensor_msgs/msg/PointCloud2', 'wheel': WHEEL, 'extra': 'std_msgs/msg/Float32'}


def write_tiny_bag(path, fmt='ros1', duration=3.0):
    """Write the tiny bag at ``path`` (a .bag file or a ROS 2 directory); return the path."""
    path = pathlib.Path(path)
    store = _store(fmt)
    make = _Messages(store, fmt == 'ros1')
    if fmt == 'ros1':
        from rosbags.rosbag1 import Writer
        writer = Writer(path)
    else:
        from rosbags.rosbag2 import Writer
        writer = Writer(path, version=9)
    schedule = _schedule(duration)
    with writer:
        connections = {}
        for _, topic, kind, _, _ in schedule:
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, TYPES[kind], typestore=store)
        for ns, topic, kind, j, t in schedule:
            msg = {'odometry': lambda: make.odometry(ns, t), 'cmd': lambda: make.cmd(ns, j),
                   'image': lambda: make.image(ns, j), 'cloud': lambda: make.cloud(ns, t),
                   'steering': lambda: store.types['std_msgs/msg/Float32'](data=talon(t)),
                   'extra': lambda: store.types['std_msgs/msg/Float32'](data=1.0),
                   'wheel': lambda: store.types[WHEEL](1.0, 2.0, 3.0, 4.0)}[kind]()
            raw = store.serialize_ros1(msg, TYPES[kind]) if fmt == 'ros1' else \
                store.serialize_cdr(msg, TYPES[kind])
            writer.write(connections[topic], ns, raw)
    return path


def params_file(path, horizon=5, heading_offset=0.0, twist_frame='child', **maps):
    """Write an extract params file for the tiny bags and return its path.

    The tiny bags' hand-made twist does not match their poses: their conventions are given.
    """
    root = pathlib.Path(__file__).resolve().parents[2]
    lines = ['extract:', '  ros__parameters:', f'    horizon: {horizon}', '    conventions:',
             f'      heading_offset: {heading_offset}', f'      twist_frame: {twist_frame}',
             '    val_fraction: 0.25', '    maps:',
             f'      map_node_params: {root / "params" / "map_node.yaml"}']
    lines += [f'      {k}: {v}' for k, v in maps.items()]
    pathlib.Path(path).write_text('\n'.join(lines) + '\n')
    return pathlib.Path(path)


def tiny_dataset(root, duration=3.0):
    """Extract two tiny bags (ROS 1 and ROS 2) into ``root / 'ds'``; return the path."""
    from piaug_nav.core.config import load_config
    from piaug_nav.core.data.config import ExtractConfig
    from piaug_nav.core.data.extract import extract
    from piaug_nav.core.mapping.pipeline import MapNodeConfig
    root = pathlib.Path(root)
    bags = [write_tiny_bag(root / 'a.bag', 'ros1', duration),
            write_tiny_bag(root / 'b', 'ros2', duration)]
    config = load_config(params_file(root / 'extract.yaml'), 'extract', ExtractConfig)
    results, errors = extract(bags, root / 'ds', config, MapNodeConfig(),
                              lambda total, label: (lambda n: None), lambda text: None)
    assert not errors, errors
    return root / 'ds'


TINY_NETWORK = {'latent': 8, 'gru_hidden': 8, 'action_hidden': 4, 'state_hidden': 8,
                'conv_channels': '[2, 2, 2, 2]'}


def train_params(path, **values):
    """Write a training params file for the tiny dataset (tiny network); return its path."""
    settings = {'horizon': 5, 'batch_size': 4, 'epochs': 2, 'steps_per_epoch': 3,
                'warmup_steps': 2, 'threads': 1, 'kbm_model': "''", 'stat_windows': 40,
                'val_stride': 1, **values}
    lines = ['train:', '  ros__parameters:'] + [f'    {k}: {v}' for k, v in settings.items()]
    lines += ['    network:'] + [f'      {k}: {v}' for k, v in TINY_NETWORK.items()]
    pathlib.Path(path).write_text('\n'.join(lines) + '\n')
    return pathlib.Path(path)


def train_config(tmp_path, data, name, method='piaug', **values):
    """Return the TrainConfig of ``train_params`` for ``data``, writing into ``tmp_path``."""
    import dataclasses

    from piaug_nav.core.config import load_config
    from piaug_nav.core.training.config import TrainConfig
    cfg = load_config(train_params(tmp_path / f'{name}.yaml', **values), 'train', TrainConfig)
    return dataclasses.replace(cfg, method=method, data=str(data),
                               out=str(tmp_path / f'{name}.pt'),
                               checkpoint=str(tmp_path / f'{name}.ckpt'))
