"""
An interactive 3D view of a plan over its city, as one HTML file (plotly), for exploring.

``uav-planner view --plan plan.json [--map F] --out plan.html``: the buildings (the cuboids
of the map, as one mesh), the users coloured by priority (hover: id, w, service time), the
charging station, the flight path, the service points (red circles: at a stop, green
squares: en route, as in the paper's figures) and a dotted line from each service point to
its user. The file embeds plotly.js (about 4.7 MB), so it opens offline; ``--cdn`` makes a
small file that loads plotly.js from its CDN instead.
"""

import pathlib

import numpy as np
import plotly.graph_objects as go

from ..core.obstacles import CuboidSet, ObstacleMap
from ..core.plan import Plan

#: Triangles of one box over its 8 corners (0-3 bottom, 4-7 top, counter-clockwise).
_BOX_TRIANGLES = np.array([
    (0, 1, 2), (0, 2, 3), (4, 5, 6), (4, 6, 7),      # bottom, top
    (0, 1, 5), (0, 5, 4), (1, 2, 6), (1, 6, 5),      # sides
    (2, 3, 7), (2, 7, 6), (3, 0, 4), (3, 4, 7)])


def box_mesh(cuboids: CuboidSet) -> tuple:
    """
    Return the cuboids as one triangle mesh: (vertices (8n, 3), triangles (12n, 3) int).

    Parameters
    ----------
    cuboids
        Oriented cuboids (their footprint corners and heights).

    """
    corners = np.asarray(cuboids.corners_xy(), dtype=float).reshape(-1, 4, 2)
    n = len(corners)
    base = np.repeat(np.asarray(cuboids.base_m, dtype=float)[:, None], 4, axis=1)
    top = np.repeat(np.asarray(cuboids.top_m, dtype=float)[:, None], 4, axis=1)
    bottom = np.concatenate([corners, base[..., None]], axis=2)
    upper = np.concatenate([corners, top[..., None]], axis=2)
    vertices = np.concatenate([bottom, upper], axis=1).reshape(-1, 3)
    triangles = (_BOX_TRIANGLES[None, :, :] + 8 * np.arange(n)[:, None, None]).reshape(-1, 3)
    return vertices, triangles


def plan_figure(plan: Plan, obstacle_map: ObstacleMap) -> go.Figure:
    """
    Return the interactive figure of ``plan`` over ``obstacle_map`` (see the module docstring).

    Traces, by name: 'buildings', 'users', 'station', 'path', 'stops', 'en route', then one
    'link <id>' per served user.
    """
    fig = go.Figure()
    if len(obstacle_map.cuboids):
        vertices, triangles = box_mesh(obstacle_map.cuboids)
        fig.add_trace(go.Mesh3d(
            x=vertices[:, 0], y=vertices[:, 1], z=vertices[:, 2], i=triangles[:, 0],
            j=triangles[:, 1], k=triangles[:, 2], name='buildings', color='lightgrey',
            opacity=0.6, flatshading=True, hoverinfo='skip', showlegend=True))
    users = plan.users
    pos = np.array([u.position_m for u in users], dtype=float).reshape(-1, 3)
    hover = [f'{u.user_id}<br>w = {u.w:.3f}<br>'
             + (f'served at {u.t_s:.1f} s{" (en route)" if u.en_route else ""}' if u.served
                else f'not served: {u.reason}') for u in users]
    fig.add_trace(go.Scatter3d(
        x=pos[:, 0], y=pos[:, 1], z=pos[:, 2], mode='markers+text', name='users',
        text=[u.user_id for u in users], hovertext=hover, hoverinfo='text',
        marker={'size': 5, 'color': [u.w for u in users], 'colorscale': 'Plasma',
                'cmin': 0.0, 'cmax': 1.0, 'colorbar': {'title': 'priority w'}}))
    st = plan.station_m
    fig.add_trace(go.Scatter3d(x=[st[0]], y=[st[1]], z=[st[2]], mode='markers',
                               name='station',
                               marker={'size': 7, 'color': 'black', 'symbol': 'diamond'}))
    wps = np.array([w.position() for w in plan.waypoints], dtype=float)
    fig.add_trace(go.Scatter3d(
        x=wps[:, 0], y=wps[:, 1], z=wps[:, 2], mode='lines', name='path',
        line={'color': 'royalblue', 'width': 5},
        hovertext=[f'{w.t_s:.1f} s' for w in plan.waypoints], hoverinfo='text'))
    for name, en_route, color, symbol in (('stops', False, 'red', 'circle-open'),
                                          ('en route', True, 'green', 'square-open')):
        served = [u for u in users if u.served and bool(u.en_route) == en_route]
        pts = np.array([u.service_xyz_m for u in served], dtype=float).reshape(-1, 3)
        fig.add_trace(go.Scatter3d(
            x=pts[:, 0], y=pts[:, 1], z=pts[:, 2], mode='markers', name=name,
            hovertext=[f'{u.user_id} at {u.t_s:.1f} s' for u in served], hoverinfo='text',
            marker={'size': 6, 'color': color, 'symbol': symbol}))
    for u in users:
        if u.served:
            (x0, y0, z0), (x1, y1, z1) = u.service_xyz_m, u.position_m
            fig.add_trace(go.Scatter3d(
                x=[x0, x1], y=[y0, y1], z=[z0, z1], mode='lines', name=f'link {u.user_id}',
                showlegend=False, hoverinfo='skip',
                line={'color': 'green' if u.en_route else 'red', 'width': 2, 'dash': 'dot'}))
    served = sum(u.served for u in users)
    fig.update_layout(
        title=(f'{plan.method}: {served}/{len(users)} users served, mission '
               f'{plan.mission_time_s:.0f} s, objective {plan.objective:.1f} s, altitude '
               f'{plan.altitude_m:.0f} m'),
        scene={'aspectmode': 'data', 'xaxis_title': 'east [m]', 'yaxis_title': 'north [m]',
               'zaxis_title': 'up [m]'},
        legend={'itemsizing': 'constant'}, margin={'l': 0, 'r': 0, 't': 40, 'b': 0})
    return fig


def write_plan_html(plan: Plan, obstacle_map: ObstacleMap, out_path,
                    cdn: bool = False) -> pathlib.Path:
    """
    Write the interactive view of ``plan`` to ``out_path`` (HTML); return the path.

    Parameters
    ----------
    plan
        The plan.
    obstacle_map
        Its map (same origin).
    out_path
        HTML file to write.
    cdn
        Load plotly.js from its CDN instead of embedding it.

    """
    path = pathlib.Path(out_path)
    plan_figure(plan, obstacle_map).write_html(
        str(path), include_plotlyjs='cdn' if cdn else True, full_html=True)
    return path
