"""Deterministic sample data shared by tests and helper processes."""

import numpy as np

from piaug_nav.core.msgtypes import LocalMapsData


def local_maps(seed: int, height: int = 64, width: int = 64) -> LocalMapsData:
    """Return seeded local maps of the given size."""
    rng = np.random.default_rng(seed)
    heights = rng.normal(size=(4, height, width)).astype(np.float32)
    return LocalMapsData(
        rgb=rng.integers(0, 256, size=(height, width, 3), dtype=np.uint8),
        heights=heights, valid=(rng.random((height, width)) > 0.3).astype(np.uint8),
        resolution=0.1875, origin_position=np.array([-2.0, -6.0, 0.5]),
        origin_quaternion=np.array([0.0, 0.0, 0.0, 1.0]), frame_id='vehicle',
        stamp=1700000000.25)


def status_fields(seed: int) -> dict:
    """Return the field values of a seeded MPPIStatus message."""
    return {'model_name': f'piaug-{seed}', 'num_samples': 2048, 'horizon': 50,
            'solve_time_ms': 12.5, 'encode_time_ms': 1.25, 'min_cost': 3.0, 'mean_cost': 7.5,
            'effective_sample_size': 123.0, 'waypoint_index': seed % 7,
            'waypoint_distance': 4.5, 'throttle': 0.25, 'steer': -0.5, 'status': 4,
            'reason': 'done'}
