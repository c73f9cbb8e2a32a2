"""Inspect bags before extracting them: what a user runs first on a new bag.

Per bag: duration; every topic with its type, count, rate and largest gap (bag receive
times); image encodings and sizes; point cloud fields; the twist frame and heading offset
detected from the odometry, with their residuals (docs/conventions.md); whether every stream
``piaug extract`` needs (its --params) is present; a one-line verdict. Markdown on stdout, or
JSON with --json (strict: a value that could not be measured is null). An unreadable bag is
one line on stderr and exit code 2; the readable bags given with it are still reported. For
example:

  piaug inspect td/run.bag
  piaug inspect runs/bags/*.bag --json > inspect.json
"""

import argparse
import json
import pathlib

from piaug_nav.core.errors import UserError
from piaug_nav.tools.commands import argtypes


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the inspect options."""
    parser.add_argument('bags', nargs='+', type=argtypes.path,
                        help='ROS 1 .bag files and/or ROS 2 bag directories')
    parser.add_argument('--params', type=argtypes.path, nargs='+', default=[
        pathlib.Path('params/extract.yaml'), pathlib.Path('params/tartandrive.yaml')],
        help='extract parameters: topics and conventions (default params/extract.yaml '
        'params/tartandrive.yaml)')
    parser.add_argument('--json', action='store_true', help='JSON instead of Markdown')


def run(args: argparse.Namespace) -> int:
    """Inspect every bag; print the reports."""
    from piaug_nav.core import paths
    from piaug_nav.core.config import load_config
    from piaug_nav.core.data.baginfo import inspect_bag, markdown
    from piaug_nav.core.data.config import ExtractConfig
    files = [p if p.is_file() else paths.resolve(str(p)) for p in args.params]
    for one in files:
        if not one.is_file():
            raise UserError(f'--params {one} {paths.not_a_file(one)}')
    config = load_config(files, 'extract', ExtractConfig)
    from piaug_nav.tools.experiments.figure8_report import clean
    reports, errors = [], []
    for bag in args.bags:
        try:
            reports.append(inspect_bag(bag, config))
        except UserError as exc:
            text = str(exc)
            errors.append(text if str(bag) in text else f'{bag}: {text}')
    if reports and args.json:
        print(json.dumps(clean(reports if len(reports) > 1 else reports[0]), indent=1))
    elif reports:
        print('\n'.join(markdown(r) for r in reports))
    if errors:  # after the readable bags' reports: every unreadable one, one line each
        raise UserError(errors[0] if len(errors) == 1 else
                        f'{len(errors)} of {len(args.bags)} bags unreadable: '
                        + '; '.join(errors))
    return 0
