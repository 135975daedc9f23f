"""
Obstacle model: buildings (footprint prisms) and the oriented cuboids that cover them.

All coordinates are in the map's local ENU frame, metres. A building is a vertical prism
(footprint polygon, base height, top height). The planner works on oriented cuboids
(centre, length, width, yaw, base, top); each building is covered by a few cuboids whose
union contains its footprint (:mod:`.cover`), so the cuboid model never invents a line of
sight. ``ObstacleMap.cover_stats`` says how much larger the cover is than the footprints.
"""

from dataclasses import dataclass, field
import functools
from typing import Optional, Sequence

import numpy as np
import shapely

from .cover import cover_polygon, union_polygons
from .errors import InvalidInputError
from .frames import GeodeticOrigin
from .validate import real

#: Tallest obstacle accepted [m]; taller values are treated as data errors.
MAX_OBSTACLE_HEIGHT_M = 1000.0


def valid_heights(base_m, top_m) -> np.ndarray:
    """
    Return whether 0 <= base < top <= MAX_OBSTACLE_HEIGHT_M, both finite: the one height rule.

    Buildings and cuboids raise on it; the map readers skip (and count) features that break
    it. Scalars give a numpy bool, arrays an array of them.
    """
    base, top = np.asarray(base_m, dtype=float), np.asarray(top_m, dtype=float)
    return (np.isfinite(base) & np.isfinite(top) & (base >= 0.0) & (base < top)
            & (top <= MAX_OBSTACLE_HEIGHT_M))


@dataclass(frozen=True)
class Building:
    """
    One building as a vertical prism.

    Parameters
    ----------
    building_id
        Id of the source feature, e.g. ``way/123``.
    footprint
        Footprint polygon in the map frame (ENU) [m].
    base_m, top_m
        Bottom and top heights [m], 0 <= base_m < top_m <= MAX_OBSTACLE_HEIGHT_M.
    height_source
        Where top_m came from: ``height`` (a tag), ``levels`` (a storey count), ``default``
        (neither) or ``geometry`` (a 3D model's vertices: CityJSON, meshes).

    """

    building_id: str
    footprint: shapely.Polygon
    base_m: float
    top_m: float
    height_source: str = 'height'

    def __post_init__(self) -> None:
        for name in ('base_m', 'top_m'):
            object.__setattr__(self, name, real(getattr(self, name),
                                                f'building {self.building_id}: {name}', unit='m'))
        if not valid_heights(self.base_m, self.top_m):
            raise InvalidInputError(
                f'building {self.building_id}: heights must satisfy 0 <= base < top <= '
                f'{MAX_OBSTACLE_HEIGHT_M} m, got base {self.base_m}, top {self.top_m}')
        if self.footprint.is_empty or self.footprint.area <= 0.0:
            raise InvalidInputError(f'building {self.building_id}: empty footprint')


