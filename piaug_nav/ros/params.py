"""Declare a node's parameters from its config dataclass and read them back."""

import typing
from typing import Any, TypeVar

from rcl_interfaces.msg import ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.node import Node

from piaug_nav.core import config as cfg

C = TypeVar('C')

_SCALAR_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
}
_ARRAY_TYPES = {
    bool: ParameterType.PARAMETER_BOOL_ARRAY,
    int: ParameterType.PARAMETER_INTEGER_ARRAY,
    float: ParameterType.PARAMETER_DOUBLE_ARRAY,
    str: ParameterType.PARAMETER_STRING_ARRAY,
}


def _parameter_type(tp: Any) -> int:
    if typing.get_origin(tp) is tuple:
        return _ARRAY_TYPES[typing.get_args(tp)[0]]
    return _SCALAR_TYPES[tp]


def declare_config(node: Node, default: C) -> C:
    """Declare ``group.field`` parameters with the dataclass defaults; return the config.

    Values given on the command line or in a ``--params-file`` override the defaults; a value
    of the wrong type is rejected by rclpy at declaration, an invalid combination by the
    dataclass (both raise, so a node fails at start-up with the reason).
    """
    types = cfg.leaf_types(type(default))
    values = {}
    for name, value in cfg.flatten(default).items():
        if types[name] is float or types[name] is cfg.AutoNumber:
            # YAML writes 5 for 5.0 (and auto-or-number fields take either); accept it here
            # and let cfg.build coerce and check it.
            descriptor = ParameterDescriptor(dynamic_typing=True)
        else:
            descriptor = ParameterDescriptor(type=_parameter_type(types[name]))
        got = node.declare_parameter(name, value, descriptor).value
        if got is None and isinstance(value, (list, tuple)):
            got = ()  # an empty list in a params file (`[]`) reaches rclpy without a value
        values[name] = got
    _read_only(node, values)
    return cfg.build(type(default), values)


def _read_only(node: Node, names) -> None:
    """Refuse ``ros2 param set`` on the config's parameters: they are read at start-up only.

    Without this, rclpy accepts the new value and the node goes on with the old one, so a
    user would believe a change took effect that did not. A change of ``use_sim_time`` is
    refused at run time too (its start-up value stands; setting the same value is fine):
    switched while running, the node's timers and its watchdog follow a /clock that may not
    exist, and the last command stays in force.
    """
    known = getattr(node, '_piaug_start_up_parameters', None)
    if known is None:
        known = node._piaug_start_up_parameters = set()

        def on_set(parameters):
            static = [p.name for p in parameters if p.name in known or (
                p.name == 'use_sim_time' and p.value != node.get_parameter(p.name).value)]
            if not static:
                return SetParametersResult(successful=True)
            return SetParametersResult(
                successful=False,
                reason=f'{", ".join(static)}: read at start-up only; restart '
                       f'{node.get_name()} with -p {static[0]}:=<value> (or a --params-file)')
        node.add_on_set_parameters_callback(on_set)
    known.update(names)
