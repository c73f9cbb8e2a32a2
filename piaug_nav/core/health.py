"""Node health for /diagnostics, without ROS: input arrivals, drops, timings and a level.

``piaug_nav.ros.diagnostics`` feeds a :class:`Health` from every subscription and timer
callback of a node and publishes :meth:`Health.snapshot` once per ``HealthConfig.period`` as
a diagnostic_msgs/DiagnosticStatus. Times are seconds on the node's clock (the clock the
controller's watchdog uses); callback durations are wall milliseconds.

The level is the worst of: a required input never received or older than ``stale_after``
(WARN), and the node's own verdict (:meth:`Health.report`; mppi_node maps the controller's
status with :func:`controller_level`).
"""

import collections
import dataclasses
import math
import re
import threading
from typing import Dict, Iterable, List, NamedTuple, Tuple

from piaug_nav.core.control import MISS_REASON

OK, WARN, ERROR, STALE = 0, 1, 2, 3  # diagnostic_msgs/DiagnosticStatus levels


@dataclasses.dataclass(frozen=True)
class HealthConfig:
    """How a node judges and reports its health (the same for every node)."""

    period: float = 1.0  # s (wall) between two /diagnostics messages
    stale_after: float = 1.0  # s (node clock) without a required input: WARN
    rate_window: float = 5.0  # s (node clock) over which input rates are measured

    def __post_init__(self) -> None:
        if min(self.period, self.stale_after, self.rate_window) <= 0:
            raise ValueError('period, stale_after and rate_window must be positive')


class Snapshot(NamedTuple):
    """One diagnostic status: level (OK..STALE), a one-line message, key/value pairs."""

    level: int
    message: str
    values: List[Tuple[str, str]]


class _Input:
    def __init__(self) -> None:
        self.count = 0
        self.last = -math.inf
        self.recent: collections.deque = collections.deque()
        self.last_ms = self.max_ms = 0.0


def rate(times: Iterable[float]) -> float:
    """Return the mean arrival rate in Hz: n - 1 over last - first time; 0 below 2 times."""
    times = list(times)
    if len(times) < 2 or times[-1] <= times[0]:
        return 0.0
    return (len(times) - 1) / (times[-1] - times[0])


def drop_kind(text: str) -> str:
    """Return the kind of a warning: its text before the first colon, numbers as '#'."""
    return re.sub(r'\d+(\.\d+)?', '#', text.split(':', 1)[0]).strip()


def controller_level(status: str, reason: str) -> int:
    """Return the diagnostic level of a controller status (piaug_msgs/MPPIStatus names).

    OK and DONE are OK; STOPPED (a human intervention), waiting for a first input, a stall
    and a missed goal are WARN; an input gone stale after it arrived and NO_PLAN are ERROR
    (no command moves the vehicle).
    """
    if status == 'NO_PLAN':
        return ERROR
    if status == 'STALE_INPUT':
        return WARN if reason.startswith('waiting for') else ERROR
    if status == 'STOPPED' or 'stall' in reason.lower() or MISS_REASON in reason:
        return WARN
    return OK


