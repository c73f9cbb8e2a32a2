"""Bags -> a dataset of sequences {X_k, U_k, Y_k, O_k} on the dt grid (paper III-C, V-A).

One bag at a time, in two passes over it:
1. odometry, steering feedback and /cmd are read and put on the grid (``grid.align``): the
   16-d network state (``dynamics.state.odometry_to_state``: heading offset, body-frame
   twist, wheel angle from Talon units) and the action [throttle, steer];
2. the FPV images and the lidar sweeps (or the bag's own map topics) are replayed in stamp
   order (within ``reorder_window``) through the mapping core (``maps.LidarMaps``), and every
   grid step takes the latest image and local map (zero-order hold, at most ``max_age`` old).
Layout of DATASET (all arrays ``.npy``, opened memory-mapped by ``dataset.Dataset``)::

    dataset.json                      index: parameters, bags, counts (written last, atomically)
    bags/<id>/states.npy   (N, 16) float64   network state at each grid step
              actions.npy  (N, 2)  float32   [throttle, steer] held from that step
              stamps.npy   (N,)    int64     grid times, ns
              valid.npy    (N,)    bool      every stream fresh at that step
              image.npy    (N, 3, 128, 128) uint8     FPV, x / 255 = the network input
              maps_rgb.npy (N, 3, 64, 64)   uint8     local RGB map
              maps_height.npy (N, 4, 64, 64) float16  min, max, mean, std (m)
              sequences.npy structured: start, split, speed, pitch, yaw_rate, V, Theta, Psi
              meta.json                       source, counts, timing (written last)

A bag is written to ``bags/.partial-<id>-<pid>`` and renamed when complete, so a finished
bag is skipped on the next run (same source file, same parameters) and a killed run leaves
only a partial folder, which the next run removes.
"""

import heapq
import json
import math
import os
import pathlib
import shutil
import time
from typing import Callable, Dict, List, NamedTuple, Optional, Tuple

import numpy as np

from piaug_nav.data import bagread, grid
from piaug_nav.data.config import ExtractConfig
from piaug_nav.data.dataset import FORMAT, sequence_table, VERSION
from piaug_nav.data.maps import LidarMaps, MapFrame, topic_maps
from piaug_nav.errors import UserError
from piaug_nav.fileio import write_text_atomic

Warn = Callable[[str], None]
Progress = Callable[[int], None]  # called with the number of messages just processed
IMAGE_SHAPE, MAP_SIZE = (3, 128, 128), 64
STATE_TOPICS = ('odometry', 'steering', 'cmd')


class BagResult(NamedTuple):
    """What one bag added to the dataset (or why it was skipped)."""

    bag: str
    frames: int
    valid: int
    sequences: int
    seconds: float
    skipped: bool  # already in the dataset


def bag_id(path: pathlib.Path) -> str:
    """Return the id of a bag in the dataset: its file or directory name without .bag."""
    return path.name[:-4] if path.name.endswith('.bag') else path.name


def source_signature(path: pathlib.Path) -> Dict[str, object]:
    """Return what identifies a bag's content for resuming: path, bytes, newest mtime."""
    files = [path] if path.is_file() else sorted(p for p in path.rglob('*') if p.is_file())
    stats = [p.stat() for p in files]
    return {'path': str(path.resolve()), 'bytes': sum(s.st_size for s in stats),
            'mtime_ns': max((s.st_mtime_ns for s in stats), default=0)}


def sim_metadata(path: pathlib.Path) -> Optional[dict]:
    """Return the ``run`` section of a simulator bag's metadata YAML (<stem>.yaml), if any."""
    import yaml
    meta = path.parent / f'{bag_id(path)}.yaml'
    if not meta.is_file():
        return None
    try:
        run = (yaml.safe_load(meta.read_text()) or {}).get('run')
    except (OSError, yaml.YAMLError, AttributeError):
        return None
    return run if isinstance(run, dict) and 'heading_offset' in run else None


