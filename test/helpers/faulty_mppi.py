"""Helper process: the real mppi_node with one fault injected, for the paths no input reaches.

    python test/helpers/faulty_mppi.py --raise-on-steering 0.625 --ros-args ...
        the steering callback raises RuntimeError (not the ValueError every rejected input
        raises) when the feedback is exactly 0.625: an unforeseen bug inside a callback.
    python test/helpers/faulty_mppi.py --skip-tick 100500000000 --ros-args ...
        the control timer's call at that node-clock time (ns) does nothing, once: the timer
        that did not fire for a lockstep tick (the stall of the outside audit of 2026-12-24).
    python test/helpers/faulty_mppi.py --slow-solve-at 100800000000 --ros-args ...
        the solve of the tick at that node-clock time (ns) takes ``--slow-seconds`` (2) more
        of wall time: a solve that outlasts its budget on any machine, however fast; it says
        when it starts, so a test moves the clock on only once it runs.
    python test/helpers/faulty_mppi.py --slow-steering 0.375 --ros-args ...
        the steering callback (the executor's thread) takes ``--slow-seconds`` when the
        feedback is exactly 0.375, logging when it starts and when it ends: a signal that
        arrives meanwhile must let it end before the node stops.
    python test/helpers/faulty_mppi.py --slow-start 30 --ros-args ...
        building the node takes ``--slow-start`` s more (a model that loads slowly), logging
        when it starts: a signal meanwhile must end the start-up with one line.

Everything else is mppi_node's own ``main``.
"""

import argparse
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent.parent))

import time  # noqa: E402

from piaug_nav.core import validation  # noqa: E402
from piaug_nav.core.control.controller import Controller  # noqa: E402
from piaug_nav.ros import mppi_node  # noqa: E402


def _raise_on_steering(value: float) -> None:
    real = validation.steering

    def steering(v, *args, **kwargs):
        if v == value:
            raise RuntimeError(f'injected fault at steering {v}')
        return real(v, *args, **kwargs)
    validation.steering = steering


def _slow_steering(value: float, seconds: float) -> None:
    real = mppi_node.MPPINode.on_steering

    def on_steering(self, msg):
        if msg.data == value:
            self.get_logger().info('injected fault: slow steering callback started')
            time.sleep(seconds)
            self.get_logger().info('injected fault: slow steering callback ended')
        return real(self, msg)
    mppi_node.MPPINode.on_steering = on_steering


def _skip_tick(ns: int) -> None:
    real = mppi_node.MPPINode.on_timer
    skipped = []

    def on_timer(self):
        if not skipped and self.get_clock().now().nanoseconds == ns:
            skipped.append(ns)
            self.get_logger().info(f'injected fault: the control timer skipped {ns} ns')
            return None
        return real(self)
    mppi_node.MPPINode.on_timer = on_timer


def _slow_solve(ns: int, seconds: float) -> None:
    real = Controller.step

    def step(self, now, inputs):
        if round(now * 1e9) == ns:
            print(f'injected fault: slow solve at {ns} ns started', file=sys.stderr, flush=True)
            time.sleep(seconds)
        return real(self, now, inputs)
    Controller.step = step


def _slow_start(seconds: float) -> None:
    real = mppi_node.MPPINode.__init__

    def init(self):
        print('injected fault: slow start', file=sys.stderr, flush=True)
        time.sleep(seconds)
        real(self)
    mppi_node.MPPINode.__init__ = init


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument('--raise-on-steering', type=float)
    parser.add_argument('--skip-tick', type=int)
    parser.add_argument('--slow-solve-at', type=int)
    parser.add_argument('--slow-steering', type=float)
    parser.add_argument('--slow-seconds', type=float, default=2.0)
    parser.add_argument('--slow-start', type=float)
    ours, rest = parser.parse_known_args()
    if ours.raise_on_steering is not None:
        _raise_on_steering(ours.raise_on_steering)
    if ours.skip_tick is not None:
        _skip_tick(ours.skip_tick)
    if ours.slow_solve_at is not None:
        _slow_solve(ours.slow_solve_at, ours.slow_seconds)
    if ours.slow_steering is not None:
        _slow_steering(ours.slow_steering, ours.slow_seconds)
    if ours.slow_start is not None:
        _slow_start(ours.slow_start)
    mppi_node.main([sys.argv[0]] + rest)


if __name__ == '__main__':
    main()
