"""``user_registry``: ingest ground users (service and topic) and publish the full set."""

import threading

from rclpy.node import Node
from uav_planner_msgs.msg import GroundUser as GroundUserMsg, GroundUserArray
from uav_planner_msgs.srv import RegisterUsers

from .conversions import user_msg_to_core, users_to_msg
from .node_main import run_node
from .qos import EVENTS, LATCHED
from ..core.errors import InvalidInputError


class UserRegistry(Node):
    """
    Keep the set of ground users by id; publish it (latched) on ``users`` after each change.

    ``register_users`` validates each entry on its own: valid entries are stored (an id that
    exists is updated), invalid ones are rejected with a reason and change nothing.
    ``user_reports`` accepts one user per message under the same rules.
    """

    def __init__(self, **kwargs) -> None:
        super().__init__('user_registry', **kwargs)
        self._users: dict = {}
        self._lock = threading.Lock()
        self._pub = self.create_publisher(GroundUserArray, 'users', LATCHED)
        self.create_service(RegisterUsers, 'register_users', self._on_register)
        self.create_subscription(GroundUserMsg, 'user_reports', self._on_report, EVENTS)
        self._publish()

    def users(self) -> list:
        """Return the registered users as core GroundUser values, sorted by id."""
        with self._lock:
            return [self._users[k] for k in sorted(self._users)]

    def _publish(self) -> None:
        self._pub.publish(users_to_msg(self.users(), self.get_clock().now().to_msg()))

    def _on_register(self, request, response):
        accepted = {}
        for msg in request.users:
            try:
                user = user_msg_to_core(msg)
                if user.user_id in accepted:
                    raise InvalidInputError(f'user {user.user_id}: duplicate id in one request')
            except InvalidInputError as err:
                response.rejected_ids.append(msg.id)
                response.rejection_reasons.append(str(err))
                continue
            accepted[user.user_id] = user
        if accepted:
            with self._lock:
                self._users.update(accepted)
            self._publish()
        response.accepted = len(accepted)
        if response.rejected_ids:
            response.error_code = RegisterUsers.Response.ERROR_INVALID_INPUT
            response.error_msg = (f'{len(response.rejected_ids)} of {len(request.users)} '
                                  f'entries rejected: ' + '; '.join(response.rejection_reasons))
            self.get_logger().warning(response.error_msg)
        return response

    def _on_report(self, msg: GroundUserMsg) -> None:
        try:
            user = user_msg_to_core(msg)
        except InvalidInputError as err:
            self.get_logger().warning(f'user_reports: rejected {msg.id!r}: {err}')
            return
        with self._lock:
            self._users[user.user_id] = user
        self._publish()


def main(args=None) -> int:
    """Run the user_registry node."""
    return run_node(UserRegistry, args)
