"""``planner``: service areas (Alg. 3) and the tour by ``planner.method``, on request."""

import dataclasses
import math
import threading
import time
from typing import Optional

from nav_msgs.msg import Path
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from uav_planner_msgs.action import PlanMission
from uav_planner_msgs.msg import GroundUserArray, ObstacleMap as ObstacleMapMsg, Plan as PlanMsg
from visualization_msgs.msg import MarkerArray

from .busy import Busy
from .conversions import (msg_to_obstacle_map, plan_to_msg, plan_to_path, progress_to_feedback,
                          user_msg_to_core)
from .diagnostics import Diagnostics
from .markers import map_markers, plan_markers
from .node_main import run_node
from .params import config_from_node, declare_config, validate_on_set
from .qos import LATCHED
from ..core.config import Config, load_config
from ..core.errors import InvalidInputError
from ..core.optimize.anytime import Progress
from ..core.planning import plan_mission
from ..workers import ray_workers

#: Config sections that are parameters of this node.
SECTIONS = ('uav', 'station', 'link', 'service_area', 'planner')
#: Least time between two optimization feedback messages [s].
FEEDBACK_PERIOD_S = 0.2
#: How long a goal waits for the first obstacle map and users [s] (a map of thousands of
#: cuboids can take seconds to arrive and convert on a loaded machine).
INPUT_WAIT_S = 10.0
#: Period of the check for automatic replanning [s].
REPLAN_CHECK_S = 0.25
#: How long a goal waits for a running automatic replan to stop [s].
AUTO_STOP_WAIT_S = 5.0


