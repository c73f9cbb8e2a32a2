"""Write a simulator parameter file with lighter sensors, for datasets made on small CPUs.

Only sensor resolution changes (lidar beams and azimuth steps, camera scale); the vehicle,
world, driver and noise parameters stay the simulator's defaults (DESIGN.md: nobody tunes
the simulator). The network sees 128 x 128 images and 64 x 64 maps of 0.1875 m cells either
way. Used by ``make models``::

  python -m piaug_nav.core.data.sim_params --out build/models/sim.yaml
"""

import argparse
import dataclasses
import sys
from typing import List, Optional

from piaug_nav.core.fileio import write_text_atomic


def light_config(beams: int, azimuth_steps: int, camera_scale: float):
    """Return the default SimConfig with the given lidar and camera resolution."""
    from piaug_nav.core.sim.config import SimConfig
    c = SimConfig()
    return dataclasses.replace(
        c, lidar_rig=dataclasses.replace(c.lidar_rig, beams=beams),
        lidar=dataclasses.replace(c.lidar, azimuth_steps=azimuth_steps),
        camera_rig=dataclasses.replace(c.camera_rig, scale=camera_scale))


def main(argv: Optional[List[str]] = None) -> int:
    """Write the parameter file."""
    parser = argparse.ArgumentParser(prog='python -m piaug_nav.core.data.sim_params',
                                     description=__doc__.split('\n')[0])
    parser.add_argument('--out', required=True)
    parser.add_argument('--beams', type=int, default=16)
    parser.add_argument('--azimuth-steps', type=int, default=360)
    parser.add_argument('--camera-scale', type=float, default=0.125)
    args = parser.parse_args(argv)
    from piaug_nav.core.sim.metadata import params_yaml
    config = light_config(args.beams, args.azimuth_steps, args.camera_scale)
    command = ' '.join(['python -m piaug_nav.core.data.sim_params'] + (argv or sys.argv[1:]))
    write_text_atomic(args.out, f'# {command}\n# simulator defaults with lighter sensors '
                      '(piaug_nav/core/data/sim_params.py)\n' + params_yaml(config))
    return 0


if __name__ == '__main__':
    sys.exit(main())
