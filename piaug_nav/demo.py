"""``make demo``: the project's main job.

The main job is the closed-loop figure-8 experiment (paper Table III) with the shipped PIAug
model and with the KBM, run through the real node graph. Until the pieces it needs land, this
says what it will run and what exists now, and does not pretend to run it.
"""

import shutil
import sys

from piaug_nav import cli, paths


def main() -> int:
    """Print what the demo will run and which of its pieces are implemented."""
    print('piaug_nav demo: closed-loop figure-8 (paper Table III), KBM vs PIAug, goal radius '
          '4 m and 1 m, through sim_node, costmap_node, map_node and mppi_node.')
    missing = [name for name, module, _, _ in cli.COMMANDS if not module]
    models = sorted(p.name for p in paths.models_dir().glob('*.pt'))
    print(f'  shipped models: {", ".join(models) or "none yet"}')
    print(f'  piaug commands not implemented yet: {", ".join(missing) or "none"}')
    if missing or 'piaug.pt' not in models:
        print('The figure-8 experiment is not available yet (issue #8 lands it). Nothing was '
              'run. The set-up is complete: `make test` runs the test suite.')
        return 0
    exe = shutil.which('piaug') or 'piaug'
    print(f'Run: {exe} figure8 --model models/piaug.pt --goal-radius 4 --runs 3')
    return 0


if __name__ == '__main__':
    sys.exit(main())
