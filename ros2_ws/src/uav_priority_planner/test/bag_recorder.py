"""
Record topics into a rosbag2 bag with the ``rosbags`` library (rosbag2 is not on PyPI).

A helper of the tests that check what the graph published (the repo's
``tests/test_ros_graph.py``, this folder's ``ros/test_user_registry.py``), not a test file:
both import it by name (the package tests' conftest.py, and the repo tests' one, put this
folder on sys.path). Messages are taken serialized (CDR) from rclpy and written as they are,
so ``ros2 bag`` reads the bag. The project's own types are registered from the installed .msg
files.
"""

import pathlib
import threading
import typing

from ament_index_python.packages import get_package_share_directory
from rclpy.node import Node
from rosbags.rosbag2 import Writer
from rosbags.typesys import get_types_from_msg, get_typestore, Stores


def project_typestore():
    """Return a ROS 2 Jazzy typestore that also knows the uav_planner_msgs messages."""
    store = get_typestore(Stores.ROS2_JAZZY)
    share = pathlib.Path(get_package_share_directory('uav_planner_msgs'))
    types = {}
    for path in sorted((share / 'msg').glob('*.msg')):
        types.update(get_types_from_msg(path.read_text(), f'uav_planner_msgs/msg/{path.stem}'))
    store.register(types)
    return store


def ros_type_name(msg_class) -> str:
    """Return 'pkg/msg/Name' for a generated message class."""
    module = msg_class.__module__.split('.')
    return f'{module[0]}/{module[1]}/{msg_class.__name__}'


class BagRecorder:
    """
    Subscribe to topics on ``node`` and write every message into a new bag at ``path``.

    Parameters
    ----------
    node
        Node whose executor delivers the messages.
    path
        Bag directory to create (must not exist).
    topics
        {topic name: (message class, QoS profile)}.

    """

    def __init__(self, node: Node, path, topics: typing.Dict[str, tuple]) -> None:
        self.typestore = project_typestore()
        self._writer = Writer(pathlib.Path(path), version=9)
        self._writer.open()
        self._lock = threading.Lock()
        self._clock = node.get_clock()
        self.counts = dict.fromkeys(topics, 0)
        self._subs = []
        for topic, (msg_class, qos) in topics.items():
            conn = self._writer.add_connection(topic, ros_type_name(msg_class),
                                               typestore=self.typestore)
            self._subs.append(node.create_subscription(
                msg_class, topic, self._callback(topic, conn), qos, raw=True))

    def _callback(self, topic: str, conn):
        def write(data: bytes) -> None:
            with self._lock:
                if self._writer is None:
                    return
                self._writer.write(conn, self._clock.now().nanoseconds, data)
                self.counts[topic] += 1
        return write

    def close(self) -> None:
        """Finish the bag (idempotent)."""
        with self._lock:
            if self._writer is not None:
                self._writer.close()
                self._writer = None
