"""Bags -> a dataset of sequences {X_k, U_k, Y_k, O_k} on the dt grid (paper III-C, V-A).

One bag at a time, in two passes over it (``streams``, ``observe``):
1. odometry, steering feedback and /cmd are read; the bag's conventions (twist frame,
   heading offset) are taken from a simulator bag's metadata, the params, or detected from
   the odometry (``data.conventions``; an undecidable bag is refused in one line); then
   everything is put on the grid (``grid.align``): the 16-d network state
   (``dynamics.state.odometry_to_state``) and the action [throttle, steer];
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

import json
import os
import pathlib
import shutil
import time
from typing import Callable, Dict, List, NamedTuple, Optional, Tuple

import numpy as np

from piaug_nav.core.data import bagread, conventions as conv, grid
from piaug_nav.core.data.config import ExtractConfig, TOPIC_MAPS_DIFFER
from piaug_nav.core.data.dataset import FORMAT, sequence_table, VERSION
from piaug_nav.core.data.maps import LidarMaps
from piaug_nav.core.data.observe import observe, Observer
from piaug_nav.core.data.streams import pose_function, read_streams, states_on_grid
from piaug_nav.core.errors import UserError
from piaug_nav.core.fileio import probe_write, write_text_atomic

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


def sim_conventions(run: Optional[dict]) -> dict:
    """Return the conventions a simulator bag's metadata sets (twist frame child if unsaid)."""
    if not run:
        return {}
    return {'heading_offset': float(run['heading_offset']),
            'twist_frame': str(run.get('twist_frame', 'child'))}  # the simulator's, always


def bag_conventions(config: conv.ConventionsConfig, odometry, given: dict
                    ) -> Tuple[conv.Resolved, Optional[conv.Detection]]:
    """
    Return the conventions of one bag and the detection (None if nothing was ``auto``).

    :param odometry: (stamps (M,) ns, values (M, 13)) of ``bagread.odometry``
    :raises bagread.BagError: the data cannot decide a convention left ``auto``
    """
    detection = _detect(odometry) if conv.needs_detection(config, given) else None
    resolved, why = conv.resolve(config, detection, given)
    if resolved is None:
        raise bagread.BagError(f'conventions undecidable: {why}; set conventions.twist_frame '
                               '/ conventions.heading_offset in the extract params')
    return resolved, detection


def given_contradicted(resolved: conv.Resolved, detection: Optional[conv.Detection],
                       odometry) -> str:
    """Return a warning if the data decide otherwise than conventions given, else ''.

    For the conventions given in params or by a simulator's metadata, also when the other
    one was detected: the detectors run (or ran) on the whole bag, and a convention they
    decide that differs from the one in force, or a twist frame in force that does not fit
    the motion at all, is named (the given one is still used). A detected convention
    agrees with itself.
    """
    if resolved.source == 'detected' or len(odometry[0]) < 3:
        return ''
    return conv.contradiction(resolved, detection if detection is not None
                              else _detect(odometry), "the bag's odometry")


def _detect(odometry) -> conv.Detection:
    """Run both detectors on (stamps (M,) ns, values (M, 13)) of ``bagread.odometry``."""
    stamps, values = odometry
    return conv.detect(stamps * 1e-9, values[:, :3], values[:, 3:7], values[:, 7:10])


