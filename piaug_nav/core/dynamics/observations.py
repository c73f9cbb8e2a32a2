"""Network observation tensors from images and local maps (docs/conventions.md, Observations).

- image: FPV RGB, float32 [3, 128, 128] in [0, 1], whole frame resized with cv2.INTER_AREA.
- maps: float32 [7, 64, 64] = RGB map (3, [0, 1]) + height min, max, mean, std (4, metres,
  relative to the vehicle origin's z); empty cells are 0 in every channel.
Both keep the message layout (row i <-> y, column j <-> x for maps).
"""

import cv2
import numpy as np
import torch

from piaug_nav.core.dynamics.contract import IMAGE_SHAPE, MAPS_SHAPE


def _resize(array: np.ndarray, size: int) -> np.ndarray:
    """Resize (H, W[, C]) float32 to (size, size[, C]) with area averaging."""
    if array.shape[:2] == (size, size):
        return array
    if array.ndim == 3 and array.shape[2] > 4:  # OpenCV's area resize takes up to 4 channels
        parts = [_resize(np.ascontiguousarray(array[..., i:i + 4]), size)
                 for i in range(0, array.shape[2], 4)]
        return np.concatenate([q.reshape(size, size, -1) for q in parts], axis=2)
    out = cv2.resize(array, (size, size), interpolation=cv2.INTER_AREA)
    return out.reshape(size, size, *array.shape[2:])


def image_to_tensor(image: np.ndarray, encoding: str = 'rgb8') -> torch.Tensor:
    """
    Return the [3, 128, 128] float32 network image of an (H, W, 3) camera image.

    :param image: uint8 (0..255) or float (0..1) pixels
    :param encoding: 'rgb8' or 'bgr8' (channel order of ``image``)
    """
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f'image must be (H, W, 3), got {image.shape}')
    if encoding not in ('rgb8', 'bgr8'):
        raise ValueError(f'image encoding must be rgb8 or bgr8, got {encoding!r}')
    pixels = image.astype(np.float32) / (255.0 if image.dtype == np.uint8 else 1.0)
    if encoding == 'bgr8':
        pixels = pixels[..., ::-1]
    small = _resize(np.ascontiguousarray(pixels), IMAGE_SHAPE[1])
    return torch.from_numpy(np.clip(small, 0.0, 1.0).transpose(2, 0, 1).copy())


def maps_to_tensor(rgb: np.ndarray, heights: np.ndarray, valid: np.ndarray,
                   z_offset: float = 0.0) -> torch.Tensor:
    """
    Return the [7, 64, 64] float32 network maps of one local map.

    A map larger than 64 x 64 is area-averaged over its valid cells only (an output cell is
    valid if any of its input cells is); non-finite heights count as empty.
    :param rgb: (H, W, 3) uint8 colours
    :param heights: (4, H, W) min, max, mean, std in metres (world z)
    :param valid: (H, W) nonzero where the cell was observed
    :param z_offset: subtracted from min, max and mean (the vehicle origin's z), not from std
    """
    if heights.ndim != 3 or heights.shape[0] != 4 or rgb.shape != heights.shape[1:] + (3,) \
            or valid.shape != heights.shape[1:]:
        raise ValueError(f'maps need rgb (H, W, 3), heights (4, H, W), valid (H, W); got '
                         f'{rgb.shape}, {heights.shape}, {valid.shape}')
    heights = heights.astype(np.float32)
    mask = (valid != 0) & np.isfinite(heights).all(axis=0)
    heights = np.where(mask, heights - np.array([z_offset] * 3 + [0.0], np.float32)[:, None, None],
                       0.0).astype(np.float32)
    layers = np.concatenate([rgb.astype(np.float32) / 255.0, heights.transpose(1, 2, 0)], -1)
    size = MAPS_SHAPE[1]
    weight = _resize(mask.astype(np.float32), size)
    summed = _resize(np.ascontiguousarray(layers * mask[..., None]), size)
    out = np.where(weight[..., None] > 0, summed / np.maximum(weight, 1e-12)[..., None], 0.0)
    return torch.from_numpy(out.transpose(2, 0, 1).astype(np.float32))
