"""Training vs evaluation coverage (issue 14).

Histograms of speed, pitch, roll, yaw rate, throttle and surface (PNG), a table of
percentiles and of the share of each evaluation set's frames outside the training data's
range (Markdown), and JSON. Example:

  piaug coverage --train build/models/data/train
      --eval build/models/data/eval_a build/models/data/eval_b --out docs/results/coverage
"""

import argparse
import json
import shlex

from piaug_nav.core.errors import UserError
from piaug_nav.tools.commands import argtypes


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the coverage options."""
    parser.add_argument('--train', required=True, type=argtypes.name,
                        help='training dataset (piaug extract)')
    parser.add_argument('--eval', nargs='+', required=True, type=argtypes.name,
                        help='evaluation datasets')
    parser.add_argument('--out', required=True, type=argtypes.path, help='report directory')


def run(args: argparse.Namespace) -> int:
    """Compute and write the coverage report."""
    if args.out.exists() and not args.out.is_dir():
        raise UserError(f'--out {args.out} exists and is not a directory')
    from piaug_nav.core.data.dataset import Dataset, relative
    from piaug_nav.core.evaluation.coverage import coverage, figure, markdown
    from piaug_nav.core.dynamics.modelfile import portable
    from piaug_nav.core.fileio import write_text_atomic
    from piaug_nav.core.fileio import make_output_dir
    train, evals = Dataset(args.train), [Dataset(d) for d in args.eval]
    names = [d.path.name for d in evals]
    if len(set(names + ['train'])) != len(names) + 1:
        raise UserError('evaluation datasets need distinct directory names other than train')
    make_output_dir(args.out)  # before the work: a report that cannot be written is lost
    result = coverage(train, evals)
    command = ' '.join(['piaug', 'coverage', '--train', shlex.quote(relative(args.train)),
                        '--eval'] + [shlex.quote(relative(d)) for d in args.eval]
                       + ['--out', relative(args.out)])
    try:
        figure(result, args.out / 'coverage.png')
        # no directory of the machine that made it (the working directory, <tmp>/, ~/)
        write_text_atomic(args.out / 'coverage.md', portable(markdown(result, command)))
        write_text_atomic(args.out / 'coverage.json',
                          json.dumps(portable({'command': command, **result}), indent=1))
    except OSError as exc:
        raise UserError(f'cannot write the report into --out {args.out}: '
                        f'{exc.strerror or exc}') from None
    print(f'wrote {args.out}/coverage.md, coverage.png, coverage.json')
    return 0
