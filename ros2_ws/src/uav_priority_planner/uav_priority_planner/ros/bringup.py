"""
``bringup``: start the four nodes in one process (``ros2 launch`` is not available here).

``start_nodes`` is also what the demo and the tests use, so they run the same graph.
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
from .planner import Planner
from .user_registry import UserRegistry
from ..core.config import Config, load_config
from ..core.errors import PlannerError


class Graph:
    """The four nodes spinning in a MultiThreadedExecutor on a background thread."""

    def __init__(self, config: Config, map_file: str, vehicle_url: str,
                 context: typing.Optional[Context] = None) -> None:
        self.context = context
        self.nodes = []
        try:
            self.nodes.append(MapServer(config, map_file, context=context))
            self.nodes.append(UserRegistry(context=context))
            self.nodes.append(Planner(config, context=context))
            self.nodes.append(MavlinkBridge(vehicle_url, context=context))
        except Exception:
            self.destroy()
            raise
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

    def wait(self) -> None:
        """Block until the executor stops (e.g. on SIGINT)."""
        self._thread.join()

    def destroy(self) -> None:
        """Stop spinning and destroy the nodes."""
        if getattr(self, 'executor', None) is not None:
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


def main(args=None) -> int:
    """Start map_server, user_registry, planner and mavlink_bridge until SIGINT."""
    parser = argparse.ArgumentParser(prog='bringup', description=__doc__)
    parser.add_argument('--config', help='YAML config (defaults: see README)')
    parser.add_argument('--map', default='', help='map file (default: embedded Helsinki)')
    parser.add_argument('--vehicle-url', default='udpout:127.0.0.1:14540',
                        help='MAVLink URL of the vehicle')
    ns, ros_args = parser.parse_known_args(args if args is not None else sys.argv[1:])
    try:
        config = load_config(ns.config)
    except PlannerError as err:
        print(f'bringup: {err}', file=sys.stderr)
        return 2
    rclpy.init(args=ros_args)
    graph = None
    try:
        graph = Graph(config, ns.map, ns.vehicle_url)
        graph.wait()
    except KeyboardInterrupt:
        pass
    except PlannerError as err:
        print(f'bringup: {err}', file=sys.stderr)
        return 1
    finally:
        if graph is not None:
            graph.destroy()
        rclpy.try_shutdown()
    return 0
