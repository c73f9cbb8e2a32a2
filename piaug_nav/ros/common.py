"""The Jazzy ``main()`` idiom shared by every node, and small helpers nodes share.

Every node runs through :func:`run_node`: start-up errors that are the user's to fix are one
line and exit code 2; SIGINT, SIGTERM, SIGHUP, SIGQUIT and SIGUSR1/2 end the spin with the
node's ``on_exit`` hook called while the context is still valid (mppi_node publishes its stop
there); a callback wrapped in :func:`contained` logs and counts an exception and returns
instead of ending the node.
"""

import array
import ctypes
import functools
import importlib
import os
import re
import signal
import struct
import sys
import threading
import time
import traceback
from typing import Callable, List, Optional

import numpy as np
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.exceptions import NameValidationException, ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
import rclpy.logging
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import PointCloud2

from piaug_nav.core import config
from piaug_nav.core.errors import one_line, UserError
from piaug_nav.core.memory import LargeMessagePolicy, ResidentRise, RSS_JUMP, SAMPLE_PERIOD
from piaug_nav.core.validation import InputLimits, reason_of, ReasonLog
from piaug_nav.ros import msgs

WARN_PERIOD = 5.0  # s between two warnings of the same reason


class Terminated(BaseException):
    """A signal that ends the node arrived: leave the spin, stop, shut down (like Ctrl-C)."""


# Every signal whose default action ends the process and that a user or the system sends to
# end a node: Ctrl-C, kill, the terminal or ssh session closing (SIGHUP), Ctrl-\ (SIGQUIT),
# the user signals. Each gets the node's stop (mppi_node: throttle 0, STOPPED) before it goes;
# SIGKILL cannot be caught (the drive-by-wire's own /cmd timeout is the stop then).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT, signal.SIGUSR1,
                signal.SIGUSR2)


# How long one spin_once waits for work before the spin loop looks for a stop signal again.
SPIN_TIMEOUT = 0.1


class _Signals:
    """The STOP_SIGNALS handler: raise ``Terminated`` while the node is built, record once spun.

    While the node is built (a model may load for seconds) a signal ends it at once: nothing
    has run, so there is nothing to stop. Once the node spins, the handler only records the
    signal and the spin loop ends between two callbacks: an exception raised at an arbitrary
    point of the executor or of a callback (Python runs a signal handler between any two
    bytecodes) could leave rclpy's or the node's state half-changed before the stop. A
    second signal before the loop has ended (a callback that does not return) raises at
    once, as the first one did before: the stop is still published (``_spin``).
    """

    def __init__(self) -> None:
        self.spinning = self.done = False
        self.received: List[str] = []

    def __call__(self, signum, _frame) -> None:
        if self.done:  # the spin has ended: the stop is under way
            return
        name = signal.Signals(signum).name
        self.received.append(name)
        if not self.spinning or len(self.received) > 1:
            raise Terminated(name)


def _one_line(exc: BaseException) -> str:
    """Return ``errors.one_line``, with rclpy's own shapes: the name after a colon, no path."""
    text = str(exc).strip().splitlines()
    line = one_line(exc)
    if line.endswith(':') and len(text) > 1:  # rclpy's name errors: the name comes next
        line += ' ' + text[1].strip()
    return re.sub(r',? at /\S+', '', line)


def startup_error(exc: BaseException) -> str:
    """Return the one-line reason of a start-up failure."""
    if isinstance(exc, RCLError) and 'params file' in str(exc):
        # "failed to initialize rcl: Couldn't parse params file: '--params-file X'. Error: Y"
        return 'parameter file: ' + _one_line(exc).replace('failed to initialize rcl: ', '')
    return _one_line(exc)


def trim_memory() -> None:
    """Give freed heap memory back to the OS (glibc ``malloc_trim``; a no-op elsewhere)."""
    try:
        ctypes.CDLL('libc.so.6').malloc_trim(0)
    except (OSError, AttributeError):  # pragma: no cover - not glibc
        pass


def contained(kind: str) -> Callable:
    """Decorate a node callback: an exception is counted, logged (throttled) and swallowed.

    The node needs ``self.reasons`` (a ReasonLog) and may define ``on_callback_error(kind,
    exc)`` (mppi_node stops the vehicle there).
    """
    def wrap(fn):
        @functools.wraps(fn)
        def callback(self, *args):
            try:
                return fn(self, *args)
            except Exception as exc:  # noqa: B902 - a callback must never end the node
                reason = f'{kind} callback raised {reason_of(exc)}'
                if self.reasons(reason):
                    self.get_logger().error(f'{reason}: {_one_line(exc)} (contained; counted '
                                            f'{self.reasons.counts()[reason]}x)')
                handler = getattr(self, 'on_callback_error', None)
                if handler is not None:
                    try:
                        handler(kind, exc)
                    except Exception:  # noqa: B902 - the stop itself failed: nothing left
                        pass
                return None
        return callback
    return wrap