# ---------------------------------------------------------------- one bag
def _topics(config: ExtractConfig, selection_topics: List[str]) -> Dict[str, str]:
    """Return {stream name: topic} of the observation topics pass 2 reads."""
    c, out = config, {}
    if c.image.topic:
        out['image'] = c.image.topic
    source = c.maps.source
    if source == 'auto':
        if c.maps.lidar_topic not in selection_topics and \
                c.maps.height_map_topic in selection_topics:
            raise bagread.BagError(f'no {c.maps.lidar_topic} for the maps, and '
                                   + TOPIC_MAPS_DIFFER)
        source = 'lidar'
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
                progress_factory: Callable[[int, str], Progress], warn: Warn,
                info: Optional[Warn] = None) -> Dict:
    """
    Extract one bag into ``folder`` (created; the caller renames it when this returns).

    :param map_config: ``MapNodeConfig`` of the mapping core
    :param progress_factory: (total messages, label) -> progress callback
    :param info: one line of information (the conventions in force); default ``warn``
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
        broken = {b.split(' ', 1)[0] for b in reader.broken}  # definitions that do not parse
        bad = 'its type definition does not parse'
        skipped = [f'{t} (unused; {bad})' if t in broken else f'{t} (unused)'
                   for t in sel.ignored] + \
            [f'{t} ({bad})' if t.split(' ', 1)[0] in broken else f'{t} (no type definition)'
             for t in sel.undecodable]
        if skipped:
            warn(f'skipping {len(skipped)} topic(s): {", ".join(skipped)}')
        if sel.missing:
            raise bagread.BagError(f'{path.name} has no {", ".join(sel.missing)} (topics are '
                                   'set in the extract params)')
        run = sim_metadata(path) if c.use_sim_metadata else None
        total = sum(con.msgcount for cons in sel.connections.values() for con in cons)
        progress = progress_factory(total, bag_id(path))
        state_cons = [con for t in state_topics.values() for con in sel.connections[t]]
        streams = read_streams(reader, state_cons, state_topics, progress, warn)
        for name, (stamps, _) in streams.items():
            if len(stamps) == 0:
                raise bagread.BagError(f'{path.name}: no readable {state_topics[name]} message')
        resolved, detection = bag_conventions(c.conventions, streams['odometry'],
                                              sim_conventions(run))
        (info or warn)(f'{bag_id(path)}: {conv.log_line(resolved, detection)}')
        contradicted = given_contradicted(resolved, detection, streams['odometry'])
        if contradicted:
            warn(f'{bag_id(path)}: {contradicted}')
        if detection is not None and 'detected' in resolved.source and \
                c.conventions.offset is None and not sim_conventions(run):
            reversing = detection.heading.reverse_warning()
            if reversing:
                warn(f'{bag_id(path)}: {reversing}')
        heading_offset = resolved.heading_offset
        dt_ns = int(round(c.dt * grid.NS))
        times = grid.grid_times([s[0] for s, _ in streams.values()],
                                [s[-1] for s, _ in streams.values()], dt_ns)
        states, actions, valid = states_on_grid(streams, times, c, resolved)
        folder.mkdir(parents=True)
        arrays = _open_arrays(folder, len(times))
        lidar = None
        if 'lidar' in observation:
            pose_at = pose_function(streams['odometry'], heading_offset,
                                    int(c.odometry.max_age * grid.NS))
            lidar = LidarMaps(map_config, c.maps.registration, pose_at)
        observer = Observer(c, times, arrays, lidar, int(map_config.max_image_age * grid.NS))
        if observation:
            names = {topic: name for name, topic in observation.items()}
            cons = [con for t in observation.values() for con in sel.connections[t]]
            observe(reader, cons, names, observer, c, progress, warn)
    finally:
        reader.close()
    state_valid = valid.copy()
    if 'image' in observation:
        valid &= observer.image_valid
    if _map_source(observation) != 'none':
        valid &= observer.maps_valid
    for array in arrays.values():
        array.flush()
    del arrays
    table = sequence_table(states, valid, c.horizon, c.stride, c.val_fraction, c.dt)
    why = invalid_steps(valid, state_valid, observer, observation)
    if len(table) == 0:
        raise bagread.BagError(f'no sequence of {c.horizon} valid steps ({why})')
    if valid.sum() < 0.5 * len(times):
        warn(f'{bag_id(path)}: {why}')
    for name, array in (('states', states), ('actions', actions), ('stamps', times),
                        ('valid', valid), ('sequences', table)):
        np.save(folder / f'{name}.npy', array)
    seconds = time.perf_counter() - start
    meta = {'id': bag_id(path), 'source': source_signature(path),
            'format': bagread.bag_format(path), 'frames': int(len(times)),
            'valid_frames': int(valid.sum()), 'sequences': int(len(table)),
            'duration_s': float(len(times) * c.dt), 'heading_offset': heading_offset,
            'heading_offset_from': resolved.source, 'twist_frame': resolved.twist_frame,
            'detection': _detection_meta(detection),
            'label': str(run.get('label', '')) if run else '',
            'profile': str(run.get('profile', '')) if run else '',
            'maps_source': _map_source(observation),
            'sweeps_skipped': lidar.skipped if lidar else 0,
            'topics': {**state_topics, **observation}, 'skipped_topics': skipped,
            'seconds': seconds}
    write_text_atomic(folder / 'meta.json', json.dumps(meta, indent=1))
    return meta


def invalid_steps(valid: np.ndarray, state_valid: np.ndarray, observer, observation) -> str:
    """Return how many grid steps are valid and which streams made the others invalid."""
    parts = [f'odometry, steering or cmd missing or stale: {int((~state_valid).sum())}']
    if 'image' in observation:
        parts.append(f'no fresh decodable image: {int((~observer.image_valid).sum())}')
    if _map_source(observation) != 'none':
        parts.append(f'no local maps: {int((~observer.maps_valid).sum())}')
    return (f'{int(valid.sum())} of {len(valid)} steps valid; invalid by stream: '
            + '; '.join(parts) + ' (max_age of each stream in the extract params)')


def _detection_meta(detection: Optional[conv.Detection]) -> Optional[Dict]:
    if detection is None:
        return None
    tw, hd = detection.twist, detection.heading
    return {'twist_frame': tw.frame, 'residual_child': tw.residual_child,
            'residual_world': tw.residual_world, 'twist_samples': tw.samples,
            'heading_offset': hd.offset, 'travel_minus_yaw': hd.mean,
            'heading_residual': hd.residual, 'heading_spread': hd.spread,
            'heading_samples': hd.samples}


# ---------------------------------------------------------------- the dataset
def _params_key(config: ExtractConfig, map_config) -> Dict:
    from piaug_nav.core.config import flatten
    return {'extract': flatten(config), 'map_node': flatten(map_config)}


def _load_index(out: pathlib.Path) -> Optional[Dict]:
    path = out / 'dataset.json'
    if not path.is_file():
        return None
    try:
        index = json.loads(path.read_text())
    except (OSError, ValueError):
        raise UserError(f'{path} is not a readable dataset index') from None
    if not isinstance(index, dict) or index.get('format') != FORMAT:
        raise UserError(f'{out} holds something else than a piaug dataset')
    return index


def _write_index(out: pathlib.Path, params: Dict, metas: List[Dict], command: str) -> None:
    labels = sorted({m['label'] for m in metas if m['label']})
    index = {'format': FORMAT, 'version': VERSION, 'label': '; '.join(labels),
             'command': command, 'params': params,
             'bags': [{k: m[k] for k in ('id', 'frames', 'valid_frames', 'sequences',
                                         'duration_s', 'heading_offset', 'twist_frame',
                                         'profile',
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
            command: str = '', info: Optional[Warn] = None) -> Tuple[List[BagResult], List[str]]:
    """
    Extract ``bags`` into the dataset ``out``; return (results, errors).

    Bags already in the dataset (same source and parameters) are skipped; a bag that fails
    is reported in ``errors`` (one line each) and the others are still extracted. An ``out``
    that cannot be created or written is a UserError before any bag is read; the folders
    this call created are removed again when no bag made it into the dataset.
    """
    out = pathlib.Path(out)
    params = _params_key(config, map_config)
    index = _load_index(out)
    if index is not None and index.get('params') != params:
        raise UserError(f'{out} was extracted with other parameters; use a new --out')
    root = out / 'bags'
    ids = [bag_id(p) for p in bags]
    duplicates = sorted({i for i in ids if ids.count(i) > 1})
    if duplicates:
        raise UserError(f'several bags are named {", ".join(duplicates)}; rename them')
    made = _make_dirs(root)  # the folders this run creates: removed again if no bag makes it
    try:
        results, errors, metas = _extract_all(bags, out, root, params, config, map_config,
                                              progress_factory, warn, command, info)
    except OSError as exc:  # writing the dataset (reading a bag is a UserError of its own)
        _remove_empty(made)
        raise UserError(f'cannot write the dataset {out}: {exc.strerror or exc}') from None
    except BaseException:
        _remove_empty(made)
        raise
    if not metas:
        _remove_empty(made)
    return results, errors


def _make_dirs(root: pathlib.Path) -> List[pathlib.Path]:
    """Create ``root`` and its missing parents; return those created (deepest first)."""
    missing = [p for p in [root, *root.parents] if not p.exists()]
    try:
        root.mkdir(parents=True, exist_ok=True)
        probe_write(root)
    except OSError as exc:
        _remove_empty(missing)
        raise UserError(f'cannot create the dataset --out {root.parent}: '
                        f'{exc.strerror or exc}') from None
    return missing


def _remove_empty(folders: List[pathlib.Path]) -> None:
    for folder in folders:  # deepest first; a folder that holds something stays
        try:
            folder.rmdir()
        except OSError:
            return


def _extract_all(bags, out, root, params, config, map_config, progress_factory, warn, command,
                 info):
    for stale in root.glob('.partial-*'):  # a killed run's unfinished bag
        shutil.rmtree(stale, ignore_errors=True)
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
            meta = extract_bag(path, folder, config, map_config, progress_factory, warn, info)
        except UserError as exc:
            shutil.rmtree(folder, ignore_errors=True)
            errors.append(str(exc) if str(path) in str(exc) else f'{path}: {exc}')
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
    return results, errors, metas
