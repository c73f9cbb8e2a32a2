"""The playback loop of bag_replay_node, without ROS: schedule, /clock, lateness accounting.

A message recorded at bag time ``t`` is due at wall time ``w0 + (t - start) / rate``. The
loop sleeps until then, publishes, and when it publishes more than ``late_tolerance`` after
the due time it counts the message as late (per topic, with the worst and the total
lateness), so a replay that cannot keep up says so instead of silently falling behind;
``drop_late`` drops such messages instead (counted as dropped). A message that does not
convert is counted as bad with the reason. Every dropped or bad message is also reported
through ``warn`` (the node's throttled log) and named, per topic, in ``summary()``. ``/clock``
follows the bag time every ``clock_period`` of bag time, also through gaps between messages.
"""

import dataclasses
import time
from typing import Callable, Dict, Optional

from piaug_nav.core.replay.bag import BagSource, NS, ReplayConfig


@dataclasses.dataclass
class TopicStats:
    """What happened to one output topic."""

    published: int = 0
    late: int = 0
    dropped: int = 0
    bad: int = 0  # messages that did not convert
    error: str = ''  # why the first bad message did not convert
    max_late: float = 0.0  # s
    total_late: float = 0.0  # s, summed over late messages


@dataclasses.dataclass
class ReplayStats:
    """Totals of a playback (JSON-able through ``as_dict``)."""

    bag: str
    rate: float
    topics: Dict[str, TopicStats] = dataclasses.field(default_factory=dict)
    skipped: Dict[str, str] = dataclasses.field(default_factory=dict)  # topic -> why
    bag_seconds: float = 0.0  # bag time played
    wall_seconds: float = 0.0
    loops: int = 0
    behind: float = 0.0  # s behind schedule at the last message
    done: bool = False
    cpu_seconds: float = 0.0  # CPU time of the playing process so far

    @property
    def late(self) -> int:
        return sum(s.late for s in self.topics.values())

    @property
    def published(self) -> int:
        return sum(s.published for s in self.topics.values())

    def as_dict(self) -> dict:
        """Return the stats as plain data."""
        out = dataclasses.asdict(self)
        out.update(late=self.late, published=self.published)
        return out

    def summary(self) -> str:
        """One line: published, late, dropped and bad (each with its topics), worst topics."""
        worst = sorted(((s.late, t) for t, s in self.topics.items() if s.late), reverse=True)
        text = (f'{self.published} messages, {self.bag_seconds:.1f} s of bag in '
                f'{self.wall_seconds:.1f} s at rate {self.rate:g}: {self.late} late')
        dropped = {t: s.dropped for t, s in self.topics.items() if s.dropped}
        if dropped:
            text += (f', {sum(dropped.values())} dropped late ('
                     + ', '.join(f'{t} {n}' for t, n in dropped.items()) + ')')
        bad = {t: s for t, s in self.topics.items() if s.bad}
        if bad:
            text += (f', {sum(s.bad for s in bad.values())} did not convert ('
                     + ', '.join(f'{t} {s.bad}: {s.error}' for t, s in bad.items()) + ')')
        if worst:
            text += ' (' + ', '.join(
                f'{t} {n}/{self.topics[t].published + self.topics[t].dropped} late, '
                f'worst {self.topics[t].max_late:.3f} s' for n, t in worst[:3]) + ')'
        return text


Publish = Callable[[str, bytes], None]


def play(source: BagSource, cfg: ReplayConfig, publish: Publish,
         publish_clock: Optional[Callable[[int], None]] = None,
         should_stop: Callable[[], bool] = lambda: False,
         now: Callable[[], float] = time.monotonic,
         sleep: Callable[[float], None] = time.sleep, skip: Optional[set] = None,
         stats: Optional[ReplayStats] = None,
         on_progress: Optional[Callable[[ReplayStats], None]] = None,
         warn: Callable[[str], None] = lambda line: None) -> ReplayStats:
    """Play ``source`` once (or forever with ``cfg.loop``); return the stats.

    :param publish: called with (output topic, CDR bytes) for each message due
    :param publish_clock: called with the bag time (ns) for /clock, or None for no clock
    :param skip: output topics not to publish (e.g. types that are not installed)
    :param warn: called with one line for each message dropped late or that did not convert
    """
    stats = stats or ReplayStats(str(source.path), cfg.rate)
    for plan in source.topics:
        if skip is None or plan.out not in skip:
            stats.topics.setdefault(plan.out, TopicStats())
    wall_start, done = now(), False
    try:
        done = _play(source, cfg, publish, publish_clock, should_stop, now, sleep, skip,
                     stats, on_progress, warn)
    finally:  # a read error part-way (BagError) still says how long it played
        _finish(stats, wall_start, now, done)
    return stats


def _play(source, cfg, publish, publish_clock, should_stop, now, sleep, skip, stats,
          on_progress, warn) -> bool:
    """Run the loop of ``play``; return True when the bag (every loop asked) was played out."""
    clock_step = int(round(cfg.clock_period * NS))
    while True:
        w0, last_clock = now(), None
        for plan, t, data in source.messages(skip):
            if should_stop():
                return False
            due = w0 + (t - source.start) / NS / cfg.rate
            if publish_clock is not None:
                last_clock = _wait(due, t, last_clock, clock_step, source.start, w0, cfg.rate,
                                   publish_clock, now, sleep, should_stop)
            else:
                _sleep_until(due, now, sleep)
            s = stats.topics[plan.out]
            late = now() - due
            stats.behind = max(0.0, late)
            if data is None:
                s.bad += 1
                s.error = s.error or source.errors.get(plan.out, 'did not convert')
                warn(f'{plan.out}: message at bag time {(t - source.start) / NS:.3f} s did not '
                     f'convert ({source.errors.get(plan.out, "unknown error")}); '
                     f'{s.bad} so far')
                continue
            if late > cfg.late_tolerance:
                if cfg.drop_late:
                    s.dropped += 1
                    warn(f'{plan.out}: dropped a message {late:.3f} s late; {s.dropped} so far')
                    continue
                s.late += 1
                s.total_late += late
                s.max_late = max(s.max_late, late)
            publish(plan.out, data)
            s.published += 1
            stats.bag_seconds = (t - source.start) / NS + stats.loops * source.duration
            if on_progress is not None:
                on_progress(stats)
        if not cfg.loop or should_stop():
            break
        stats.loops += 1
    return True


def _finish(stats: ReplayStats, wall_start: float, now, done: bool) -> ReplayStats:
    stats.wall_seconds = now() - wall_start
    stats.done = done
    return stats


def _sleep_until(due: float, now, sleep) -> None:
    wait = due - now()
    if wait > 0:
        sleep(wait)


def _wait(due: float, t: int, last_clock: Optional[int], clock_step: int, start: int,
          w0: float, rate: float, publish_clock, now, sleep, should_stop) -> int:
    """Sleep until ``due``, publishing /clock every ``clock_step`` of bag time; return it."""
    if last_clock is None:
        publish_clock(t)
        last_clock = t
    while last_clock + clock_step < t and now() < due and not should_stop():
        tick = last_clock + clock_step
        _sleep_until(w0 + (tick - start) / NS / rate, now, sleep)
        publish_clock(tick)
        last_clock = tick
    _sleep_until(due, now, sleep)
    if t - last_clock >= clock_step:
        publish_clock(t)
        last_clock = t
    return last_clock
