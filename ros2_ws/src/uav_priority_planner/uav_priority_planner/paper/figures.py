"""
The paper's figures as PNG files (matplotlib), each made by one ``uav-planner figure NAME``.

- ``city``: the city in 3D and from above, users coloured by priority, the charging station,
  the flight path of a plan by :func:`core.planning.plan_mission`; red circles where users are
  served at a stop, green squares where they are served en route (the paper's Fig. 1 / sf1);
- ``regions``: the exact service regions (:func:`core.regions.service_region`) of 7 users at
  the flight altitude, in 3D and from above (Fig. ch);
- ``tradeoff``: trajectory (mission) time for I_w = 0, 2, 4 with 12 users: the tours of the
  first seed from above, labelled CS (charging station), HPN (higher-priority nodes, served
  at a stop) and RN (removed nodes: excluded from the ordering and served en route), and the
  median over seeds (Fig. cf);
- ``convergence``: best objective versus processing time of Algorithms 4, 5, 6 (``ga``,
  ``alg5``, ``alg6``) and the project's ``default``, N = 10, I_w = 2, median and quartiles
  over seeded instances, and the trajectory time each reaches (Fig. sg1);
- ``simplify``: the buildings before and after the model reduction :func:`core.simplify`
  (Fig. cm).

Maps: the embedded Helsinki extract (default), ``synthetic`` (:func:`core.synthetic.
synthetic_downtown`, the West Bay-like downtown of the benchmarks) or any map file
:func:`core.maps.load_map` reads. Users are seeded (:func:`core.scenario.random_users`) unless
a users file is given; the station is the configured one, else the roof nearest the map
centre; the altitude the configured one, else the tallest obstacle + 10 m (260 m on the
synthetic downtown, as in the paper). Every figure is the same for the same inputs and seed,
except ``convergence``, whose x axis is wall-clock time, and runs stopped by a time limit.
Each PNG is ``FIGSIZE_IN[name]`` inches at ``dpi`` (default 100) pixels per inch.

The maps, instances and runs come from :mod:`paper.scenes` (shared with
:mod:`paper.reproduce`), the command's options from :mod:`paper.options`;
``python -m uav_priority_planner.paper.figures`` (``make figures``) writes the standard set
(:func:`main`).
"""

import argparse
import dataclasses
import pathlib
import sys
import time
from typing import Optional, Sequence

import matplotlib

matplotlib.use('Agg')

from matplotlib.collections import PolyCollection  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import PathPatch  # noqa: E402
from matplotlib.path import Path  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402
import numpy as np  # noqa: E402
import shapely  # noqa: E402

from .options import add_figure_arguments, FIGURES  # noqa: E402
from .scenes import (convergence_data, CONVERGENCE_METHODS, ConvergenceData,  # noqa: E402
                     load_figure_map, map_label, METHOD_LABELS, paper_config, progress_bar,
                     quartiles, SYNTHETIC, tradeoff_data, TradeoffData, with_roof_station)
from ..core.config import Config  # noqa: E402
from ..core.errors import InvalidInputError, PlannerError  # noqa: E402
from ..core.link import d_max_m  # noqa: E402
from ..core.obstacles import CuboidSet, ObstacleMap  # noqa: E402
from ..core.optimize.anytime import Progress  # noqa: E402
from ..core.plan import Plan  # noqa: E402
from ..core.planning import plan_mission, resolve_altitude  # noqa: E402
from ..core.regions import service_region, ServiceRegion  # noqa: E402
from ..core.scenario import random_users  # noqa: E402
from ..core.simplify import simplify, SimplifyReport  # noqa: E402
from ..core.users import GroundUser  # noqa: E402
from ..core.users_io import read_users  # noqa: E402

#: Size of each figure [in]; the PNG has FIGSIZE_IN * dpi pixels.
FIGSIZE_IN = {'city': (16.0, 8.0), 'regions': (16.0, 8.0), 'tradeoff': (12.0, 10.0),
              'convergence': (14.0, 6.0), 'simplify': (16.0, 14.0)}
#: Default resolution [pixels per inch].
DEFAULT_DPI = 100
#: Users of each figure when --n-users is not given (the paper's numbers).
DEFAULT_USERS = {'city': 14, 'regions': 7, 'tradeoff': 12, 'convergence': 10, 'simplify': 0}
#: Line colours of the methods.
METHOD_COLORS = {'ga': 'tab:purple', 'alg5': 'tab:orange', 'alg6': 'tab:blue',
                 'default': 'tab:green', 'exact': 'tab:gray'}
#: Colour map of the users' priorities.
PRIORITY_CMAP = 'plasma'


def figure_size_px(name: str, dpi: int = DEFAULT_DPI) -> tuple:
    """Return the (width, height) in pixels of figure ``name`` written at ``dpi``."""
    w_in, h_in = FIGSIZE_IN[name]
    return int(round(w_in * dpi)), int(round(h_in * dpi))


# ----------------------------------------------------------------------------------------
# Drawing helpers.


