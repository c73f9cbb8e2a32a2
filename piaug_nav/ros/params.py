"""Declare a node's parameters from its config dataclass and read them back."""

import typing
from typing import Any, TypeVar

from rcl_interfaces.msg import ParameterDescriptor, ParameterType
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
        values[name] = node.declare_parameter(name, value, descriptor).value
    return cfg.build(type(default), values)
