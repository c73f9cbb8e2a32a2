"""Turn ROS 1 / ROS 2 bags into a dataset of training sequences (X_k, U_k, Y_k, O_k).

Every stream is put on the dt = 0.1 s grid (header stamps; zero-order hold, the lab
converter's rule or interpolation, per stream); the local maps come from map_node's mapping
core on the lidar and camera (or from the bag's own map topics). Topics, offsets, horizon and
alignment are read from --params (node ``extract``); the map core's from the file it names
(params/map_node.yaml). The conventions (``conventions.twist_frame``, ``heading_offset``:
``auto`` = detected from each bag's odometry, logged with the residuals; a bag that cannot
decide them is refused) come from --params; a simulator bag's metadata YAML beside it sets
its own. For TartanDrive bags add params/tartandrive.yaml (a later --params overrides).
Extraction resumes: bags already in DATASET are skipped; a bad bag is reported in one line
and the others are kept. Example:

  piaug extract runs/bags/*.bag --out runs/data/train --params params/extract.yaml
  piaug extract td/*.bag --out runs/data/td --params params/extract.yaml params/tartandrive.yaml
"""

import argparse
import pathlib
import shlex
import sys
import time

from piaug_nav.core import paths
from piaug_nav.core.errors import UserError
from piaug_nav.core.paths import not_a_file
from piaug_nav.tools.commands import argtypes


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the extract options."""
    parser.add_argument('bags', nargs='+', type=argtypes.path,
                        help='ROS 1 .bag files and/or ROS 2 bag directories')
    parser.add_argument('--out', required=True, type=argtypes.path, help='dataset directory')
    parser.add_argument('--params', type=argtypes.path, nargs='+', default=[pathlib.Path(
        'params/extract.yaml')], help='extraction parameters, later files override earlier '
        'ones (default params/extract.yaml)')
    parser.add_argument('--quiet', action='store_true', help='no progress bars')


def _configs(args: argparse.Namespace):
    from piaug_nav.core.config import load_config
    from piaug_nav.core.data.config import ExtractConfig
    from piaug_nav.core.mapping.pipeline import MapNodeConfig
    files = [paths.resolve(str(one)) for one in args.params]  # else the package's params/
    for given, one in zip(args.params, files):
        if not one.is_file():
            raise UserError(f'--params {given} {not_a_file(one)}')
    config = load_config(files, 'extract', ExtractConfig)
    node_params = config.maps.map_node_params
    if not node_params:
        return config, MapNodeConfig()
    path = pathlib.Path(node_params)
    if not path.is_absolute() and not path.exists():
        path = files[0].parent.parent / node_params  # relative to the repository root
    return config, load_config(path, 'map_node', MapNodeConfig)


def run(args: argparse.Namespace) -> int:
    """Extract the bags; print one line per bag and the throughput."""
    config, map_config = _configs(args)
    if args.out.exists() and not args.out.is_dir():
        raise UserError(f'--out {args.out} exists and is not a directory')
    from tqdm import tqdm

    from piaug_nav.core.data.extract import extract
    bars = []

    def progress_factory(total: int, label: str):
        bar = tqdm(total=total, unit='msg', file=sys.stderr, disable=args.quiet,
                   desc=f'extract {label}', leave=False)
        bars.append(bar)
        return bar.update

    def warn(text: str) -> None:
        print(f'piaug extract: warning: {text}', file=sys.stderr)

    def info(text: str) -> None:
        print(f'piaug extract: {text}', file=sys.stderr)

    command = ' '.join(['piaug', 'extract'] + [shlex.quote(str(b)) for b in args.bags]
                       + ['--out', str(args.out), '--params']
                       + [str(p) for p in args.params])
    start = time.perf_counter()
    try:
        results, errors = extract(list(args.bags), args.out, config, map_config,
                                  progress_factory, warn, command, info)
    finally:
        for bar in bars:
            bar.close()
    seconds = time.perf_counter() - start
    new = [r for r in results if not r.skipped]
    for r in results:
        state = 'already extracted' if r.skipped else f'{r.seconds:.1f} s'
        print(f'{r.bag}: {r.frames} steps, {r.valid} valid, {r.sequences} sequences '
              f'(T = {config.horizon}), {state}')
    sequences = sum(r.sequences for r in new)
    if new:
        print(f'extracted {len(new)} bag(s), {sequences} sequences in {seconds:.1f} s '
              f'({sequences / max(seconds, 1e-9):.1f} sequences/s) into {args.out}')
    if errors:
        for line in errors[:-1]:
            print(f'piaug extract: error: {line}', file=sys.stderr)
        raise UserError(errors[-1] + (f' ({len(errors)} bags failed)' if len(errors) > 1
                                      else ''))
    return 0