class ReasonWarnings:
    """Mixin: ``self.reasons`` and ``warn(reason, text)``, one warning per reason per period."""

    reasons: ReasonLog

    def warn(self, reason: str, text: str) -> None:
        """Count ``reason``; log ``text`` unless the same reason was logged recently."""
        if self.reasons(reason):
            self.get_logger().warning(text)

    def reject(self, what: str, exc: BaseException) -> None:
        """Count and log a dropped input (its reason is the throttle key)."""
        reason = reason_of(exc)
        self.warn(reason, f'dropped {what}: {exc}')


def _spin(node: Node, executor, signals: _Signals) -> str:
    """Spin until a stop signal or shutdown; return why it ended.

    One callback at a time (``spin_once``), the signals looked at between two of them and at
    least every ``SPIN_TIMEOUT`` s; a second signal that interrupts a callback ends it too.
    No signal ends the node after this returns (its stop comes next).
    """
    signals.spinning = True
    try:
        return _spin_loop(node, executor, signals)
    except Terminated as exc:  # a second signal: the callback that ran was left half-way
        first = signals.received[0]
        return (f'{first} received again while a callback ran' if str(exc) == first else
                f'{first} received, then {exc} while a callback ran')
    finally:
        signals.done = True


def _spin_loop(node: Node, executor, signals: _Signals) -> str:
    """Run callbacks until a signal or shutdown. Contain an exception a callback let escape.

    An exception that escaped its callback (one not wrapped in :func:`contained`) is logged
    (one line per kind per period), handed to the node's ``on_callback_error`` (mppi_node
    stops the vehicle) and the spin goes on.
    """
    errors = ReasonLog(5.0)
    while not signals.received:
        if not node.context.ok():
            return 'shutdown'
        try:
            executor.spin_once(timeout_sec=SPIN_TIMEOUT)
        except (KeyboardInterrupt, ExternalShutdownException):
            return 'shutdown'
        except Exception as exc:  # noqa: B902 - escaped a callback: contain it, keep spinning
            if not rclpy.ok():
                return f'uncaught {type(exc).__name__}: {_one_line(exc)}'
            service = _raised_in_parameter_service(exc)
            reason = ('malformed parameter request' if service else
                      f'callback raised {type(exc).__name__}')
            if errors(reason):
                node.get_logger().error(f'{reason}: {_one_line(exc)} (contained' + (
                    '; not answered)' if service else ')'))
            handler = getattr(node, 'on_callback_error', None)
            if handler is not None and not service:  # rclpy's own service: no stop for it
                try:
                    handler('executor', exc)
                except Exception:  # noqa: B902 - the stop itself failed: keep spinning
                    pass
    return f'{signals.received[0]} received'


# The most names (or parameters, or prefixes) one parameter-service request may carry. rclpy
# answers on the executor that runs the inputs and the watchdog, in Python, about 25 us a
# name: a request of 200,000 names held mppi_node's executor for 5-8 s (no stop while the
# odometry went stale; outside audit 2026-12-25). Every node here has under 200 parameters.
PARAMETER_REQUEST_LIMIT = 1024
_REQUEST_LISTS = {  # service type: (rclpy's service name under the node, the request's list)
    'GetParameters': ('get_parameters', 'names'),
    'DescribeParameters': ('describe_parameters', 'names'),
    'GetParameterTypes': ('get_parameter_types', 'names'),
    'SetParameters': ('set_parameters', 'parameters'),
    'SetParametersAtomically': ('set_parameters_atomically', 'parameters'),
    'ListParameters': ('list_parameters', 'prefixes')}


def bound_parameter_services(node: Node, limit: int = PARAMETER_REQUEST_LIMIT) -> None:
    """Refuse parameter-service requests of more than ``limit`` entries before rclpy reads them.

    The refusal is an empty answer (no values, no results; SetParametersAtomically: not
    successful, with the reason) and one throttled warning, so any other participant on the
    graph cannot hold the node's executor with one request.
    """
    for service in node.services:
        name, field = _REQUEST_LISTS.get(service.srv_type.__name__, ('', ''))
        if not name or not service.srv_name.endswith(f'{node.get_name()}/{name}'):
            continue

        def bounded(request, response, _answer=service.callback, _field=field,
                    _name=service.srv_name):
            count = len(getattr(request, _field))
            if count <= limit:
                return _answer(request, response)
            node.get_logger().warning(
                f'{_name}: a request of {count} {_field} refused (at most {limit})',
                throttle_duration_sec=5.0)
            if hasattr(response, 'result'):  # SetParametersAtomically
                response.result.successful = False
                response.result.reason = f'{count} {_field}: at most {limit} per request'
            return response
        service.callback = bounded


