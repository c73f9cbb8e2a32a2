"""Local-map observations for extraction: map_node's mapping core, or a bag's own maps.

Both give, per map event, ``rgb`` (3, 64, 64) uint8 and ``heights`` (4, 64, 64) float32
(min, max, mean, std, m above the vehicle origin; empty cells 0 in every channel,
docs/conventions.md), which the dataset stores as uint8 and float16.
- :class:`LidarMaps` runs ``mapping.pipeline.MapPipeline`` (the core behind map_node) on
  each sweep, coloured by the FPV image closest to it. Registration ``odometry`` places the
  points with the bag's odometry, interpolated at every point's own time (deskewed), and
  feeds ``MapPipeline.add`` as map_node does with registered points + odometry;
  ``kiss_icp`` registers the raw sweep with the pipeline's own KISS-ICP (map_node's
  default), started at the odometry pose of the first sweep.
- :func:`topic_maps` converts a TartanDrive GridMap (+ RGB map image) with
  ``dynamics.observations.maps_to_tensor``.
"""

import dataclasses
from typing import Callable, NamedTuple, Optional

import numpy as np

from piaug_nav.core.mapping import transforms as tf

PoseFn = Callable[[np.ndarray], Optional[np.ndarray]]  # (K,) ns -> (K, 4, 4) or None
TIME_BIN = 0.005  # s; points of a sweep within one bin share one interpolated pose


class MapFrame(NamedTuple):
    """One local map on the network's 64 x 64 window."""

    rgb: np.ndarray  # (3, 64, 64) uint8
    heights: np.ndarray  # (4, 64, 64) float32


def to_frame(rgb: np.ndarray, heights: np.ndarray, valid: np.ndarray) -> MapFrame:
    """Return the 64 x 64 network layout of (H, W, 3) rgb, (4, H, W) heights, (H, W) valid."""
    from piaug_nav.core.dynamics.observations import maps_to_tensor
    t = maps_to_tensor(np.ascontiguousarray(rgb), heights, valid).numpy()
    return MapFrame(np.clip(np.rint(t[:3] * 255.0), 0, 255).astype(np.uint8), t[3:])


def pose_to_values(pose: np.ndarray) -> tuple:
    """Return (x, y, z, roll, pitch, yaw) of a 4 x 4 pose (R = Rz Ry Rx)."""
    r = pose[:3, :3]
    yaw = np.arctan2(r[1, 0], r[0, 0])
    pitch = np.arcsin(np.clip(-r[2, 0], -1.0, 1.0))
    roll = np.arctan2(r[2, 1], r[2, 2])
    return tuple(float(v) for v in (*pose[:3, 3], roll, pitch, yaw))


class LidarMaps:
    """Sweeps (+ image) -> local maps through map_node's ``MapPipeline``."""

    def __init__(self, config, registration: str, pose_at: PoseFn) -> None:
        self.config, self.registration, self.pose_at = config, registration, pose_at
        self.mount = tf.make_pose(translation=config.lidar_mount)
        self.pipeline = None if registration == 'kiss_icp' else self._make(config)
        self.skipped = 0

    @staticmethod
    def _make(config):
        from piaug_nav.core.mapping.pipeline import MapPipeline
        return MapPipeline(config)

    def sweep(self, stamp_ns: int, points: np.ndarray, times: Optional[np.ndarray],
              image: Optional[np.ndarray]) -> Optional[MapFrame]:
        """Add a lidar-frame sweep with its header stamp and point times (s); return the maps."""
        finite = np.isfinite(points).all(axis=1)
        points = points[finite]
        times = None if times is None else times[finite]
        if self.registration == 'kiss_icp':
            return self._kiss(stamp_ns, points, times, image)
        if times is None or len(times) == 0 or not np.isfinite(times).all():
            times = np.zeros(len(points))
        end_ns = stamp_ns + int(round(float(times.max(initial=0.0)) * 1e9))
        bins = np.rint(times / TIME_BIN).astype(np.int64)
        keys, inverse = np.unique(bins, return_inverse=True)
        poses = self.pose_at(np.concatenate([stamp_ns + np.rint(keys * TIME_BIN * 1e9)
                                             .astype(np.int64), [end_ns]]))
        if poses is None:
            self.skipped += 1
            return None
        sensor = poses[:-1] @ self.mount  # (B, 4, 4) T_odom_lidar per time bin
        odom = np.einsum('nij,nj->ni', sensor[inverse, :3, :3], points) \
            + sensor[inverse, :3, 3]
        maps = self.pipeline.add(odom, poses[-1], end_ns * 1e-9, image)
        return to_frame(maps.rgb, maps.heights, maps.valid)

    def _kiss(self, stamp_ns, points, times, image) -> Optional[MapFrame]:
        from piaug_nav.core.mapping.odometry import Skipped
        if self.pipeline is None:
            start = self.pose_at(np.array([stamp_ns]))
            if start is None:
                self.skipped += 1
                return None
            config = dataclasses.replace(self.config, initial_pose=pose_to_values(start[0]))
            self.pipeline = self._make(config)
        maps = self.pipeline.process(points, times, stamp_ns * 1e-9, image)
        if isinstance(maps, Skipped):
            self.skipped += 1
            return None
        return to_frame(maps.rgb, maps.heights, maps.valid)


def topic_maps(heights: np.ndarray, valid: np.ndarray, rgb: Optional[np.ndarray],
               flip: bool) -> MapFrame:
    """Return the map frame of a bag's height layers (4, H, W) and RGB map (h, w, 3) or None."""
    import cv2
    h, w = valid.shape
    if rgb is None:
        rgb = np.zeros((h, w, 3), np.uint8)
    elif rgb.shape[:2] != (h, w):
        rgb = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA)
    if flip:
        heights, valid, rgb = heights[:, ::-1, ::-1], valid[::-1, ::-1], rgb[::-1, ::-1]
    return to_frame(np.ascontiguousarray(rgb), np.ascontiguousarray(heights, np.float32),
                    np.ascontiguousarray(valid))
