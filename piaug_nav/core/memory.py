"""When a node should give a large message's memory back (``ros.common.LargeMessages``), no ROS.

A reader (rmw_fastrtps, history memory PREALLOCATED_WITH_REALLOC) keeps its sample buffer at
the largest sample it has received, for its life; only re-creating the reader frees it. That
pays off after a one-off large message, and costs messages for nothing on a stream whose
messages are all large (a 128-beam lidar's 12 MB clouds, a 12 MB camera image: the next one
allocates the same buffer again). So a reader is re-created once its stream has gone back to
messages less than half the size of the largest it holds, or has gone quiet; and every reader
when the process's resident memory jumped in one period with no large message delivered (a
message too large to arrive whole, which no callback sees; which reader holds it cannot be
told). The jump is a rise within ``RISE_WINDOW`` s of wall time (``ResidentRise``, sampled
apart from the node's executor), not the growth between two ticks: a tick held off by a busy
executor (KISS-ICP on sweeps of noise) came seconds late and read the slow growth of the
KISS map in that time as a jump, re-creating readers (and losing messages) for nothing.
"""

import collections
import threading
from typing import Deque, Dict, Optional, Tuple

TRIM_BYTES = 8 << 20  # a message this large is tracked: its reader may be re-created
RSS_JUMP = 32 << 20  # resident memory gained in one period with no large message delivered
RISE_WINDOW = 1.0  # s of wall time within which a rise of RSS_JUMP is a jump
SAMPLE_PERIOD = 0.25  # s between two samples of the resident memory


class ResidentRise:
    """The largest rise of resident memory within any ``window`` s since the last ``take``.

    Fed by a sampler apart from the node's executor (``ros.common.LargeMessages``); a gap
    between two samples longer than the window (the sampler held off too) is measured
    between those two samples. Thread-safe.
    """

    def __init__(self, window: float = RISE_WINDOW) -> None:
        self.window = window
        self.samples: Deque[Tuple[float, int]] = collections.deque()  # (s, bytes)
        self.largest = 0
        self.lock = threading.Lock()

    def sample(self, t: float, resident: int) -> None:
        """Note the resident memory (bytes) at wall time ``t`` (s, increasing)."""
        with self.lock:
            self.samples.append((t, resident))
            while len(self.samples) > 1 and t - self.samples[1][0] >= self.window:
                self.samples.popleft()  # keeps the last sample at or before the window
            low = min(r for _, r in self.samples)
            self.largest = max(self.largest, resident - low)

    def take(self) -> int:
        """Return the largest rise (bytes) since the last call, and start again from now."""
        with self.lock:
            largest, self.largest = self.largest, 0
            if self.samples:
                self.samples = collections.deque([self.samples[-1]])
            return largest


class LargeMessagePolicy:
    """Track the messages delivered per reader; say at each period which to re-create."""

    def __init__(self, resident: int, rss_jump: Optional[int] = RSS_JUMP) -> None:
        """Start with the process's resident memory (bytes).

        :param rss_jump: the resident memory jump that re-creates every reader; None: never
            (a process whose own allocations jump, as mppi_node's solve does at its first ticks)
        """
        self.held: Dict[int, int] = {}  # reader -> largest message (bytes >= TRIM_BYTES) held
        self.recent: Dict[int, int] = {}  # reader -> largest message since the last period
        self.resident, self.rss_jump = resident, rss_jump
        self.started: set = set()  # readers that have delivered a message
        self.first = False  # a reader delivered its first message in this period

    def delivered(self, reader: int, size: int) -> None:
        """Note a message of ``size`` bytes delivered on ``reader``."""
        if reader not in self.started:
            self.started.add(reader)
            self.first = True
        if size > self.recent.get(reader, 0):
            self.recent[reader] = size
        if size >= TRIM_BYTES and size > self.held.get(reader, 0):
            self.held[reader] = size

    def period(self, resident: int, readers: int, rise: Optional[int] = None) -> Dict[int, str]:
        """Return {reader: reason} of the readers to re-create now (of ``readers`` in all).

        :param resident: the process's resident memory now (bytes)
        :param rise: the largest rise within ``RISE_WINDOW`` since the last period
            (``ResidentRise.take``); None: the growth since the last period
        """
        recent, self.recent = self.recent, {}
        first, self.first = self.first, False
        grew = resident - self.resident if rise is None else rise
        self.resident = resident
        why = {}
        for reader, held in sorted(self.held.items()):
            since = recent.get(reader, 0)
            if 2 * since < held:
                why[reader] = (f'a {held / 1e6:.0f} MB message, '
                               + (f'{since / 1e6:.1f} MB ones since' if since else
                                  'none since'))
        # a jump in the period of a reader's first message is the node's own first work on
        # it (map_node's first sweep: KISS-ICP and the pipeline allocate +50 MB at once)
        if not why and self.rss_jump is not None and grew >= self.rss_jump and not first \
                and max(recent.values(), default=0) < TRIM_BYTES:
            within = 'one period' if rise is None else f'{RISE_WINDOW:g} s'
            why = {i: f'{grew / 1e6:.0f} MB resident gained in {within}, no message that '
                      f'large delivered: one too large to arrive whole?' for i in range(readers)}
        for reader in why:
            self.held.pop(reader, None)
        return why

    def recreated(self, resident: int) -> None:
        """Note the resident memory after the re-creation and trim (the next period's base)."""
        self.resident = resident
