"""Record a drive: driver + simulator -> bag, ground-truth sidecar and metadata (atomically).

Files in the output directory, for a stem ``<profile>_seed<seed>``:
  ``<stem>.bag`` (ROS 1) or ``<stem>/`` (ROS 2 bag directory),
  ``<stem>_truth.npz`` (every integration tick: ``simulator.TRUTH_FIELDS`` plus
  ``stamp_ns``, the absolute header-stamp clock),
  ``<stem>.yaml`` (metadata: all parameters and the seed, see ``metadata``).
Each is written under a temporary name and renamed when complete: the bag first, the truth
after it, the metadata last. An existing path of the run is replaced only when it is what
this tool writes there (a file; for a ROS 2 bag a directory holding only a bag): anything
else is refused before the drive starts (``check_targets``).
"""

import os
import pathlib
import shutil
import sys
from typing import Callable, NamedTuple, Optional, Tuple

import numpy as np

from piaug_nav import __version__
from piaug_nav.core.errors import UserError
from piaug_nav.core.sim import bag, metadata
from piaug_nav.core.sim.config import SimConfig
from piaug_nav.core.sim.course import figure8_course, random_start
from piaug_nav.core.sim.driver import Driver
from piaug_nav.core.sim.simulator import Simulator
from piaug_nav.core.sim.world import World

DRIVER_STREAM = 11
START_STREAM = 12  # the random start pose (driver.start: random)


class RunFiles(NamedTuple):
    """Paths of a recorded run."""

    bag: pathlib.Path
    truth: pathlib.Path
    metadata: pathlib.Path


def run_files(out_dir: pathlib.Path, stem: str, fmt: str) -> RunFiles:
    """Return where a run with ``stem`` goes."""
    return RunFiles(out_dir / (f'{stem}.bag' if fmt == 'ros1' else stem),
                    out_dir / f'{stem}_truth.npz', out_dir / f'{stem}.yaml')


BAG_STORAGE = ('.db3', '.mcap', '.db3-shm', '.db3-wal')  # what a ROS 2 bag directory holds


def is_ros2_bag_dir(path: pathlib.Path) -> bool:
    """Tell whether ``path`` is a directory holding a ROS 2 bag and nothing else (or nothing).

    A bag: ``metadata.yaml`` (rosbag2_bagfile_information) and its storage files, no other
    file or folder, so replacing it loses nothing that is not a previous bag.
    """
    try:
        entries = list(path.iterdir())
    except OSError:
        return False
    if not entries:
        return True
    names = {e.name for e in entries}
    if 'metadata.yaml' not in names or not all(e.is_file() for e in entries):
        return False
    if any(not n.endswith(BAG_STORAGE) for n in names - {'metadata.yaml'}):
        return False
    try:
        with open(path / 'metadata.yaml', 'rb') as f:
            head = f.read(4096)
    except OSError:
        return False
    return b'rosbag2_bagfile_information' in head


def check_targets(files: RunFiles, fmt: str) -> None:
    """Raise UserError when a path of the run exists and is not what this tool replaces.

    The bag of a ROS 1 run, the truth and the metadata must be files where they exist; a ROS
    2 bag must be a directory holding only a bag (``is_ros2_bag_dir``): anything else there
    is the user's and would be lost (or would fail the rename after the whole drive).
    """
    if fmt == 'ros2':
        if files.bag.is_symlink() or (files.bag.exists() and not (
                files.bag.is_dir() and is_ros2_bag_dir(files.bag))):
            raise UserError(f'{files.bag} exists and is not a ROS 2 bag directory; it is not '
                            'replaced: move it away or give another --name')
    elif files.bag.exists() and not files.bag.is_file():
        raise UserError(f'{files.bag} exists and is not a file; it is not replaced: move it '
                        'away or give another --name')
    for path in (files.truth, files.metadata):
        if path.exists() and not path.is_file():
            raise UserError(f'{path} exists and is not a file; it is not replaced: move it '
                            'away or give another --name')


def _replace(tmp: pathlib.Path, final: pathlib.Path) -> None:
    """Rename ``tmp`` onto ``final`` (a ROS 2 bag is a directory: swap it in)."""
    if tmp.is_dir() and final.exists():
        old = final.with_name(f'.{final.name}.old-{os.getpid()}')
        os.replace(final, old)
        os.replace(tmp, final)
        shutil.rmtree(old) if old.is_dir() else old.unlink()
    else:
        os.replace(tmp, final)


