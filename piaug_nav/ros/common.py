"""The Jazzy ``main()`` idiom shared by every node, and small helpers nodes share."""

import importlib
import re
import struct
import sys
import time
from typing import Callable, List, Optional

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from sensor_msgs.msg import PointCloud2

from piaug_nav.core.errors import UserError
from piaug_nav.ros import msgs

WARN_PERIOD = 5.0  # s between two warnings of the same kind


def run_node(make_node: Callable[[], Node], args: Optional[List[str]] = None) -> int:
    """Init, build the node, spin until Ctrl-C or shutdown; return the exit code.

    A ``UserError`` while building the node (bad parameter, missing or invalid file) is
    printed as one line and gives exit code 2, without a traceback.
    """
    rclpy.init(args=args)
    try:
        node = make_node()
    except UserError as exc:
        print(f'[FATAL] {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


class Throttle:
    """Say yes once per ``period`` seconds for each kind of message (monotonic clock)."""

    def __init__(self, period: float = WARN_PERIOD) -> None:
        self.period, self.last = period, {}

    def __call__(self, kind: str) -> bool:
        kind = re.sub(r'\d+', '#', kind)  # the same message with other numbers: one kind
        now = time.monotonic()
        if now - self.last.get(kind, -np.inf) < self.period:
            return False
        self.last[kind] = now
        return True


def read_cloud(msg: PointCloud2):
    """Return (points (N, 3), times (N,) or None) of a cloud; raise ValueError if malformed."""
    has_time = any(f.name == 'time' for f in msg.fields)
    columns = msgs.pointcloud2_to_arrays(msg, ('x', 'y', 'z', 'time') if has_time
                                         else ('x', 'y', 'z'))
    points = np.stack([columns['x'], columns['y'], columns['z']], axis=1)
    return points, columns.get('time')


def message_class(msgtype: str):
    """Return the rclpy message class of 'pkg/msg/Type'; raise ValueError if unavailable."""
    pkg, kind, name = msgtype.split('/')
    try:
        return getattr(importlib.import_module(f'{pkg}.{kind}'), name)
    except (ImportError, AttributeError):
        raise ValueError(f'message type {msgtype} is not installed') from None


def raw_stamp(raw: bytes) -> float:
    """Return the header stamp (s) of a raw little-endian CDR message that starts with one."""
    sec, nanosec = struct.unpack_from('<iI', raw, 4)
    return sec + nanosec * 1e-9
