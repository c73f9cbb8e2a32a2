"""Write a ROS 1 bag in TartanDrive's conventions whose vehicle is an exact, known KBM.

The vehicle is the extended KBM of paper Eq. 1 (``dynamics.kbm.kbm_rollout``, midpoint, dt
0.1 s, flat ground) with constants ``TRUE`` (not the lab's: L 2.4 m, steer gain -0.40 rad),
driven by seeded piecewise-constant commands. TartanDrive's conventions (the ones the stack
must detect): odometry yaw = vehicle heading - pi/2, the twist in the **world** frame.
Streams (TartanDrive topic names):
- ``/odometry/filtered_odom`` 50 Hz at t = 0.02 j: the KBM state at every 0.1 s grid time,
  linear in between (position, heading, speed, wheel angle);
- ``/ros_talon/current_position`` 10 Hz at the grid times: delta / TALON_TO_DELTA;
- ``/cmd`` TwistStamped 10 Hz, 10 ms before each grid time: the action of that step;
- ``/multisense/left/image_rect_color`` bgr8 64 x 34, 10 Hz (+ 0.02 s);
- ``/velodyne_1/velodyne_points`` 10 Hz, the velodyne layout (x y z intensity ring time,
  32 rings): flat ground at z = 0 and posts ``POSTS`` (world-fixed), in the lidar frame of
  the vehicle pose at the stamp (times 0);
- ``/wheel_rpm`` (racepak custom type, declared).
``convention='simulator'`` writes the same drive in this project's simulator convention
instead (odometry yaw = heading, twist in the child frame).
"""

import dataclasses
import math
import pathlib

import numpy as np
from rosbags.typesys import get_types_from_msg, get_typestore, Stores

START_NS = 1_700_000_000 * 10 ** 9
DT = 0.1
HEADING_OFFSET = math.pi / 2  # vehicle heading = odometry yaw + pi/2 (TartanDrive)
MOUNT = (1.2, 0.0, 2.0)  # lidar in the vehicle frame (params/map_node.yaml)
POSTS = ((20.0, 6.0), (35.0, 25.0), (0.0, 30.0), (-15.0, 10.0), (45.0, -5.0))
WHEEL = 'racepak/msg/rp_wheel_encoders'
WHEEL_DEF = 'float32 front_left\nfloat32 front_right\nfloat32 rear_left\nfloat32 rear_right\n'
TOPICS = {'odometry': '/odometry/filtered_odom', 'steering': '/ros_talon/current_position',
          'cmd': '/cmd', 'image': '/multisense/left/image_rect_color',
          'cloud': '/velodyne_1/velodyne_points', 'wheel': '/wheel_rpm'}
TYPES = {'odometry': 'nav_msgs/msg/Odometry', 'steering': 'std_msgs/msg/Float32',
         'cmd': 'geometry_msgs/msg/TwistStamped', 'image': 'sensor_msgs/msg/Image',
         'cloud': 'sensor_msgs/msg/PointCloud2', 'wheel': WHEEL}


def true_kbm():
    """Return the vehicle's KBMConfig (differs from the lab's defaults)."""
    from piaug_nav.core.dynamics.kbm import KBMConfig
    return KBMConfig(wheelbase=2.4, k_throttle=2.3, k_brake=0.15, k_friction=0.3,
                     k_gravity=0.45, k_steer=1.3, steer_gain=-0.40)


@dataclasses.dataclass
class Drive:
    """The KBM drive on the grid: t (N,) s, states (N, 5) [x, y, psi, v, delta], actions."""

    t: np.ndarray
    states: np.ndarray
    actions: np.ndarray  # (N, 2); action k acts from state k to k + 1

    def at(self, t):
        """Return the states (K, 5) at times t (K,), linear between grid times."""
        t = np.asarray(t, float)
        return np.stack([np.interp(t, self.t, self.states[:, k]) for k in range(5)], axis=1)


