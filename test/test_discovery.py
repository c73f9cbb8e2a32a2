"""core.discovery: matched endpoint counts as /diagnostics values, and the gaps to the graph."""

from piaug_nav.core import discovery as d


def test_matched_values_sum_per_topic_and_leave_the_plumbing_out():
    values = d.matched_values([(d.PUBLISHES, '/local_costmap', 2),
                               (d.SUBSCRIBES, '/odometry', 1),
                               (d.SUBSCRIBES, '/odometry', 1),  # two readers of one topic
                               (d.PUBLISHES, '/rosout', 1), (d.PUBLISHES, '/diagnostics', 3),
                               (d.SUBSCRIBES, '/parameter_events', 0)])
    assert values == [('/local_costmap subscribers matched', '2'),
                      ('/odometry publishers matched', '2')]


def test_parse_reads_back_what_matched_values_wrote_and_skips_other_keys():
    values = d.matched_values([(d.PUBLISHES, '/a', 0), (d.SUBSCRIBES, '/a', 4)])
    other = [('solve ms', '12.5'), ('/x publishers matched', 'many'), ('rate', '10')]
    assert d.parse(values + other) == {(d.PUBLISHES, '/a'): 0, (d.SUBSCRIBES, '/a'): 4}


def test_gaps_name_each_endpoint_whose_count_differs_from_the_graph():
    graph = {('mppi_node', d.SUBSCRIBES, '/local_costmap'): 1,
             ('costmap_node', d.PUBLISHES, '/local_costmap'): 2}
    reports = {'mppi_node': {(d.SUBSCRIBES, '/local_costmap'): 0},
               'costmap_node': {(d.PUBLISHES, '/local_costmap'): 2}}
    expected = lambda node, kind, topic: graph[(node, kind, topic)]  # noqa: E731
    assert d.gaps(reports, expected) == [
        'mppi_node subscribes /local_costmap: 0 of 1 publishers matched']
    reports['mppi_node'][(d.SUBSCRIBES, '/local_costmap')] = 1
    assert d.gaps(reports, expected) == []
    # a count above the graph's: this node's view of the graph is behind, not settled either
    reports['costmap_node'][(d.PUBLISHES, '/local_costmap')] = 3
    assert d.gaps(reports, expected) == [
        'costmap_node publishes /local_costmap: 3 of 2 subscribers matched']
