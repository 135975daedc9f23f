"""
``user_registry``: the ground users waiting for help, by id, persisted and published as one set.

The rules of validation, upsert, staleness, duplicates and removal are the store's
(:mod:`..core.registry_store`); this node puts them on ROS:

- ``register_users`` (RegisterUsers): one batch; its accepted changes are on disk (one
  transaction, fsync'd) and published on ``users`` before the response is sent.
- ``remove_users`` (RemoveUsers): explicit removal by id, under the same durability.
- ``user_reports`` (GroundUser, one user per message, ``qos.REPORTS``: qos.EVENTS with a
  depth of qos.REPORT_QUEUE_DEPTH): the callback only queues the reports received; a writer
  thread stores every report queued at that moment in one transaction (at most
  MAX_REPORTS_PER_TRANSACTION; each report is its own batch for the rules, so the duplicate
  rule does not apply across messages) and publishes ``users`` within MIN_PUBLISH_GAP_S
  (longer while a large set streams in). A rejected report is logged as a warning with its
  reason. A report is durable once a ``users`` message holding it has been published.
- ``users`` (GroundUserArray, ``qos.LATCHED``): the full set sorted by id, each user with its
  report time (header.stamp) and version, after every change and at start after the reload.
- ``obstacles`` (ObstacleMap, ``qos.LATCHED``): with ``bounds.from_map``, the accepted
  horizontal positions are also cut to the map's extent grown by ``bounds.map_margin_m``
  (until a map arrives, the ``bounds.*`` box alone applies).

Parameters: ``database_path`` (read only), ``bounds.{x,y,z}_{min,max}_m``,
``bounds.from_map``, ``bounds.map_margin_m``, ``max_future_s`` (see ``_declare``). Changes are
validated when set (a bad value is refused with the reason, the old one stays) and apply to
new reports only: users already stored outside new bounds are kept (and a warning says so).
"""

import collections
from dataclasses import dataclass
import threading
import time
import typing

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from rclpy.parameter import Parameter
from uav_planner_msgs.msg import (GroundUser as GroundUserMsg, GroundUserArray,
                                  ObstacleMap as ObstacleMapMsg)
from uav_planner_msgs.srv import RegisterUsers, RemoveUsers

from .conversions import (msg_to_obstacle_map, stored_user_to_msg, user_msg_to_report,
                          users_to_msg)
from .diagnostics import Diagnostics
from .node_main import run_node
from .qos import LATCHED, REPORT_QUEUE_DEPTH, REPORTS
from ..core.errors import InvalidInputError
from ..core.registry_store import (ACCEPTED, Bounds, DUPLICATE, INVALID, NOT_FOUND, Outcome,
                                   RegistryStore, RegistryStoreError, STALE)
from ..core.users import GroundUser
from ..core.validate import boolean, real

#: Most queued user_reports written in one transaction.
MAX_REPORTS_PER_TRANSACTION = 1000

#: Shortest time between two publications of users caused by user_reports [s] (longer when
#: publishing the set takes longer: twice the time the last publication took).
MIN_PUBLISH_GAP_S = 0.05

#: Most rejection reasons quoted in a response's error_msg (all are in rejection_reasons).
MAX_REASONS_IN_MSG = 10

#: Every bounds.* coordinate parameter lies in [-BOUND_LIMIT_M, BOUND_LIMIT_M] [m].
BOUND_LIMIT_M = 1.0e6

#: Range of bounds.map_margin_m [m].
MAP_MARGIN_LIMIT_M = 1.0e5

#: Range of max_future_s [s] (one day).
MAX_FUTURE_LIMIT_S = 86400.0

_BOUND_NAMES = ('x_min_m', 'x_max_m', 'y_min_m', 'y_max_m', 'z_min_m', 'z_max_m')

_BOUND_DOCS = {
    'x_min_m': 'smallest accepted east coordinate of a user, map frame [m]',
    'x_max_m': 'largest accepted east coordinate of a user, map frame [m]',
    'y_min_m': 'smallest accepted north coordinate of a user, map frame [m]',
    'y_max_m': 'largest accepted north coordinate of a user, map frame [m]',
    'z_min_m': 'smallest accepted height of a user above the origin ground, map frame [m]',
    'z_max_m': 'largest accepted height of a user above the origin ground, map frame [m]',
}


def _double(description: str, lo: float, hi: float) -> ParameterDescriptor:
    return ParameterDescriptor(description=description, floating_point_range=[
        FloatingPointRange(from_value=lo, to_value=hi, step=0.0)])


