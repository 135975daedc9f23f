"""
RViz markers (visualization_msgs/MarkerArray) of the map and of a plan, in the ``map`` frame.

Namespaces: ``buildings`` (one CUBE per cuboid, grey), ``users`` (one SPHERE per user,
coloured by priority from yellow, w -> 0, to red, w = 1), ``regions`` (one LINE_STRIP per
ring of each user's exact service region, at the flight altitude, in the user's colour),
``path`` (the flight path, a LINE_STRIP), ``stops`` and ``en_route`` (SPHERE_LIST of the
service points: red at stops, green en route, as in the paper's figures). Every array
starts with a DELETEALL marker, so that a new array replaces the previous one.
"""

import math

from geometry_msgs.msg import Point
import shapely
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

#: Frame of every marker.
FRAME_ID = 'map'
#: Diameter of user spheres [m] and width of lines [m].
USER_SIZE_M = 8.0
LINE_WIDTH_M = 1.5


def priority_color(w: float, alpha: float = 1.0) -> ColorRGBA:
    """Return yellow (w -> 0) to red (w = 1) for a priority in (0, 1]."""
    w = min(max(float(w), 0.0), 1.0)
    return ColorRGBA(r=1.0, g=float(1.0 - w), b=0.0, a=float(alpha))


def _marker(ns: str, ident: int, kind: int, stamp) -> Marker:
    m = Marker(ns=ns, id=ident, type=kind, action=Marker.ADD)
    m.header.frame_id = FRAME_ID
    m.header.stamp = stamp
    m.pose.orientation.w = 1.0
    return m


def _clear(stamp) -> Marker:
    m = Marker(action=Marker.DELETEALL)
    m.header.frame_id = FRAME_ID
    m.header.stamp = stamp
    return m


def cuboid_markers(cuboids, stamp) -> list:
    """Return one CUBE marker per cuboid (oriented by its yaw)."""
    out = []
    for i in range(len(cuboids)):
        m = _marker('buildings', i, Marker.CUBE, stamp)
        base, top = float(cuboids.base_m[i]), float(cuboids.top_m[i])
        m.pose.position.x = float(cuboids.center_xy_m[i, 0])
        m.pose.position.y = float(cuboids.center_xy_m[i, 1])
        m.pose.position.z = 0.5 * (base + top)
        half = 0.5 * float(cuboids.yaw_rad[i])
        m.pose.orientation.z, m.pose.orientation.w = math.sin(half), math.cos(half)
        m.scale.x = float(cuboids.length_m[i])
        m.scale.y = float(cuboids.width_m[i])
        m.scale.z = top - base
        m.color = ColorRGBA(r=0.6, g=0.6, b=0.65, a=0.8)
        out.append(m)
    return out


def map_markers(cuboids, stamp) -> MarkerArray:
    """Return the markers of the map alone (before any plan)."""
    return MarkerArray(markers=[_clear(stamp)] + cuboid_markers(cuboids, stamp))


def plan_markers(plan, areas, cuboids, stamp) -> MarkerArray:
    """
    Return the markers of the map, the users, their service regions and the plan.

    Parameters
    ----------
    plan
        The core Plan.
    areas
        ServiceArea of each user (their ``region`` is drawn when it is not empty).
    cuboids
        The map's CuboidSet.
    stamp
        builtin_interfaces/Time of every marker.

    """
    markers = [_clear(stamp)] + cuboid_markers(cuboids, stamp)
    for i, user in enumerate(plan.users):
        m = _marker('users', i, Marker.SPHERE, stamp)
        m.pose.position.x, m.pose.position.y, m.pose.position.z = map(float, user.position_m)
        m.scale.x = m.scale.y = m.scale.z = USER_SIZE_M
        m.color = priority_color(user.w)
        m.text = user.user_id
        markers.append(m)
    ident = 0
    # A user served from several altitudes (a ServiceAreaStack) has a region at each.
    regions = [(level.region, area.user.w) for area in areas
               for level in getattr(area, 'levels', (area,))]
    for region, w in regions:
        if region is None or region.empty:
            continue
        for part in shapely.get_parts(region.polygon):
            for ring in shapely.get_rings(part):
                m = _marker('regions', ident, Marker.LINE_STRIP, stamp)
                ident += 1
                m.scale.x = LINE_WIDTH_M / 2
                m.color = priority_color(w, 0.8)
                m.points = [Point(x=float(x), y=float(y), z=float(region.altitude_m))
                            for x, y in shapely.get_coordinates(ring)]
                markers.append(m)
    path = _marker('path', 0, Marker.LINE_STRIP, stamp)
    path.scale.x = LINE_WIDTH_M
    path.color = ColorRGBA(r=0.1, g=0.4, b=1.0, a=1.0)
    path.points = [Point(x=w.x_m, y=w.y_m, z=w.z_m) for w in plan.waypoints]
    markers.append(path)
    for ns, en_route, color in (('stops', False, ColorRGBA(r=1.0, a=1.0)),
                                ('en_route', True, ColorRGBA(g=0.8, a=1.0))):
        m = _marker(ns, 0, Marker.SPHERE_LIST, stamp)
        m.scale.x = m.scale.y = m.scale.z = USER_SIZE_M / 2
        m.color = color
        m.points = [Point(x=float(u.service_xyz_m[0]), y=float(u.service_xyz_m[1]),
                          z=float(u.service_xyz_m[2]))
                    for u in plan.users if u.served and bool(u.en_route) == en_route]
        markers.append(m)
    return MarkerArray(markers=markers)
