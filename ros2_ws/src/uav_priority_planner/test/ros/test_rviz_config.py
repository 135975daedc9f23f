"""The shipped RViz config parses and shows the planner's latched topics with matching QoS."""

import pathlib

from ament_index_python.packages import get_package_share_directory
from uav_priority_planner.ros import qos
import yaml

SOURCE = pathlib.Path(__file__).resolve().parents[2]


def test_rviz_config_shows_markers_and_path_with_the_publishers_qos():
    # The source file, and the copy installed in the package's share directory.
    installed = pathlib.Path(get_package_share_directory('uav_priority_planner'))
    source = (SOURCE / 'rviz' / 'planner.rviz').read_text()
    assert (installed / 'rviz' / 'planner.rviz').read_text() == source
    config = yaml.safe_load(source)
    manager = config['Visualization Manager']
    assert manager['Global Options']['Fixed Frame'] == 'map'
    displays = {d['Class']: d for d in manager['Displays']}
    for cls, topic in (('rviz_default_plugins/MarkerArray', '/markers'),
                       ('rviz_default_plugins/Path', '/path')):
        t = displays[cls]['Topic']
        assert t['Value'] == topic
        assert t['Durability Policy'] == 'Transient Local'
        assert t['Reliability Policy'] == 'Reliable'
        assert t['Depth'] == qos.LATCHED.depth
    namespaces = set(displays['rviz_default_plugins/MarkerArray']['Namespaces'])
    assert namespaces == {'buildings', 'users', 'regions', 'path', 'stops', 'en_route'}