@dataclass(frozen=True)
class RegistryConfig:
    """The registry's parameters other than database_path, validated together."""

    box: Bounds
    from_map: bool
    map_margin_m: float
    max_future_s: float


class UserRegistry(Node):
    """
    Keep the ground users by id in a RegistryStore; serve, subscribe and publish them.

    Parameters
    ----------
    database_path
        Default of the ``database_path`` parameter (empty: in memory).
    **kwargs
        Passed to ``rclpy.node.Node`` (e.g. ``context``).

    Raises
    ------
    RegistryStoreError
        If the database cannot be opened or holds a corrupt row (the node does not start).
    InvalidInputError
        If the initial parameter values are inconsistent (e.g. a min above its max).

    """

    def __init__(self, database_path: str = '', **kwargs) -> None:
        super().__init__('user_registry', **kwargs)
        try:
            self._declare(database_path)
            settings = self._settings({})
            self._map_corners = None
            path = self.get_parameter('database_path').value
            self._store = RegistryStore(path, self._bounds(settings), settings.max_future_s)
        except Exception:
            super().destroy_node()
            raise
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)
        self._lock = threading.Lock()          # store call + message cache, in commit order
        self._pub_lock = threading.Lock()      # one publication at a time, newest last
        self._msgs = {r.user_id: stored_user_to_msg(r) for r in self._store.users()}
        self._seq = 1
        self._published_seq = 0
        self._publish_gap_s = MIN_PUBLISH_GAP_S
        self.reports_received = 0
        self.reports_rejected = 0
        self._queue: typing.Deque = collections.deque()
        self._cv = threading.Condition()
        self._stopping = False
        self._pub = self.create_publisher(GroundUserArray, 'users', LATCHED)
        self.create_service(RegisterUsers, 'register_users', self._on_register)
        self.create_service(RemoveUsers, 'remove_users', self._on_remove)
        self.create_subscription(ObstacleMapMsg, 'obstacles', self._on_map, LATCHED)
        self._report_sub = self.create_subscription(
            GroundUserMsg, 'user_reports', self._on_report, REPORTS,
            callback_group=MutuallyExclusiveCallbackGroup())
        where = path or 'memory (database_path empty: nothing survives the process)'
        self.get_logger().info(f'{len(self._store)} users loaded from {where}; accepted '
                               f'positions: {self._store.bounds.describe()}')
        self._publish()
        self._writer = threading.Thread(target=self._write_reports, name='user_reports_writer',
                                        daemon=True)
        self._writer.start()
        Diagnostics(self, self._health)

    def _health(self) -> tuple:
        path = self.get_parameter('database_path').value
        values = {'users': len(self._store), 'database_path': path or '(memory)',
                  'reports_received': self.reports_received,
                  'reports_rejected': self.reports_rejected,
                  'accepted_positions': self._store.bounds.describe()}
        if not path:
            return 'warn', 'in memory: the users do not survive a restart', values
        return 'ok', f'{len(self._store)} users, persisted', values

    # -- parameters -----------------------------------------------------------------------

    def _declare(self, database_path: str) -> None:
        self.declare_parameter('database_path', database_path, ParameterDescriptor(
            description='SQLite file of the registry (created with its folder if missing; WAL, '
                        'fsync at every commit); empty: in memory, lost when the node exits',
            read_only=True))
        default = Bounds()
        for name in _BOUND_NAMES:
            self.declare_parameter(f'bounds.{name}', getattr(default, name), _double(
                _BOUND_DOCS[name], -BOUND_LIMIT_M, BOUND_LIMIT_M))
        self.declare_parameter('bounds.from_map', True, ParameterDescriptor(
            description='also cut the accepted x, y to the extent of the map received on '
                        'obstacles, grown by bounds.map_margin_m [bool]'))
        self.declare_parameter('bounds.map_margin_m', 200.0, _double(
            'margin added around the map extent on each side when bounds.from_map is set [m]',
            0.0, MAP_MARGIN_LIMIT_M))
        self.declare_parameter('max_future_s', 60.0, _double(
            'how far a report time (header.stamp) may be ahead of the registry clock [s]; '
            'later reports are rejected', 0.0, MAX_FUTURE_LIMIT_S))

    def _settings(self, changes: dict) -> RegistryConfig:
        """Return the settings with ``changes`` applied (raises InvalidInputError if bad)."""
        def value(name):
            return changes[name] if name in changes else self.get_parameter(name).value

        box = Bounds(**{name: value(f'bounds.{name}') for name in _BOUND_NAMES})
        box.check()
        # Checked here, when a parameter is set (a refused value keeps the old one); the store
        # and Bounds.around_map check >= 0 again as public API of their own.
        margin = real(value('bounds.map_margin_m'), 'bounds.map_margin_m', lo=0.0,
                      hi=MAP_MARGIN_LIMIT_M, unit='m')
        future = real(value('max_future_s'), 'max_future_s', lo=0.0, hi=MAX_FUTURE_LIMIT_S,
                      unit='s')
        return RegistryConfig(box, boolean(value('bounds.from_map'), 'bounds.from_map'), margin,
                              future)

    def _bounds(self, settings: RegistryConfig) -> Bounds:
        if settings.from_map and self._map_corners is not None:
            return settings.box.around_map(self._map_corners, settings.map_margin_m)
        return settings.box

    def _on_set_parameters(self, params: typing.List[Parameter]) -> SetParametersResult:
        changes = {p.name: p.value for p in params}
        try:
            self._settings(changes)
        except InvalidInputError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, params: typing.List[Parameter]) -> None:
        self._apply_settings()

    def _apply_settings(self) -> None:
        settings = self._settings({})
        bounds = self._bounds(settings)
        self._store.bounds = bounds
        self._store.max_future_s = settings.max_future_s
        outside = sum(1 for r in self._store.users()
                      if not bounds.contains(r.user.x_m, r.user.y_m, r.user.z_m))
        message = f'accepted positions: {bounds.describe()}'
        if bounds.is_empty():
            self.get_logger().warning(f'{message}: empty, every new report will be rejected')
        elif outside:
            self.get_logger().warning(f'{message}; {outside} stored users lie outside and are '
                                      'kept')
        else:
            self.get_logger().info(message)

    def _on_map(self, msg: ObstacleMapMsg) -> None:
        try:
            cuboids = msg_to_obstacle_map(msg).cuboids
        except InvalidInputError as err:
            self.get_logger().error(f'obstacles: map ignored for the bounds: {err}')
            return
        self._map_corners = cuboids.corners_xy() if len(cuboids) else None
        self._apply_settings()

    # -- reading --------------------------------------------------------------------------

    def users(self) -> typing.List[GroundUser]:
        """Return the registered users as core GroundUser values, sorted by id."""
        return [r.user for r in self._store.users()]

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    # -- writing --------------------------------------------------------------------------

    def _note(self, outcomes: typing.Iterable[Outcome]) -> bool:
        """Refresh the cached messages of the changed ids (caller holds _lock)."""
        changed = False
        for o in outcomes:
            if o.status != ACCEPTED:
                continue
            record = self._store.get(o.user_id)
            if record is None:
                self._msgs.pop(o.user_id, None)
            else:
                self._msgs[o.user_id] = stored_user_to_msg(record)
            changed = True
        if changed:
            self._seq += 1
        return changed

    def _publish(self) -> None:
        with self._pub_lock:
            with self._lock:
                seq = self._seq
                if seq == self._published_seq:
                    return
                msgs = [self._msgs[k] for k in sorted(self._msgs)]
            t0 = time.monotonic()
            self._pub.publish(users_to_msg(msgs, self.get_clock().now().to_msg()))
            self._published_seq = seq
            # Publishing a large set holds the interpreter: keep it to about a third of the
            # time while reports stream in.
            self._publish_gap_s = max(MIN_PUBLISH_GAP_S, 2.0 * (time.monotonic() - t0))

    @staticmethod
    def _summary(rejected: typing.List[str], total: int) -> str:
        shown = '; '.join(rejected[:MAX_REASONS_IN_MSG])
        more = len(rejected) - MAX_REASONS_IN_MSG
        return (f'{len(rejected)} of {total} entries rejected: {shown}'
                + (f'; and {more} more (see rejection_reasons)' if more > 0 else ''))

    def _on_register(self, request, response):
        reports = [user_msg_to_report(m) for m in request.users]
        codes = RegisterUsers.Response
        try:
            with self._lock:
                outcomes = self._store.register(reports, self._now_ns())
                changed = self._note(outcomes)
        except RegistryStoreError as err:
            response.rejected_ids = [m.id for m in request.users]
            response.rejection_reasons = [f'not stored: {err}'] * len(request.users)
            response.error_code = codes.ERROR_STORAGE
            response.error_msg = str(err)
            self.get_logger().error(f'register_users: {err}')
            return response
        if changed:
            self._publish()
        for o in outcomes:
            if o.accepted:
                response.accepted_ids.append(o.user_id)
                response.versions.append(o.version)
            else:
                response.rejected_ids.append(o.user_id)
                response.rejection_reasons.append(o.reason)
        response.accepted = len(response.accepted_ids)
        statuses = {o.status for o in outcomes}
        if statuses & {INVALID, DUPLICATE}:
            response.error_code = codes.ERROR_INVALID_INPUT
        elif STALE in statuses:
            response.error_code = codes.ERROR_STALE
        if response.rejected_ids:
            response.error_msg = self._summary(response.rejection_reasons, len(reports))
            self.get_logger().warning(f'register_users: {response.error_msg}')
        return response

    def _on_remove(self, request, response):
        codes = RemoveUsers.Response
        try:
            with self._lock:
                outcomes = self._store.remove(list(request.ids), self._now_ns())
                changed = self._note(outcomes)
        except RegistryStoreError as err:
            response.rejected_ids = list(request.ids)
            response.rejection_reasons = [f'not removed: {err}'] * len(request.ids)
            response.error_code = codes.ERROR_STORAGE
            response.error_msg = str(err)
            self.get_logger().error(f'remove_users: {err}')
            return response
        if changed:
            self._publish()
        for o in outcomes:
            if o.accepted:
                response.removed += 1
            else:
                response.rejected_ids.append(o.user_id)
                response.rejection_reasons.append(o.reason)
        statuses = {o.status for o in outcomes}
        if INVALID in statuses:
            response.error_code = codes.ERROR_INVALID_INPUT
        elif NOT_FOUND in statuses:
            response.error_code = codes.ERROR_NOT_FOUND
        if response.rejected_ids:
            response.error_msg = self._summary(response.rejection_reasons, len(request.ids))
            self.get_logger().warning(f'remove_users: {response.error_msg}')
        return response

    def _on_report(self, msg: GroundUserMsg) -> None:
        reports = [user_msg_to_report(msg)]
        # The executor hands over one message per wait cycle (a few hundred per second):
        # take the others already received here, as the executor itself takes them.
        handle = self._report_sub.handle
        with handle:
            while len(reports) < REPORT_QUEUE_DEPTH:
                taken = handle.take_message(GroundUserMsg, False)
                if taken is None:
                    break
                reports.append(user_msg_to_report(taken[0]))
        with self._cv:
            self._queue.extend(reports)
            self._cv.notify()

    def _write_reports(self) -> None:
        """Writer thread: store the queued reports, many per transaction, until stopped."""
        due = None      # when the changes stored since the last publication must be published
        while True:
            with self._cv:
                while not self._queue and not self._stopping:
                    timeout = None if due is None else due - time.monotonic()
                    if timeout is not None and timeout <= 0.0:
                        break
                    self._cv.wait(timeout)
                n = min(len(self._queue), MAX_REPORTS_PER_TRANSACTION)
                batch = [self._queue.popleft() for _ in range(n)]
            if batch and self._store_reports(batch) and due is None:
                due = time.monotonic() + self._publish_gap_s
            if due is not None and (time.monotonic() >= due or self._stopping):
                try:
                    self._publish()
                except Exception as err:
                    # At shutdown the context may be gone: the reports are stored already and
                    # the next start publishes them. Otherwise say so; the writer goes on.
                    if not self._stopping:
                        self.get_logger().error(f'users: publication failed: {err}')
                due = None
            if self._stopping and not batch and due is None:
                return

    def _store_reports(self, batch: typing.List) -> bool:
        """Store reports from user_reports (each its own batch); return whether any changed."""
        n = len(batch)
        self.reports_received += n
        try:
            with self._lock:
                results = self._store.register_many([[r] for r in batch], self._now_ns())
                changed = self._note(out for (out,) in results)
        except Exception as err:
            # A failed write (RegistryStoreError) or anything unforeseen: never silent, and
            # the writer thread goes on with the next reports.
            self.reports_rejected += n
            self.get_logger().error(f'user_reports: {n} reports not stored: {err}')
            return False
        for (o,) in results:
            if not o.accepted:
                self.reports_rejected += 1
                self.get_logger().warning(f'user_reports: rejected ({o.status}): {o.reason}')
        return changed

    def destroy_node(self) -> None:
        """Store the reports still queued, stop the writer, close the database, destroy."""
        writer = getattr(self, '_writer', None)
        if writer is not None:
            with self._cv:
                self._stopping = True
                self._cv.notify()
            writer.join(timeout=30.0)
            self._writer = None
            self._store.close()
        super().destroy_node()


def main(args=None) -> int:
    """Run the user_registry node."""
    return run_node(UserRegistry, args)