def _box_faces(cuboids: CuboidSet) -> tuple:
    """Return (faces (5n, 4, 3) [m], top flag (5n,), cuboid index (5n,)) of the boxes."""
    corners = cuboids.corners_xy()
    n = len(cuboids)
    if n == 0:
        return np.zeros((0, 4, 3)), np.zeros(0, bool), np.zeros(0, int)
    base = np.repeat(cuboids.base_m[:, None], 4, axis=1)
    top = np.repeat(cuboids.top_m[:, None], 4, axis=1)
    lower = np.concatenate([corners, base[..., None]], axis=-1)
    upper = np.concatenate([corners, top[..., None]], axis=-1)
    faces = [upper]
    for j in range(4):
        k = (j + 1) % 4
        faces.append(np.stack([lower[:, j], lower[:, k], upper[:, k], upper[:, j]], axis=1))
    faces = np.stack(faces, axis=1)
    is_top = np.tile(np.array([True, False, False, False, False]), n)
    return faces.reshape(-1, 4, 3), is_top, np.repeat(np.arange(n), 5)


def draw_boxes_3d(ax, cuboids: CuboidSet, vmax_m: Optional[float] = None,
                  alpha: float = 0.85, linewidth: float = 0.1) -> None:
    """Draw the cuboids as oriented boxes (tops lighter than sides), grey by height."""
    faces, is_top, idx = _box_faces(cuboids)
    if len(faces) == 0:
        return
    vmax = vmax_m or float(cuboids.top_m.max())
    shade = 0.25 + 0.5 * np.clip(cuboids.top_m[idx] / max(vmax, 1e-9), 0.0, 1.0)
    shade = np.where(is_top, shade * 0.8, shade)
    colors = plt.get_cmap('Greys')(shade)
    colors[:, 3] = alpha
    coll = Poly3DCollection(faces, facecolors=colors, edgecolors=(0.2, 0.2, 0.2, 0.4),
                            linewidths=linewidth)
    ax.add_collection3d(coll)


def draw_footprints(ax, cuboids: CuboidSet, vmax_m: Optional[float] = None,
                    colorbar: bool = False, fig=None) -> None:
    """Draw the cuboids' footprints from above, grey by height."""
    if len(cuboids) == 0:
        return
    coll = PolyCollection(cuboids.corners_xy(), array=cuboids.top_m, cmap='Greys',
                          edgecolors='0.45', linewidths=0.2, zorder=1)
    coll.set_clim(-0.3 * (vmax_m or float(cuboids.top_m.max())),
                  vmax_m or float(cuboids.top_m.max()))
    ax.add_collection(coll)
    if colorbar and fig is not None:
        fig.colorbar(coll, ax=ax, shrink=0.6, label='building top [m]')


def _extent(cuboids: CuboidSet, points_xy: Sequence = ()) -> tuple:
    """Return (xmin, xmax, ymin, ymax) of the footprints and the points [m]."""
    xy = [cuboids.corners_xy().reshape(-1, 2)] if len(cuboids) else []
    xy += [np.asarray(p, dtype=float).reshape(-1, 2) for p in points_xy if len(p)]
    if not xy:
        return -1.0, 1.0, -1.0, 1.0
    allxy = np.vstack(xy)
    lo, hi = allxy.min(axis=0), allxy.max(axis=0)
    pad = 0.03 * max(float((hi - lo).max()), 1.0)
    return (float(lo[0]) - pad, float(hi[0]) + pad, float(lo[1]) - pad, float(hi[1]) + pad)


def set_3d_view(ax, extent: tuple, z_top_m: float) -> None:
    """Set equal horizontal scale, a visible vertical scale and labels of a 3D axis."""
    xmin, xmax, ymin, ymax = extent
    dx, dy = max(xmax - xmin, 1.0), max(ymax - ymin, 1.0)
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_zlim(0.0, max(z_top_m, 1.0))
    ax.set_box_aspect((dx, dy, max(z_top_m, 0.3 * max(dx, dy))), zoom=1.05)
    ax.set_xlabel('east [m]')
    ax.set_ylabel('north [m]')
    ax.set_zlabel('height [m]')
    ax.view_init(elev=32.0, azim=-60.0)


def _priority_colors(ws) -> np.ndarray:
    return plt.get_cmap(PRIORITY_CMAP)(np.clip(np.asarray(ws, dtype=float), 0.0, 1.0))


def _priority_colorbar(fig, cax) -> None:
    sm = plt.cm.ScalarMappable(cmap=PRIORITY_CMAP, norm=plt.Normalize(0.0, 1.0))
    fig.colorbar(sm, cax=cax, label='user priority w')


def _two_panels(fig) -> tuple:
    """Return (3D axis, top-view axis, colour-bar axis) laid out on a wide figure."""
    ax3 = fig.add_axes((0.0, 0.02, 0.5, 0.9), projection='3d', computed_zorder=False)
    ax2 = fig.add_axes((0.6, 0.08, 0.26, 0.84))
    cax = fig.add_axes((0.9, 0.1, 0.01, 0.35))
    return ax3, ax2, cax


