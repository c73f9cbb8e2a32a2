"""recorder_node against real publishers: a best-effort one (a sensor driver's) is recorded."""

import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float32

from piaug_nav.core import recording

pytestmark = pytest.mark.ros


def test_best_effort_and_reliable_publishers_are_both_recorded(launch, ros_client, tmp_path):
    node = ros_client.node
    pubs = {'/rec/be': node.create_publisher(Float32, '/rec/be', QoSProfile(
        depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)),
        '/rec/rel': node.create_publisher(Float32, '/rec/rel', 10)}
    bag = tmp_path / 'rec'
    proc = launch('recorder_node', 'recorder_node', ros_args=[
        '-p', f'bag:={bag}', '-p',
        'topics:=["/rec/be:std_msgs/msg/Float32", "/rec/rel:std_msgs/msg/Float32"]'])
    # both publishers matched by the recorder's subscriptions (the best-effort one after the
    # recorder saw what it offers), then 40 messages each
    assert ros_client.spin_until(lambda: all(p.get_subscription_count() == 1
                                             for p in pubs.values()), 15), proc.output()
    for k in range(40):
        for pub in pubs.values():
            pub.publish(Float32(data=float(k)))
        ros_client.spin_for(0.02)
    ros_client.spin_for(1.0)
    assert proc.stop() == 0, proc.output()
    counts = recording.read_counts(bag)
    assert counts.get('/rec/rel') == 40, counts
    assert counts.get('/rec/be', 0) >= 30, counts  # best effort: most, on loopback all
    assert 'recording /rec/be best effort' in proc.output()
    for pub in pubs.values():
        node.destroy_publisher(pub)
