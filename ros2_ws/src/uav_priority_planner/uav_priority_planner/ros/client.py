"""A small rclpy client of the planner graph: register users, plan, upload (demo and tests)."""

import time
import typing

from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from uav_planner_msgs.action import FlyMission, PlanMission, UploadMission
from uav_planner_msgs.msg import GroundUserArray
from uav_planner_msgs.srv import RegisterUsers, RemoveUsers

from .conversions import user_to_msg
from .qos import LATCHED


class PlannerClient:
    """
    Call the graph's services and action from a node of its own (own executor).

    Parameters
    ----------
    context
        rclpy context of the graph.
    name
        Node name of the client.

    """

    def __init__(self, context=None, name: str = 'planner_client') -> None:
        self.node = Node(name, context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self._register = self.node.create_client(RegisterUsers, 'register_users')
        self._remove = self.node.create_client(RemoveUsers, 'remove_users')
        self._upload = ActionClient(self.node, UploadMission, 'upload_mission')
        self._plan = ActionClient(self.node, PlanMission, 'plan_mission')
        self._fly = ActionClient(self.node, FlyMission, 'fly_mission')
        self.users_msg = None
        self.node.create_subscription(GroundUserArray, 'users', self._on_users, LATCHED)

    def _on_users(self, msg: GroundUserArray) -> None:
        self.users_msg = msg

    def _wait(self, future, timeout_s: float, what: str):
        self.executor.spin_until_future_complete(future, timeout_sec=timeout_s)
        if not future.done():
            raise TimeoutError(f'{what}: no answer within {timeout_s} s')
        return future.result()

    def wait_for_services(self, timeout_s: float = 10.0,
                          names=('register_users', 'upload_mission', 'plan_mission')) -> None:
        """Wait until the named services / action servers are available."""
        deadline = time.monotonic() + timeout_s
        waits = {'register_users': self._register.wait_for_service,
                 'remove_users': self._remove.wait_for_service,
                 'upload_mission': self._upload.wait_for_server,
                 'plan_mission': self._plan.wait_for_server,
                 'fly_mission': self._fly.wait_for_server}
        for name in names:
            if not waits[name](timeout_sec=max(0.1, deadline - time.monotonic())):
                raise TimeoutError(f'{name} not available within {timeout_s} s')

    def register(self, users, timeout_s: float = 10.0) -> RegisterUsers.Response:
        """Register core users (or GroundUser messages) and return the response."""
        msgs = [u if hasattr(u, 'priority') else user_to_msg(u) for u in users]
        return self._wait(self._register.call_async(RegisterUsers.Request(users=msgs)),
                          timeout_s, 'register_users')

    def remove(self, user_ids, timeout_s: float = 10.0) -> RemoveUsers.Response:
        """Remove users by id (remove_users) and return the response."""
        return self._wait(self._remove.call_async(RemoveUsers.Request(ids=list(user_ids))),
                          timeout_s, 'remove_users')

    def wait_for_users(self, count: int, timeout_s: float = 10.0) -> GroundUserArray:
        """Spin until the latched ``users`` topic holds ``count`` users."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.users_msg is not None and len(self.users_msg.users) == count:
                return self.users_msg
            self.executor.spin_once(timeout_sec=0.1)
        have = None if self.users_msg is None else len(self.users_msg.users)
        raise TimeoutError(f'users topic: expected {count} users, have {have}')

    def send_plan(self, method: str = '', time_limit_s: float = 0.0,
                  on_feedback: typing.Optional[typing.Callable] = None):
        """Send a plan_mission goal; return its goal handle (``accepted`` may be False)."""
        goal = PlanMission.Goal(method=method, time_limit_s=time_limit_s)
        callback = (lambda fb: on_feedback(fb.feedback)) if on_feedback else None
        return self._wait(self._plan.send_goal_async(goal, feedback_callback=callback), 10.0,
                          'plan_mission goal')

    def plan(self, method: str = '', time_limit_s: float = 0.0, timeout_s: float = 300.0,
             on_feedback: typing.Optional[typing.Callable] = None):
        """Send a plan_mission goal and wait for its end; return (status, result)."""
        handle = self.send_plan(method, time_limit_s, on_feedback)
        if not handle.accepted:
            raise RuntimeError('plan_mission goal rejected')
        return self.result_of(handle, timeout_s)

    def send_upload(self, url: str = '', timeout_s: float = 0.0, profile: str = '',
                    on_feedback: typing.Optional[typing.Callable] = None):
        """Send an upload_mission goal; return its goal handle (``accepted`` may be False)."""
        goal = UploadMission.Goal(url=url, timeout_s=timeout_s, profile=profile)
        callback = (lambda fb: on_feedback(fb.feedback)) if on_feedback else None
        return self._wait(self._upload.send_goal_async(goal, feedback_callback=callback), 10.0,
                          'upload_mission goal')

    def result_of(self, handle, wait_s: float = 60.0):
        """Wait for the result of an accepted goal (either action); return (status, result)."""
        response = self._wait(handle.get_result_async(), wait_s, 'goal result')
        return response.status, response.result

    def cancel(self, handle, wait_s: float = 5.0) -> None:
        """Request the cancel of an accepted goal and wait for the answer."""
        self._wait(handle.cancel_goal_async(), wait_s, 'cancel')

    def upload(self, url: str = '', timeout_s: float = 0.0, profile: str = '',
               wait_s: float = 60.0, on_feedback: typing.Optional[typing.Callable] = None):
        """Run upload_mission to its end and return its result."""
        handle = self.send_upload(url, timeout_s, profile, on_feedback)
        if not handle.accepted:
            raise RuntimeError('upload_mission goal rejected')
        return self.result_of(handle, wait_s)[1]

    def fly(self, url: str = '', timeout_s: float = 0.0, profile: str = '',
            wait_s: float = 900.0, on_feedback: typing.Optional[typing.Callable] = None):
        """Run fly_mission to its end and return (status, result)."""
        goal = FlyMission.Goal(url=url, timeout_s=timeout_s, profile=profile)
        callback = (lambda fb: on_feedback(fb.feedback)) if on_feedback else None
        handle = self._wait(self._fly.send_goal_async(goal, feedback_callback=callback), 10.0,
                            'fly_mission goal')
        if not handle.accepted:
            raise RuntimeError('fly_mission goal rejected')
        return self.result_of(handle, wait_s)

    def destroy(self) -> None:
        """Destroy the client node."""
        self._plan.destroy()
        self._upload.destroy()
        self._fly.destroy()
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