def path_m(plan: Plan) -> np.ndarray:
    """Return the flight path of a plan (k, 3): its waypoints, station to station [m]."""
    return np.array([[w.x_m, w.y_m, w.z_m] for w in plan.waypoints])


def draw_plan_3d(ax, plan: Plan) -> None:
    """Draw the path (dashed), users by priority, station, stops and en-route services."""
    p = path_m(plan)
    ax.plot(p[:, 0], p[:, 1], p[:, 2], '--', color='tab:blue', lw=1.4)
    pos = np.array([u.position_m for u in plan.users])
    ax.scatter(pos[:, 0], pos[:, 1], pos[:, 2], s=40, c=_priority_colors(
        [u.w for u in plan.users]), edgecolors='k', depthshade=False)
    for u in plan.users:
        if not u.served:
            ax.scatter(*u.position_m, marker='x', s=60, color='k', depthshade=False)
            continue
        sx = u.service_xyz_m
        color = 'tab:green' if u.en_route else 'tab:red'
        ax.plot([u.position_m[0], sx[0]], [u.position_m[1], sx[1]], [u.position_m[2], sx[2]],
                ':', color=color, lw=0.7)
        ax.scatter(*sx, marker='s' if u.en_route else 'o', s=55, facecolors='none',
                   edgecolors=color, linewidths=1.6, depthshade=False)
    ax.scatter(*plan.station_m, marker='*', s=220, color='k', depthshade=False)


def draw_plan_top(ax, plan: Plan, paper_labels: bool = False) -> None:
    """
    Draw a plan's flight from above.

    With ``paper_labels`` the nodes carry the paper's labels: CS (charging station), HPN
    (served at a stop) and RN (removed from the ordering, served en route); else their ids.
    """
    p = path_m(plan)
    ax.plot(p[:, 0], p[:, 1], '--', color='tab:blue', lw=1.3, zorder=3)
    for u in plan.users:
        ax.scatter(u.position_m[0], u.position_m[1], s=45, color=_priority_colors([u.w])[0],
                   edgecolors='k', zorder=5)
        if not u.served:
            label = 'unserved'
        else:
            color = 'tab:green' if u.en_route else 'tab:red'
            sx = u.service_xyz_m
            ax.plot([u.position_m[0], sx[0]], [u.position_m[1], sx[1]], ':', color=color,
                    lw=0.8, zorder=4)
            ax.scatter(sx[0], sx[1], marker='s' if u.en_route else 'o', s=50,
                       facecolors='none', edgecolors=color, linewidths=1.5, zorder=4)
            label = ('RN' if u.en_route else 'HPN') if paper_labels else u.user_id
        if paper_labels or not u.served:
            label = f'{label} ({u.w:.2f})' if paper_labels else f'{u.user_id} {label}'
        ax.annotate(label, u.position_m[:2], fontsize=6.5, xytext=(3, 3),
                    textcoords='offset points', zorder=6)
    ax.scatter(plan.station_m[0], plan.station_m[1], marker='*', s=200, color='k',
               zorder=6)
    ax.annotate('CS', plan.station_m[:2], fontsize=8, fontweight='bold', xytext=(5, -10),
                textcoords='offset points', zorder=6)
    ax.set_aspect('equal')
    ax.set_xlabel('east [m]')
    ax.set_ylabel('north [m]')


def _plan_legend() -> list:
    return [Line2D([], [], ls='--', color='tab:blue', label='flight path'),
            Line2D([], [], ls='', marker='*', ms=12, color='k', label='CS: charging station'),
            Line2D([], [], ls='', marker='o', mfc='none', mec='tab:red', mew=1.5,
                   label='HPN: served at a stop'),
            Line2D([], [], ls='', marker='s', mfc='none', mec='tab:green', mew=1.5,
                   label='RN: removed node, served en route')]


def _save(fig, out_path, dpi: int) -> pathlib.Path:
    out = pathlib.Path(out_path)
    if out.parent != pathlib.Path(''):
        out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


def served_summary(plan: Plan) -> str:
    """Return 'k/n users served (e en route), trajectory time ..., objective ...'."""
    served = sum(u.served for u in plan.users)
    en_route = sum(u.served and u.en_route for u in plan.users)
    return (f'{served}/{len(plan.users)} users served ({en_route} en route), trajectory '
            f'time {plan.mission_time_s:.0f} s, objective {plan.objective:.0f} s'
            + ('' if plan.feasible else ' (exceeds T_max)'))


# ----------------------------------------------------------------------------------------
# city (Fig. 1 / sf1)


