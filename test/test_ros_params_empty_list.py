"""``declare_config`` and an empty list in a params file (the rcl YAML parser gives no value)."""

import dataclasses

import rclpy
from rclpy.node import Node

from piaug_nav.core.control import config as cc
from piaug_nav.ros.params import declare_config


@dataclasses.dataclass(frozen=True)
class Section:
    mppi: cc.MPPIConfig = cc.MPPIConfig()


def _declared(tmp_path, text: str) -> Section:
    path = tmp_path / 'p.yaml'
    path.write_text('mppi_node:\n  ros__parameters:\n' + text)
    context = rclpy.Context()
    rclpy.init(args=['--ros-args', '--params-file', str(path)], context=context)
    try:
        node = Node('mppi_node', context=context)
        try:
            return declare_config(node, Section())
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_an_empty_list_in_a_params_file_is_the_empty_tuple(tmp_path):
    """README: ``mppi.switch_fractions: []`` turns the two-segment primitives off.

    rclpy declares such a parameter with the value None (found 2026-12-25), which the
    config then refused as "must be a list"; the constant primitives stay.
    """
    got = _declared(tmp_path, '    mppi.switch_fractions: []\n')
    assert got.mppi.switch_fractions == () and got.mppi.primitive_steers == (-1.0, -0.5, 0.5, 1.0)
    assert len(cc.primitive_table(got.mppi)) == 4
    kept = _declared(tmp_path, '    mppi.switch_fractions: [0.3]\n')
    assert kept.mppi.switch_fractions == (0.3,)
