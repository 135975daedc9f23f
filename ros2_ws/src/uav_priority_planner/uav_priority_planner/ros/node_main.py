"""The shared ``main`` of every node executable (spin, clean shutdown on SIGINT)."""

import sys
import typing

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

from ..core.errors import PlannerError


def run_node(factory: typing.Callable, args: typing.Optional[list] = None) -> int:
    """
    Create the node(s) with ``factory()``, spin them, and shut down cleanly.

    ``factory`` returns one node or a list of nodes (all spun by one MultiThreadedExecutor).
    A core error raised while they start (e.g. an unreadable map) is printed to stderr and
    gives exit code 1.
    """
    rclpy.init(args=args)
    nodes = []
    try:
        made = factory()
        nodes = list(made) if isinstance(made, (list, tuple)) else [made]
        executor = MultiThreadedExecutor()
        for node in nodes:
            executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except PlannerError as err:
        print(f'error: {err}', file=sys.stderr)
        return 1
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