# ---------------------------------------------------------------- pass 1: state and action
def read_streams(reader, connections: list, topics: Dict[str, str], progress: Progress,
                 warn: Warn) -> Dict[str, Tuple[np.ndarray, np.ndarray]]:
    """Return {name: (stamps (M,) ns sorted, values (M, D))} of the state and action topics."""
    decode = {'odometry': bagread.odometry, 'steering': lambda m: [bagread.scalar(m)],
              'cmd': bagread.command}
    by_topic = {topic: name for name, topic in topics.items()}
    data: Dict[str, Tuple[list, list]] = {name: ([], []) for name in topics}
    bad = count = 0
    for count, (topic, t, msg) in enumerate(bagread.messages(reader, connections), 1):
        if count % 500 == 0:
            progress(500)
        try:
            value = decode[by_topic[topic]](msg)
        except (AttributeError, TypeError, ValueError):
            bad += 1
            continue
        data[by_topic[topic]][0].append(bagread.stamp_ns(msg, t))
        data[by_topic[topic]][1].append(value)
    progress(count % 500)
    if bad:
        warn(f'{bad} malformed state/command messages skipped')
    return {name: grid.sort_stream(np.array(s, np.int64), np.array(v, np.float64))
            for name, (s, v) in data.items()}


def _quaternion_matrix(q: np.ndarray) -> np.ndarray:
    """Return (N, 3, 3) rotations of (N, 4) unit quaternions (x, y, z, w)."""
    x, y, z, w = q.T
    return np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
                     2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
                     2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
                    axis=-1).reshape(-1, 3, 3)


