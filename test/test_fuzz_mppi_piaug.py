"""Fuzz mppi_node with the PIAug model: hostile FPV images and local maps (a real process).

Its own module, so that the KBM node of test_fuzz_mppi_node.py is gone before this one starts
(both are /mppi_node on the same topics).
"""

import time

from fuzz_env import MppiEnv
from helpers import hostile
from hypothesis import given, strategies as st
from piaug_msgs.msg import MPPIStatus
import pytest
from test_fuzz_mppi_node import batch, fuzz


@pytest.fixture(scope='module')
def piaug(tmp_path_factory):
    env = MppiEnv(tmp_path_factory.mktemp('fuzz_piaug'), model='models/piaug.pt')
    yield env
    code = env.close()
    assert code == 0, env.node.output()[-2000:]
    assert 'Traceback' not in env.node.output()


@fuzz(4)
@given(data=st.data())
def test_hostile_images_stop_the_piaug_vehicle(piaug, data):
    now = time.time()
    piaug.starve('image', data.draw(batch(hostile.hostile_image(now, 1.0))), now)


@fuzz(4)
@given(data=st.data())
def test_hostile_local_maps_stop_the_piaug_vehicle(piaug, data):
    now = time.time()
    piaug.starve('maps', data.draw(batch(hostile.hostile_local_maps(now, 1.0))), now)


@fuzz(3)
@given(data=st.data())
def test_images_of_any_listed_size_and_encoding_are_used(piaug, data):
    """Only valid images of random size/encoding on the image topic: status stays usable."""
    piaug.wait_ok()
    piaug.feeding.discard('image')
    try:
        now = time.time()
        images = data.draw(st.lists(hostile.valid_image(now), min_size=1, max_size=3))
        start = len(piaug.statuses)
        piaug.send_until('image', images, now,
                         lambda: len(piaug.statuses) > start + 15 or not piaug.node.alive())
        assert piaug.node.alive(), piaug.tail()
        assert piaug.statuses[-1].status == MPPIStatus.OK, piaug.tail()
    finally:
        piaug.feeding.add('image')


def test_issue_0x0_image_and_local_maps_do_not_crash_piaug(piaug):
    now = time.time()
    piaug.starve('image', [hostile.image(now, 0, 0)], now)
    empty = hostile.local_maps(now, size=1)
    empty.width = empty.height = 0
    empty.rgb, empty.heights, empty.valid = [], [], []
    piaug.starve('maps', [empty], now)
    assert 'local maps empty' in piaug.node.output() and 'image empty' in piaug.node.output()


def test_a_large_image_is_given_back_and_the_controller_goes_on(piaug):
    """An 11 MB image amid the feed's small ones is given back; the controller plans on.

    A valid 2500 x 1500 rgb8 image amid the 256 x 136 feed: mppi_node's image reader is
    re-created once the feed is small again (``LargeMessages``).
    """
    piaug.wait_ok()
    before = piaug.node.output().count('reader re-created')
    piaug.pubs['image'].publish(hostile.image(time.time(), 2500, 1500, 'rgb8'))
    assert piaug.client.spin_until(
        lambda: piaug.node.output().count('reader re-created') > before
        or not piaug.node.alive(), 10.0), piaug.tail()
    assert 'image_rect_color: reader re-created' in piaug.node.output(), piaug.tail()
    start = len(piaug.statuses)
    piaug.wait_ok()
    assert piaug.client.spin_until(lambda: len(piaug.statuses) > start + 10, 10.0)
    assert piaug.statuses[-1].status == MPPIStatus.OK, piaug.tail()
