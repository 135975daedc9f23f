"""
Obstacle model: buildings (footprint prisms), their exact convex pieces, and a cuboid cover.

All coordinates are in the map's local ENU frame, metres. A building is a vertical prism
(footprint polygon, base height, top height). Two models are derived from the buildings, each
for the questions it answers without error in the unsafe direction:

- :class:`PrismSet`, the exact model: each footprint split into convex pieces that tile it
  (:mod:`.convex`). Line of sight and the service regions use it, so they neither invent
  nor lose a line of sight.
- :class:`CuboidSet`, the conservative model: each footprint covered by a few oriented
  cuboids (centre, length, width, yaw, base, top) whose union contains it (:mod:`.cover`).
  The ``obstacles`` topic publishes it, and flying uses it (the clearance check, the transit
  graph, the keep-out zones), so the vehicle never flies where a building could be.
  ``ObstacleMap.cover_stats`` says how much larger the cover is than the footprints.

A map made of cuboids only (a cuboid file, the synthetic downtown) has no other model: its
prisms are its cuboids.
"""

import dataclasses
from dataclasses import dataclass, field
import functools
from typing import Optional, Sequence, Union

import numpy as np
import shapely

from .constants import CONVEX_SINE_TOL
from .convex import convex_pieces, next_vertex, turn_sines
from .cover import cover_polygons, union_polygons
from .errors import InvalidInputError
from .frames import GeodeticOrigin
from .validate import finite_array, real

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
        covers = cover_polygons([b.footprint for b in buildings], tolerance, max_per_building)
        for b, cover in zip(buildings, covers):
            rects.append(cover)
            k = len(cover)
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

    @functools.cached_property
    def prisms(self) -> 'PrismSet':
        """Return the cuboids as prisms, each a 4-vertex piece (computed once)."""
        return PrismSet.from_cuboids(self)


