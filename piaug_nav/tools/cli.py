"""The ``piaug`` command line: ``python -m piaug_nav <command> ...``.

Every subcommand lives in ``piaug_nav.tools.commands.<module>`` with ``add_arguments(parser)`` and
``run(args) -> int``. A user mistake (``UserError``) is one line on stderr and exit code 2, and
so is an ``OSError`` that reaches here (a file that could not be read or written: its reason
and path, not a traceback); the commands check their outputs before long work, so that this
is a last line of defence, not where a result is lost. SIGTERM, SIGHUP and SIGQUIT (``kill``,
the terminal or ssh session closing, Ctrl-backslash) end a command as Ctrl-C does: its cleanup runs
(child processes stopped, no half-written output), one line, exit code 128 + the signal's
number. The nodes take these too, and SIGUSR1/2 (``piaug_nav.ros.common``).
"""

import argparse
import contextlib
import importlib
import signal
import sys
import threading
from typing import List, Optional

from piaug_nav import __version__
from piaug_nav.core.errors import Interrupted, raise_interrupted, UserError
from piaug_nav.core.fileio import exclusive

# name, module under piaug_nav.tools.commands, one-line help
COMMANDS = (
    ('simulate', 'simulate', 'drive the simulator and write TartanDrive-format bags'),
    ('inspect', 'inspect_bags', 'what a bag holds: topics, rates, conventions, extract-ready'),
    ('extract', 'extract', 'turn bags into training sequences (X, U, Y, O)'),
    ('fit-kbm', 'fit_kbm', 'fit the extended KBM constants to a dataset, export models/kbm.pt'),
    ('train', 'train', 'train a Vanilla, PINN or PIAug dynamics network'),
    ('evaluate', 'evaluate', 'compare dynamics models per velocity domain and maneuver group'),
    ('coverage', 'coverage', 'training vs evaluation coverage: histograms and table'),
    ('study', 'study', 'studies: scaling (error against minutes of training data)'),
    ('export', 'export', 'export a dynamics model to a TorchScript model file'),
    ('bench', 'bench', 'benchmarks (rollout, sim, mapping, mppi): table + JSON'),
    ('figure8', 'figure8', 'closed-loop figure-8 experiment through the nodes (Table III)'),
    ('replay', 'replay', 'replay a bag through the nodes and report rates, latency, errors'),
)


# commands whose --out (a folder or a file) one run at a time may write: a second run is
# refused in one line (core.fileio.exclusive). Not simulate: runs of other seeds write other
# files into one folder. train holds its own (its --out has a default, and its checkpoint).
EXCLUSIVE_OUT = ('extract', 'fit-kbm', 'evaluate', 'coverage', 'study', 'export', 'figure8',
                 'replay')

# signals whose default would end the process at once, its finally blocks never run (SIGQUIT
# with a core dump: a `piaug train` ended by Ctrl-\ said nothing, its children left behind)
INTERRUPT_SIGNALS = (signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT)


class Parser(argparse.ArgumentParser):
    """argparse's parser whose usage errors are one line (the contract above), exit code 2."""

    def error(self, message: str):
        """Print ``<prog>: error: <message> (<prog> --help)`` and exit 2, without the usage."""
        self.exit(2, f'{self.prog}: error: {message} (see {self.prog} --help)\n')


def build_parser() -> argparse.ArgumentParser:
    """Return the top-level parser with one subparser per command (all ``Parser``)."""
    parser = Parser(
        prog='piaug', description='PIAug navigation stack: simulation, data, training, '
        'evaluation, benchmarks and closed-loop experiments.')
    parser.add_argument('--version', action='version', version=f'piaug_nav {__version__}')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND', required=True)
    for name, module, help_text in COMMANDS:
        mod = importlib.import_module(f'piaug_nav.tools.commands.{module}')
        p = sub.add_parser(name, help=help_text, description=mod.__doc__)
        mod.add_arguments(p)
        p.set_defaults(func=mod.run)
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    """Run the CLI; return the exit code."""
    # the handlers first: building the parser imports every command (kiss_icp, scipy,
    # torch: a second or two), and a Ctrl-C then was a KeyboardInterrupt traceback
    previous = ({s: signal.signal(s, raise_interrupted) for s in INTERRUPT_SIGNALS}
                if threading.current_thread() is threading.main_thread() else {})
    try:
        return _main(argv)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def _main(argv: Optional[List[str]]) -> int:
    name = ''  # the command's, once the arguments are read
    try:
        parser = build_parser()
        try:  # a usage error (or --help, --version) ends argparse with SystemExit: its code
            args, extra = parser.parse_known_args(argv)
            if extra and not getattr(args, 'takes_any_arguments', False):  # a missing bench
                parser.error(f'unrecognized arguments: {" ".join(extra)}')
        except SystemExit as stop:
            return stop.code if isinstance(stop.code, int) else 2
        name = ' '.join(str(n) for n in (args.command, getattr(args, 'bench', None)) if n)
        out = getattr(args, 'out', None) if args.command in EXCLUSIVE_OUT else None
        with exclusive(out, f'--out {out}', best_effort=True) if out else \
                contextlib.nullcontext():
            return int(args.func(args) or 0)
    except UserError as exc:
        print(f'piaug {name}: error: {exc}', file=sys.stderr)
        return 2
    except OSError as exc:  # a file the command could not read or write (full disk, /proc)
        where = ' '.join(str(f) for f in (exc.filename, exc.filename2) if f)
        print(f'piaug {name}: error: {exc.strerror or type(exc).__name__}'
              f'{": " + where if where else ""}', file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # Ctrl-C, or Interrupted: SIGTERM, SIGHUP, SIGQUIT
        by = f' by {exc}' if isinstance(exc, Interrupted) else ''
        print(f'piaug {name}: interrupted{by}' if name else
              f'piaug: interrupted{by} while starting', file=sys.stderr)
        return 128 + exc.signum if isinstance(exc, Interrupted) else 130