def states_on_grid(streams, times: np.ndarray, config: ExtractConfig,
                   heading_offset: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (states (N, 16) float64, actions (N, 2), valid (N,)) at the grid times."""
    import torch

    from piaug_nav.dynamics.state import odometry_to_state, talon_to_delta
    c, ns = config, grid.NS
    odom, ok_o = grid.align(*streams['odometry'], times, c.odometry.method,
                            int(c.odometry.max_age * ns), quaternions=slice(3, 7))
    steer, ok_s = grid.align(*streams['steering'], times, c.steering.method,
                             int(c.steering.max_age * ns))
    cmd, ok_c = grid.align(*streams['cmd'], times, c.cmd.method, int(c.cmd.max_age * ns))
    odom[:, :3] = grid.moving_average(odom[:, :3], c.smooth_position)
    quat = odom[:, 3:7] / np.linalg.norm(odom[:, 3:7], axis=1, keepdims=True).clip(1e-12)
    linear, angular = odom[:, 7:10], odom[:, 10:13]
    if c.twist_frame == 'world':  # to the odometry child frame: v_c = R_wc^T v_w
        r = _quaternion_matrix(quat)
        linear = np.einsum('nji,nj->ni', r, linear)
        angular = np.einsum('nji,nj->ni', r, angular)
    as_t = (lambda a: torch.as_tensor(np.ascontiguousarray(a), dtype=torch.float64))
    delta = talon_to_delta(as_t(steer[:, 0]))
    states = odometry_to_state(as_t(odom[:, :3]), as_t(quat), as_t(linear), as_t(angular),
                               delta, heading_offset).numpy()
    valid = ok_o & ok_s & ok_c & np.isfinite(states).all(axis=1) & np.isfinite(cmd).all(axis=1)
    return states, cmd.astype(np.float32), valid


def pose_function(odometry: Tuple[np.ndarray, np.ndarray], heading_offset: float,
                  max_gap_ns: int):
    """Return pose_at(t (K,) ns) -> (K, 4, 4) T_odom_vehicle, or None outside the odometry."""
    stamps, values = odometry
    c, s = math.cos(heading_offset), math.sin(heading_offset)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def pose_at(t: np.ndarray) -> Optional[np.ndarray]:
        v, ok = grid.align(stamps, values, np.asarray(t, np.int64), 'interpolate', max_gap_ns,
                           quaternions=slice(3, 7))
        if not ok.all():
            return None
        poses = np.tile(np.eye(4), (len(t), 1, 1))
        poses[:, :3, :3] = _quaternion_matrix(v[:, 3:7]) @ rz  # R_wb = R_wc Rz(offset)
        poses[:, :3, 3] = v[:, :3]
        return poses
    return pose_at


# ---------------------------------------------------------------- pass 2: observations
class _Observer:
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
            from piaug_nav.dynamics.observations import image_to_tensor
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


def observe(reader, connections: list, names: Dict[str, str], observer: _Observer,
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


# ---------------------------------------------------------------- one bag
def _topics(config: ExtractConfig, selection_topics: List[str]) -> Dict[str, str]:
    """Return {stream name: topic} of the observation topics pass 2 reads."""
    c, out = config, {}
    if c.image.topic:
        out['image'] = c.image.topic
    source = c.maps.source
    if source == 'auto':
        has_maps = c.maps.height_map_topic in selection_topics
        source = 'topic' if has_maps else 'lidar'
    if source == 'lidar':
        out['lidar'] = c.maps.lidar_topic
    elif source == 'topic':
        out['height_map'] = c.maps.height_map_topic
        if c.maps.rgb_map_topic:
            out['rgb_map'] = c.maps.rgb_map_topic
    return out


def _map_source(observation_topics: Dict[str, str]) -> str:
    if 'lidar' in observation_topics:
        return 'lidar'
    return 'topic' if 'height_map' in observation_topics else 'none'


def _open_arrays(folder: pathlib.Path, n: int) -> Dict[str, np.ndarray]:
    from numpy.lib.format import open_memmap
    shapes = {'image': ((n,) + IMAGE_SHAPE, np.uint8),
              'maps_rgb': ((n, 3, MAP_SIZE, MAP_SIZE), np.uint8),
              'maps_height': ((n, 4, MAP_SIZE, MAP_SIZE), np.float16)}
    return {name: open_memmap(folder / f'{name}.npy', mode='w+', dtype=dtype, shape=shape)
            for name, (shape, dtype) in shapes.items()}


def extract_bag(path: pathlib.Path, folder: pathlib.Path, config: ExtractConfig, map_config,
                progress_factory: Callable[[int, str], Progress], warn: Warn) -> Dict:
    """
    Extract one bag into ``folder`` (created; the caller renames it when this returns).

    :param map_config: ``MapNodeConfig`` of the mapping core
    :param progress_factory: (total messages, label) -> progress callback
    :return: the bag's meta.json content
    """
    start = time.perf_counter()
    c = config
    reader = bagread.open_bag(path)
    try:
        all_topics = sorted({con.topic for con in reader.connections})
        observation = _topics(c, all_topics)
        state_topics = {name: getattr(c, name).topic for name in STATE_TOPICS}
        wanted = list(state_topics.values()) + list(observation.values())
        sel = bagread.select(reader, wanted)
        skipped = [f'{t} (unused)' for t in sel.ignored] + \
            [f'{t} (no type definition)' for t in sel.undecodable]
        if skipped:
            warn(f'skipping {len(skipped)} topic(s): {", ".join(skipped)}')
        if sel.missing:
            raise bagread.BagError(f'{path.name} has no {", ".join(sel.missing)} (topics are '
                                   'set in the extract params)')
        run = sim_metadata(path) if c.use_sim_metadata else None
        heading_offset = float(run['heading_offset']) if run else c.heading_offset
        total = sum(con.msgcount for cons in sel.connections.values() for con in cons)
        progress = progress_factory(total, bag_id(path))
        state_cons = [con for t in state_topics.values() for con in sel.connections[t]]
        streams = read_streams(reader, state_cons, state_topics, progress, warn)
        for name, (stamps, _) in streams.items():
            if len(stamps) == 0:
                raise bagread.BagError(f'{path.name}: no readable {state_topics[name]} message')
        dt_ns = int(round(c.dt * grid.NS))
        times = grid.grid_times([s[0] for s, _ in streams.values()],
                                [s[-1] for s, _ in streams.values()], dt_ns)
        states, actions, valid = states_on_grid(streams, times, c, heading_offset)
        folder.mkdir(parents=True)
        arrays = _open_arrays(folder, len(times))
        lidar = None
        if 'lidar' in observation:
            pose_at = pose_function(streams['odometry'], heading_offset,
                                    int(c.odometry.max_age * grid.NS))
            lidar = LidarMaps(map_config, c.maps.registration, pose_at)
        observer = _Observer(c, times, arrays, lidar, int(map_config.max_image_age * grid.NS))
        if observation:
            names = {topic: name for name, topic in observation.items()}
            cons = [con for t in observation.values() for con in sel.connections[t]]
            observe(reader, cons, names, observer, c, progress, warn)
    finally:
        reader.close()
    if 'image' in observation:
        valid &= observer.image_valid
    if _map_source(observation) != 'none':
        valid &= observer.maps_valid
    for array in arrays.values():
        array.flush()
    del arrays
    table = sequence_table(states, valid, c.horizon, c.stride, c.val_fraction, c.dt)
    for name, array in (('states', states), ('actions', actions), ('stamps', times),
                        ('valid', valid), ('sequences', table)):
        np.save(folder / f'{name}.npy', array)
    seconds = time.perf_counter() - start
    meta = {'id': bag_id(path), 'source': source_signature(path),
            'format': bagread.bag_format(path), 'frames': int(len(times)),
            'valid_frames': int(valid.sum()), 'sequences': int(len(table)),
            'duration_s': float(len(times) * c.dt), 'heading_offset': heading_offset,
            'heading_offset_from': 'simulator metadata' if run else 'params',
            'label': str(run.get('label', '')) if run else '',
            'profile': str(run.get('profile', '')) if run else '',
            'maps_source': _map_source(observation),
            'sweeps_skipped': lidar.skipped if lidar else 0,
            'topics': {**state_topics, **observation}, 'skipped_topics': skipped,
            'seconds': seconds}
    write_text_atomic(folder / 'meta.json', json.dumps(meta, indent=1))
    return meta


# ---------------------------------------------------------------- the dataset
def _params_key(config: ExtractConfig, map_config) -> Dict:
    from piaug_nav.config import flatten
    return {'extract': flatten(config), 'map_node': flatten(map_config)}


def _load_index(out: pathlib.Path) -> Optional[Dict]:
    path = out / 'dataset.json'
    if not path.is_file():
        return None
    try:
        index = json.loads(path.read_text())
    except (OSError, ValueError):
        raise UserError(f'{path} is not a readable dataset index') from None
    if index.get('format') != FORMAT:
        raise UserError(f'{out} holds something else than a piaug dataset')
    return index


def _write_index(out: pathlib.Path, params: Dict, metas: List[Dict], command: str) -> None:
    labels = sorted({m['label'] for m in metas if m['label']})
    index = {'format': FORMAT, 'version': VERSION, 'label': '; '.join(labels),
             'command': command, 'params': params,
             'bags': [{k: m[k] for k in ('id', 'frames', 'valid_frames', 'sequences',
                                         'duration_s', 'heading_offset', 'profile',
                                         'maps_source', 'label')} for m in metas]}
    write_text_atomic(out / 'dataset.json', json.dumps(index, indent=1))


def _existing(out: pathlib.Path, ids: List[str]) -> Dict[str, Dict]:
    metas = {}
    for bid in ids:
        meta = out / 'bags' / bid / 'meta.json'
        if meta.is_file():
            try:
                metas[bid] = json.loads(meta.read_text())
            except (OSError, ValueError):
                continue
    return metas


def extract(bags: List[pathlib.Path], out: pathlib.Path, config: ExtractConfig, map_config,
            progress_factory: Callable[[int, str], Progress], warn: Warn,
            command: str = '') -> Tuple[List[BagResult], List[str]]:
    """
    Extract ``bags`` into the dataset ``out``; return (results, errors).

    Bags already in the dataset (same source and parameters) are skipped; a bag that fails
    is reported in ``errors`` (one line each) and the others are still extracted.
    """
    out = pathlib.Path(out)
    params = _params_key(config, map_config)
    index = _load_index(out)
    if index is not None and index.get('params') != params:
        raise UserError(f'{out} was extracted with other parameters; use a new --out')
    root = out / 'bags'
    root.mkdir(parents=True, exist_ok=True)
    for stale in root.glob('.partial-*'):  # a killed run's unfinished bag
        shutil.rmtree(stale, ignore_errors=True)
    ids = [bag_id(p) for p in bags]
    duplicates = sorted({i for i in ids if ids.count(i) > 1})
    if duplicates:
        raise UserError(f'several bags are named {", ".join(duplicates)}; rename them')
    known = [p.name for p in root.iterdir() if p.is_dir() and not p.name.startswith('.')]
    metas = _existing(out, sorted(set(known)))
    results, errors = [], []
    for path in bags:
        bid = bag_id(path)
        old = metas.get(bid)
        if old is not None and path.exists() and old['source'] == source_signature(path):
            results.append(BagResult(bid, old['frames'], old['valid_frames'], old['sequences'],
                                     0.0, True))
            continue
        folder = root / f'.partial-{bid}-{os.getpid()}'
        try:
            meta = extract_bag(path, folder, config, map_config, progress_factory, warn)
        except UserError as exc:
            shutil.rmtree(folder, ignore_errors=True)
            errors.append(f'{path}: {exc}')
            continue
        except BaseException:
            shutil.rmtree(folder, ignore_errors=True)
            raise
        final = root / bid
        if final.exists():
            shutil.rmtree(final)
        os.replace(folder, final)
        metas[bid] = meta
        _write_index(out, params, [metas[k] for k in sorted(metas)], command)
        results.append(BagResult(bid, meta['frames'], meta['valid_frames'], meta['sequences'],
                                 meta['seconds'], False))
    if metas:
        _write_index(out, params, [metas[k] for k in sorted(metas)], command)
    return results, errors
