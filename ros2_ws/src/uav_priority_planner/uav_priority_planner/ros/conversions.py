"""Message <-> core conversions, in one module: every node goes through these."""

import array
import math
import typing

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion, Vector3
from nav_msgs.msg import Path
import numpy as np
from std_msgs.msg import Header
from uav_planner_msgs.action import PlanMission
from uav_planner_msgs.msg import (Cuboid, GroundUser as GroundUserMsg, GroundUserArray,
                                  LinkBudget as LinkBudgetMsg, ObstacleMap as ObstacleMapMsg,
                                  Plan as PlanMsg, PlannedUser as PlannedUserMsg, PlanWaypoint,
                                  Prism)

from ..core.config import LinkConfig
from ..core.errors import InvalidInputError
from ..core.frames import GeodeticOrigin
from ..core.obstacles import CuboidSet, ObstacleMap, PrismSet
from ..core.optimize.anytime import Progress
from ..core.plan import Plan, PlannedUser, Waypoint
from ..core.registry_store import short_id, StoredUser, UserReport
from ..core.settings import to_mapping
from ..core.users import GroundUser

#: Frame id of every local position.
MAP_FRAME = 'map'


def _header(stamp: Time) -> Header:
    return Header(stamp=stamp, frame_id=MAP_FRAME)


def obstacle_map_to_msg(obstacle_map: ObstacleMap, stamp: Time) -> ObstacleMapMsg:
    """
    Convert a core ObstacleMap to its message: the cuboid cover and the exact prisms.

    ``prisms`` is filled when the map's exact model is more than its cuboids (a map with
    buildings, or one received with its prisms); a map made of cuboids only leaves it empty
    (its prisms are its cuboids, which the receiver rebuilds: the message stays small).
    """
    cub = obstacle_map.cuboids
    msg = ObstacleMapMsg(header=_header(stamp),
                         origin_latitude_deg=obstacle_map.origin.lat_deg,
                         origin_longitude_deg=obstacle_map.origin.lon_deg,
                         origin_altitude_m=obstacle_map.origin.alt_m,
                         source=obstacle_map.source)
    for i in range(len(cub)):
        yaw = float(cub.yaw_rad[i])
        base, top = float(cub.base_m[i]), float(cub.top_m[i])
        pose = Pose(position=Point(x=float(cub.center_xy_m[i, 0]), y=float(cub.center_xy_m[i, 1]),
                                   z=(base + top) / 2.0),
                    orientation=Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2.0),
                                           w=math.cos(yaw / 2.0)))
        msg.cuboids.append(Cuboid(pose=pose, size=Vector3(x=float(cub.length_m[i]),
                                                          y=float(cub.width_m[i]), z=top - base),
                                  building_id=cub.building_ids[i]))
    prisms = obstacle_map.prisms
    if prisms is not cub.prisms:
        msg.prisms = prisms_to_msgs(prisms)
    return msg


def prisms_to_msgs(prisms: PrismSet) -> typing.List[Prism]:
    """Return each piece of ``prisms`` as a Prism message (vertices as given, bit for bit)."""
    # One array.array per coordinate, sliced per piece: no per-vertex Python work.
    x = array.array('d', np.ascontiguousarray(prisms.vertex_xy_m[:, 0]).tobytes())
    y = array.array('d', np.ascontiguousarray(prisms.vertex_xy_m[:, 1]).tobytes())
    start = prisms.piece_start.tolist()
    return [Prism(building_id=bid, base_m=base, top_m=top, x_m=x[a:b], y_m=y[a:b])
            for bid, base, top, a, b in zip(prisms.building_ids, prisms.base_m.tolist(),
                                            prisms.top_m.tolist(), start[:-1], start[1:])]


def msgs_to_prisms(msgs: typing.Sequence[Prism]) -> PrismSet:
    """
    Convert Prism messages to a PrismSet.

    Raises
    ------
    InvalidInputError
        If a prism is bad, naming its index: x_m and y_m of different lengths, a vertex not
        finite, fewer than 3 vertices, a repeated vertex, a footprint not convex and
        counter-clockwise, or heights outside 0 <= base < top <= MAX_OBSTACLE_HEIGHT_M.

    """
    count = np.array([len(p.x_m) for p in msgs], dtype=np.int64)
    count_y = np.array([len(p.y_m) for p in msgs], dtype=np.int64)
    bad = np.flatnonzero(count != count_y)
    if bad.size:
        i = int(bad[0])
        raise InvalidInputError(f'prism {i}: x_m has {count[i]} entries but y_m has '
                                f'{count_y[i]}: one pair per vertex')
    start = np.concatenate([[0], np.cumsum(count)]).astype(np.int64)
    xy = np.column_stack([np.concatenate([np.zeros(0)] + [np.asarray(p.x_m, dtype=float)
                                                          for p in msgs]),
                          np.concatenate([np.zeros(0)] + [np.asarray(p.y_m, dtype=float)
                                                          for p in msgs])])
    bad = np.flatnonzero(~np.isfinite(xy).all(axis=1))
    if bad.size:
        i = int(np.searchsorted(start, bad[0], side='right') - 1)
        raise InvalidInputError(f'prism {i}: vertex {int(bad[0] - start[i])} is not finite')
    return PrismSet(xy, start, np.array([p.base_m for p in msgs], dtype=float),
                    np.array([p.top_m for p in msgs], dtype=float),
                    tuple(p.building_id for p in msgs))


