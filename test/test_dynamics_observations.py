"""Observation tensors: image and local maps in the layout of docs/conventions.md."""

import numpy as np
import pytest
import torch

from piaug_nav.core.dynamics.observations import image_to_tensor, maps_to_tensor


def test_image_is_resized_scaled_and_channel_ordered():
    image = np.zeros((544, 1024, 3), np.uint8)
    image[..., 0], image[..., 2] = 255, 51
    rgb = image_to_tensor(image)
    assert rgb.shape == (3, 128, 128) and rgb.dtype == torch.float32
    assert torch.allclose(rgb[0], torch.ones(128, 128)) and torch.allclose(rgb[2], torch.full(
        (128, 128), 0.2))
    bgr = image_to_tensor(image, encoding='bgr8')
    assert torch.equal(bgr[0], rgb[2]) and torch.equal(bgr[2], rgb[0])
    with pytest.raises(ValueError, match='encoding'):
        image_to_tensor(image, encoding='mono8')
    with pytest.raises(ValueError):
        image_to_tensor(image[..., 0])


def _maps(size):
    rgb = np.full((size, size, 3), 128, np.uint8)
    heights = np.stack([np.full((size, size), v, np.float32) for v in (1.0, 3.0, 2.0, 0.5)])
    valid = np.ones((size, size), np.uint8)
    return rgb, heights, valid


def test_maps_channels_offset_and_empty_cells():
    rgb, heights, valid = _maps(64)
    valid[5, 7] = 0
    heights[0, 9, 9] = np.nan  # a non-finite height is an empty cell too
    out = maps_to_tensor(rgb, heights, valid, z_offset=1.5)
    assert out.shape == (7, 64, 64) and out.dtype == torch.float32
    assert out[:, 0, 0].tolist() == pytest.approx([128 / 255] * 3 + [-0.5, 1.5, 0.5, 0.5])
    assert torch.equal(out[:, 5, 7], torch.zeros(7)) and torch.equal(out[:, 9, 9], torch.zeros(7))


def test_larger_maps_average_only_valid_cells():
    rgb, heights, valid = _maps(128)
    valid[:] = 0
    valid[0, 0] = 1  # one valid cell of the first 2 x 2 block
    heights[2, 0, 0] = 4.0
    out = maps_to_tensor(rgb, heights, valid)
    assert out[5, 0, 0].item() == pytest.approx(4.0)  # mean height, not diluted by empty cells
    assert torch.equal(out[:, 1:, 1:], torch.zeros(7, 63, 63))
    with pytest.raises(ValueError, match='maps need'):
        maps_to_tensor(rgb[:64], heights, valid)


@pytest.mark.parametrize('size', [37, 65, 100, 128, 1000])
def test_seven_channel_maps_of_any_size_are_area_averaged(size):
    """Seven map channels of any size are resized, in groups of at most four.

    OpenCV's area resize takes at most 4 channels at a non-integer scale (65, 100, 1000:
    cv2.error before).
    """
    from piaug_nav.core.dynamics.observations import _resize
    a = np.random.default_rng(size).random((size, size, 7), dtype=np.float32)
    out = _resize(a, 64)
    assert out.shape == (64, 64, 7) and out.dtype == np.float32
    np.testing.assert_allclose(out.mean((0, 1)), a.mean((0, 1)), atol=1e-4)  # area weights
    for c in range(7):  # each channel is the channel's own resize
        single = _resize(np.ascontiguousarray(a[..., c:c + 1]), 64)
        np.testing.assert_allclose(out[..., c], single[..., 0], rtol=0, atol=1e-6)
