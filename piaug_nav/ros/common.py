"""The Jazzy ``main()`` idiom shared by every node, and small helpers nodes share."""

import sys
from typing import Callable, List, Optional

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from piaug_nav.errors import UserError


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
