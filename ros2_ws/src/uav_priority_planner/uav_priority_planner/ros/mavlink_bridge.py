"""
``mavlink_bridge``: turn the latest ``plan`` into a MAVLink mission; upload and follow it.

- ``upload_mission`` (action, uav_planner_msgs/UploadMission): builds the mission for the
  ``profile`` (px4 / ardupilot), uploads it with the QGroundControl retry rules, downloads
  it back and compares; feedback after every item (stage, items done, total); cancel stops
  the transfer (the result says so; nothing is claimed uploaded). One upload at a time: a
  goal that arrives while one runs is rejected (the client sees the rejection at once).
  Served from its own callback group, so the node keeps taking plans and cancels meanwhile.
- Before anything is sent, the plan is checked once more, independently of the planner,
  against the latest ``obstacles`` with the node's ``uav.clearance_m``,
  ``uav.min_altitude_m`` and ``uav.max_altitude_m`` (:func:`core.safety.require_safe`):
  an unsafe plan, or no map to check it against, is refused (ERROR_UNSAFE_PLAN,
  ERROR_NO_MAP) and nothing goes to the vehicle.
- ``mission_progress`` (uav_planner_msgs/MissionProgress, event QoS): the vehicle's
  MISSION_CURRENT / MISSION_ITEM_REACHED from the start of an upload until the mission's
  last item is reached, for at most the upload's timeout + ``follow_progress_s`` (0: not
  followed), on a connection of its own; stopped if the upload fails; and during a flight.
- ``fly_mission`` (action, uav_planner_msgs/FlyMission): flies the mission the vehicle
  holds (:func:`mavlink.flight.fly_mission`: ready, arm, AUTO / mission start, to the
  landing and disarm), bounded by the goal's or the node's ``fly_timeout_s``; meanwhile
  every GLOBAL_POSITION_INT goes out on ``vehicle_pose`` (geometry_msgs/PoseStamped, frame
  ``map``, z from the height above home + the station's z: the plan's map frame) and the
  progress on ``mission_progress``. It shares the one-at-a-time rule with uploads.
"""

from functools import partial
import math
import threading
import time
from typing import Optional

from geometry_msgs.msg import Point, PoseStamped
from rcl_interfaces.msg import (FloatingPointRange, ParameterDescriptor, ParameterType,
                                SetParametersResult)
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from uav_planner_msgs.action import FlyMission, UploadMission
from uav_planner_msgs.msg import MissionProgress, ObstacleMap as ObstacleMapMsg, Plan as PlanMsg

from .busy import Busy
from .conversions import MAP_FRAME, msg_to_obstacle_map, msg_to_plan
from .diagnostics import Diagnostics
from .node_main import run_node
from .qos import EVENTS, LATCHED, TRACK
from ..core.config import Config
from ..core.errors import InvalidInputError, UnsafePlanError
from ..core.frames import mission_geodetic_to_enu
from ..core.mission import check_profile, mission_items_from_plan
from ..core.safety import require_safe, SafetyLimits
from ..core.validate import choice, real
from ..mavlink.flight import FlightConfig, fly_mission
from ..mavlink.upload import follow_progress, upload_mission, UploadConfig

#: UploadResult.error -> UploadMission error code.
_ERROR_CODES = {
    'no_vehicle': UploadMission.Result.ERROR_NO_VEHICLE,
    'bad_url': UploadMission.Result.ERROR_NO_VEHICLE,
    'rejected': UploadMission.Result.ERROR_REJECTED,
    'timeout': UploadMission.Result.ERROR_TIMEOUT,
    'verify_failed': UploadMission.Result.ERROR_VERIFY_FAILED,
    'cancelled': UploadMission.Result.ERROR_CANCELLED,
}
#: FlightResult.error -> FlyMission error code.
_FLY_ERRORS = {
    'no_vehicle': FlyMission.Result.ERROR_NO_VEHICLE,
    'bad_url': FlyMission.Result.ERROR_NO_VEHICLE,
    'not_ready': FlyMission.Result.ERROR_NOT_READY,
    'no_mission': FlyMission.Result.ERROR_NO_MISSION,
    'wrong_mission': FlyMission.Result.ERROR_NO_MISSION,
    'arm_refused': FlyMission.Result.ERROR_REFUSED,
    'mode_refused': FlyMission.Result.ERROR_REFUSED,
    'aborted': FlyMission.Result.ERROR_REFUSED,
    'timeout': FlyMission.Result.ERROR_TIMEOUT,
    'cancelled': FlyMission.Result.ERROR_CANCELLED,
}
#: Least time between two feedback messages [s] (the last item always gets one).
FEEDBACK_PERIOD_S = 0.1
#: The safety limits the bridge checks with (``uav.<name>`` parameters).
_LIMITS = ('clearance_m', 'min_altitude_m', 'max_altitude_m')
#: Mission endings and frames, as the ROS parameters spell them.
_ENDS = ('land', 'rtl')
_FRAMES = ('relative', 'amsl')


