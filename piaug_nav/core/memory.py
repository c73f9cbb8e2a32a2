"""When a node should give a large message's memory back (``ros.common.LargeMessages``), no ROS.

A reader (rmw_fastrtps, history memory PREALLOCATED_WITH_REALLOC) keeps its sample buffer at
the largest sample it has received, for its life; only re-creating the reader frees it. That
pays off after a one-off large message, and costs messages for nothing on a stream whose
messages are all large (a 128-beam lidar's 12 MB clouds, a 12 MB camera image: the next one
allocates the same buffer again). So a reader is re-created once its stream has gone back to
messages less than half the size of the largest it holds, or has gone quiet; and every reader
when the process's resident memory jumped in one period with no large message delivered (a
message too large to arrive whole, which no callback sees; which reader holds it cannot be
told).
"""

from typing import Dict, Optional

TRIM_BYTES = 8 << 20  # a message this large is tracked: its reader may be re-created
RSS_JUMP = 32 << 20  # resident memory gained in one period with no large message delivered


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

    def delivered(self, reader: int, size: int) -> None:
        """Note a message of ``size`` bytes delivered on ``reader``."""
        if size > self.recent.get(reader, 0):
            self.recent[reader] = size
        if size >= TRIM_BYTES and size > self.held.get(reader, 0):
            self.held[reader] = size

    def period(self, resident: int, readers: int) -> Dict[int, str]:
        """Return {reader: reason} of the readers to re-create now (of ``readers`` in all).

        :param resident: the process's resident memory now (bytes)
        """
        recent, self.recent = self.recent, {}
        grew, self.resident = resident - self.resident, resident
        why = {}
        for reader, held in sorted(self.held.items()):
            since = recent.get(reader, 0)
            if 2 * since < held:
                why[reader] = (f'a {held / 1e6:.0f} MB message, '
                               + (f'{since / 1e6:.1f} MB ones since' if since else
                                  'none since'))
        if not why and self.rss_jump is not None and grew >= self.rss_jump \
                and max(recent.values(), default=0) < TRIM_BYTES:
            why = {i: f'{grew / 1e6:.0f} MB resident gained in one period, no message that '
                      f'large delivered: one too large to arrive whole?' for i in range(readers)}
        for reader in why:
            self.held.pop(reader, None)
        return why

    def recreated(self, resident: int) -> None:
        """Note the resident memory after the re-creation and trim (the next period's base)."""
        self.resident = resident
