"""Has DDS discovery settled? Matched endpoint counts against the graph (no ROS).

DDS discovery runs in every participant on its own: a subscription that node B already
sees in the graph may not yet be matched by node C's publisher, and what C sends before
then never reaches it (a volatile topic keeps nothing for late readers). So every node's
/diagnostics carries, per topic it publishes or subscribes, how many endpoints its own
publishers or subscriptions have matched (:func:`matched_values`), and sim_node starts its
lockstep clock only once each report equals what its graph shows (:func:`gaps`): in the
failing start-up this replaces, mppi_node answered "waiting for costmap" for 2.9 s of
simulated time while costmap_node published a costmap every 0.1 s
(``docs/results/faults.md``).
"""

from typing import Callable, Dict, Iterable, List, Mapping, Tuple

PUBLISHES, SUBSCRIBES = 'publishes', 'subscribes'
# key suffix per kind: what a publisher matches are subscribers, and the other way round
_SUFFIX = {PUBLISHES: ' subscribers matched', SUBSCRIBES: ' publishers matched'}
# the graph's own plumbing: every node has these, and they say nothing about the data flow
IGNORED = ('/rosout', '/parameter_events', '/diagnostics')

Endpoint = Tuple[str, str]  # (kind, fully qualified topic)


def key(kind: str, topic: str) -> str:
    """Return the /diagnostics key of ``kind`` endpoints on ``topic``."""
    return topic + _SUFFIX[kind]


def matched_values(endpoints: Iterable[Tuple[str, str, int]]) -> List[Tuple[str, str]]:
    """Return the (key, value) pairs of (kind, topic, matched count) endpoints, summed per key.

    The topics in :data:`IGNORED` are left out; the pairs are sorted by key.
    """
    total: Dict[str, int] = {}
    for kind, topic, count in endpoints:
        if topic not in IGNORED:
            total[key(kind, topic)] = total.get(key(kind, topic), 0) + int(count)
    return [(k, str(v)) for k, v in sorted(total.items())]


def parse(values: Iterable[Tuple[str, str]]) -> Dict[Endpoint, int]:
    """Return {(kind, topic): matched} of the matched-count pairs among ``values``."""
    out: Dict[Endpoint, int] = {}
    for k, v in values:
        for kind, suffix in _SUFFIX.items():
            if k.endswith(suffix) and k.startswith('/'):
                try:
                    out[(kind, k[:-len(suffix)])] = int(v)
                except ValueError:
                    pass  # not a count: someone else's key that ends the same way
    return out


def gaps(reports: Mapping[str, Mapping[Endpoint, int]],
         expected: Callable[[str, str, str], int]) -> List[str]:
    """Return one line per reported endpoint whose matched count is not the expected one.

    ``reports`` maps a node's name to its parsed report; ``expected(node, kind, topic)`` is
    how many compatible endpoints of the other kind the graph shows on that topic. Empty
    means settled (as far as the reporting nodes can tell).
    """
    out = []
    for node, report in sorted(reports.items()):
        for (kind, topic), matched in sorted(report.items()):
            want = expected(node, kind, topic)
            if matched != want:
                other = 'subscribers' if kind == PUBLISHES else 'publishers'
                out.append(f'{node} {kind} {topic}: {matched} of {want} {other} matched')
    return out