def _range(description: str, low: float, high: float) -> ParameterDescriptor:
    return ParameterDescriptor(description=description, floating_point_range=[
        FloatingPointRange(from_value=low, to_value=high, step=0.0)])


class MavlinkBridge(Node):
    """
    Keep the latest plan; the ``upload_mission`` action sends it to the vehicle (pymavlink).

    Parameters (ROS): ``vehicle_url``, ``profile`` (px4 | ardupilot), ``frame`` (relative |
    amsl), ``end`` (land | rtl), ``timeout_s``, ``heartbeat_timeout_s``,
    ``acceptance_radius_m``, ``follow_progress_s``, ``fly_timeout_s``, ``signing_key`` (read
    only), and the
    safety limits ``uav.clearance_m``, ``uav.min_altitude_m``, ``uav.max_altitude_m`` (read
    only, from ``config``).
    """

    def __init__(self, vehicle_url: str = 'udpout:127.0.0.1:14540',
                 config: Optional[Config] = None, **kwargs) -> None:
        super().__init__('mavlink_bridge', **kwargs)
        uav = (config or Config()).uav
        for name in _LIMITS:
            self.declare_parameter(f'uav.{name}', float(getattr(uav, name)), ParameterDescriptor(
                description=f'safety check before upload: uav.{name} [m] (read only)',
                read_only=True))
        self._map = None
        self.declare_parameter('vehicle_url', vehicle_url, ParameterDescriptor(
            description='vehicle connection, e.g. udpout:127.0.0.1:14540 (pymavlink URL)'))
        self.declare_parameter('profile', 'px4', ParameterDescriptor(
            description='autopilot: px4, or ardupilot (a home item at seq 0)'))
        self.declare_parameter('frame', 'relative', ParameterDescriptor(
            description='altitudes relative to the station (home), or amsl (z + origin '
            'altitude)'))
        self.declare_parameter('end', 'land', ParameterDescriptor(
            description='mission ending: land at the station, or rtl (return to launch)'))
        self.declare_parameter('timeout_s', 60.0, _range(
            'bound on one upload and its verification [s]', 1e-3, 3600.0))
        self.declare_parameter('heartbeat_timeout_s', 3.0, _range(
            'wait for the vehicle heartbeat [s]', 1e-3, 3600.0))
        self.declare_parameter('acceptance_radius_m', 2.0, _range(
            'waypoint acceptance radius [m]', 0.0, 1000.0))
        self.declare_parameter('follow_progress_s', 0.0, _range(
            'after a verified upload, publish mission_progress for this long [s] (0: off)',
            0.0, 86400.0))
        self.declare_parameter('fly_timeout_s', 900.0, _range(
            'bound on one fly_mission goal, the wait for readiness included [s]', 1e-3,
            86400.0))
        self.declare_parameter('signing_key', '', ParameterDescriptor(
            description='MAVLink 2 signing key: empty (no signing) or 64 hex digits',
            read_only=True, type=ParameterType.PARAMETER_STRING))
        self._check(self._values())
        self.add_on_set_parameters_callback(self._on_set)
        self._plan_msg = None
        self._busy = Busy()
        self._last = None  # (time.monotonic(), UploadResult, url) of the last upload
        Diagnostics(self, self._health)
        self.create_subscription(PlanMsg, 'plan', self._on_plan, LATCHED)
        self.create_subscription(ObstacleMapMsg, 'obstacles', self._on_obstacles, LATCHED)
        self._progress_pub = self.create_publisher(MissionProgress, 'mission_progress', EVENTS)
        self._pose_pub = self.create_publisher(PoseStamped, 'vehicle_pose', TRACK)
        # A group of its own, reentrant: goal and cancel requests are answered while an
        # upload runs (the node's executor is multi-threaded).
        self._action = ActionServer(
            self, UploadMission, 'upload_mission', partial(self._exclusive, self._upload),
            goal_callback=self._on_goal, cancel_callback=lambda _goal: CancelResponse.ACCEPT,
            callback_group=ReentrantCallbackGroup())
        self._fly_action = ActionServer(
            self, FlyMission, 'fly_mission', partial(self._exclusive, self._fly),
            goal_callback=self._on_goal, cancel_callback=lambda _goal: CancelResponse.ACCEPT,
            callback_group=ReentrantCallbackGroup())

    def _values(self) -> dict:
        return {name: self.get_parameter(name).value for name in (
            'profile', 'frame', 'end', 'signing_key')}

    @staticmethod
    def _check(values: dict) -> None:
        """Raise InvalidInputError if a string parameter is not one of its values."""
        if 'profile' in values:
            check_profile(values['profile'])
        if 'frame' in values:
            choice(values['frame'], 'frame', _FRAMES)
        if 'end' in values:
            choice(values['end'], 'end', _ENDS)
        if 'signing_key' in values:
            UploadConfig(signing_key=values['signing_key'])

    def _on_set(self, params) -> SetParametersResult:
        try:
            self._check({p.name: p.value for p in params
                         if p.name in ('profile', 'frame', 'end', 'signing_key')})
        except InvalidInputError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _health(self) -> tuple:
        values = {'vehicle_url': self.get_parameter('vehicle_url').value,
                  'profile': self.get_parameter('profile').value,
                  'plan_received': self._plan_msg is not None, 'uploading': self._busy.running}
        if self._last is None:
            return 'ok', 'vehicle link not used yet', values
        when, outcome, url = self._last
        values.update(last_upload_age_s=f'{time.monotonic() - when:.1f}', last_upload_url=url,
                      last_upload_error=outcome.error or 'none')
        if outcome.success:
            return 'ok', f'vehicle holds the last mission ({outcome.items_sent} items)', values
        level = 'warn' if outcome.error == 'cancelled' else 'error'
        return level, f'last upload failed: {outcome.message}', values

    def _on_plan(self, msg: PlanMsg) -> None:
        self._plan_msg = msg

    def _on_obstacles(self, msg: ObstacleMapMsg) -> None:
        try:
            self._map = msg_to_obstacle_map(msg)
        except InvalidInputError as err:
            self.get_logger().error(f'obstacles: ignoring an invalid map: {err}')

    def _limits(self) -> SafetyLimits:
        return SafetyLimits(*(self.get_parameter(f'uav.{name}').value for name in _LIMITS))

    def _on_goal(self, _goal) -> GoalResponse:
        if not self._busy.claim():
            self.get_logger().warning('goal rejected: an upload or a flight is running')
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _exclusive(self, body, goal_handle):
        """Run an accepted goal's ``body`` and free the one-at-a-time claim afterwards."""
        try:
            return body(goal_handle)
        finally:
            self._busy.release()

    def _mission(self, plan, profile: str) -> list:
        """Return the mission items of ``plan`` for ``profile`` with the node's parameters."""
        return mission_items_from_plan(
            plan, self.get_parameter('acceptance_radius_m').value, profile=profile,
            frame=self.get_parameter('frame').value, end=self.get_parameter('end').value)

    def _publish_progress(self, kind: str, seq: int, total: int) -> None:
        """Publish one vehicle event ('current' or 'reached') on ``mission_progress``."""
        msg = MissionProgress(event=(MissionProgress.EVENT_CURRENT if kind == 'current'
                                     else MissionProgress.EVENT_REACHED),
                              seq=max(0, min(seq, 0xFFFF)), items_total=min(total, 0xFFFF))
        msg.header.stamp = self.get_clock().now().to_msg()
        self._progress_pub.publish(msg)

    def _upload(self, goal_handle):
        goal = goal_handle.request
        result = UploadMission.Result()

        def fail(code: int, message: str):
            result.error_code, result.error_msg = code, message
            self.get_logger().error(f'upload_mission: {message}')
            goal_handle.abort()
            return result

        if self._plan_msg is None:
            return fail(UploadMission.Result.ERROR_NO_PLAN, 'no plan received yet')
        try:
            real(goal.timeout_s, 'timeout_s', unit='s')
        except InvalidInputError as err:
            return fail(UploadMission.Result.ERROR_INVALID_INPUT, str(err))
        profile = goal.profile or self.get_parameter('profile').value
        try:
            check_profile(profile)
        except InvalidInputError as err:
            return fail(UploadMission.Result.ERROR_INVALID_INPUT, str(err))
        obstacle_map = self._map
        if obstacle_map is None:
            return fail(UploadMission.Result.ERROR_NO_MAP,
                        'no obstacle map received yet: the plan cannot be checked')
        try:
            plan = msg_to_plan(self._plan_msg)
            report = require_safe(plan, obstacle_map, self._limits())
            items = self._mission(plan, profile)
        except UnsafePlanError as err:
            return fail(UploadMission.Result.ERROR_UNSAFE_PLAN, f'plan refused: {err}')
        except InvalidInputError as err:
            return fail(UploadMission.Result.ERROR_INVALID_PLAN, str(err))
        self.get_logger().info(f'upload_mission: {report.summary()}')
        url = goal.url or self.get_parameter('vehicle_url').value
        timeout = goal.timeout_s if goal.timeout_s > 0.0 else self.get_parameter('timeout_s').value
        params = UploadConfig(heartbeat_timeout_s=self.get_parameter('heartbeat_timeout_s').value,
                              profile=profile,
                              signing_key=self.get_parameter('signing_key').value)
        clock = self.get_clock()
        start = clock.now()
        last = [-math.inf]

        def progress(stage: str, done: int, total: int) -> None:
            now = clock.now()
            elapsed = (now - start).nanoseconds * 1e-9
            if done < total and elapsed - last[0] < FEEDBACK_PERIOD_S:
                return
            last[0] = elapsed
            goal_handle.publish_feedback(UploadMission.Feedback(
                stage=stage, items_done=done, items_total=total, elapsed_s=elapsed))

        # Follow the vehicle from before the upload, so that no event of a vehicle that
        # starts the mission at once is missed; stopped if the upload fails.
        stop_following = threading.Event()
        follow_s = self.get_parameter('follow_progress_s').value
        if follow_s > 0.0:
            threading.Thread(target=self._follow, daemon=True, args=(
                url, timeout + follow_s, len(items), params, stop_following.is_set)).start()
        outcome = upload_mission(url, items, timeout_s=timeout, params=params,
                                 on_progress=progress,
                                 stop_requested=lambda: goal_handle.is_cancel_requested)
        self._last = (time.monotonic(), outcome, url)
        result.success = outcome.success
        result.items_sent = outcome.items_sent if outcome.success else 0
        result.elapsed_s = outcome.elapsed_s
        result.error_msg = outcome.message
        if not outcome.success:
            stop_following.set()
            result.error_code = _ERROR_CODES.get(outcome.error,
                                                 UploadMission.Result.ERROR_REJECTED)
            self.get_logger().error(f'upload_mission to {url}: {outcome.message}')
            if outcome.error == 'cancelled':
                goal_handle.canceled()
            else:
                goal_handle.abort()
            return result
        self.get_logger().info(f'upload_mission to {url} ({profile}): {outcome.message} in '
                               f'{outcome.elapsed_s:.2f} s')
        goal_handle.succeed()
        return result

    def _fly(self, goal_handle):
        goal = goal_handle.request
        result = FlyMission.Result(flight_time_s=math.nan, battery_used_mah=math.nan,
                                   battery_remaining_pct=math.nan)

        def fail(code: int, message: str):
            result.error_code, result.error_msg = code, message
            self.get_logger().error(f'fly_mission: {message}')
            goal_handle.abort()
            return result

        if self._plan_msg is None:
            return fail(FlyMission.Result.ERROR_INVALID_INPUT, 'no plan received yet')
        profile = goal.profile or self.get_parameter('profile').value
        try:
            check_profile(profile)
            real(goal.timeout_s, 'timeout_s', unit='s')
            plan = msg_to_plan(self._plan_msg)
            n_items = len(self._mission(plan, profile))
        except InvalidInputError as err:
            return fail(FlyMission.Result.ERROR_INVALID_INPUT, str(err))
        url = goal.url or self.get_parameter('vehicle_url').value
        timeout = (goal.timeout_s if goal.timeout_s > 0.0
                   else self.get_parameter('fly_timeout_s').value)
        station_z = float(plan.station_m[2])
        state = {'current': 0, 'reached': 0, 't_s': 0.0, 'samples': 0, 'fed': -math.inf}
        feedback = FlyMission.Feedback(stage='flying')

        def on_sample(t_s, lat_deg, lon_deg, _alt_amsl_m, rel_alt_m) -> None:
            x, y, z = (float(c) for c in mission_geodetic_to_enu(
                lat_deg, lon_deg, rel_alt_m + station_z, plan.origin, 'vehicle')[0])
            result.track_t_s.append(float(t_s))
            result.track_m.append(Point(x=x, y=y, z=z))
            pose = PoseStamped()
            pose.header.stamp = self.get_clock().now().to_msg()
            pose.header.frame_id = MAP_FRAME
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = x, y, z
            pose.pose.orientation.w = 1.0
            self._pose_pub.publish(pose)
            state['samples'] += 1
            state['t_s'] = t_s
            if t_s - state['fed'] >= FEEDBACK_PERIOD_S:
                state['fed'] = t_s
                feedback.current_seq = state['current']
                feedback.reached_seq = state['reached']
                feedback.flight_time_s = float(t_s)
                feedback.position_m = pose.pose.position
                goal_handle.publish_feedback(feedback)

        def on_event(kind: str, seq: int, _t_s: float) -> None:
            state['current' if kind == 'current' else 'reached'] = seq
            self._publish_progress(kind, seq, n_items)

        config = FlightConfig(mission_timeout_s=timeout,
                              heartbeat_timeout_s=self.get_parameter('heartbeat_timeout_s').value)
        self.get_logger().info(f'fly_mission: {profile} vehicle at {url}, {n_items} items')
        flown = fly_mission(url, profile, n_items, config, on_sample=on_sample,
                            on_event=on_event,
                            stop_requested=lambda: goal_handle.is_cancel_requested)
        result.success = flown.success
        result.flight_time_s = float(flown.flight_time_s)
        result.landed = bool(flown.landed)
        result.track_samples = len(result.track_t_s)
        reached = [(seq, t) for kind, seq, t in flown.events if kind == 'reached']
        result.reached_seq = [max(0, min(seq, 0xFFFF)) for seq, _ in reached]
        result.reached_t_s = [float(t) for _, t in reached]
        result.items_reached = len({seq for seq, _ in reached})
        result.battery_used_mah = float(flown.battery_used_mah)
        result.battery_remaining_pct = float(flown.battery_remaining_pct_end)
        result.error_msg = flown.message
        if not flown.success:
            result.error_code = _FLY_ERRORS.get(flown.error, FlyMission.Result.ERROR_REFUSED)
            self.get_logger().error(f'fly_mission at {url}: {flown.message}')
            if flown.error == 'cancelled':
                goal_handle.canceled()
            else:
                goal_handle.abort()
            return result
        self.get_logger().info(f'fly_mission at {url}: {flown.message}')
        goal_handle.succeed()
        return result

    def _follow(self, url: str, duration_s: float, total: int, params: UploadConfig,
                stop_requested) -> None:
        """Publish the vehicle's progress on ``mission_progress`` until the mission ends."""
        for event in follow_progress(url, duration_s, total, params, stop_requested):
            if event.kind == 'end':
                self.get_logger().info(f'mission_progress: {event.message}')
                return
            self._publish_progress(event.kind, event.seq, total)


def main(args=None) -> int:
    """Run the mavlink_bridge node."""
    return run_node(MavlinkBridge, args)