class Health:
    """Thread-safe counters of one node; ``snapshot`` turns them into one status."""

    def __init__(self, config: HealthConfig = HealthConfig(),
                 required: Iterable[str] = ()) -> None:
        self.config = config
        self.required = tuple(required)
        self.inputs: Dict[str, _Input] = collections.OrderedDict()
        self.timers: Dict[str, Tuple[float, float, int]] = {}  # name -> last, max ms, count
        self.dropped: Dict[str, int] = collections.Counter()
        self.warnings: Dict[str, int] = collections.Counter()
        self.verdict: Tuple[int, str] = (OK, '')
        self.verdict_until = math.inf  # node-clock time after which the verdict is stale
        self.values: Dict[str, str] = {}
        self.lock = threading.Lock()

    def add_input(self, name: str) -> None:
        """Declare an input so that it is reported (as never received) before it arrives."""
        with self.lock:
            self.inputs.setdefault(name, _Input())

    def received(self, name: str, now: float, ms: float = 0.0) -> None:
        """Count one message of input ``name`` at ``now``; its callback took ``ms``."""
        with self.lock:
            entry = self.inputs.setdefault(name, _Input())
            entry.count += 1
            entry.last = now
            entry.last_ms, entry.max_ms = ms, max(entry.max_ms, ms)
            entry.recent.append(now)
            self._trim(entry, now)

    def _trim(self, entry: _Input, now: float) -> None:
        """Forget the arrivals of ``entry`` older than the rate window (lock held)."""
        while entry.recent and entry.recent[0] < now - self.config.rate_window:
            entry.recent.popleft()

    def timed(self, name: str, ms: float) -> None:
        """Record one run of a timer callback (or any timed step) that took ``ms``."""
        with self.lock:
            _, worst, n = self.timers.get(name, (0.0, 0.0, 0))
            self.timers[name] = (ms, max(worst, ms), n + 1)

    def warned(self, text: str) -> None:
        """Count a warning; one that starts 'dropped' or 'skipped' counts as a dropped input."""
        kind = drop_kind(text)
        with self.lock:
            (self.dropped if kind.lower().startswith(('dropped', 'skipped'))
             else self.warnings)[kind] += 1

    def report(self, level: int, message: str = '', until: float = math.inf,
               **values) -> None:
        """Set the node's own verdict and extra values.

        The verdict holds until the next report; past ``until`` (node clock) without one it
        turns into WARN 'no report for ... s' (a controller that stopped deciding).
        """
        with self.lock:
            self.verdict = (int(level), message)
            self.verdict_until = until
            self.values.update({k: _fmt(v) for k, v in values.items()})

    def snapshot(self, now: float) -> Snapshot:
        """Return the status at ``now`` (node clock)."""
        with self.lock:
            problems: List[Tuple[int, str]] = []
            values: List[Tuple[str, str]] = []
            for name, e in self.inputs.items():
                age = now - e.last
                self._trim(e, now)  # an input that stopped: its rate falls to 0
                values += [(f'{name} age s', _fmt(age) if e.count else 'never'),
                           (f'{name} rate Hz', _fmt(rate(e.recent))),
                           (f'{name} count', str(e.count)),
                           (f'{name} callback ms', f'{e.last_ms:.2f} (max {e.max_ms:.2f})')]
            for name in self.required:
                e = self.inputs.get(name)
                if e is None or not e.count:
                    problems.append((WARN, f'waiting for {name}'))
                elif now - e.last > self.config.stale_after:
                    problems.append((WARN, f'{name} {now - e.last:.1f} s old'))
            for name, (last, worst, n) in self.timers.items():
                values.append((f'{name} ms', f'{last:.2f} (max {worst:.2f}, {n} runs)'))
            values += [(f'dropped: {k}', str(n)) for k, n in sorted(self.dropped.items())]
            values += [(f'warning: {k}', str(n)) for k, n in sorted(self.warnings.items())]
            values.append(('dropped total', str(sum(self.dropped.values()))))
            values += sorted(self.values.items())
            if now > self.verdict_until:
                problems.insert(0, (max(WARN, self.verdict[0]), f'no new report for '
                                    f'{now - self.verdict_until:.1f} s after: '
                                    f'{self.verdict[1] or "OK"}'))
            elif self.verdict[0] != OK or self.verdict[1]:
                problems.insert(0, self.verdict)
        level = max([p[0] for p in problems], default=OK)
        message = '; '.join(m for lv, m in problems if m and (lv > OK or level == OK)) or 'OK'
        return Snapshot(level, message, values)


def _fmt(value) -> str:
    if isinstance(value, float):
        return f'{value:.3f}' if math.isfinite(value) else str(value)
    return str(value)