@dataclass(frozen=True)
class PrismSet:
    """
    Convex vertical prisms: the exact obstacle model (footprints split into convex pieces).

    Piece i has the footprint ``vertex_xy_m[piece_start[i]:piece_start[i + 1]]`` (a convex
    polygon, counter-clockwise, at least 3 vertices, the first not repeated) and spans the
    heights ``[base_m[i], top_m[i]]``. The pieces of one building tile its footprint and carry
    its id.

    Parameters
    ----------
    vertex_xy_m : (V, 2) float
        Footprint vertices of all pieces, piece by piece, ENU [m].
    piece_start : (n + 1,) int
        Where each piece's vertices start in ``vertex_xy_m``; ``piece_start[n] = V``.
    base_m, top_m : (n,) float
        Bottom and top heights [m], 0 <= base < top.
    building_ids : tuple of str
        Source building of each piece.
    fallbacks : int
        Buildings whose footprint could not be split exactly and are represented by their
        cuboid cover instead (conservative: never a false line of sight).

    """

    vertex_xy_m: np.ndarray
    piece_start: np.ndarray
    base_m: np.ndarray
    top_m: np.ndarray
    building_ids: tuple = field(default=())
    fallbacks: int = 0

    def __post_init__(self) -> None:
        xy = finite_array(np.asarray(self.vertex_xy_m, dtype=float).reshape(-1, 2),
                          'prisms: vertex_xy_m', (None, 2), unit='m')
        start = np.asarray(self.piece_start, dtype=np.int64).reshape(-1)
        if start.size == 0 or start[0] != 0 or start[-1] != xy.shape[0]:
            raise InvalidInputError(f'prisms: piece_start must run from 0 to {xy.shape[0]}')
        count = np.diff(start)
        n = count.size
        if np.any(count < 3):
            raise InvalidInputError(
                f'prism {int(np.flatnonzero(count < 3)[0])}: a footprint needs >= 3 vertices')
        base = np.asarray(self.base_m, dtype=float).reshape(-1)
        top = np.asarray(self.top_m, dtype=float).reshape(-1)
        if base.shape != (n,) or top.shape != (n,):
            raise InvalidInputError(f'prisms: base_m and top_m must have {n} entries')
        bad = np.flatnonzero(~valid_heights(base, top))
        if bad.size:
            i = int(bad[0])
            raise InvalidInputError(
                f'prism {i}: heights must satisfy 0 <= base < top <= {MAX_OBSTACLE_HEIGHT_M} m,'
                f' got base {base[i]}, top {top[i]}')
        repeated = np.flatnonzero(np.all(xy == xy[next_vertex(start)], axis=1))
        if repeated.size:
            i = int(np.searchsorted(start, repeated[0], side='right') - 1)
            raise InvalidInputError(f'prism {i}: footprint repeats a vertex')
        reflex = turn_sines(xy, start) < -CONVEX_SINE_TOL
        if np.any(reflex):
            i = int(np.searchsorted(start, np.flatnonzero(reflex)[0], side='right') - 1)
            raise InvalidInputError(f'prism {i}: footprint is not convex and counter-clockwise')
        ids = tuple(str(s) for s in self.building_ids) if self.building_ids else tuple(
            str(i) for i in range(n))
        if len(ids) != n:
            raise InvalidInputError(f'prisms: building_ids must have {n} entries')
        for name, arr in (('vertex_xy_m', xy), ('piece_start', start), ('base_m', base),
                          ('top_m', top)):
            arr = np.array(arr)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, 'building_ids', ids)

    def __len__(self) -> int:
        return self.piece_start.size - 1

    @classmethod
    def from_cuboids(cls, cuboids: 'CuboidSet') -> 'PrismSet':
        """Return the cuboids as prisms (each a 4-vertex piece; cuboids are exact boxes)."""
        n = len(cuboids)
        return cls(cuboids.corners_xy().reshape(-1, 2), np.arange(0, 4 * n + 1, 4),
                   cuboids.base_m, cuboids.top_m, cuboids.building_ids)

    @classmethod
    def from_buildings(cls, buildings: Sequence[Building],
                       cuboids: Optional['CuboidSet'] = None) -> 'PrismSet':
        """
        Split each building's footprint into convex pieces (:func:`.convex.convex_pieces`).

        Parameters
        ----------
        buildings
            Buildings in the map frame.
        cuboids
            Their cuboid cover: a building whose footprint cannot be split exactly (a rare
            GEOS failure, or rounding at two vertices 1e-100 m apart) is represented by its
            cuboids (those with its id); None: by its own cover, made then
            (:func:`.cover.cover_polygon`, default tolerances).

        """
        cover = {}
        if cuboids is not None:
            for i, bid in enumerate(cuboids.building_ids):
                cover.setdefault(bid, []).append(i)
        corners = cuboids.corners_xy() if cuboids is not None else None
        rings, base, top, ids = [], [], [], []
        fallbacks = 0
        for b in buildings:
            pieces = convex_pieces(b.footprint)
            if pieces is None:
                if b.building_id in cover:
                    pieces = [corners[i] for i in cover[b.building_id]]
                else:
                    pieces = list(CuboidSet.from_buildings([b]).corners_xy())
                fallbacks += 1
            rings += pieces
            base += [b.base_m] * len(pieces)
            top += [b.top_m] * len(pieces)
            ids += [b.building_id] * len(pieces)
        sizes = [len(r) for r in rings]
        start = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        xy = np.concatenate(rings) if rings else np.zeros((0, 2))
        return cls(xy, start, np.array(base, dtype=float), np.array(top, dtype=float),
                   tuple(ids), fallbacks)

    @classmethod
    def empty(cls) -> 'PrismSet':
        """Return a set with no prism."""
        return cls(np.zeros((0, 2)), np.zeros(1, dtype=np.int64), np.zeros(0), np.zeros(0))

    def vertex_counts(self) -> np.ndarray:
        """Return the number of footprint vertices of each piece."""
        return np.diff(self.piece_start)

    def owner(self) -> np.ndarray:
        """Return, for each vertex of ``vertex_xy_m``, the index of its piece."""
        return np.repeat(np.arange(len(self)), self.vertex_counts())

    def footprints(self) -> np.ndarray:
        """Return the pieces' footprints as an array of shapely polygons."""
        if len(self) == 0:
            return np.zeros(0, dtype=object)
        rings = shapely.linearrings(self.vertex_xy_m, indices=self.owner())
        return shapely.polygons(rings)

    def bounds_xy_m(self) -> np.ndarray:
        """
        Return each piece's footprint bounding box.

        Returns
        -------
        (n, 4) float
            xmin, ymin, xmax, ymax [m].

        """
        starts = self.piece_start[:-1]
        x, y = self.vertex_xy_m[:, 0], self.vertex_xy_m[:, 1]
        if len(self) == 0:
            return np.zeros((0, 4))
        return np.column_stack([np.minimum.reduceat(x, starts), np.minimum.reduceat(y, starts),
                                np.maximum.reduceat(x, starts), np.maximum.reduceat(y, starts)])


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
    exact_prisms
        The exact model when it is known apart from the buildings (a map received as a
        message); None: made from the buildings (or the cuboids) when first used
        (:attr:`prisms`). Not kept by ``dataclasses.replace``, which makes them anew.

    """

    origin: GeodeticOrigin
    cuboids: CuboidSet
    source: str = ''
    buildings: tuple = ()
    stats: Optional[ImportStats] = None
    exact_prisms: dataclasses.InitVar[Optional[PrismSet]] = None

    def __post_init__(self, exact_prisms: Optional[PrismSet]) -> None:
        if exact_prisms is not None:
            if not isinstance(exact_prisms, PrismSet):
                raise InvalidInputError('exact_prisms must be a PrismSet')
            self.__dict__['prisms'] = exact_prisms

    @functools.cached_property
    def prisms(self) -> PrismSet:
        """
        Return the exact obstacle model: the buildings' footprints split into convex pieces.

        Without buildings (a map of cuboids only) the cuboids are the prisms. A building whose
        footprint cannot be split is represented by its cuboids (``PrismSet.fallbacks``).
        """
        if not self.buildings:
            return self.cuboids.prisms
        return PrismSet.from_buildings(self.buildings, self.cuboids)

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


#: What the exact models accept as obstacles: the prisms, or cuboids taken as prisms.
Obstacles = Union[PrismSet, CuboidSet]


def as_prisms(obstacles: Obstacles) -> PrismSet:
    """
    Return obstacles as prisms: a PrismSet as it is, a CuboidSet's cuboids as 4-vertex pieces.

    Raises
    ------
    InvalidInputError
        If ``obstacles`` is neither.

    """
    if isinstance(obstacles, PrismSet):
        return obstacles
    if isinstance(obstacles, CuboidSet):
        return obstacles.prisms
    raise InvalidInputError(
        f'obstacles must be a PrismSet or a CuboidSet, got {type(obstacles).__name__}')
