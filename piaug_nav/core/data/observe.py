"""Pass 2 of extraction: FPV images and lidar sweeps (or bag maps) held on the grid.

Messages are replayed in stamp order (a heap over ``reorder_window``); every grid step takes
the latest image and local map, at most ``max_age`` old (zero-order hold). Sweeps go through
map_node's mapping core (``maps.LidarMaps``), coloured by the image closest to them.
"""

import heapq
from typing import Callable, Dict, Optional, Tuple

import numpy as np

from piaug_nav.core.data import bagread, grid
from piaug_nav.core.data.config import ExtractConfig
from piaug_nav.core.data.maps import LidarMaps, MapFrame, topic_maps

Warn = Callable[[str], None]
Progress = Callable[[int], None]


class Observer:
    """Replays images and sweeps (or map topics) in stamp order; holds them on the grid."""

    def __init__(self, config: ExtractConfig, times: np.ndarray, arrays: Dict[str, np.ndarray],
                 lidar: Optional[LidarMaps], image_age_ns: int) -> None:
        self.c, self.times, self.arrays, self.lidar = config, times, arrays, lidar
        self.next_slot = 0
        self.image: Optional[Tuple[int, np.ndarray, np.ndarray]] = None  # stamp, raw, tensor
        self.maps: Optional[Tuple[int, MapFrame]] = None
        self.rgb_map: Optional[Tuple[int, np.ndarray]] = None
        self.image_age_ns = image_age_ns  # map_node's max_image_age for colouring
        self.image_valid = np.zeros(len(times), bool)
        self.maps_valid = np.zeros(len(times), bool)

    def emit_until(self, stamp: int) -> None:
        """Fill every grid step before ``stamp`` with the latest image and maps."""
        c, ns = self.c, grid.NS
        while self.next_slot < len(self.times) and self.times[self.next_slot] < stamp:
            k, t = self.next_slot, self.times[self.next_slot]
            if self.image is not None and t - self.image[0] <= c.image.max_age * ns:
                self.arrays['image'][k] = self.image[2]
                self.image_valid[k] = True
            if self.maps is not None and t - self.maps[0] <= c.maps.max_age * ns:
                self.arrays['maps_rgb'][k] = self.maps[1].rgb
                self.arrays['maps_height'][k] = self.maps[1].heights
                self.maps_valid[k] = True
            self.next_slot += 1

    def event(self, stamp: int, kind: str, payload) -> None:
        """Apply one decoded message (in stamp order)."""
        self.emit_until(stamp)
        if kind == 'image':
            from piaug_nav.core.dynamics.observations import image_to_tensor
            tensor = image_to_tensor(payload).numpy()
            self.image = (stamp, payload, np.rint(tensor * 255.0).astype(np.uint8))
        elif kind == 'sweep':
            header, points, times = payload
            image = None
            if self.image is not None and abs(stamp - self.image[0]) <= self.image_age_ns:
                image = self.image[1]
            frame = self.lidar.sweep(header, points, times, image)
            if frame is not None:
                self.maps = (stamp, frame)
        elif kind == 'rgb_map':
            self.rgb_map = (stamp, payload)
        elif kind == 'height_map':
            heights, valid = payload
            rgb = None
            if self.rgb_map is not None and abs(stamp - self.rgb_map[0]) <= \
                    self.c.maps.max_age * grid.NS:
                rgb = self.rgb_map[1]
            self.maps = (stamp, topic_maps(heights, valid, rgb, self.c.maps.flip))


def _decode_observation(name: str, msg, t: int, config: ExtractConfig):
    """Return (stamp ns, kind, payload) of an image, sweep or map message."""
    stamp = bagread.stamp_ns(msg, t)
    if name == 'image':
        return stamp, 'image', bagread.image(msg)
    if name == 'rgb_map':
        return stamp, 'rgb_map', bagread.image(msg)
    if name == 'height_map':
        return stamp, 'height_map', bagread.gridmap(msg, ('min', 'max', 'mean', 'std'),
                                                    config.maps.height_layer,
                                                    config.maps.empty_value)
    points, times = bagread.cloud(msg)
    end = 0.0 if times is None or len(times) == 0 else float(np.nanmax(times))
    return stamp + int(round(max(end, 0.0) * 1e9)), 'sweep', (stamp, points, times)


def observe(reader, connections: list, names: Dict[str, str], observer: Observer,
            config: ExtractConfig, progress: Progress, warn: Warn) -> None:
    """Run pass 2: decode, reorder by stamp within the window, hand events to ``observer``."""
    window = int(config.reorder_window * grid.NS)
    heap: list = []
    bad = 0
    for i, (topic, t, msg) in enumerate(bagread.messages(reader, connections)):
        try:
            stamp, kind, payload = _decode_observation(names[topic], msg, t, config)
        except (AttributeError, TypeError, ValueError) as exc:
            if bad == 0:
                warn(f'skipping malformed {topic} messages: {bagread.one_line(exc)}')
            bad += 1
            continue
        heapq.heappush(heap, (stamp, i, kind, payload))
        while heap and heap[0][0] <= t - window:
            observer.event(*_pop(heap))
        progress(1)
    while heap:
        observer.event(*_pop(heap))
    observer.emit_until(np.iinfo(np.int64).max)
    if bad > 1:
        warn(f'{bad} malformed image/lidar/map messages skipped in all')


def _pop(heap: list):
    stamp, _, kind, payload = heapq.heappop(heap)
    return stamp, kind, payload