class Planner(Node):
    """
    Plan missions over the latest ``obstacles`` and ``users``; publish ``plan`` and ``path``.

    ``plan_mission`` runs one goal at a time (a goal sent meanwhile is rejected); cancel
    returns the best plan so far. ``markers`` (MarkerArray, latched) shows the map when it
    arrives and, after each plan, the users, their service regions and the path (see
    :mod:`.markers`). With ``replan_period_s`` > 0 the planner also replans by itself when the
    users or the map change (at most once per period, warm-started from its last plan, with
    the node's parameters), publishing the result like a goal's; a goal stops such a replan
    and goes first. Every parameter of the problem is a ROS parameter named by its config key
    (``uav.speed_mps``, ``planner.iw``, ...; NaN means "derived", as null in the YAML).
    """

    def __init__(self, config: Optional[Config] = None, **kwargs) -> None:
        super().__init__('planner', **kwargs)
        self.declare_parameter('config_file', '', ParameterDescriptor(
            description='YAML config giving the defaults of the parameters below; empty: the '
            'built-in defaults (ignored when the config is passed in by bringup)',
            read_only=True))
        if config is None:
            config = load_config(self.get_parameter('config_file').value or None)
        self._base = config
        if config.uavs:
            self.get_logger().warning(
                f'the config has a fleet of {len(config.uavs)} vehicles (uavs); this node plans '
                'one vehicle, the top-level uav and station: plan the fleet with '
                '`uav-planner plan --config FILE`')
        self._names = declare_config(self, config, SECTIONS)
        config_from_node(self, self._names, config)  # fail early on bad overrides
        validate_on_set(self, self._names, lambda: self._base)
        self._map = None
        self._users = []
        self.create_subscription(ObstacleMapMsg, 'obstacles', self._on_obstacles, LATCHED)
        self.create_subscription(GroundUserArray, 'users', self._on_users, LATCHED)
        self._plan_pub = self.create_publisher(PlanMsg, 'plan', LATCHED)
        self._path_pub = self.create_publisher(Path, 'path', LATCHED)
        self._markers_pub = self.create_publisher(MarkerArray, 'markers', LATCHED)
        self._busy = Busy()
        self._last = None  # (time.monotonic(), status, message) of the last plan
        self._pool = None  # (spec, its Workers or None in-process) of planner.workers
        Diagnostics(self, self._health)
        # Automatic replanning: when the users or the map changed, at most once per
        # replan_period_s, warm-started from the last plan; a goal stops it and goes first.
        self.declare_parameter('replan_period_s', 0.0, ParameterDescriptor(
            description='automatic replanning when the users or the map change: least time '
            'between two replans [s]; 0: off', floating_point_range=[
                FloatingPointRange(from_value=0.0, to_value=86400.0, step=0.0)]))
        self._dirty = False
        self._last_plan = None
        self._auto = False
        self._auto_started = -math.inf
        self._auto_stop = threading.Event()
        self.create_timer(REPLAN_CHECK_S, self._maybe_replan,
                          callback_group=MutuallyExclusiveCallbackGroup())
        # Reentrant, so that cancel (and the rejection of a second goal) is answered while a
        # goal runs; the node's executor is multi-threaded.
        self._action = ActionServer(
            self, PlanMission, 'plan_mission', self._execute, goal_callback=self._on_goal,
            cancel_callback=lambda _goal: CancelResponse.ACCEPT,
            callback_group=ReentrantCallbackGroup())

    def _workers(self, cfg: Config):
        """
        Return where the service areas are computed (``planner.workers``).

        None (in this process), or the Ray it names, started at the first plan that asks for
        it and kept while the parameter stays the same.

        Raises
        ------
        InvalidInputError
            If Ray cannot be started or joined (the message says why).

        """
        spec = cfg.planner.workers
        if self._pool is None or self._pool[0] != spec:
            self._close_workers()
            try:
                self._pool = (spec, ray_workers(spec))
            except RuntimeError as err:
                raise InvalidInputError(f'planner.workers {spec!r}: {err}') from err
        return self._pool[1]

    def _close_workers(self) -> None:
        if self._pool is not None and self._pool[1] is not None:
            self._pool[1].close()
        self._pool = None

    def destroy_node(self) -> None:
        """Shut down the workers' Ray (if this node started it), then the node."""
        self._close_workers()
        super().destroy_node()

    def _on_obstacles(self, msg: ObstacleMapMsg) -> None:
        try:
            self._map = msg_to_obstacle_map(msg)
        except InvalidInputError as err:
            self.get_logger().error(f'obstacles: ignoring an invalid map: {err}')
            return
        self._dirty = True
        self.get_logger().info(f'obstacle map: {len(self._map.cuboids)} cuboids, '
                               f'{len(self._map.prisms)} prisms')
        self._markers_pub.publish(map_markers(self._map.cuboids,
                                              self.get_clock().now().to_msg()))

    def _on_users(self, msg: GroundUserArray) -> None:
        users = []
        seen = set()
        for u in msg.users:
            try:
                user = user_msg_to_core(u)
            except InvalidInputError as err:
                self.get_logger().error(f'users: ignoring {u.id!r}: {err}')
                continue
            if user.user_id in seen:
                self.get_logger().error(f'users: ignoring a second user with id {u.id!r}')
                continue
            seen.add(user.user_id)
            users.append(user)
        self._users = users
        self._dirty = True

    def _health(self) -> tuple:
        obstacle_map = self._map
        values = {'cuboids': len(obstacle_map.cuboids) if obstacle_map else 0,
                  'prisms': len(obstacle_map.prisms) if obstacle_map else 0,
                  'users': len(self._users), 'planning': self._busy.running}
        if self._last is not None:
            values.update(last_plan_age_s=f'{time.monotonic() - self._last[0]:.1f}',
                          last_plan_status=self._last[1])
        if self._map is None:
            return 'warn', 'no obstacle map received yet', values
        if not self._users:
            return 'warn', 'no users registered', values
        if self._last is not None and self._last[1] in ('infeasible', 'no_solution'):
            return 'warn', f'last plan {self._last[1]}: {self._last[2]}', values
        return 'ok', 'planning' if self._busy.running else 'ready', values

    def _publish_markers(self, outcome, cuboids, stamp) -> None:
        self._markers_pub.publish(plan_markers(outcome.plan, outcome.areas, cuboids, stamp))

    def _on_goal(self, _goal) -> GoalResponse:
        # Policy: one goal at a time; a goal sent while one runs is rejected (the client
        # knows at once and may cancel the running one or retry later). An automatic replan
        # is stopped instead: goals go first.
        if self._auto:
            self._auto_stop.set()
            deadline = time.monotonic() + AUTO_STOP_WAIT_S
            while self._auto and time.monotonic() < deadline:
                time.sleep(0.01)
        if not self._busy.claim():
            self.get_logger().warning('plan_mission: goal rejected, a plan is running')
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _maybe_replan(self) -> None:
        period = self.get_parameter('replan_period_s').value
        if period <= 0.0 or not self._dirty or self._map is None or not self._users:
            return
        if time.monotonic() - self._auto_started < period:
            return
        if not self._busy.claim():
            return
        self._auto = True
        try:
            self._dirty = False
            self._auto_started = time.monotonic()
            self._auto_stop.clear()
            self._replan()
        finally:
            # Free the flag before clearing _auto: a goal waiting for _auto then claims it.
            self._busy.release()
            self._auto = False

    def _replan(self) -> None:
        """Plan for the current users and map, warm-started; publish unless stopped."""
        obstacle_map, users = self._map, list(self._users)
        try:
            cfg = config_from_node(self, self._names, self._base)
            outcome = plan_mission(obstacle_map, users, cfg, None, self._auto_stop.is_set,
                                   self._last_plan, self._workers(cfg))
        except InvalidInputError as err:
            self.get_logger().error(f'automatic replan: {err}')
            return
        if outcome.status == 'cancelled' or outcome.plan is None:
            self._dirty = self._dirty or outcome.status == 'cancelled'
            self.get_logger().info(f'automatic replan: {outcome.status}: {outcome.message}')
            return
        self._publish_plan(outcome, obstacle_map)
        self.get_logger().info(f'automatic replan: {outcome.status}: {outcome.message}')

    def _publish_plan(self, outcome, obstacle_map):
        """Publish a finished plan on plan, path and markers; return its message."""
        self._last = (time.monotonic(), outcome.status, outcome.message)
        self._last_plan = outcome.plan
        stamp = self.get_clock().now().to_msg()
        msg = plan_to_msg(outcome.plan, stamp)
        self._plan_pub.publish(msg)
        self._path_pub.publish(plan_to_path(outcome.plan, stamp))
        self._publish_markers(outcome, obstacle_map.cuboids, stamp)
        return msg

    def _execute(self, goal_handle):
        try:
            return self._plan(goal_handle)
        finally:
            self._busy.release()

    def _plan(self, goal_handle):
        t0 = time.monotonic()
        req = goal_handle.request
        result = PlanMission.Result()
        # A goal may arrive right after start-up, before the latched inputs: wait a little.
        while ((self._map is None or not self._users)
               and time.monotonic() - t0 < INPUT_WAIT_S):
            time.sleep(0.05)
        obstacle_map, users = self._map, list(self._users)

        def fail(code: int, message: str):
            result.error_code, result.error_msg = code, message
            self.get_logger().error(f'plan_mission: {message}')
            goal_handle.abort()
            return result

        if obstacle_map is None:
            return fail(PlanMission.Result.ERROR_NO_MAP, 'no obstacle map received yet')
        if not users:
            return fail(PlanMission.Result.ERROR_NO_USERS, 'no users registered')
        try:
            cfg = config_from_node(self, self._names, self._base)
            # The config checks the method and the limit (an unknown method is named).
            limit = req.time_limit_s if req.time_limit_s > 0.0 else cfg.planner.time_limit_s
            cfg = dataclasses.replace(cfg, planner=dataclasses.replace(
                cfg.planner, method=req.method or cfg.planner.method, time_limit_s=limit))
        except InvalidInputError as err:
            return fail(PlanMission.Result.ERROR_INVALID_INPUT, str(err))
        last = [0.0]

        def progress(record: Progress) -> None:
            now = time.monotonic()
            if (record.stage == 'optimizing' and record.iteration < record.iterations_total
                    and now - last[0] < FEEDBACK_PERIOD_S):
                return
            last[0] = now
            goal_handle.publish_feedback(progress_to_feedback(record))

        try:
            outcome = plan_mission(obstacle_map, users, cfg, progress,
                                   lambda: goal_handle.is_cancel_requested,
                                   workers=self._workers(cfg))
        except InvalidInputError as err:
            return fail(PlanMission.Result.ERROR_INVALID_INPUT, str(err))
        self._last = (time.monotonic(), outcome.status, outcome.message)
        if outcome.status == 'cancelled':
            # The best plan so far, marked: status canceled, ERROR_CANCELLED (not published
            # as the planner's plan).
            if outcome.plan is not None:
                result.plan = plan_to_msg(outcome.plan, self.get_clock().now().to_msg())
            result.error_code = PlanMission.Result.ERROR_CANCELLED
            result.error_msg = outcome.message
            self.get_logger().info(f'plan_mission: {outcome.message}')
            goal_handle.canceled()
            return result
        if outcome.status == 'unsafe':
            return fail(PlanMission.Result.ERROR_UNSAFE_PLAN, outcome.message)
        if outcome.plan is None:
            return fail(PlanMission.Result.ERROR_INFEASIBLE, outcome.message)
        result.plan = self._publish_plan(outcome, obstacle_map)
        result.error_msg = outcome.message
        if not outcome.plan.feasible:
            result.error_code = PlanMission.Result.ERROR_INFEASIBLE
        self.get_logger().info(f'plan_mission: {outcome.status}: {outcome.message}')
        goal_handle.succeed()
        return result


def main(args=None) -> int:
    """Run the planner node."""
    return run_node(Planner, args)
