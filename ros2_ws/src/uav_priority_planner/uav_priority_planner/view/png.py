"""
Top-view PNGs: a plan (buildings, service areas, users by priority, the flight path), a flight.

:func:`plot_plan` draws a plan; :func:`plot_flight` a flown track over its plan, with the
service events of both and the altitudes against time (:mod:`..core.flight_check`).
"""

import matplotlib

matplotlib.use('Agg')

from matplotlib.collections import PolyCollection  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..core.flight_check import FlightReport, Track  # noqa: E402
from ..core.obstacles import ObstacleMap  # noqa: E402
from ..core.plan import Plan  # noqa: E402

#: Colour map of the users' priorities w.
_USER_CMAP = 'autumn_r'


def plot_plan(plan: Plan, obstacle_map: ObstacleMap, areas, out_path, dpi: int = 150) -> None:
    """
    Write a top-view figure of ``plan`` to ``out_path`` (PNG).

    Buildings are shaded by height, outlined in red where they rise above the flight
    altitude (the towers the path goes around); each user's valid service points (Algorithm
    3's grid) are drawn faintly in the user's colour; stops are red circles, users served en
    route green squares (as in the paper's Fig. 6), transit corners (waypoints that serve no
    one) small blue dots, the station a black star.
    """
    fig, ax = plt.subplots(figsize=(9, 9))
    _draw_buildings(fig, ax, obstacle_map, plan.altitude_m)
    cmap = plt.get_cmap(_USER_CMAP)
    for area in areas:
        if area.empty:
            continue
        pts = area.points_xyz_m
        ax.scatter(pts[:, 0], pts[:, 1], s=1, color=cmap(area.user.w), alpha=0.05,
                   linewidths=0, zorder=2)
    path = np.array([[w.x_m, w.y_m] for w in plan.waypoints])
    ax.plot(path[:, 0], path[:, 1], '--', color='tab:blue', lw=1.5, zorder=3, label='path')
    corners_xy = np.array([[w.x_m, w.y_m] for w in plan.waypoints[2:-2] if not w.serves])
    if len(corners_xy):
        ax.scatter(corners_xy[:, 0], corners_xy[:, 1], s=8, color='tab:blue', zorder=3,
                   label='transit corner')
    _draw_users(ax, plan, cmap)
    ax.set_aspect('equal')
    ax.autoscale_view()
    ax.set_xlabel('east [m]')
    ax.set_ylabel('north [m]')
    ax.set_title(f'{plan.method}: {sum(u.served for u in plan.users)}/{len(plan.users)} users, '
                 f'mission {plan.mission_time_s:.0f} s, objective {plan.objective:.0f} s, '
                 f'altitude {plan.altitude_m:.0f} m, I_w={plan.iw:g}', fontsize=9)
    ax.legend(loc='lower right', fontsize=8)
    fig.tight_layout()
    fig.savefig(out_path, dpi=dpi)
    plt.close(fig)