def _raised_in_parameter_service(exc: BaseException) -> bool:
    """Tell whether rclpy's parameter service raised.

    A request it cannot read (an unknown parameter type: ValueError before any callback of
    ours runs) is no reason to stop the vehicle.
    """
    return any(frame.filename.endswith(os.path.join('rclpy', 'parameter_service.py'))
               for frame in traceback.extract_tb(exc.__traceback__))


def _plain(value):
    """Return a parameter value as YAML gives it (rclpy holds arrays as array.array)."""
    return list(value) if isinstance(value, array.array) else value


def check_arguments(node: Node, argv: List[str]) -> None:
    """Refuse what rcl takes from the arguments without a word (``config.check_ros_arguments``).

    An unknown name in the node's own ``--params-file`` section or a ``-p`` (a typo), and a
    later file's value that rcl dropped because its type differs from an earlier file's.
    """
    declared = set(node.list_parameters([], 0).names)
    config.check_ros_arguments(node.get_name(), declared,
                               lambda name: _plain(node.get_parameter(name).value), argv)


_startup_argv: Optional[List[str]] = None  # run_node's arguments while it builds a node


def check_arguments_early(node: Node) -> None:
    """Run :func:`check_arguments` now, once every parameter is declared, before slow work.

    A node that loads something slow (mppi_node: its model) calls this after its
    declarations, so that a typo in a parameter name is refused before the load, not after
    it and its log lines; run_node checks again after the node is built (cheap). Nothing
    happens for a node built outside run_node.
    """
    if _startup_argv is not None:
        check_arguments(node, _startup_argv)


def run_node(make_node: Callable[[], Node], args: Optional[List[str]] = None) -> int:
    """Init, build the node, spin until a STOP_SIGNALS signal or shutdown; return the exit code.

    A ``UserError`` while building the node (bad parameter, missing or invalid file), a
    parameter file rcl cannot parse and a parameter of the wrong type are printed as one line
    and give exit code 2, without a traceback; so is any other exception while building it
    (a value no check of ours caught), with its type. A node may define ``make_executor()``
    (default single-threaded) and ``on_exit(reason)``, called before the node is destroyed.
    """
    global _startup_argv
    # rcl logs its own line ('Failed to parse global arguments') before the error reaches us:
    # quiet while the arguments are parsed, so a bad --params-file is one line too
    rclpy.logging.set_logger_level('rcl', rclpy.logging.LoggingSeverity.FATAL)
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:
        print(f'[FATAL] {startup_error(exc)}', file=sys.stderr)
        return 2
    finally:
        argv = sys.argv if args is None else args
        if not any(a.startswith('rcl:=') for a in argv):  # else the user's level is in force
            rclpy.logging.set_logger_level('rcl', rclpy.logging.LoggingSeverity.UNSET)
    signals = _Signals()
    previous = {s: signal.signal(s, signals) for s in STOP_SIGNALS}
    node = None
    _startup_argv = sys.argv if args is None else args
    try:
        try:
            node = make_node()
            check_arguments(node, _startup_argv)
            bound_parameter_services(node)
        except (UserError, RCLError, ParameterException, NameValidationException) as exc:
            print(f'[FATAL] {startup_error(exc)}', file=sys.stderr)
            return 2
        except Exception as exc:  # noqa: B902 - a value no check caught: still one line, exit 2
            print(f'[FATAL] cannot start: {type(exc).__name__}: {_one_line(exc)}',
                  file=sys.stderr)
            return 2
        finally:
            _startup_argv = None
        executor = (node.make_executor() if hasattr(node, 'make_executor')
                    else SingleThreadedExecutor())
        executor.add_node(node)
        reason, code = _spin(node, executor, signals), 0
        for s in previous:  # a second Ctrl-C must not interrupt the stop
            signal.signal(s, signal.SIG_IGN)
        hook = getattr(node, 'on_exit', None)
        if hook is not None:
            try:
                hook(reason)
            except Exception as exc:  # noqa: B902 - the context may already be gone
                print(f'[ERROR] stop on exit failed: {_one_line(exc)}', file=sys.stderr)
        executor.shutdown(timeout_sec=1.0)
        return code
    except Terminated as exc:  # before the first callback: nothing to stop, but say so
        print(f'[INFO] {exc} received while starting: stopped before the first callback',
              file=sys.stderr)
        return 0
    finally:
        for s in previous:  # nothing interrupts the teardown (a signal then: ignored)
            signal.signal(s, signal.SIG_IGN)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)