def draw_city(obstacle_map: ObstacleMap, plan: Plan, out_path, title: str = '',
              dpi: int = DEFAULT_DPI) -> pathlib.Path:
    """Write the city figure of a plan: 3D view and top view side by side."""
    fig = plt.figure(figsize=FIGSIZE_IN['city'])
    ax3, ax2, cax = _two_panels(fig)
    cub = obstacle_map.cuboids
    pts = [np.array([u.position_m[:2] for u in plan.users]), path_m(plan)[:, :2]]
    extent = _extent(cub, pts)
    draw_boxes_3d(ax3, cub)
    draw_plan_3d(ax3, plan)
    set_3d_view(ax3, extent, plan.altitude_m * 1.05)
    draw_footprints(ax2, cub)
    draw_plan_top(ax2, plan)
    ax2.set_xlim(extent[0], extent[1])
    ax2.set_ylim(extent[2], extent[3])
    ax2.legend(handles=_plan_legend(), loc='upper left', bbox_to_anchor=(1.02, 1.0),
               fontsize=7.5)
    _priority_colorbar(fig, cax)
    fig.suptitle(title or f'{map_label(obstacle_map)}: {plan.method}, I_w = {plan.iw:g}, '
                 f'altitude {plan.altitude_m:.0f} m; {served_summary(plan)}', fontsize=10)
    return _save(fig, out_path, dpi)


def city_figure(obstacle_map: ObstacleMap, config: Config, out_path, n_users: int = 14,
                seed: int = 0, users: Optional[Sequence[GroundUser]] = None,
                dpi: int = DEFAULT_DPI) -> Plan:
    """
    Plan a mission with :func:`core.planning.plan_mission` and write its city figure.

    Parameters
    ----------
    obstacle_map
        The map.
    config
        The problem (method, I_w, iterations, time limit, ...); its station, else the roof
        nearest the map centre.
    out_path
        PNG to write.
    n_users
        Seeded random users (ignored when ``users`` is given).
    seed
        Seed of the users and of the planner.
    users
        The users, instead of random ones.
    dpi
        Resolution [pixels per inch].

    Returns
    -------
    Plan
        The plan drawn.

    Raises
    ------
    InvalidInputError
        If no plan could be made (the message says why).

    """
    config = with_roof_station(config, obstacle_map)
    config = dataclasses.replace(config, planner=dataclasses.replace(config.planner,
                                                                     seed=int(seed)))
    users = list(users) if users is not None else random_users(obstacle_map, n_users, seed)
    shown = {'stage': 'service_areas'}
    with progress_bar(len(users), 'city: service_areas') as bar:
        def on_progress(record: Progress) -> None:
            if record.stage != shown['stage']:
                shown['stage'] = record.stage
                bar.reset(total=record.iterations_total)
                bar.set_description(f'city: {record.stage}')
            bar.update(record.iteration - bar.n)

        result = plan_mission(obstacle_map, users, config, on_progress)
    if result.plan is None:
        raise InvalidInputError(f'no plan for the city figure: {result.status}: '
                                f'{result.message}')
    draw_city(obstacle_map, result.plan, out_path, dpi=dpi)
    return result.plan


# ----------------------------------------------------------------------------------------
# regions (Fig. ch)


def _polygon_parts(geom) -> list:
    if geom.is_empty:
        return []
    return list(geom.geoms) if hasattr(geom, 'geoms') else [geom]


def _polygon_path(poly: shapely.Polygon) -> Path:
    """Return a matplotlib path of a polygon with its holes."""
    verts, codes = [], []
    for ring in [poly.exterior, *poly.interiors]:
        xy = np.asarray(ring.coords)[:, :2]
        verts.append(xy)
        codes += [Path.MOVETO] + [Path.LINETO] * (len(xy) - 2) + [Path.CLOSEPOLY]
    return Path(np.vstack(verts), codes)


def _triangles_3d(geom, z_m: float) -> np.ndarray:
    """Return the (k, 3, 3) triangles of a (multi)polygon lifted to height ``z_m``."""
    tris = []
    for part in _polygon_parts(geom):
        for t in shapely.constrained_delaunay_triangles(part).geoms:
            xy = np.asarray(t.exterior.coords)[:3, :2]
            tris.append(np.column_stack([xy, np.full(3, z_m)]))
    return np.array(tris).reshape(-1, 3, 3)


def regions_data(obstacle_map: ObstacleMap, config: Config, n_users: int = 7, seed: int = 0,
                 altitude_m: Optional[float] = None,
                 users: Optional[Sequence[GroundUser]] = None) -> tuple:
    """Return (users, regions, altitude [m]) of the regions figure."""
    users = list(users) if users is not None else random_users(obstacle_map, n_users, seed)
    altitude = float(altitude_m) if altitude_m is not None else resolve_altitude(
        config, obstacle_map)
    regions = []
    with progress_bar(len(users), 'regions') as bar:
        for u in users:
            regions.append(service_region(u, float(d_max_m(u.w, config.link)), altitude,
                                          obstacle_map.prisms))
            bar.update(1)
    return users, regions, altitude


