"""
``bringup``: start the four nodes in one process (``ros2 launch`` is not available here).

``make_nodes`` builds the graph for this entry point and for ``Graph`` / ``graph_session``,
which the demo and the tests use, so they all run the same four nodes.
"""

import argparse
import contextlib
import sys
import threading
import typing

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

from .map_server import MapServer
from .mavlink_bridge import MavlinkBridge
from .node_main import run_node
from .planner import Planner
from .user_registry import UserRegistry
from ..core.config import Config, load_config
from ..core.errors import PlannerError


def make_nodes(config: Config, map_file: str, vehicle_url: str,
               context: typing.Optional[Context] = None) -> list:
    """Create map_server, user_registry, planner and mavlink_bridge (all or none)."""
    nodes = []
    try:
        nodes.append(MapServer(config, map_file, context=context))
        nodes.append(UserRegistry(context=context))
        nodes.append(Planner(config, context=context))
        nodes.append(MavlinkBridge(vehicle_url, config, context=context))
    except Exception:
        for node in nodes:
            node.destroy_node()
        raise
    return nodes


class Graph:
    """The four nodes spinning in a MultiThreadedExecutor on a background thread."""

    def __init__(self, config: Config, map_file: str, vehicle_url: str,
                 context: typing.Optional[Context] = None) -> None:
        self.context = context
        self.nodes = make_nodes(config, map_file, vehicle_url, context)
        self.executor = MultiThreadedExecutor(num_threads=6, context=context)
        for node in self.nodes:
            self.executor.add_node(node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except ExternalShutdownException:
            pass

    def destroy(self) -> None:
        """Stop spinning and destroy the nodes."""
        self.executor.shutdown(timeout_sec=5.0)
        self._thread.join(timeout=5.0)
        for node in self.nodes:
            node.destroy_node()
        self.nodes = []


@contextlib.contextmanager
def graph_session(config: Config, map_file: str, vehicle_url: str, domain_id: int,
                  client_name: str = 'planner_client'):
    """
    Run the graph in a context of its own on ``domain_id``; yield (graph, client).

    Everything is torn down on exit, also after an error.
    """
    from .client import PlannerClient
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    graph = client = None
    try:
        graph = Graph(config, map_file, vehicle_url, context)
        client = PlannerClient(context, client_name)
        yield graph, client
    finally:
        if client is not None:
            client.destroy()
        if graph is not None:
            graph.destroy()
        rclpy.try_shutdown(context=context)


def arg_parser() -> argparse.ArgumentParser:
    """Return the parser of the ``bringup`` command line (ROS arguments pass through)."""
    parser = argparse.ArgumentParser(prog='bringup', description=__doc__)
    parser.add_argument('--config', help='YAML config (defaults: see README)')
    parser.add_argument('--map', default='', help='map file (default: embedded Helsinki)')
    parser.add_argument('--vehicle-url', default='udpout:127.0.0.1:14540',
                        help='MAVLink URL of the vehicle')
    return parser


def main(args=None) -> int:
    """Start map_server, user_registry, planner and mavlink_bridge until SIGINT."""
    ns, ros_args = arg_parser().parse_known_args(args if args is not None else sys.argv[1:])
    try:
        config = load_config(ns.config)
    except PlannerError as err:
        print(f'bringup: {err}', file=sys.stderr)
        return 2
    return run_node(lambda: make_nodes(config, ns.map, ns.vehicle_url), ros_args)