def read_cloud(msg: PointCloud2, limits: InputLimits = InputLimits()):
    """Return (points (N, 3), times (N,) or None) of a cloud; raise ValueError if malformed.

    A cloud of more than ``limits.max_points`` points is rejected before it is read.
    """
    has_time = any(f.name == 'time' for f in msg.fields)
    columns = msgs.pointcloud2_to_arrays(msg, ('x', 'y', 'z', 'time') if has_time
                                         else ('x', 'y', 'z'), limits)
    points = np.stack([columns['x'], columns['y'], columns['z']], axis=1)
    return points, columns.get('time')


def resident_bytes() -> int:
    """Return this process's resident memory (bytes); 0 where /proc is not there."""
    try:
        with open('/proc/self/statm') as f:
            return int(f.read().split()[1]) * os.sysconf('SC_PAGE_SIZE')
    except (OSError, ValueError, IndexError):  # pragma: no cover - not Linux
        return 0


class LargeMessages:
    """Give the memory of a large message back to the OS: its reader re-created, heap trimmed.

    Two things keep it otherwise. glibc keeps freed heap (rclpy frees a message after its
    callback returns, so the trim runs on the node's next ``tick``, a 1 Hz timer). And Fast DDS,
    as rmw_fastrtps configures its readers (history memory PREALLOCATED_WITH_REALLOC), keeps a
    reader's sample buffer at the largest sample it has received, for the reader's life, even
    a sample it never delivers: a best-effort 60 MB cloud, too large for the 32 MiB shared
    memory segment, arrives in UDP fragments, some are lost, no callback runs, and the reader
    holds 60-90 MB from then on (``docs/results/hostile_bench.md``). Destroying the reader frees
    it. So the tick re-creates a subscription made here (same type, topic, QoS, callback as
    ``diagnostics`` wrapped it, and group) when ``core.memory.LargeMessagePolicy`` says so: its
    stream went back to messages under half the largest one it holds (a stream of large
    messages keeps its reader), or resident memory jumped (within ``RISE_WINDOW`` s, sampled
    by a thread of its own every ``SAMPLE_PERIOD`` s) with no large message delivered. A
    message or two of a re-created topic may be missed while its new reader matches.
    """

    def __init__(self, node: Node, watch_resident: bool = True) -> None:
        """Watch ``node``'s readers made by ``subscribe``.

        :param watch_resident: re-create every reader after a jump of resident memory
        """
        self.node = node
        self.subscriptions: List = []
        self.policy = LargeMessagePolicy(resident_bytes(),
                                         RSS_JUMP if watch_resident else None)
        self.recreated = 0  # readers re-created so far
        self.rise: Optional[ResidentRise] = None
        if watch_resident:  # sampled apart from the executor, which a long callback holds
            self.rise = ResidentRise()
            threading.Thread(target=self._sample, name='resident memory', daemon=True).start()

    def _sample(self) -> None:
        while True:
            self.rise.sample(time.monotonic(), resident_bytes())
            time.sleep(SAMPLE_PERIOD)

    def subscribe(self, msg_type, topic: str, callback: Callable, qos,
                  size: Callable = lambda msg: len(msg.data)):
        """Create a subscription whose large messages are handed back (``tick``).

        :param size: the bytes of a message (default: its ``data`` field's length)
        """
        index = len(self.subscriptions)

        def noted(msg):
            try:
                return callback(msg)
            finally:
                self.policy.delivered(index, size(msg))
        sub = self.node.create_subscription(msg_type, topic, noted, qos)
        self.subscriptions.append(sub)
        return sub

    def tick(self) -> None:
        """Re-create the readers that hold a large message's memory; trim the heap."""
        why = self.policy.period(resident_bytes(), len(self.subscriptions),
                                 None if self.rise is None else self.rise.take())
        for index, reason in sorted(why.items()):
            old = self.subscriptions[index]
            self.node.destroy_subscription(old)
            self.subscriptions[index] = self.node.create_subscription(
                old.msg_type, old.topic, old.callback, old.qos_profile,
                callback_group=old.callback_group, raw=old.raw)
            self.recreated += 1
            self.node.get_logger().warning(f'{old.topic}: reader re-created to give memory '
                                           f'back ({reason})')
        if why:
            trim_memory()
            self.policy.recreated(resident_bytes())


def message_class(msgtype: str):
    """Return the rclpy message class of 'pkg/msg/Type'; raise ValueError if unavailable."""
    pkg, kind, name = msgtype.split('/')
    try:
        return getattr(importlib.import_module(f'{pkg}.{kind}'), name)
    except (ImportError, AttributeError):
        raise ValueError(f'message type {msgtype} is not installed') from None


def raw_stamp(raw: bytes) -> float:
    """Return the header stamp (s) of a raw little-endian CDR message that starts with one."""
    sec, nanosec = struct.unpack_from('<iI', raw, 4)
    return sec + nanosec * 1e-9