def draw_regions(obstacle_map: ObstacleMap, users: Sequence[GroundUser],
                 regions: Sequence[ServiceRegion], altitude_m: float, out_path,
                 dpi: int = DEFAULT_DPI) -> pathlib.Path:
    """Write the regions figure: 3D view (regions on the flight plane) and top view."""
    fig = plt.figure(figsize=FIGSIZE_IN['regions'])
    ax3, ax2, cax = _two_panels(fig)
    cax.set_visible(False)
    ax2.set_position((0.585, 0.08, 0.26, 0.84))
    cub = obstacle_map.cuboids
    bounds = [np.asarray(r.polygon.bounds).reshape(2, 2) for r in regions if not r.empty]
    extent = _extent(cub, [np.array([[u.x_m, u.y_m] for u in users])] + bounds)
    colors = plt.get_cmap('tab10')
    draw_boxes_3d(ax3, cub, alpha=0.6)
    draw_footprints(ax2, cub)
    handles = []
    for i, (u, r) in enumerate(zip(users, regions)):
        color = colors(i % 10)
        tris = _triangles_3d(r.polygon, altitude_m)
        if len(tris):
            ax3.add_collection3d(Poly3DCollection(tris, facecolors=[(*color[:3], 0.35)],
                                                  edgecolors='none'))
        for part in _polygon_parts(r.polygon):
            for ring in [part.exterior, *part.interiors]:
                xy = np.asarray(ring.coords)
                ax3.plot(xy[:, 0], xy[:, 1], np.full(len(xy), altitude_m), color=color, lw=0.6)
            ax2.add_patch(PathPatch(_polygon_path(part), facecolor=(*color[:3], 0.3),
                                    edgecolor=color, lw=0.8, zorder=2))
        ax3.plot([u.x_m, u.x_m], [u.y_m, u.y_m], [u.z_m, altitude_m], ':', color=color, lw=0.8)
        ax3.scatter(u.x_m, u.y_m, u.z_m, s=45, color=color, edgecolors='k', depthshade=False)
        ax2.scatter(u.x_m, u.y_m, s=45, color=color, edgecolors='k', zorder=5)
        ax2.annotate(f'{u.user_id} w={u.w:.2f}', (u.x_m, u.y_m), fontsize=7, xytext=(4, 4),
                     textcoords='offset points', zorder=6)
        area = f'{r.area_m2 / 1e6:.3f} km2' if not r.empty else 'empty'
        handles.append(Line2D([], [], ls='', marker='s', ms=9, mfc=(*color[:3], 0.4),
                              mec=color, label=f'{u.user_id} w={u.w:.2f}: d_max '
                              f'{r.d_max_m:.0f} m, {area}'))
    set_3d_view(ax3, extent, altitude_m * 1.05)
    ax2.set_xlim(extent[0], extent[1])
    ax2.set_ylim(extent[2], extent[3])
    ax2.set_aspect('equal')
    ax2.set_xlabel('east [m]')
    ax2.set_ylabel('north [m]')
    ax2.legend(handles=handles, loc='upper left', bbox_to_anchor=(1.02, 1.0), fontsize=7)
    fig.suptitle(f'{map_label(obstacle_map)}: exact service regions of {len(users)} users at '
                 f'the flight altitude z_u = {altitude_m:.0f} m (3D view, top view)',
                 fontsize=10)
    return _save(fig, out_path, dpi)


# ----------------------------------------------------------------------------------------
# tradeoff (Fig. cf)


