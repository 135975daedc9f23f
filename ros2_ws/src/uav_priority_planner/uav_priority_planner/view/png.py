"""Top-view PNG of a plan: buildings, service areas, users by priority, the flight path."""

import matplotlib

matplotlib.use('Agg')

from matplotlib.collections import PolyCollection  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..core.obstacles import ObstacleMap  # noqa: E402
from ..core.plan import Plan  # noqa: E402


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
    corners = obstacle_map.cuboids.corners_xy()
    heights = obstacle_map.cuboids.top_m
    coll = PolyCollection(corners, array=heights, cmap='Greys', edgecolors='0.4',
                          linewidths=0.3, zorder=1)
    ax.add_collection(coll)
    fig.colorbar(coll, ax=ax, shrink=0.6, label='building top [m]')
    towers = heights > plan.altitude_m
    if towers.any():
        ax.add_collection(PolyCollection(corners[towers], facecolors='none',
                                         edgecolors='tab:red', linewidths=0.8, zorder=1))
        ax.plot([], [], color='tab:red', lw=0.8, label='above the flight altitude')
    cmap = plt.get_cmap('autumn_r')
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