@dataclass(frozen=True)
class CuboidSet:
    """
    Oriented cuboids, as arrays of length n (the wire format's ``Cuboid``).

    Parameters
    ----------
    center_xy_m : (n, 2) float
        Centre of each footprint rectangle, ENU [m].
    length_m, width_m : (n,) float
        Extent along the cuboid's own x and y axes [m], > 0.
    yaw_rad : (n,) float
        Rotation of the cuboid's x axis from east, counter-clockwise [rad].
    base_m, top_m : (n,) float
        Bottom and top heights [m], base < top.
    building_ids : tuple of str
        Source building of each cuboid.

    """

    center_xy_m: np.ndarray
    length_m: np.ndarray
    width_m: np.ndarray
    yaw_rad: np.ndarray
    base_m: np.ndarray
    top_m: np.ndarray
    building_ids: tuple = field(default=())

    def __post_init__(self) -> None:
        center = np.asarray(self.center_xy_m, dtype=float).reshape(-1, 2)
        n = center.shape[0]
        arrays = {'center_xy_m': center}
        for name in ('length_m', 'width_m', 'yaw_rad', 'base_m', 'top_m'):
            arr = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            if arr.shape != (n,):
                raise InvalidInputError(f'cuboids: {name} must have {n} entries, got {arr.size}')
            arrays[name] = arr
        for name, arr in arrays.items():
            if not np.all(np.isfinite(arr)):
                bad = int(np.flatnonzero(~np.isfinite(arr.reshape(n, -1)).any(axis=1))[0])
                raise InvalidInputError(f'cuboid {bad}: {name} is not finite')
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        for name in ('length_m', 'width_m'):
            bad = np.flatnonzero(arrays[name] <= 0.0)
            if bad.size:
                raise InvalidInputError(f'cuboid {bad[0]}: {name} must be > 0')
        bad = np.flatnonzero(~valid_heights(arrays['base_m'], arrays['top_m']))
        if bad.size:
            i = int(bad[0])
            raise InvalidInputError(
                f'cuboid {i}: heights must satisfy 0 <= base < top <= {MAX_OBSTACLE_HEIGHT_M} m,'
                f' got base {arrays["base_m"][i]}, top {arrays["top_m"][i]}')
        ids = tuple(str(s) for s in self.building_ids) if self.building_ids else tuple(
            str(i) for i in range(n))
        if len(ids) != n:
            raise InvalidInputError(f'cuboids: building_ids must have {n} entries')
        object.__setattr__(self, 'building_ids', ids)

    def __len__(self) -> int:
        return self.center_xy_m.shape[0]

    @classmethod
    def empty(cls) -> 'CuboidSet':
        """Return a set with no cuboid."""
        z = np.zeros(0)
        return cls(np.zeros((0, 2)), z, z, z, z, z, ())

    @classmethod
    def from_buildings(cls, buildings: Sequence[Building], tolerance: float = 0.15,
                       max_per_building: int = 8) -> 'CuboidSet':
        """
        Cover each building by a few oriented cuboids (:func:`.cover.cover_polygon`).

        Each building's footprint is covered by at most ``max_per_building`` rectangles whose
        union contains it, so the cover is conservative; each rectangle becomes a cuboid with
        the building's base and top.

        Parameters
        ----------
        buildings
            Buildings in the map frame.
        tolerance
            Extra footprint area accepted per building before it is split further, as a
            fraction of its footprint area [-] (BuildingsConfig.cover_tolerance).
        max_per_building
            Most cuboids per building (1: its minimum rotated rectangle).

        Returns
        -------
        CuboidSet
            The cuboids, building by building in the given order; ``building_ids`` repeats a
            building's id for each of its cuboids.

        """
        rects, base, top, ids = [np.zeros((0, 5))], [], [], []
        for b in buildings:
            cover = cover_polygon(b.footprint, tolerance, max_per_building)
            rects.append(cover.rects)
            k = len(cover.rects)
            base += [b.base_m] * k
            top += [b.top_m] * k
            ids += [b.building_id] * k
        r = np.concatenate(rects)
        return cls(r[:, :2], r[:, 2], r[:, 3], r[:, 4], np.array(base, dtype=float),
                   np.array(top, dtype=float), tuple(ids))

    def corners_xy(self) -> np.ndarray:
        """
        Return the footprint corners of every cuboid.

        Returns
        -------
        (n, 4, 2) float
            Corners in counter-clockwise order, ENU [m].

        """
        c, s = np.cos(self.yaw_rad), np.sin(self.yaw_rad)
        hl, hw = self.length_m / 2.0, self.width_m / 2.0
        local = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
        lx = local[None, :, 0] * hl[:, None]
        ly = local[None, :, 1] * hw[:, None]
        x = self.center_xy_m[:, None, 0] + c[:, None] * lx - s[:, None] * ly
        y = self.center_xy_m[:, None, 1] + s[:, None] * lx + c[:, None] * ly
        return np.stack([x, y], axis=-1)

    def footprints(self) -> np.ndarray:
        """Return the footprint rectangles as an array of shapely polygons."""
        return shapely.polygons(self.corners_xy())


