"""What a controller does with a simulated clock that repeats its time (lockstep).

sim_node's lockstep holds its clock on a control tick until the controller's status for that
tick arrives, and repeats the held time every ``republish_clock`` s of wall time meanwhile.
A controller that sees a time again decides here what the repeat means:

- it answered that time before: the answer did not arrive, so it is sent again, unless the
  repeat came within ``crossed_s`` of the answer (the repeat was sent before the answer
  arrived there: the two crossed on the wire, and sending again would answer twice);
- it did not answer that tick and has had 1.5 periods of wall time since the time was first
  seen: its control timer did not fire for the tick (seen with rclpy's simulated-time
  timers), so the tick is decided now, as the timer would have;
- anything else (a new time, a duplicate right after the first, a time between ticks, a
  solve still running, the node closing) needs nothing.

Pure and ROS-free: mppi_node feeds it the clock's nanoseconds and a monotonic wall time.
"""

import dataclasses
import enum
from typing import Optional

# s: a repeat this soon after the answer to its tick crossed that answer in flight (loopback
# latency 3.6-5.5 ms median, ROS_ENV.md); a lost answer is sent again at the next repeat,
# sim_node's republish_clock (0.2 s) later
CROSSED_S = 0.05


class Repeat(enum.Enum):
    """What to do with one /clock message."""

    NOTHING = 'nothing'
    RESEND = 'resend'  # publish the last answer (its /cmd and status) again
    DECIDE = 'decide'  # run the control tick the timer did not fire for


@dataclasses.dataclass
class ClockRepeats:
    """The last time seen on the clock and when it was first seen (wall, s)."""

    period_s: float
    crossed_s: float = CROSSED_S
    last_ns: int = -1
    since: float = 0.0

    def on_clock(self, t_ns: int, wall: float, answered_ns: Optional[int],
                 answered_wall: float, busy: bool) -> Repeat:
        """Return what a /clock of ``t_ns`` received at ``wall`` calls for.

        ``answered_ns`` / ``answered_wall``: the stamp of the last answer sent and when it
        was sent (None / anything when nothing was answered yet); ``busy``: a solve runs or
        the node is closing (the answer is on its way, or no answer is wanted).
        """
        if t_ns != self.last_ns:
            self.last_ns, self.since = t_ns, wall
            return Repeat.NOTHING
        if busy:
            return Repeat.NOTHING
        if answered_ns == t_ns:
            return Repeat.NOTHING if wall - answered_wall < self.crossed_s else Repeat.RESEND
        period_ns = int(round(self.period_s * 1e9))
        on_tick = period_ns > 0 and t_ns % period_ns == 0
        later = answered_ns is None or answered_ns < t_ns
        if on_tick and later and wall - self.since > 1.5 * self.period_s:
            return Repeat.DECIDE
        return Repeat.NOTHING