def drive(duration=40.0, seed=0, standing=False, steer_scale=1.0):
    """Return the KBM drive: commands held 1-3 s, throttle 0.3-0.8, steer -1..1.

    ``standing``: throttle 0 from stand-still (the vehicle only steers); ``steer_scale``
    scales the steer commands (gentle curves).
    """
    import torch

    from piaug_nav.core.dynamics.kbm import kbm_rollout
    rng = np.random.default_rng(seed)
    n = int(round(duration / DT))
    actions, k = np.zeros((n, 2)), 0
    while k < n:
        hold = int(rng.integers(10, 31))
        actions[k:k + hold] = [rng.uniform(0.3, 0.8), steer_scale * rng.uniform(-1.0, 1.0)]
        k += hold
    cfg = true_kbm()
    x0 = torch.tensor([5.0, -3.0, 0.4, 0.0 if standing else 2.5, 0.0], dtype=torch.float64)
    if standing:
        actions[:, 0] = 0.0
    flat = torch.zeros(n - 1, dtype=torch.float64)
    future = kbm_rollout(x0, torch.as_tensor(actions[:-1]), flat,
                         torch.tensor(cfg.constants(), dtype=torch.float64), cfg.dt,
                         cfg.gravity, cfg.max_steer, cfg.min_speed, cfg.max_speed)
    states = np.concatenate([x0[None].numpy(), future.numpy()])
    return Drive(DT * np.arange(n), states, actions)


def _store():
    store = get_typestore(Stores.ROS1_NOETIC)
    store.register(get_types_from_msg(WHEEL_DEF, WHEEL))
    return store


def _quat(yaw):
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def cloud_points(state):
    """Return (N, 3) float32 points of the ground and posts in the lidar frame of ``state``."""
    x, y, psi = state[0], state[1], state[2]
    r = np.arange(3.0, 24.0, 1.0)
    a = np.arange(0.0, 2 * np.pi, np.pi / 48)
    rr, aa = np.meshgrid(r, a)
    ground = np.stack([x + rr.ravel() * np.cos(aa.ravel()), y + rr.ravel() * np.sin(aa.ravel()),
                       np.zeros(rr.size)], axis=1)
    posts = [np.stack([np.full(12, px) + 0.2 * np.cos(np.arange(12)),
                       np.full(12, py) + 0.2 * np.sin(np.arange(12)),
                       np.full(12, h)], axis=1)
             for px, py in POSTS for h in np.arange(0.25, 2.0, 0.25)]
    world = np.concatenate([ground] + posts)
    world = world[np.hypot(world[:, 0] - x, world[:, 1] - y) < 40.0]
    c, s = math.cos(psi), math.sin(psi)
    rel = world - np.array([x, y, 0.0])
    vehicle = np.stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1],
                        rel[:, 2]], axis=1)
    return (vehicle - np.array(MOUNT)).astype(np.float32)


CONVENTIONS = {'tartandrive': (HEADING_OFFSET, 'world'), 'simulator': (0.0, 'child')}