@dataclass(frozen=True)
class ImportStats:
    """
    What an importer did with a map file.

    Parameters
    ----------
    buildings
        Buildings imported.
    height_from_tag, height_from_levels, height_defaulted, height_from_geometry
        How each imported building's height was found: a ``height`` tag, a storey count, the
        default height, or a 3D model's vertices.
    skipped
        Features skipped, by reason (reason -> count).
    cuboids
        Cuboids made (a building is covered by one or more).

    """

    buildings: int = 0
    height_from_tag: int = 0
    height_from_levels: int = 0
    height_defaulted: int = 0
    skipped: dict = field(default_factory=dict)
    height_from_geometry: int = 0
    cuboids: int = 0


@dataclass(frozen=True)
class CoverStats:
    """
    How much larger a map's cuboid cover is than its building footprints.

    Parameters
    ----------
    buildings
        Buildings of the map.
    cuboids
        Cuboids covering them.
    footprint_area_m2
        Sum of the buildings' footprint areas [m^2].
    cover_area_m2
        Sum over buildings of the area of the union of the building's cuboid footprints
        [m^2].
    extra_area_m2
        cover_area_m2 - footprint_area_m2 [m^2]: area that is blocked in the model but not in
        the data (>= 0: the cover is conservative).

    """

    buildings: int
    cuboids: int
    footprint_area_m2: float
    cover_area_m2: float
    extra_area_m2: float

    @property
    def over_coverage_pct(self) -> float:
        """Return extra_area_m2 as a percentage of footprint_area_m2 [%]."""
        if self.footprint_area_m2 <= 0.0:
            return 0.0
        return 100.0 * self.extra_area_m2 / self.footprint_area_m2


@dataclass(frozen=True)
class ObstacleMap:
    """
    A map: cuboid obstacles in a local ENU frame with its geodetic origin.

    Parameters
    ----------
    origin
        Geodetic origin of the map frame.
    cuboids
        The obstacles the planner uses.
    source
        Path or name of the map file.
    buildings
        The imported buildings (empty when the map came from cuboids only).
    stats
        Import statistics (None when the map was not imported from a file).

    """

    origin: GeodeticOrigin
    cuboids: CuboidSet
    source: str = ''
    buildings: tuple = ()
    stats: Optional[ImportStats] = None

    def bounds_xy_m(self) -> tuple:
        """Return (xmin, ymin, xmax, ymax) of all cuboid footprints [m]."""
        if len(self.cuboids) == 0:
            raise InvalidInputError(f'map {self.source!r} has no obstacle')
        corners = self.cuboids.corners_xy().reshape(-1, 2)
        return (float(corners[:, 0].min()), float(corners[:, 1].min()),
                float(corners[:, 0].max()), float(corners[:, 1].max()))

    def tallest_m(self) -> float:
        """Return the top of the tallest obstacle [m] (0 for an empty map)."""
        return float(self.cuboids.top_m.max()) if len(self.cuboids) else 0.0

    @functools.cached_property
    def cover_stats(self) -> CoverStats:
        """
        Return the cover's over-coverage, building by building.

        Each building's cuboids are those carrying its id; the area of their union (shapely,
        checked: :func:`.cover.union_polygons`) less the building's footprint area is its
        extra area. Without buildings (a map made
        of cuboids only) the areas are 0.
        """
        n = len(self.cuboids)
        if not self.buildings:
            return CoverStats(0, n, 0.0, 0.0, 0.0)
        footprint = {}
        for b in self.buildings:
            footprint.setdefault(b.building_id, []).append(b.footprint)
        index = {}
        for i, bid in enumerate(self.cuboids.building_ids):
            index.setdefault(bid, []).append(i)
        rect_area = self.cuboids.length_m * self.cuboids.width_m
        rects = self.cuboids.footprints()
        exact = covered = 0.0
        for bid, prints in footprint.items():
            exact += prints[0].area if len(prints) == 1 else float(
                union_polygons(prints)[0].area)
            mine = index.get(bid, [])
            if len(mine) == 1:
                covered += float(rect_area[mine[0]])
            elif mine:
                covered += float(union_polygons(rects[mine])[0].area)
        return CoverStats(len(self.buildings), n, exact, covered, covered - exact)

    def over_coverage_pct(self) -> float:
        """Return how much larger the cuboids' footprint area is than the buildings' [%]."""
        return self.cover_stats.over_coverage_pct