def draw_tradeoff(obstacle_map: ObstacleMap, data: TradeoffData, out_path,
                  dpi: int = DEFAULT_DPI) -> pathlib.Path:
    """Write the trade-off figure: the first seed's tours per I_w and the medians."""
    fig, axes = plt.subplots(2, 2, figsize=FIGSIZE_IN['tradeoff'])
    axes = axes.ravel()
    cub = obstacle_map.cuboids
    pts = [np.array([u.position_m[:2] for p in data.plans for u in p.users])]
    pts += [path_m(p)[:, :2] for p in data.plans]
    extent = _extent(cub, pts) if data.plans else _extent(cub)
    for k, plan in enumerate(data.plans[:3]):
        ax = axes[k]
        draw_footprints(ax, cub)
        draw_plan_top(ax, plan, paper_labels=True)
        ax.set_xlim(extent[0], extent[1])
        ax.set_ylim(extent[2], extent[3])
        ax.set_title(f'({"abc"[k]}) I_w = {plan.iw:g}: trajectory time '
                     f'{plan.mission_time_s:.0f} s (seed {data.seeds[0]}, '
                     f'{METHOD_LABELS.get(plan.method, plan.method)})', fontsize=9)
    if data.plans:
        axes[0].legend(handles=_plan_legend(), loc='lower right', fontsize=6.5)
    ax = axes[3]
    x = np.asarray(data.iws)
    for m in data.methods:
        t = data.mission_s[m]
        color = METHOD_COLORS.get(m)
        for row in t:
            ax.plot(x, row, '-', color=color, alpha=0.2, lw=0.8)
        med, lo, hi = quartiles(t)
        ax.errorbar(x, med, yerr=[med - lo, hi - med], fmt='-o', color=color, capsize=4,
                    label=f'{METHOD_LABELS.get(m, m)}: median (quartiles)')
        for xi, yi in zip(x, med):
            ax.annotate(f'{yi:.0f} s', (xi, yi), fontsize=7, xytext=(5, -10),
                        textcoords='offset points', color=color)
    ax.set_xticks(x)
    ax.set_xlabel('priority exponent I_w')
    ax.set_ylabel('trajectory time [s]')
    ax.set_title(f'(d) {len(data.seeds)} seeds, {data.n_users} users, median and quartiles '
                 '(thin lines: seeds)', fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.suptitle(f'{data.map_name}, altitude {data.altitude_m:.0f} m: trajectory time for '
                 f'I_w = {", ".join(f"{v:g}" for v in data.iws)} ({data.n_users} users; '
                 'iterations per run: ' + ', '.join(f'{METHOD_LABELS.get(m, m)} {n}' for m, n
                                                    in data.iterations.items()) + ')',
                 fontsize=10)
    fig.tight_layout()
    return _save(fig, out_path, dpi)


# ----------------------------------------------------------------------------------------
# convergence (Fig. sg1)


def draw_convergence(data: ConvergenceData, out_path, dpi: int = DEFAULT_DPI) -> pathlib.Path:
    """Write the convergence figure: objective / best known vs time, and trajectory times."""
    fig, (ax, bx) = plt.subplots(1, 2, figsize=FIGSIZE_IN['convergence'],
                                 gridspec_kw={'width_ratios': [2.0, 1.0]})
    t_lo = max(min((tr[0, 0] for trs in data.traces.values() for tr in trs if len(tr)),
                   default=1e-3), 1e-4)
    grid = np.geomspace(t_lo, data.budget_s, 300)
    top = 1.0
    for m in data.methods:
        r = data.ratio_at(m, grid)
        color = METHOD_COLORS.get(m)
        med, lo, hi = quartiles(r)
        ok = np.isfinite(med)
        ax.plot(grid[ok], med[ok], '-', color=color, lw=1.8, label=METHOD_LABELS.get(m, m))
        band = np.isfinite(lo) & np.isfinite(hi)
        ax.fill_between(grid[band], lo[band], hi[band], color=color, alpha=0.15, lw=0)
        if ok.any():
            top = max(top, float(med[ok][0]))
    ax.set_xscale('log')
    ax.set_ylim(0.995, min(top * 1.05, 3.0))
    ax.set_xlabel('processing time [s]')
    ax.set_ylabel('best objective so far / best known (all methods)')
    ax.set_title(f'(a) median and quartiles over {len(data.seeds)} instances', fontsize=9)
    ax.grid(alpha=0.3, which='both')
    ax.legend(fontsize=8)
    mission = [data.mission_s[m][np.isfinite(data.mission_s[m])] for m in data.methods]
    bx.boxplot(mission, showfliers=False)
    for k, (m, vals) in enumerate(zip(data.methods, mission), start=1):
        bx.scatter(np.full(len(vals), k), vals, s=14, color=METHOD_COLORS.get(m), zorder=3)
        if len(vals):
            bx.annotate(f'{np.median(vals):.0f} s', (k, np.median(vals)), fontsize=7,
                        xytext=(8, 0), textcoords='offset points')
    bx.set_xticks(range(1, len(data.methods) + 1))
    bx.set_xticklabels([METHOD_LABELS.get(m, m) for m in data.methods], fontsize=8)
    bx.set_ylabel('trajectory time at the end of the budget [s]')
    bx.set_title(f'(b) trajectory time after {data.budget_s:g} s', fontsize=9)
    bx.grid(alpha=0.3, axis='y')
    fig.suptitle(f'{data.map_name}: convergence, N = {data.n_users}, I_w = {data.iw:g}, '
                 f'{data.budget_s:g} s per method and instance (seeds {data.seeds[0]}-'
                 f'{data.seeds[-1]})', fontsize=10)
    fig.tight_layout()
    return _save(fig, out_path, dpi)


# ----------------------------------------------------------------------------------------
# simplify (Fig. cm)


def _zoom_window(cuboids: CuboidSet, fraction: float = 0.3) -> tuple:
    """Return (xmin, xmax, ymin, ymax) of a square ``fraction`` of the map at its centre."""
    xmin, xmax, ymin, ymax = _extent(cuboids)
    half = 0.5 * fraction * max(xmax - xmin, ymax - ymin)
    cx, cy = 0.5 * (xmin + xmax), 0.5 * (ymin + ymax)
    return cx - half, cx + half, cy - half, cy + half


def _draw_outlines(ax, cuboids: CuboidSet, window: tuple) -> int:
    """Draw each cuboid's footprint in the window in its own colour; return how many."""
    corners = cuboids.corners_xy()
    if len(corners) == 0:
        return 0
    c = corners.mean(axis=1)
    inside = ((c[:, 0] >= window[0]) & (c[:, 0] <= window[1]) & (c[:, 1] >= window[2])
              & (c[:, 1] <= window[3]))
    colors = plt.get_cmap('tab20')(np.arange(len(corners)) % 20)
    colors[:, 3] = 0.45
    ax.add_collection(PolyCollection(corners[inside], facecolors=colors[inside],
                                     edgecolors='k', linewidths=0.6))
    ax.set_xlim(window[0], window[1])
    ax.set_ylim(window[2], window[3])
    ax.set_aspect('equal')
    ax.set_xlabel('east [m]')
    ax.set_ylabel('north [m]')
    return int(inside.sum())


def draw_simplify(obstacle_map: ObstacleMap, simplified: CuboidSet, report: SimplifyReport,
                  height_tolerance_m: float, gap_m: float, out_path,
                  dpi: int = DEFAULT_DPI) -> pathlib.Path:
    """
    Write the model-reduction figure: the cuboids before and after.

    Top row: the whole map in 3D; bottom row: the footprints at the centre of the map
    (30 % of its side), each cuboid in its own colour, so that the merges show.
    """
    fig = plt.figure(figsize=FIGSIZE_IN['simplify'])
    cub = obstacle_map.cuboids
    extent = _extent(cub)
    window = _zoom_window(cub)
    z_top = float(cub.top_m.max()) * 1.05 if len(cub) else 1.0
    added_pct = 100.0 * report.added_volume_m3 / max(report.union_volume_before_m3, 1e-9)
    panels = ((cub, f'(a) the map: N_b = {report.count_before} cuboids'),
              (simplified, f'(b) simplified: N_b = {report.count_after} cuboids'))
    for k, (cset, label) in enumerate(panels):
        ax = fig.add_axes((0.01 + 0.5 * k, 0.42, 0.46, 0.52), projection='3d')
        draw_boxes_3d(ax, cset, vmax_m=z_top)
        set_3d_view(ax, extent, z_top)
        ax.set_title(label, fontsize=10)
        bx = fig.add_axes((0.5 * k + 0.08, 0.04, 0.36, 0.36))
        shown = _draw_outlines(bx, cset, window)
        bx.set_title(f'({"cd"[k]}) centre of the map from above: {shown} cuboids', fontsize=9)
    fig.suptitle(f'{map_label(obstacle_map)}: model reduction (height tolerance '
                 f'{height_tolerance_m:g} m, gap {gap_m:g} m): {report.count_before} -> '
                 f'{report.count_after} cuboids, union volume +{added_pct:.1f} %', fontsize=10)
    return _save(fig, out_path, dpi)


# ----------------------------------------------------------------------------------------
# The command.


def _config_of(ns) -> Config:
    overrides = {'planner.method': getattr(ns, 'method', None),
                 'planner.iw': getattr(ns, 'iw', None),
                 'planner.iterations': getattr(ns, 'iterations', None),
                 'planner.time_limit_s': getattr(ns, 'time_limit_s', None),
                 'uav.altitude_m': getattr(ns, 'altitude_m', None)}
    if ns.name in ('tradeoff', 'convergence'):
        # Their I_w, method, iterations and bounds are per run (see run_figure).
        overrides = {'uav.altitude_m': overrides['uav.altitude_m']}
    return paper_config(ns.config, overrides)


def run_figure(ns) -> int:
    """
    Make the figure ``ns.name`` (the ``uav-planner figure`` command); return the exit code.

    ``ns`` holds the command's options: name, map, config, origin, seed, n_users, out, dpi,
    method, iw, altitude_m, time_limit_s, iterations, seeds, users, height_tolerance_m,
    gap_m and max_area_growth.
    """
    t0 = time.monotonic()
    if ns.name not in FIGURES:
        raise InvalidInputError(f'unknown figure {ns.name!r} (known: {", ".join(FIGURES)})')
    for name in ('n_users', 'seeds', 'dpi', 'iterations'):
        value = getattr(ns, name, None)
        if value is not None and value < 1:
            raise InvalidInputError(f'--{name.replace("_", "-")} must be >= 1, got {value}')
    config = _config_of(ns)
    obstacle_map = load_figure_map(ns.map, config, ns.origin)
    print(f'map {map_label(obstacle_map)}: {len(obstacle_map.cuboids)} cuboids',
          file=sys.stderr)
    out = ns.out or f'{ns.name}.png'
    dpi = ns.dpi or DEFAULT_DPI
    n_users = ns.n_users or DEFAULT_USERS[ns.name]
    users = read_users(ns.users, obstacle_map.origin) if getattr(ns, 'users', None) else None
    seed = ns.seed
    if ns.name == 'city':
        plan = city_figure(obstacle_map, config, out, n_users, seed, users, dpi)
        summary = (f'{plan.method}: mission {plan.mission_time_s:.1f} s, objective '
                   f'{plan.objective:.1f} s, {sum(u.en_route for u in plan.users)} en route')
    elif ns.name == 'regions':
        users, regions, altitude = regions_data(obstacle_map, config, n_users, seed,
                                                ns.altitude_m, users)
        draw_regions(obstacle_map, users, regions, altitude, out, dpi)
        summary = f'{len(regions)} regions at {altitude:.0f} m, ' + ', '.join(
            f'{r.user_id} {r.area_m2:.0f} m2' for r in regions)
    elif ns.name == 'tradeoff':
        data = tradeoff_data(obstacle_map, config, n_users, range(seed, seed + (ns.seeds or 5)),
                             (ns.method or 'alg6',), ns.iterations or 200,
                             ns.time_limit_s or 60.0)
        draw_tradeoff(obstacle_map, data, out, dpi)
        summary = 'median trajectory time ' + ', '.join(
            f'I_w={iw:g}: {t:.1f} s' for iw, t in zip(data.iws, data.median_s(data.methods[0])))
    elif ns.name == 'convergence':
        methods = (ns.method,) if ns.method else CONVERGENCE_METHODS
        data = convergence_data(obstacle_map, config, n_users,
                                range(seed, seed + (ns.seeds or 5)), methods,
                                ns.time_limit_s or 10.0, 2.0 if ns.iw is None else ns.iw)
        draw_convergence(data, out, dpi)
        summary = 'median trajectory time at the end ' + ', '.join(
            f'{m}: {np.nanmedian(data.mission_s[m]):.1f} s' for m in data.methods)
    else:
        merged, report = simplify(obstacle_map.cuboids, ns.height_tolerance_m, ns.gap_m,
                                  ns.max_area_growth)
        draw_simplify(obstacle_map, merged, report, ns.height_tolerance_m, ns.gap_m, out, dpi)
        summary = f'cuboids {report.count_before} -> {report.count_after}'
    w_px, h_px = figure_size_px(ns.name, dpi)
    print(f'{ns.name}: {summary}')
    print(f'wrote {out} ({w_px}x{h_px} px) in {time.monotonic() - t0:.1f} s')
    return 0


#: The figures of ``make figures``: (file stem, map (None: Helsinki), the other arguments of
#: ``uav-planner figure``).
STANDARD_FIGURES = (
    ('city_helsinki', None, ['city']),
    ('city_synthetic', SYNTHETIC, ['city']),
    ('regions_helsinki', None, ['regions']),
    ('regions_synthetic', SYNTHETIC, ['regions']),
    ('tradeoff_helsinki', None, ['tradeoff', '--seeds', '5']),
    ('tradeoff_synthetic', SYNTHETIC, ['tradeoff', '--seeds', '5']),
    ('convergence_synthetic', SYNTHETIC, ['convergence', '--seeds', '5', '--time-limit-s', '5']),
    ('simplify_helsinki', None, ['simplify', '--max-area-growth', '0.2']),
    ('simplify_synthetic', SYNTHETIC, ['simplify']),
)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """
    Write the standard set of figures (``make figures``), each as ``uav-planner figure`` does.

    ``--out-dir`` (default docs/figures) receives ``STEM.png`` for every entry of
    ``STANDARD_FIGURES``; ``--only STEM[,STEM]`` makes a subset; ``--dpi`` sets the
    resolution. Each figure is made by :func:`run_figure` with its entry's options (those of
    :func:`paper.options.add_figure_arguments`). Returns the first non-zero exit code of a
    figure (2 when one fails, its error on stderr as the command prints it), else 0.
    """
    parser = argparse.ArgumentParser(prog='python -m uav_priority_planner.paper.figures',
                                     description=main.__doc__)
    parser.add_argument('--out-dir', default='docs/figures')
    parser.add_argument('--only', help='comma-separated stems of STANDARD_FIGURES')
    parser.add_argument('--dpi', type=int, default=DEFAULT_DPI)
    args = parser.parse_args(argv)
    known = [stem for stem, _, _ in STANDARD_FIGURES]
    only = args.only.split(',') if args.only else known
    unknown = sorted(set(only) - set(known))
    if unknown:
        parser.error(f'unknown figure stems {unknown} (known: {", ".join(known)})')
    out_dir = pathlib.Path(args.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    figure = argparse.ArgumentParser(prog='uav-planner figure')
    add_figure_arguments(figure)
    for stem, map_arg, fig_args in STANDARD_FIGURES:
        if stem not in only:
            continue
        options = [*fig_args, '--dpi', str(args.dpi), '--out', str(out_dir / f'{stem}.png')]
        shown = [options[0], *(['--map', map_arg] if map_arg else []), *options[1:]]
        print(f'uav-planner figure {" ".join(shown)}', flush=True)
        ns = figure.parse_args(options, argparse.Namespace(map=map_arg, config=None,
                                                           origin=None))
        try:
            rc = run_figure(ns)
        except PlannerError as err:
            print(f'uav-planner figure: {err}', file=sys.stderr)
            return 2
        if rc != 0:
            return rc
    return 0


if __name__ == '__main__':
    sys.exit(main())