def msg_to_obstacle_map(msg: ObstacleMapMsg) -> ObstacleMap:
    """
    Convert an ObstacleMap message to the core type (raises InvalidInputError if bad).

    Non-empty ``prisms`` become the map's exact model (:attr:`ObstacleMap.prisms`); empty, the
    cuboids are the prisms. A bad cuboid or prism is named by its index.
    """
    n = len(msg.cuboids)
    center = np.zeros((n, 2))
    length, width, yaw, base, top = (np.zeros(n) for _ in range(5))
    for i, c in enumerate(msg.cuboids):
        center[i] = (c.pose.position.x, c.pose.position.y)
        length[i], width[i] = c.size.x, c.size.y
        q = c.pose.orientation
        yaw[i] = 2.0 * math.atan2(q.z, q.w)
        base[i] = c.pose.position.z - c.size.z / 2.0
        top[i] = c.pose.position.z + c.size.z / 2.0
    cuboids = CuboidSet(center, length, width, yaw, base, top,
                        tuple(c.building_id for c in msg.cuboids))
    prisms = msgs_to_prisms(msg.prisms) if len(msg.prisms) else None
    origin = GeodeticOrigin(msg.origin_latitude_deg, msg.origin_longitude_deg,
                            msg.origin_altitude_m)
    return ObstacleMap(origin, cuboids, msg.source, exact_prisms=prisms)


def user_msg_to_core(msg: GroundUserMsg) -> GroundUser:
    """
    Convert a GroundUser message (raises InvalidInputError naming the bad field).

    The frame must be ``map`` (or empty); the dwell time is kept; the header's stamp and the
    version are not.
    """
    if msg.header.frame_id not in ('', MAP_FRAME):
        raise InvalidInputError(f'user {short_id(msg.id)}: frame {msg.header.frame_id!r} is '
                                f"not accepted: positions must be in the '{MAP_FRAME}' frame")
    return GroundUser(msg.id, msg.position.x, msg.position.y, msg.position.z, msg.priority,
                      msg.dwell_s)


def user_msg_to_report(msg: GroundUserMsg) -> UserReport:
    """Return a GroundUser message as a registry report, unvalidated (the store checks it)."""
    return UserReport(msg.id, msg.position.x, msg.position.y, msg.position.z, msg.priority,
                      msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id,
                      msg.dwell_s)


def time_from_ns(stamp_ns: int) -> Time:
    """Return a time since the epoch [ns], >= 0, as a builtin_interfaces/Time."""
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def user_to_msg(user: GroundUser, stamp: typing.Optional[Time] = None,
                version: int = 0) -> GroundUserMsg:
    """
    Convert a core GroundUser to its message (frame ``map``), its dwell time included.

    ``stamp`` is the report time; None leaves it zero (unset: the registry stamps the report
    on reception). ``version`` is the registry's (0 on input).
    """
    return GroundUserMsg(header=_header(stamp if stamp is not None else Time()), id=user.user_id,
                         position=Point(x=user.x_m, y=user.y_m, z=user.z_m), priority=user.w,
                         dwell_s=user.dwell_s, version=version)


def stored_user_to_msg(record: StoredUser) -> GroundUserMsg:
    """Convert a registry record to its message: report time in the header, and version."""
    return user_to_msg(record.user, time_from_ns(record.stamp_ns), record.version)


def users_to_msg(users, stamp: Time) -> GroundUserArray:
    """
    Return a GroundUserArray stamped ``stamp``.

    Each element of ``users`` is a registry StoredUser, a core GroundUser (report time unset,
    version 0) or already a GroundUser message (used as it is).
    """
    msgs = []
    for u in users:
        if isinstance(u, GroundUserMsg):
            msgs.append(u)
        elif isinstance(u, StoredUser):
            msgs.append(stored_user_to_msg(u))
        else:
            msgs.append(user_to_msg(u))
    return GroundUserArray(header=_header(stamp), users=msgs)