def record(config: SimConfig, duration: float, out_dir: pathlib.Path, fmt: str = 'ros1',
           stem: str = '', progress: Optional[Callable[[float], None]] = None,
           command: str = '') -> RunFiles:
    """Drive for ``duration`` seconds and write the run; return its files.

    :param progress: called with the simulated seconds done after every control period
    """
    out_dir = pathlib.Path(out_dir)
    stem = stem or f'{config.driver.profile}_seed{config.seed}'
    files = run_files(out_dir, stem, fmt)
    check_targets(files, fmt)
    out_dir.mkdir(parents=True, exist_ok=True)
    world = World.from_config(config)
    start = start_pose(config, world)
    sim = Simulator(config, world, start=start)
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, DRIVER_STREAM]))
    driver = Driver(config.driver, world, config.vehicle, rng, 1.0 / config.control_rate_hz,
                    start=start)
    steps = int(round(duration * config.control_rate_hz))
    # written under its final name inside a private folder, then moved: a ROS 2 bag's storage
    # file is named after its directory (and metadata.yaml names it), so writing the
    # directory under a temporary name left a hidden '.<stem>.partial-<pid>.db3' inside the
    # finished bag, which a 'cp <bag>/*' leaves behind
    partial = out_dir / f'.{files.bag.name}.partial-{os.getpid()}'
    if partial.exists():
        shutil.rmtree(partial) if partial.is_dir() else partial.unlink()
    partial.mkdir()
    tmp_bag = partial / files.bag.name
    try:
        with bag.BagWriter(tmp_bag, fmt, config) as writer:
            for k in range(steps):
                result = sim.step(*driver.act(sim.snapshot()))
                for message in result.messages:
                    writer.write(message)
                if progress is not None:
                    progress((k + 1) / config.control_rate_hz)
        truth = sim.truth()
        truth['stamp_ns'] = sim.start_ns + np.round(truth['t'] * 1e9).astype(np.int64)
        tmp_truth = partial / files.truth.name  # staged too: no truth without its bag
        with open(tmp_truth, 'wb') as f:
            np.savez_compressed(f, **truth)
            f.flush()
            os.fsync(f.fileno())
        check_targets(files, fmt)  # again: the drive took a while
        files.metadata.unlink(missing_ok=True)  # a previous run's: never beside the new bag
        _replace(tmp_bag, files.bag)
        os.replace(tmp_truth, files.truth)
    finally:
        shutil.rmtree(partial, ignore_errors=True)
    run = _run_info(config, duration, fmt, files, writer.counts, truth, driver, command,
                    start)
    metadata.write_metadata(files.metadata, config, run)
    umask = os.umask(0)
    os.umask(umask)
    for path in (files.truth, files.metadata):  # temp files are private; these are not
        path.chmod(0o666 & ~umask)
    return files


def start_pose(config: SimConfig, world: World) -> Tuple[float, float, float]:
    """Return the run's start pose (x, y, yaw): the origin, or ``driver.start: random``'s draw.

    The draw has a random stream of its own (START_STREAM), so the driver's and the sensors'
    streams are those of an origin start with the same seed.
    """
    if config.driver.start != 'random' or config.driver.profile == 'figure8':
        return 0.0, 0.0, 0.0
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, START_STREAM]))
    return random_start(world, rng, config.world.flat_radius)


def _run_info(config, duration, fmt, files, counts, truth, driver, command, start) -> dict:
    info = {
        'label': 'SIMULATED DATA (piaug_nav simulator, not a real vehicle)',
        'created_by': f'piaug_nav {__version__} piaug simulate',
        'command': command or ' '.join(sys.argv),
        'profile': config.driver.profile, 'seed': config.seed,
        'start_pose': [float(v) for v in start],
        'world_seed': config.world_seed, 'duration': float(duration), 'format': fmt,
        'bag': files.bag.name, 'truth': files.truth.name,
        'start_time': config.start_time, 'heading_offset': config.odom.heading_offset,
        'twist_frame': 'child',  # sim odometry: twist in the child frame (conventions.md)
        'topics': [{'name': tp.name, 'type': tp.msgtype, 'rate_hz': tp.rate_hz,
                    'count': counts[tp.name]} for tp in bag.topics(config)],
        'custom_types': dict(bag.CUSTOM_TYPES),
        'summary': {'mean_speed': float(np.mean(np.abs(truth['vx']))),
                    'max_speed': float(np.max(np.abs(truth['vx']), initial=0.0)),
                    'collision_ticks': int(truth['collision'].sum()),
                    'driver_recoveries': driver.recoveries},
    }
    if config.driver.profile == 'figure8':
        course = figure8_course()
        info['course'] = [[float(v) for v in p[:2]] + [float(y)]
                          for p, y in zip(course.positions, course.yaw)]
    return info
