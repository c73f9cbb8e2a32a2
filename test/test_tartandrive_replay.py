"""A TartanDrive-convention bag replayed through costmap_node, map_node and mppi_node (auto).

Real processes: bag_replay_node plays the exact-KBM fixture (helpers/tartandrive_bag.py:
odometry yaw = heading - pi/2, world-frame twist) on /clock; costmap_node and mppi_node take
params/tartandrive.yaml (conventions auto) and detect them online from the first moving
window. Then the costmap's pose (/kiss/odometry), the controller's plan and map_node's local
maps all sit in the vehicle frame whose x axis is the direction of travel. Gentle steering
(steer x 0.1: yaw rate below 0.1 rad/s) so that comparing stamps 0.1 s apart costs < 0.01 rad.
"""

from helpers import tartandrive_bag as td
from nav_msgs.msg import Odometry, Path
import numpy as np
from piaug_msgs.msg import LocalMaps, MPPIStatus
import pytest

from piaug_nav.core.waypoints import save_waypoints, Waypoints
from piaug_nav.ros import msgs

DURATION = 12.0
RATE = 0.25  # of real time: the nodes share two loaded cores with other work
CONVENTIONS = ['--params-file', 'params/tartandrive.yaml']


def _yaw(q):
    x, y, z, w = np.asarray(q, float).T
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def _angle(a):
    return np.abs(np.angle(np.exp(1j * np.asarray(a))))


def _p(**values):
    return [a for k, v in values.items() for a in ('-p', f'{k}:={v}')]


@pytest.fixture
def replayed(launch, ros_client, tmp_path):
    bag, drive = td.write_tartandrive_bag(tmp_path / 'td.bag', duration=DURATION, seed=2,
                                          steer_scale=0.1)
    every = np.arange(30, len(drive.t), 30)
    xy = drive.states[every, :2]
    end = drive.states[-1]  # the last goal 100 m past the end: the mission lasts the replay
    xy = np.vstack([xy, end[:2] + 100.0 * np.array([np.cos(end[2]), np.sin(end[2])])])
    save_waypoints(tmp_path / 'wps.yaml', Waypoints(np.column_stack([xy, np.zeros(len(xy))]),
                                                    np.zeros(len(xy)), np.full(len(xy), 3.0)))
    got = {'odom': ros_client.subscribe(Odometry, 'kiss/odometry', 50),
           'plan': ros_client.subscribe(Path, 'mppi/plan', 50),
           'maps': ros_client.subscribe(LocalMaps, 'local_maps', 50),
           'status': ros_client.subscribe(MPPIStatus, 'mppi/status', 50)}
    nodes = [launch('costmap_node', 'costmap_node', params='params/costmap_node.yaml', timeout=120,
                    ros_args=CONVENTIONS + _p(use_sim_time='true', publish_tf='false',
                                              publish_registered_points='true')),
             launch('map_node', 'map_node', params='params/map_node.yaml', timeout=120,
                    ros_args=_p(use_sim_time='true', use_registered_points='true')),
             launch('mppi_node', 'mppi_node', params='params/mppi.yaml', timeout=120,
                    ros_args=CONVENTIONS + _p(use_sim_time='true', device='cpu',
                                              model_path='models/kbm_lab.pt',
                                              waypoint_file=str(tmp_path / 'wps.yaml'),
                                              **{'mppi.num_samples': 64, 'mppi.horizon': 10}))]
    player = launch('bag_replay_node', 'bag_replay_node', wait=False,
                    params='params/bag_replay_node.yaml',
                    ros_args=_p(bag=str(bag), wait_for_subscribers=10.0, rate=RATE))
    ros_client.spin_until(lambda: not player.alive(), 2 * DURATION / RATE + 60)
    ros_client.spin_for(2.0)
    logs = '\n'.join(n.output() for n in nodes)
    assert player.wait(10) == 0, player.output()
    return drive, got, logs


def test_costmap_plan_and_maps_agree_on_the_direction_of_travel(replayed):
    drive, got, logs = replayed
    # one line each: what was detected, with both residuals
    assert logs.count('conventions: twist frame world, heading offset +1.5708 rad '
                      '(detected)') == 2, logs[-3000:]
    assert 'residual child' in logs and 'Traceback' not in logs
    # mppi_node waited for the detection with STALE_INPUT and throttle 0 ...
    first = got['status'][0]
    assert first.status == MPPIStatus.STALE_INPUT and first.throttle == 0.0
    assert 'conventions' in first.reason or 'waiting' in first.reason
    # ... then planned
    assert len(got['plan']) > 10, [s.reason for s in got['status'][-20:]]
    assert any(s.status == MPPIStatus.OK for s in got['status'])

    t0 = td.START_NS * 1e-9
    odom = [msgs.odometry_to_numpy(m) for m in got['odom']]
    assert len(odom) > 30
    t_odom = np.array([o.stamp for o in odom]) - t0
    yaw_odom = _yaw([o.quaternion for o in odom])
    truth = drive.at(t_odom)
    assert _angle(yaw_odom - truth[:, 2]).max() < 0.02  # the costmap's vehicle = the truth's
    body = np.array([o.linear for o in odom[1:]])  # from the poses: forward, no sideways
    assert np.abs(body[:, 0] - truth[1:, 3]).max() < 0.3 and np.abs(body[:, 1]).max() < 0.1

    # /kiss/odometry yaw == the yaw of /mppi/plan's first pose (0.1 s ahead of the state)
    diffs = []
    for plan in got['plan']:
        _, quaternions = msgs.path_to_numpy(plan)
        t = msgs.stamp_to_sec(plan.header.stamp) - t0 + drive.t[1]
        if t_odom[0] <= t <= t_odom[-1]:
            diffs.append(_yaw(quaternions[:1])[0] - np.interp(t, t_odom, np.unwrap(yaw_odom)))
    assert len(diffs) > 10 and _angle(diffs).max() < 0.02, np.round(diffs, 3)

    # map_node's local maps: yaw-aligned with the direction of travel, vehicle at (2, 6) m
    maps = [msgs.local_maps_to_numpy(m) for m in got['maps']]
    assert len(maps) > 30
    t_maps = np.array([m.stamp for m in maps]) - t0
    truth = drive.at(t_maps)
    yaw_maps = _yaw([m.origin_quaternion for m in maps])
    assert _angle(yaw_maps - truth[:, 2]).max() < 0.02
    c, s = np.cos(yaw_maps), np.sin(yaw_maps)
    corner = np.array([m.origin_position[:2] for m in maps])
    vehicle = corner + np.stack([2 * c - 6 * s, 2 * s + 6 * c], axis=1)  # window x -2, y -6
    assert np.abs(vehicle - truth[:, :2]).max() < 0.05
