"""The nodes' console scripts: a node module is imported only once the script runs.

A node module imports torch, rclpy and the message packages, which takes a second or two; a
Ctrl-C in that time raised KeyboardInterrupt out of the import with a traceback, and a
SIGTERM ended the process without a word (outside audits, 2026-12-24). Here the import runs
under handlers of the stop signals: interrupted, the script says so in one line and exits
128 + the signal (130 for Ctrl-C), as a shell does. Once the node's ``main`` runs its own
handlers take over (``common.run_node``: the stop is published, exit 0); these stay behind
them for the moments before (``rclpy.init``), and once ``main`` has returned every stop signal
is ignored: the process is ending, and a late second signal must not change its exit code.
"""

import functools
import importlib
import signal
import sys

from piaug_nav.core.errors import Interrupted, raise_interrupted

# common.STOP_SIGNALS but SIGINT (Python's own handler raises KeyboardInterrupt for it);
# common is not imported here: it imports rclpy
_SIGNALS = (signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT, signal.SIGUSR1, signal.SIGUSR2)


def _stop(name: str, exc: KeyboardInterrupt, when: str) -> None:
    by, code = ((f' by {exc}', 128 + exc.signum) if isinstance(exc, Interrupted)
                else ('', 130))
    print(f'[FATAL] {name}: interrupted{by}{when}', file=sys.stderr)
    sys.exit(code)


def _run(name: str) -> None:
    previous = {s: signal.signal(s, raise_interrupted) for s in _SIGNALS}
    try:
        try:
            module = importlib.import_module(f'piaug_nav.ros.{name}')
        except KeyboardInterrupt as exc:  # Ctrl-C, or Interrupted by another stop signal
            _stop(name, exc, ' while starting')
        try:
            module.main()
        except KeyboardInterrupt as exc:  # outside the node's own handlers
            _stop(name, exc, '')
    finally:  # the process is ending: a late signal must not kill it mid-teardown
        for s in previous:
            signal.signal(s, signal.SIG_IGN)
        signal.signal(signal.SIGINT, signal.SIG_IGN)


# one console script per node (setup.py NODES)
waypoint_publisher = functools.partial(_run, 'waypoint_publisher')
costmap_node = functools.partial(_run, 'costmap_node')
map_node = functools.partial(_run, 'map_node')
mppi_node = functools.partial(_run, 'mppi_node')
bag_replay_node = functools.partial(_run, 'bag_replay_node')
sim_node = functools.partial(_run, 'sim_node')
monitor_node = functools.partial(_run, 'monitor_node')
recorder_node = functools.partial(_run, 'recorder_node')