def _point(xyz) -> Point:
    if xyz is None:
        return Point(x=math.nan, y=math.nan, z=math.nan)
    return Point(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2]))


def plan_to_msg(plan: Plan, stamp: Time) -> PlanMsg:
    """Convert a core Plan to its message (unset times and positions are NaN)."""
    msg = PlanMsg(header=_header(stamp), origin_latitude_deg=plan.origin.lat_deg,
                  origin_longitude_deg=plan.origin.lon_deg, origin_altitude_m=plan.origin.alt_m,
                  altitude_m=plan.altitude_m, speed_mps=plan.speed_mps, t_max_s=plan.t_max_s,
                  iw=plan.iw, station=_point(plan.station_m),
                  link=LinkBudgetMsg(**to_mapping(plan.link)), method=plan.method,
                  seed=int(plan.seed), objective=plan.objective,
                  mission_time_s=plan.mission_time_s, feasible=plan.feasible)
    msg.waypoints = [PlanWaypoint(position=Point(x=w.x_m, y=w.y_m, z=w.z_m), t_s=w.t_s,
                                  dwell_s=w.dwell_s, serves=list(w.serves))
                     for w in plan.waypoints]
    msg.users = [PlannedUserMsg(id=u.user_id, priority=u.w, position=_point(u.position_m),
                                d_max_m=u.d_max_m, served=u.served,
                                t_s=u.t_s if u.t_s is not None else math.nan,
                                service_position=_point(u.service_xyz_m),
                                en_route=u.en_route, dwell_s=u.dwell_s, reason=u.reason or '')
                 for u in plan.users]
    return msg


def msg_to_plan(msg: PlanMsg) -> Plan:
    """
    Convert a Plan message to the core type.

    Raises
    ------
    InvalidInputError
        If a dwell time is not finite or negative (the message names the waypoint or user).

    """
    link = LinkConfig(**{k: getattr(msg.link, k) for k in to_mapping(LinkConfig())})
    users = []
    for u in msg.users:
        sp = u.service_position
        try:
            users.append(PlannedUser(
                user_id=u.id, w=u.priority,
                position_m=(u.position.x, u.position.y, u.position.z), d_max_m=u.d_max_m,
                served=u.served, t_s=u.t_s if u.served else None,
                service_xyz_m=(sp.x, sp.y, sp.z) if u.served else None,
                reason=u.reason or None, en_route=u.en_route, dwell_s=u.dwell_s))
        except InvalidInputError as err:
            raise InvalidInputError(f'plan: user {short_id(u.id)}: {err}') from err
    waypoints = []
    for index, w in enumerate(msg.waypoints):
        try:
            waypoints.append(Waypoint(w.position.x, w.position.y, w.position.z, w.t_s,
                                      tuple(w.serves), w.dwell_s))
        except InvalidInputError as err:
            raise InvalidInputError(f'plan: waypoint {index}: {err}') from err
    return Plan(origin=GeodeticOrigin(msg.origin_latitude_deg, msg.origin_longitude_deg,
                                      msg.origin_altitude_m),
                altitude_m=msg.altitude_m, speed_mps=msg.speed_mps, t_max_s=msg.t_max_s,
                iw=msg.iw, station_m=(msg.station.x, msg.station.y, msg.station.z), link=link,
                waypoints=tuple(waypoints), users=tuple(users), objective=msg.objective,
                mission_time_s=msg.mission_time_s, feasible=msg.feasible, method=msg.method,
                seed=msg.seed)


def plan_to_path(plan: Plan, stamp: Time) -> Path:
    """Return the plan's waypoints as a nav_msgs/Path (identity orientations)."""
    header = _header(stamp)
    return Path(header=header, poses=[
        PoseStamped(header=header, pose=Pose(position=Point(x=w.x_m, y=w.y_m, z=w.z_m),
                                             orientation=Quaternion(w=1.0)))
        for w in plan.waypoints])


def progress_to_feedback(record: Progress) -> PlanMission.Feedback:
    """Convert a core progress record to the ``plan_mission`` action's feedback."""
    best = record.best_objective_s
    return PlanMission.Feedback(stage=record.stage, iteration=int(record.iteration),
                                iterations_total=int(record.iterations_total),
                                best_objective=best if math.isfinite(best) else math.nan,
                                users_served=int(record.users_served),
                                elapsed_s=float(record.elapsed_s))
