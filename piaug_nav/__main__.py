"""``python -m piaug_nav``: the ``piaug`` command line."""

import sys

from piaug_nav.tools.cli import main

sys.exit(main())
