"""``map_server``: load a map file and publish its cuboids and prisms on ``obstacles``."""

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from uav_planner_msgs.msg import ObstacleMap as ObstacleMapMsg

from .conversions import obstacle_map_to_msg
from .diagnostics import Diagnostics
from .node_main import run_node
from .params import config_from_node, declare_config
from .qos import LATCHED
from ..core.config import Config
from ..core.maps import default_map_path, load_map


class MapServer(Node):
    """
    Publish the obstacles of one map file (latched).

    Parameters (ROS): ``map_file`` (read only; empty: the embedded Helsinki extract),
    ``buildings.*`` (height rules) and ``origin.*`` (NaN: the map's centre).

    Raises
    ------
    MapLoadError
        If the map cannot be read (the node does not start).

    """

    def __init__(self, config: Config = Config(), map_file: str = '', **kwargs) -> None:
        super().__init__('map_server', **kwargs)
        self.declare_parameter('map_file', map_file, ParameterDescriptor(
            description='map file (.osm.pbf, .osm, .geojson); empty: embedded Helsinki extract',
            read_only=True))
        # Read only: the map is loaded once, at start.
        names = declare_config(self, config, ['buildings', 'origin'], read_only=True)
        cfg = config_from_node(self, names, config)
        path = self.get_parameter('map_file').value or str(default_map_path())
        self.obstacle_map = load_map(path, cfg.buildings, cfg.origin.geodetic())
        self._pub = self.create_publisher(ObstacleMapMsg, 'obstacles', LATCHED)
        self._pub.publish(obstacle_map_to_msg(self.obstacle_map, self.get_clock().now().to_msg()))
        cover = self.obstacle_map.cover_stats
        self._path = path
        Diagnostics(self, self._health)
        self.get_logger().info(
            f'{path}: {cover.buildings} buildings as {cover.cuboids} cuboids '
            f'(+{cover.over_coverage_pct:.1f} % footprint area) and '
            f'{len(self.obstacle_map.prisms)} prisms, origin '
            f'{self.obstacle_map.origin.lat_deg:.6f}, {self.obstacle_map.origin.lon_deg:.6f}')

    def _health(self) -> tuple:
        cover = self.obstacle_map.cover_stats
        origin = self.obstacle_map.origin
        return ('ok', 'map loaded', {
            'map_file': self._path, 'buildings': cover.buildings, 'cuboids': cover.cuboids,
            'prisms': len(self.obstacle_map.prisms),
            'origin_lat_deg': f'{origin.lat_deg:.7f}', 'origin_lon_deg': f'{origin.lon_deg:.7f}',
            'tallest_m': f'{self.obstacle_map.tallest_m():.1f}'})


def main(args=None) -> int:
    """Run the map_server node."""
    return run_node(MapServer, args)