def plot_flight(plan: Plan, obstacle_map: ObstacleMap, track: Track, report: FlightReport,
                out_path, dpi: int = 150) -> None:
    """
    Write a figure of a flown track over its plan to ``out_path`` (PNG).

    Above, the top view: the buildings, users and planned service points as
    :func:`plot_plan` draws them (stops red circles, en route green squares, each labelled
    with its planned time), the planned path (blue, dashed, waypoints as dots; those the
    track did not reach circled in magenta), the flown track (orange), and each user's first
    flown service point (purple cross, labelled with the user and the lag flown - planned).
    Below, the altitude against time: the plan's waypoints (z at their arrival and, after a
    dwell, at their departure) and the flown z, with the same service events. The title
    gives the planned and flown mission times and the landing offset.

    Parameters
    ----------
    plan
        The plan flown.
    obstacle_map
        Its map.
    track
        The flown track, map frame.
    report
        :func:`.core.flight_check.check_flight` of the plan and the track.
    out_path
        The PNG file to write.
    dpi
        Resolution [pixels per inch].

    """
    fig = plt.figure(figsize=(9, 11))
    grid = fig.add_gridspec(2, 1, height_ratios=(4, 1))
    ax = fig.add_subplot(grid[0])
    ax_z = fig.add_subplot(grid[1])
    _draw_buildings(fig, ax, obstacle_map, plan.altitude_m)
    path = np.array([w.position() for w in plan.waypoints])
    ax.plot(path[:, 0], path[:, 1], '--', color='tab:blue', lw=1.2, marker='o', ms=3,
            zorder=3, label='planned path')
    missed = [c.xyz_m for c in report.waypoints if not c.reached]
    if missed:
        xy = np.array(missed)
        ax.scatter(xy[:, 0], xy[:, 1], s=90, facecolors='none', edgecolors='m', linewidths=1.2,
                   zorder=4, label='waypoint not reached')
    xyz = track.xyz_m
    ax.plot(xyz[:, 0], xyz[:, 1], '-', color='tab:orange', lw=1.2, zorder=3,
            label='flown track')
    _draw_users(ax, plan, plt.get_cmap(_USER_CMAP))
    for u in plan.users:
        if u.served:
            ax.annotate(f'{u.t_s:.0f} s', u.service_xyz_m[:2], fontsize=6, xytext=(4, -9),
                        textcoords='offset points', color='0.25', zorder=6)
    flown = [c for c in report.users if c.served]
    for c in flown:
        lag = '' if c.lag_s is None else f' {c.lag_s:+.1f} s'
        ax.annotate(f'{c.user_id}{lag}', c.first_xyz_m[:2], fontsize=7, xytext=(4, -10),
                    textcoords='offset points', color='tab:purple', zorder=7)
    if flown:
        first = np.array([c.first_xyz_m for c in flown])
        ax.scatter(first[:, 0], first[:, 1], marker='x', s=50, color='tab:purple', zorder=7,
                   label='first flown service')
    ax.set_aspect('equal', adjustable='datalim')   # fill the panel: the track may be long
    ax.autoscale_view()
    ax.set_xlabel('east [m]')
    ax.set_ylabel('north [m]')
    ratio = ('' if report.mission_time_ratio is None
             else f' (x{report.mission_time_ratio:.2f})')
    ax.set_title(f'mission planned {report.planned_mission_time_s:.0f} s, flown '
                 f'{report.flown_mission_time_s:.0f} s{ratio} ({report.flown_time_source}); '
                 f'landing {report.landing_offset_m:.1f} m from the station', fontsize=9)
    ax.legend(loc='best', fontsize=7, framealpha=0.8)

    planned_t = [t for w in plan.waypoints for t in (w.t_s, w.t_s + w.dwell_s)]
    planned_z = [w.z_m for w in plan.waypoints for _ in (0, 1)]
    ax_z.plot(planned_t, planned_z, '--', color='tab:blue', lw=1.2, marker='o', ms=3,
              label='planned')
    ax_z.plot(track.t_s, xyz[:, 2], '-', color='tab:orange', lw=1.2, label='flown')
    for u in plan.users:
        if u.served:
            color = 'tab:green' if u.en_route else 'tab:red'
            ax_z.scatter(u.t_s, u.service_xyz_m[2], s=25, facecolors='none', edgecolors=color,
                         zorder=4)
    if flown:
        ax_z.scatter([c.t_first_s for c in flown], [c.first_xyz_m[2] for c in flown],
                     marker='x', s=30, color='tab:purple', zorder=5, label='first flown service')
    ax_z.set_xlabel('time from the mission start [s]')
    ax_z.set_ylabel('z [m]')
    ax_z.grid(alpha=0.3)
    ax_z.legend(loc='lower center', fontsize=7, ncol=3)
    fig.tight_layout()
    fig.savefig(out_path, dpi=dpi)
    plt.close(fig)


def _draw_buildings(fig, ax, obstacle_map: ObstacleMap, altitude_m: float) -> None:
    """Draw the buildings shaded by height, outlined in red above ``altitude_m``."""
    corners = obstacle_map.cuboids.corners_xy()
    heights = obstacle_map.cuboids.top_m
    coll = PolyCollection(corners, array=heights, cmap='Greys', edgecolors='0.4',
                          linewidths=0.3, zorder=1)
    ax.add_collection(coll)
    fig.colorbar(coll, ax=ax, shrink=0.6, label='building top [m]')
    towers = heights > altitude_m
    if towers.any():
        ax.add_collection(PolyCollection(corners[towers], facecolors='none',
                                         edgecolors='tab:red', linewidths=0.8, zorder=1))
        ax.plot([], [], color='tab:red', lw=0.8, label='above the flight altitude')


def _draw_users(ax, plan: Plan, cmap) -> None:
    """Draw the users by priority, the planned service points, the station, their legend."""
    for u in plan.users:
        ax.scatter(u.position_m[0], u.position_m[1], s=60, color=cmap(u.w), edgecolors='k',
                   zorder=5)
        label = f'{u.user_id} w={u.w:.2f}' + ('' if u.served else ' (unserved)')
        ax.annotate(label, u.position_m[:2], fontsize=7, xytext=(4, 4),
                    textcoords='offset points', zorder=6)
        if u.served:
            marker, color = ('s', 'tab:green') if u.en_route else ('o', 'tab:red')
            ax.scatter(u.service_xyz_m[0], u.service_xyz_m[1], marker=marker, s=40,
                       facecolors='none', edgecolors=color, linewidths=1.5, zorder=4)
            ax.plot([u.position_m[0], u.service_xyz_m[0]], [u.position_m[1], u.service_xyz_m[1]],
                    ':', color=color, lw=0.8, zorder=4)
    ax.scatter(plan.station_m[0], plan.station_m[1], marker='*', s=200, color='k', zorder=6,
               label='station')
    ax.scatter([], [], marker='o', facecolors='none', edgecolors='tab:red', label='served at stop')
    ax.scatter([], [], marker='s', facecolors='none', edgecolors='tab:green',
               label='served en route')
