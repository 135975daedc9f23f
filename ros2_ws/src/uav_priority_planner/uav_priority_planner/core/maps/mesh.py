"""
Mesh reader (OBJ, STL, PLY, glTF/glb via trimesh): connected components -> building prisms.

A mesh file is a city model in a metric frame: x east, y north, z up, metres, its (0, 0, 0) at
a geodetic origin the file does not carry (BuildingsConfig.mesh_origin_lat_deg/lon_deg, else the
map origin). With BuildingsConfig.mesh_up_axis ``y`` (glTF's convention, Blender's glTF export)
the file's (x, y, z) is east = x, north = -z, up = y.

The mesh's vertices are welded (equal positions merged, whatever their normals or texture
coordinates) and its faces grouped into connected components as ``trimesh.Trimesh.split``
does: two faces are connected when they share an edge that no third face shares. Each
component is one prism:

- footprint: the 2D union of its faces' projections on the ground plane (zero-area faces,
  such as walls, dropped); if shapely fails on that union, the convex hull of the
  component's vertices (larger, still conservative), logged;
- base: its lowest z, clipped at the ground (z = 0); top: its highest z.

A component entirely at or below the ground, or flat (a ground plane, a floor slab), is
skipped and counted. Two closed solids touching along a wall (its edges then belong to four
faces) stay two prisms. The prisms are as conservative as the components are closed solids:
a model of loose surfaces (a roof that shares no edge with its walls) gives a roof prism
floating at the roof's height, as the data says; weld or close such models first.
"""

from collections import Counter
import logging
import os
from typing import List, Tuple

import numpy as np
import shapely

from .tags import Heights, LOGGER, SourceFeature
from ..constants import MESH_DEGENERATE_REL_TOL, MESH_FLAT_REL_TOL
from ..errors import MapLoadError

#: File name suffix -> trimesh file type.
MESH_TYPES = {'.obj': 'obj', '.stl': 'stl', '.ply': 'ply', '.gltf': 'gltf', '.glb': 'glb'}


def read_mesh(path: os.PathLike, up_axis: str = 'z') -> Tuple[List[SourceFeature], Counter]:
    """
    Read the components of a mesh file as building prisms in the mesh's own frame.

    Parameters
    ----------
    path
        The file (.obj, .stl, .ply, .gltf, .glb).
    up_axis
        ``z`` (x east, y north, z up) or ``y`` (x east, y up, z south).

    Returns
    -------
    (list of SourceFeature, Counter)
        The prisms (footprints in the mesh frame [m], heights from the geometry), and the
        components skipped, by reason.

    Raises
    ------
    MapLoadError
        If trimesh cannot read the file as the mesh its extension says, or it holds no
        triangle.

    """
    import trimesh  # trimesh is slow to import; only mesh maps need it

    suffix = os.path.splitext(str(path))[1].lower()
    file_type = MESH_TYPES.get(suffix)
    what = file_type.upper() if file_type else 'mesh'
    quiet = logging.getLogger('trimesh')
    level = quiet.level
    quiet.setLevel(logging.ERROR)
    try:
        mesh = trimesh.load(str(path), file_type=file_type, force='mesh', process=False)
    except Exception as err:  # trimesh raises anything on a bad file
        raise MapLoadError(f'map {path}: cannot read as a {what} mesh: '
                           f'{type(err).__name__}: {err}') from err
    finally:
        quiet.setLevel(level)
    faces = np.asarray(getattr(mesh, 'faces', np.zeros((0, 3))), dtype=np.int64)
    vertices = np.asarray(getattr(mesh, 'vertices', np.zeros((0, 3))), dtype=float)
    if faces.ndim != 2 or faces.shape[0] == 0 or vertices.shape[0] == 0:
        raise MapLoadError(f'map {path}: holds no triangle (not a {what} mesh?)')
    if up_axis == 'y':
        vertices = vertices[:, [0, 2, 1]] * np.array([1.0, -1.0, 1.0])
    elif up_axis != 'z':
        raise MapLoadError(f'map {path}: mesh up axis {up_axis!r} must be z or y')
    welded = trimesh.Trimesh(vertices, faces, process=False)
    welded.merge_vertices(merge_tex=True, merge_norm=True)
    labels = trimesh.graph.connected_component_labels(welded.face_adjacency,
                                                      node_count=len(welded.faces))
    features: List[SourceFeature] = []
    skipped: Counter = Counter()
    order = np.argsort(labels, kind='stable')
    bounds = np.flatnonzero(np.diff(labels[order])) + 1
    groups = sorted(np.split(order, bounds), key=lambda g: int(g.min()))
    for number, group in enumerate(groups):
        feature_id = f'mesh/{number}'
        tri = welded.vertices[welded.faces[group]]
        try:
            features.append(_prism(feature_id, tri))
        except ValueError as err:
            LOGGER.info('%s skipped: %s', feature_id, err)
            skipped[str(err)] += 1
    return features, skipped


def _prism(feature_id: str, tri: np.ndarray) -> SourceFeature:
    """Return the prism of one component's triangles (k, 3, 3), or raise ValueError(reason)."""
    if not np.all(np.isfinite(tri)):
        raise ValueError('invalid coordinates')
    zmin, zmax = float(tri[..., 2].min()), float(tri[..., 2].max())
    if zmax - zmin <= MESH_FLAT_REL_TOL * max(1.0, abs(zmax)):
        raise ValueError('flat component')
    if zmax <= 0.0:
        raise ValueError('below ground')
    xy = tri[..., :2]
    extent = float(np.ptp(xy.reshape(-1, 2), axis=0).max())
    d1, d2 = xy[:, 1] - xy[:, 0], xy[:, 2] - xy[:, 0]
    area2 = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
    keep = area2 > MESH_DEGENERATE_REL_TOL * max(extent, 1e-3) ** 2
    footprint = None
    if keep.any():
        rings = np.concatenate([xy[keep], xy[keep][:, :1]], axis=1)
        try:
            union = shapely.union_all(shapely.polygons(rings))
            polys = [g for g in shapely.get_parts(union)
                     if isinstance(g, shapely.Polygon) and g.area > 0.0]
            footprint = shapely.MultiPolygon(polys) if polys else None
        except shapely.errors.GEOSException as err:
            LOGGER.info('%s: union of the face projections failed (%s); using the convex '
                        'hull', feature_id, err)
    if footprint is None:
        hull = shapely.MultiPoint(xy.reshape(-1, 2)).convex_hull
        if not isinstance(hull, shapely.Polygon) or hull.area <= 0.0:
            raise ValueError('no footprint')
        LOGGER.info('%s: footprint is the convex hull of its vertices', feature_id)
        footprint = shapely.MultiPolygon([hull])
    heights = Heights(max(zmin, 0.0), zmax, 'geometry')
    return SourceFeature(feature_id, footprint, {}, len(footprint.geoms) > 1, heights)
