"""Helper process: ``piaug <argv>`` with the training loss of one torchrun rank made NaN.

    python -m torch.distributed.run --standalone --nproc_per_node=2 \
        test/helpers/faulty_train.py --nan-rank 1 train --method piaug ...
        every loss of rank 1 is NaN (a divergence in its shard only); the other ranks'
        losses stay finite. The run must end on every rank with one line, not hang.

Everything else is ``piaug``'s own ``main``.
"""

import argparse
import os
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent.parent))

from piaug_nav.core.training import train as training  # noqa: E402
from piaug_nav.tools import cli  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument('--nan-rank', type=int, required=True)
    ours, rest = parser.parse_known_args()
    if int(os.environ.get('RANK', '0')) == ours.nan_rank:
        real = training.batch_loss

        def nan_loss(*args):
            loss, l_d, l_p = real(*args)
            return loss * float('nan'), l_d, l_p
        training.batch_loss = nan_loss
    return cli.main(rest)


if __name__ == '__main__':
    sys.exit(main())
