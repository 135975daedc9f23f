"""The shared ``main`` of every node executable (spin, clean shutdown on SIGINT)."""

import sys
import typing

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

from ..core.errors import PlannerError


def run_node(factory: typing.Callable, args: typing.Optional[list] = None) -> int:
    """
    Create the node with ``factory()``, spin it, and shut down cleanly.

    A core error raised while the node starts (e.g. an unreadable map) is logged and gives
    exit code 1.
    """
    rclpy.init(args=args)
    node = None
    try:
        node = factory()
        executor = MultiThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except PlannerError as err:
        print(f'error: {err}', file=sys.stderr)
        return 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