class _Messages:
    def __init__(self, store, kbm, convention):
        self.t, self.kbm = store.types, kbm
        self.offset, self.frame = CONVENTIONS[convention]

    def header(self, ns, frame=''):
        stamp = self.t['builtin_interfaces/msg/Time'](sec=ns // 10 ** 9, nanosec=ns % 10 ** 9)
        return self.t['std_msgs/msg/Header'](seq=0, stamp=stamp, frame_id=frame)

    def vec(self, x, y, z):
        return self.t['geometry_msgs/msg/Vector3'](x=float(x), y=float(y), z=float(z))

    def odometry(self, ns, s):
        t_ = self.t
        x, y, psi, v, delta = s
        q = _quat(psi - self.offset)  # TartanDrive: odometry yaw = heading - pi/2
        pose = t_['geometry_msgs/msg/Pose'](
            position=t_['geometry_msgs/msg/Point'](x=float(x), y=float(y), z=0.0),
            orientation=t_['geometry_msgs/msg/Quaternion'](x=q[0], y=q[1], z=q[2], w=q[3]))
        yaw_rate = v * math.tan(delta) / self.kbm.wheelbase
        if self.frame == 'world':  # TartanDrive
            linear = self.vec(v * math.cos(psi), v * math.sin(psi), 0.0)
        else:  # child frame c = vehicle frame rotated by -offset
            linear = self.vec(v * math.cos(self.offset), v * math.sin(self.offset), 0.0)
        twist = t_['geometry_msgs/msg/Twist'](linear=linear,
                                              angular=self.vec(0.0, 0.0, yaw_rate))
        cov = np.zeros(36)
        return t_['nav_msgs/msg/Odometry'](
            header=self.header(ns, 'odom'), child_frame_id='base_link',
            pose=t_['geometry_msgs/msg/PoseWithCovariance'](pose=pose, covariance=cov),
            twist=t_['geometry_msgs/msg/TwistWithCovariance'](twist=twist, covariance=cov))

    def cmd(self, ns, action):
        twist = self.t['geometry_msgs/msg/Twist'](linear=self.vec(action[0], 0, 0),
                                                  angular=self.vec(0, 0, action[1]))
        return self.t['geometry_msgs/msg/TwistStamped'](header=self.header(ns), twist=twist)

    def image(self, ns, j):
        pixels = np.empty((34, 64, 3), np.uint8)
        pixels[...] = np.array([(3 * j) % 256, 100, 200], np.uint8)  # b, g, r
        return self.t['sensor_msgs/msg/Image'](
            header=self.header(ns, 'multisense/left_camera_optical_frame'), height=34,
            width=64, encoding='bgr8', is_bigendian=0, step=64 * 3, data=pixels.reshape(-1))

    def cloud(self, ns, s):
        pts = cloud_points(s)
        data = np.zeros(len(pts), dtype=[('x', '<f4'), ('y', '<f4'), ('z', '<f4'),
                                         ('intensity', '<f4'), ('ring', '<u2'),
                                         ('time', '<f4')])
        data['x'], data['y'], data['z'] = pts[:, 0], pts[:, 1], pts[:, 2]
        data['intensity'], data['ring'] = 10.0, np.arange(len(pts)) % 32
        field = self.t['sensor_msgs/msg/PointField']
        layout = (('x', 0, 7), ('y', 4, 7), ('z', 8, 7), ('intensity', 12, 7), ('ring', 16, 4),
                  ('time', 18, 7))
        fields = [field(name=n, offset=o, datatype=d, count=1) for n, o, d in layout]
        return self.t['sensor_msgs/msg/PointCloud2'](
            header=self.header(ns, 'velodyne_1'), height=1, width=len(data), fields=fields,
            is_bigendian=False, point_step=22, row_step=22 * len(data),
            data=np.frombuffer(data.tobytes(), np.uint8), is_dense=True)


def write_tartandrive_bag(path, duration=40.0, seed=0, convention='tartandrive',
                          standing=False, steer_scale=1.0):
    """Write the bag at ``path`` (.bag); return (path, the Drive)."""
    from rosbags.rosbag1 import Writer

    from piaug_nav.core.data.conventions import TALON_TO_DELTA
    path = pathlib.Path(path)
    d = drive(duration, seed, standing, steer_scale)
    store = _store()
    make = _Messages(store, true_kbm(), convention)
    end = d.t[-1]
    schedule = []
    for j in range(int(round(end / 0.02)) + 1):
        schedule.append((0.02 * j, 'odometry', j))
    for k in range(len(d.t)):
        schedule += [(d.t[k], 'steering', k), (max(d.t[k] - 0.01, 0.0), 'cmd', k),
                     (d.t[k], 'wheel', k)]
        if d.t[k] + 0.02 <= end:
            schedule.append((d.t[k] + 0.02, 'image', k))
        schedule.append((d.t[k], 'cloud', k))
    schedule.sort(key=lambda e: (round(e[0] * 1e9), e[1]))
    with Writer(path) as writer:
        cons = {kind: writer.add_connection(TOPICS[kind], TYPES[kind], typestore=store)
                for kind in TOPICS}
        for t, kind, j in schedule:
            ns = START_NS + int(round(t * 1e9))
            if kind == 'odometry':
                msg = make.odometry(ns, d.at([t])[0])
            elif kind == 'steering':
                msg = store.types['std_msgs/msg/Float32'](data=d.states[j, 4] / TALON_TO_DELTA)
            elif kind == 'cmd':
                msg = make.cmd(ns, d.actions[j])
            elif kind == 'image':
                msg = make.image(ns, j)
            elif kind == 'cloud':
                msg = make.cloud(ns, d.states[j])
            else:
                msg = store.types[WHEEL](1.0, 2.0, 3.0, 4.0)
            writer.write(cons[kind], ns, store.serialize_ros1(msg, TYPES[kind]))
    return path, d
