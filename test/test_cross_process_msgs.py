"""piaug_msgs messages cross a process boundary over real DDS (loopback only)."""

from helpers import samples
import numpy as np
from piaug_msgs.msg import LocalMaps, MPPIStatus
import pytest

from piaug_nav.ros import msgs


def test_each_piaug_msgs_message_crosses_processes(launch, ros_client):
    talker = launch('test/helpers/msg_talker.py', 'msg_talker',
                    params='test/params/msg_talker.yaml')
    maps = ros_client.subscribe(LocalMaps, 'local_maps')
    status = ros_client.subscribe(MPPIStatus, 'mppi/status')
    assert ros_client.spin_until(lambda: maps and status, timeout=15), talker.output()

    got = msgs.local_maps_to_numpy(maps[0])
    want = samples.local_maps(seed=7)  # the seed in test/params/msg_talker.yaml
    np.testing.assert_array_equal(got.rgb, want.rgb)
    np.testing.assert_array_equal(got.heights, want.heights)
    np.testing.assert_array_equal(got.valid, want.valid)
    assert got.resolution == pytest.approx(want.resolution)
    np.testing.assert_allclose(got.origin_position, want.origin_position)
    assert got.frame_id == 'vehicle'
    assert got.stamp == pytest.approx(want.stamp, abs=1e-6)

    for field, value in samples.status_fields(seed=7).items():
        assert getattr(status[0], field) == pytest.approx(value), field
    assert status[0].status == MPPIStatus.DONE


def test_process_is_torn_down(launch, ros_client):
    talker = launch('test/helpers/msg_talker.py', 'msg_talker',
                    params='test/params/msg_talker.yaml')
    assert talker.alive()
    assert talker.stop() == 0  # SIGINT is a clean shutdown, exit code 0
    assert ros_client.spin_until(lambda: '/msg_talker' not in ros_client.node_names(), 15)
