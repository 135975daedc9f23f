"""
City-scale maps: a deterministic synthetic city of any size, and real extracts tiled (issue 15).

:func:`synthetic_city` lays out a street grid and fills its blocks with building footprints:

- the grid: block sides drawn uniformly from ``CityStyle.block_m`` along each axis
  separately (so blocks of one street row share a depth, as in a planned downtown), separated
  by streets of ``street_m``, every ``avenue_every``-th one an avenue of ``avenue_m``; the
  grid's extent grows with the number of buildings (about 1,000 buildings per km^2, streets
  and plazas included: 50,000 buildings over about 50 km^2);
- ``plaza_share`` of the blocks are left empty (plazas and parks);
- every other block is cut into lots: two rows back to back (one where the block is too
  shallow), each lot fronting a street, frontages uniform in ``lot_m``;
- ``n_buildings`` lots, drawn at random, hold one building each (the rest stay vacant); the
  building keeps a setback of 0.5-2.5 m from the lot's sides, 0.5-5 m from the street and at
  least 0.5 m from the lot's back, so no two footprints meet (the gap between neighbours is
  at least 1 m) and all lie inside their blocks;
- footprints are polygons like those of real extracts, in these shares: rectangles 70 %,
  L-shapes 14 %, T-shapes 6 %, U-shapes 5 % (a courtyard open on one side: concave, no
  hole), and rectangles turned 8-40 degrees from the street 5 % (a shape that does not fit
  its lot becomes a rectangle);
- heights: log-normal, median ``median_height_m`` (15 m) and log-standard deviation
  ``height_sigma`` (0.55), so 90 % of the buildings are below about 30 m and 99 % below
  about 54 m, clipped to [``min_height_m``, ``tower_min_m``) (3-100 m): a mid-rise downtown
  like the Helsinki extract (median 12 m, 90 % below 21 m, 99 % below 35 m) a little
  taller; plus ``tower_share`` (0.4 %, at least one) towers, heights log-uniform in
  [``tower_min_m``, ``tower_max_m``] (100-320 m; the Abu Dhabi extract's tallest is 381 m),
  standing on the larger lots near the centre (a lot's weight: its footprint area squared
  times exp(-(r / 0.15 L)^2), r its distance to the centre, L the side the grid is sized
  for).

Everything is drawn from one ``numpy.random.Generator`` seeded with ``seed`` and vectorized, so
the same arguments give the same map, bit for bit. The buildings then take the importers' path
(:class:`~uav_priority_planner.core.obstacles.Building`,
``CuboidSet.from_buildings`` for the cuboid cover, ``ObstacleMap.prisms`` for the exact convex
pieces), so a synthetic city has buildings, cuboids and prisms as a real map has.

:func:`tile_map` repeats a real extract's buildings on an nx x ny grid of offset copies, to
reach city size from the extracts we have.
"""

from collections import Counter
from dataclasses import dataclass, field
import math
from typing import Optional, Sequence, Tuple

import numpy as np
import shapely

from .errors import InvalidInputError
from .frames import GeodeticOrigin
from .obstacles import Building, CuboidSet, ImportStats, ObstacleMap, PrismSet
from .synthetic import WEST_BAY_ORIGIN
from .validate import integer, real

#: Buildings per km^2 the grid is first sized for (gross: streets, plazas and vacant lots
#: included); the grid grows if its lots are too few.
DENSITY_PER_KM2 = 730.0
#: Most buildings of one synthetic city, and of one tiled map.
MAX_BUILDINGS = 2_000_000
#: Footprint shapes and their shares.
SHAPE_SHARES = (('rectangle', 0.70), ('L', 0.14), ('T', 0.06), ('U', 0.05),
                ('rotated', 0.05))
#: Setbacks of a building from its lot: sides, street (front), back (least) [m].
SIDE_SETBACK_M = (0.5, 2.5)
FRONT_SETBACK_M = (0.5, 5.0)
BACK_SETBACK_M = 0.5
#: Depth of a building from its front [m] (less where the lot is shallower).
BUILDING_DEPTH_M = (10.0, 40.0)
#: Grid extents tried before giving up (each about 5 % larger than the lots needed).
_MAX_ATTEMPTS = 20


def _range(value, name: str, lo: float, hi: float) -> Tuple[float, float]:
    """Return a (low, high) pair of reals with lo <= low <= high <= hi."""
    try:
        a, b = value
    except (TypeError, ValueError):
        raise InvalidInputError(f'{name} must be a (low, high) pair of numbers [m], '
                                f'got {value!r}') from None
    a = real(a, f'{name} low', lo=lo, hi=hi, unit='m')
    b = real(b, f'{name} high', lo=lo, hi=hi, unit='m')
    if b < a:
        raise InvalidInputError(f'{name} must have low <= high, got {value!r}')
    return a, b


@dataclass(frozen=True)
class CityStyle:
    """
    How a synthetic city looks: its grid, lots, plazas and heights (see the module's notes).

    Parameters
    ----------
    block_m
        (low, high) side of a block [m], 20 <= low <= high <= 2000.
    street_m, avenue_m
        Width of a street and of an avenue [m], > 0 and <= 200.
    avenue_every
        Every how many streets one is an avenue, >= 1 (1: all are avenues).
    lot_m
        (low, high) frontage of a lot [m], 8 <= low <= high, low <= block_m low.
    plaza_share
        Share of the blocks left empty (plazas, parks) [-], in [0, 0.9].
    median_height_m
        Median height of the buildings that are not towers [m], in [min_height_m,
        tower_min_m].
    height_sigma
        Standard deviation of the log of those heights [-], in [0, 3].
    min_height_m
        Lowest building [m], in [1, 100].
    tower_min_m, tower_max_m
        Towers' heights, log-uniform in [tower_min_m, tower_max_m] [m]; also the (open) top
        of the other buildings' heights; tower_min_m > min_height_m and tower_max_m <= 1000.
    tower_share
        Share of the buildings that are towers [-], in [0, 0.5]; > 0 makes at least one.

    """

    block_m: Tuple[float, float] = (50.0, 130.0)
    street_m: float = 12.0
    avenue_m: float = 25.0
    avenue_every: int = 5
    lot_m: Tuple[float, float] = (12.0, 32.0)
    plaza_share: float = 0.05
    median_height_m: float = 15.0
    height_sigma: float = 0.55
    min_height_m: float = 3.0
    tower_min_m: float = 100.0
    tower_max_m: float = 320.0
    tower_share: float = 0.004

    def __post_init__(self) -> None:
        block = _range(self.block_m, 'city block_m', 20.0, 2000.0)
        lot = _range(self.lot_m, 'city lot_m', 8.0, 2000.0)
        if lot[0] > block[0]:
            raise InvalidInputError(f'city lot_m low ({lot[0]:g} m) must be <= block_m low '
                                    f'({block[0]:g} m)')
        values = {'block_m': block, 'lot_m': lot}
        for name in ('street_m', 'avenue_m'):
            values[name] = real(getattr(self, name), f'city {name}', lo=0.0, hi=200.0,
                                lo_open=True, unit='m')
        values['avenue_every'] = integer(self.avenue_every, 'city avenue_every', lo=1)
        values['plaza_share'] = real(self.plaza_share, 'city plaza_share', lo=0.0, hi=0.9)
        values['min_height_m'] = real(self.min_height_m, 'city min_height_m', lo=1.0,
                                      hi=100.0, unit='m')
        values['tower_min_m'] = real(self.tower_min_m, 'city tower_min_m',
                                     lo=values['min_height_m'], lo_open=True, hi=1000.0,
                                     unit='m')
        values['tower_max_m'] = real(self.tower_max_m, 'city tower_max_m',
                                     lo=values['tower_min_m'], hi=1000.0, unit='m')
        values['median_height_m'] = real(self.median_height_m, 'city median_height_m',
                                         lo=values['min_height_m'],
                                         hi=values['tower_min_m'], unit='m')
        values['height_sigma'] = real(self.height_sigma, 'city height_sigma', lo=0.0, hi=3.0)
        values['tower_share'] = real(self.tower_share, 'city tower_share', lo=0.0, hi=0.5)
        for name, value in values.items():
            object.__setattr__(self, name, value)


@dataclass(frozen=True)
class CityLayout:
    """
    A synthetic city before its cover: the buildings and the grid they stand on.

    Parameters
    ----------
    buildings
        The buildings (ids ``city/0`` ...), block by block.
    extent_xy_m
        (xmin, ymin, xmax, ymax) of the street grid, outer streets included [m].
    blocks_xy_m : (k, 4) float
        Blocks cut into lots: xmin, ymin, xmax, ymax [m].
    plazas_xy_m : (p, 4) float
        Blocks left empty, as ``blocks_xy_m`` [m].
    lots
        Number of lots (built and vacant).
    towers
        Number of towers (heights from the tower range).
    shapes
        Shape name -> number of footprints of that shape.

    """

    buildings: tuple
    extent_xy_m: tuple
    blocks_xy_m: np.ndarray
    plazas_xy_m: np.ndarray
    lots: int
    towers: int
    shapes: dict = field(default_factory=dict)

    @property
    def area_km2(self) -> float:
        """Return the area of the street grid [km^2]."""
        xmin, ymin, xmax, ymax = self.extent_xy_m
        return (xmax - xmin) * (ymax - ymin) / 1e6

    @property
    def density_per_km2(self) -> float:
        """Return buildings per km^2 of the grid [1/km^2]."""
        return len(self.buildings) / self.area_km2


def _axis(rng: np.random.Generator, side_m: float, style: CityStyle) -> tuple:
    """Return ((lo, hi) of each block along one axis (k, 2), half the grid's length) [m]."""
    lo, hi = style.block_m
    k = int(side_m // lo) + 2
    width = rng.uniform(lo, hi, k)
    street = np.where(np.arange(k + 1) % style.avenue_every == 0, style.avenue_m,
                      style.street_m)
    start = np.cumsum(street[:k]) + np.cumsum(width) - width
    end = start + width
    keep = max(1, int(np.searchsorted(end, side_m, side='right')))
    edges = np.column_stack([start[:keep], end[:keep]])
    half = (end[keep - 1] + street[keep]) / 2.0
    return edges - half, half


def _lots(rng: np.random.Generator, blocks: np.ndarray, style: CityStyle) -> tuple:
    """
    Cut blocks into lots, each fronting a street.

    Returns
    -------
    tuple
        (origin (m, 2), frontage axis (m, 2), depth axis (m, 2), frontage (m,), depth (m,)):
        a lot spans origin + a * axis_a + b * axis_b for a in [0, frontage], b in [0, depth]
        (b = 0 on the street) [m].

    """
    lot_lo, lot_hi = style.lot_m
    out = ([], [], [], [], [])
    for x0, y0, x1, y1 in blocks:
        along_x = (x1 - x0) >= (y1 - y0)
        long_side, short_side = (x1 - x0, y1 - y0) if along_x else (y1 - y0, x1 - x0)
        rows = 2 if short_side >= 2.0 * BUILDING_DEPTH_M[0] + 2.0 * FRONT_SETBACK_M[1] else 1
        depth = short_side / rows
        draws = rng.uniform(lot_lo, lot_hi, int(long_side // lot_lo) + 1)
        cuts = np.cumsum(draws)
        cuts = cuts[cuts <= long_side - lot_lo]
        edges = np.concatenate([[0.0], cuts, [long_side]])
        a0, width = edges[:-1], np.diff(edges)
        m = a0.size
        for row in range(rows):
            if along_x:
                axis_a, axis_b = (1.0, 0.0), (0.0, 1.0) if row == 0 else (0.0, -1.0)
                origin = np.column_stack([x0 + a0, np.full(m, y0 if row == 0 else y1)])
            else:
                axis_a, axis_b = (0.0, 1.0), (1.0, 0.0) if row == 0 else (-1.0, 0.0)
                origin = np.column_stack([np.full(m, x0 if row == 0 else x1), y0 + a0])
            out[0].append(origin)
            out[1].append(np.broadcast_to(axis_a, (m, 2)))
            out[2].append(np.broadcast_to(axis_b, (m, 2)))
            out[3].append(width)
            out[4].append(np.full(m, depth))
    if not out[0]:
        return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), np.zeros(0)
    return tuple(np.concatenate(part) for part in out)


def _grid(rng: np.random.Generator, side_m: float, style: CityStyle) -> tuple:
    """Return (extent, blocks with lots (k, 4), plazas (p, 4), lots) of a grid of one side."""
    (xs, half_x), (ys, half_y) = _axis(rng, side_m, style), _axis(rng, side_m, style)
    ix, iy = np.meshgrid(np.arange(len(xs)), np.arange(len(ys)), indexing='ij')
    blocks = np.column_stack([xs[ix.ravel(), 0], ys[iy.ravel(), 0], xs[ix.ravel(), 1],
                              ys[iy.ravel(), 1]])
    plaza = rng.random(len(blocks)) < style.plaza_share
    if plaza.all():
        plaza[0] = False
    extent = (-half_x, -half_y, half_x, half_y)
    built = blocks[~plaza]
    return extent, built, blocks[plaza], _lots(rng, built, style)


def _local_shapes(rng: np.random.Generator, kind: np.ndarray, w: np.ndarray,
                  d: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return every footprint's vertices in its lot's frame, and the vertex counts.

    A footprint of frontage w and depth d has its vertices in [0, w] x [0, d] (b = 0 on the
    street side), counter-clockwise in that frame.
    """
    counts = np.array([4, 6, 8, 8, 4])[kind]
    start = np.concatenate([[0], np.cumsum(counts)])
    xy = np.zeros((int(start[-1]), 2))
    for k in range(len(SHAPE_SHARES)):
        idx = np.flatnonzero(kind == k)
        if idx.size == 0:
            continue
        ww, dd = w[idx], d[idx]
        zero = np.zeros(idx.size)
        if k == 0:  # rectangle
            pts = [(zero, zero), (ww, zero), (ww, dd), (zero, dd)]
        elif k == 1:  # L: a back corner cut away
            cw = ww * rng.uniform(0.35, 0.65, idx.size)
            cd = dd * rng.uniform(0.35, 0.65, idx.size)
            pts = [(zero, zero), (ww, zero), (ww, dd - cd), (ww - cw, dd - cd), (ww - cw, dd),
                   (zero, dd)]
        elif k == 2:  # T: a bar on the street, a stem behind
            bar = dd * rng.uniform(0.35, 0.55, idx.size)
            stem = ww * rng.uniform(0.35, 0.6, idx.size)
            s0 = (ww - stem) * rng.uniform(0.2, 0.8, idx.size)
            pts = [(zero, zero), (ww, zero), (ww, bar), (s0 + stem, bar), (s0 + stem, dd),
                   (s0, dd), (s0, bar), (zero, bar)]
        elif k == 3:  # U: a courtyard open at the back
            notch = ww * rng.uniform(0.3, 0.5, idx.size)
            nd = dd * rng.uniform(0.35, 0.6, idx.size)
            a1 = (ww - notch) / 2.0
            a2 = a1 + notch
            pts = [(zero, zero), (ww, zero), (ww, dd), (a2, dd), (a2, dd - nd), (a1, dd - nd),
                   (a1, dd), (zero, dd)]
        else:  # a rectangle turned from the street, shrunk to fit
            theta = np.radians(rng.uniform(8.0, 40.0, idx.size)) * rng.choice([-1.0, 1.0],
                                                                              idx.size)
            c, s = np.cos(theta), np.sin(theta)
            la = ww * rng.uniform(0.6, 0.9, idx.size)
            lb = dd * rng.uniform(0.6, 0.9, idx.size)
            ac, as_ = np.abs(c), np.abs(s)
            scale = np.minimum(1.0, np.minimum(ww / (la * ac + lb * as_),
                                               dd / (la * as_ + lb * ac)))
            la, lb = la * scale / 2.0, lb * scale / 2.0
            pts = []
            for sa, sb in ((-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)):
                pts.append((ww / 2.0 + sa * la * c - sb * lb * s,
                            dd / 2.0 + sa * la * s + sb * lb * c))
        rows = start[idx][:, None] + np.arange(len(pts))
        xy[rows, 0] = np.column_stack([p[0] for p in pts])
        xy[rows, 1] = np.column_stack([p[1] for p in pts])
    return xy, counts


def _heights(rng: np.random.Generator, areas: np.ndarray, centres: np.ndarray, side_m: float,
             style: CityStyle) -> Tuple[np.ndarray, np.ndarray]:
    """Return (tops [m], indices of the towers)."""
    n = areas.size
    # Heights to 0.1 m, the buildings that are not towers strictly below tower_min_m.
    low = np.round(rng.lognormal(math.log(style.median_height_m), style.height_sigma, n), 1)
    top = np.clip(low, style.min_height_m, np.nextafter(style.tower_min_m, 0.0))
    n_towers = 0 if style.tower_share == 0.0 else max(1, int(round(style.tower_share * n)))
    r2 = np.sum(centres ** 2, axis=1) / (0.15 * side_m) ** 2
    weight = areas ** 2 * np.exp(-r2)
    if np.count_nonzero(weight) < n_towers:  # far out: the centre's weight underflowed
        weight = areas ** 2
    towers = np.sort(rng.choice(n, n_towers, replace=False, p=weight / weight.sum()))
    tall = np.round(np.exp(rng.uniform(math.log(style.tower_min_m),
                                       math.log(style.tower_max_m), n_towers)), 1)
    top[towers] = np.clip(tall, style.tower_min_m, style.tower_max_m)
    return top, towers


def city_layout(n_buildings: int, seed: int = 0, style: Optional[CityStyle] = None
                ) -> CityLayout:
    """
    Lay out a synthetic city of exactly ``n_buildings`` buildings (no cover yet).

    Parameters
    ----------
    n_buildings
        Number of buildings, in [1, MAX_BUILDINGS].
    seed
        Random seed, >= 0 (same seed and style, same city, bit for bit).
    style
        Grid, lots, plazas and heights; None: ``CityStyle()``.

    Returns
    -------
    CityLayout
        The buildings (base 0 m, heights with source ``height``) and the grid.

    Raises
    ------
    InvalidInputError
        If an argument is out of range.

    """
    n = integer(n_buildings, 'n_buildings', lo=1, hi=MAX_BUILDINGS)
    seed = integer(seed, 'seed', lo=0)
    style = CityStyle() if style is None else style
    if not isinstance(style, CityStyle):
        raise InvalidInputError(f'style must be a CityStyle, got {type(style).__name__}')
    side = 1000.0 * math.sqrt(n / DENSITY_PER_KM2)
    for attempt in range(_MAX_ATTEMPTS):
        rng = np.random.default_rng([seed, attempt])
        extent, blocks, plazas, lots = _grid(rng, side, style)
        if lots[3].size >= n:
            break
        side *= 1.05 * math.sqrt(n / max(lots[3].size, 1))
    else:  # pragma: no cover - the grid grows by more than its shortfall each time
        raise InvalidInputError(f'city: no grid of {n} lots found')
    origin, axis_a, axis_b, frontage, depth = lots
    chosen = np.sort(rng.choice(frontage.size, n, replace=False))
    origin, axis_a, axis_b = origin[chosen], axis_a[chosen], axis_b[chosen]
    frontage, depth = frontage[chosen], depth[chosen]
    left = rng.uniform(*SIDE_SETBACK_M, n)
    right = rng.uniform(*SIDE_SETBACK_M, n)
    front = rng.uniform(*FRONT_SETBACK_M, n)
    w = frontage - left - right
    d = np.minimum(depth - front - BACK_SETBACK_M, rng.uniform(*BUILDING_DEPTH_M, n))
    shares = np.array([share for _, share in SHAPE_SHARES])
    kind = rng.choice(len(SHAPE_SHARES), n, p=shares / shares.sum())
    # Shapes that would be too thin in their lot stay rectangles.
    small = ((kind == 1) & ((w < 12.0) | (d < 12.0))) | (
        np.isin(kind, (2, 3)) & ((w < 16.0) | (d < 14.0)))
    kind[small] = 0
    local, counts = _local_shapes(rng, kind, w, d)
    owner = np.repeat(np.arange(n), counts)
    a = local[:, 0] + left[owner]
    b = local[:, 1] + front[owner]
    xy = origin[owner] + a[:, None] * axis_a[owner] + b[:, None] * axis_b[owner]
    polygons = shapely.orient_polygons(shapely.polygons(shapely.linearrings(xy, indices=owner)))
    areas = shapely.area(polygons)
    centres = np.column_stack([np.bincount(owner, xy[:, 0]), np.bincount(owner, xy[:, 1])]) \
        / counts[:, None]
    top, towers = _heights(rng, areas, centres, side, style)
    buildings = tuple(Building(f'city/{i}', polygons[i], 0.0, float(top[i]), 'height')
                      for i in range(n))
    shapes = {name: int(np.sum(kind == k)) for k, (name, _) in enumerate(SHAPE_SHARES)}
    return CityLayout(buildings, tuple(float(v) for v in extent), blocks, plazas,
                      int(lots[3].size), int(towers.size), shapes)


def buildings_map(buildings: Sequence[Building], origin: GeodeticOrigin, source: str,
                  cover_tolerance: float = 0.15,
                  max_cuboids_per_building: int = 8) -> ObstacleMap:
    """
    Return the map of buildings as an importer makes it: the cuboid cover, the buildings.

    Parameters
    ----------
    buildings
        The buildings (unique ids), map frame [m].
    origin
        Geodetic origin of the map frame.
    source
        Name of the map.
    cover_tolerance, max_cuboids_per_building
        As ``BuildingsConfig`` (``CuboidSet.from_buildings``).

    Returns
    -------
    ObstacleMap
        With ``stats`` counting the buildings by height source and the cuboids; its exact
        prisms are made from the buildings when first used (``ObstacleMap.prisms``).

    """
    buildings = tuple(buildings)
    cuboids = CuboidSet.from_buildings(buildings, cover_tolerance, max_cuboids_per_building)
    counts = Counter(b.height_source for b in buildings)
    stats = ImportStats(buildings=len(buildings), height_from_tag=counts['height'],
                        height_from_levels=counts['levels'], height_defaulted=counts['default'],
                        height_from_geometry=counts['geometry'], cuboids=len(cuboids))
    return ObstacleMap(origin, cuboids, source, buildings, stats)


def synthetic_city(n_buildings: int, seed: int = 0, style: Optional[CityStyle] = None,
                   origin: GeodeticOrigin = WEST_BAY_ORIGIN, cover_tolerance: float = 0.15,
                   max_cuboids_per_building: int = 8) -> ObstacleMap:
    """
    Return a synthetic city of exactly ``n_buildings`` buildings centred on the origin.

    The layout is :func:`city_layout`'s (see the module's notes for the grid, the shapes and
    the heights); the cover and the prisms are made as an importer makes them.

    Parameters
    ----------
    n_buildings
        Number of buildings, in [1, MAX_BUILDINGS].
    seed
        Random seed, >= 0 (same arguments, same map, bit for bit).
    style
        Grid, lots, plazas and heights; None: ``CityStyle()``.
    origin
        Geodetic origin of the map frame (default: the synthetic downtown's, West Bay).
    cover_tolerance, max_cuboids_per_building
        Cuboid cover, as ``BuildingsConfig``.

    Returns
    -------
    ObstacleMap
        Source ``synthetic_city(n_buildings=..., seed=...)``.

    Raises
    ------
    InvalidInputError
        If an argument is out of range.

    """
    layout = city_layout(n_buildings, seed, style)
    return buildings_map(layout.buildings, origin,
                         f'synthetic_city(n_buildings={n_buildings}, seed={seed})',
                         cover_tolerance, max_cuboids_per_building)


def _tile_offsets(bounds: Sequence[float], nx: int, ny: int, gap_m: float) -> np.ndarray:
    """Return the (nx * ny, 2) offsets of the copies, row by row, centred on the original."""
    xmin, ymin, xmax, ymax = bounds
    px, py = (xmax - xmin) + gap_m, (ymax - ymin) + gap_m
    jj, ii = np.meshgrid(np.arange(ny), np.arange(nx), indexing='ij')
    return np.column_stack([(ii.ravel() - (nx - 1) / 2.0) * px,
                            (jj.ravel() - (ny - 1) / 2.0) * py])


def _tile_args(nx, ny, gap_m, count: int) -> Tuple[int, int, float]:
    nx = integer(nx, 'tile nx', lo=1)
    ny = integer(ny, 'tile ny', lo=1)
    gap_m = real(gap_m, 'tile gap_m', lo=0.0, unit='m')
    if nx * ny * count > MAX_BUILDINGS:
        raise InvalidInputError(f'tiles: {nx} x {ny} copies of {count} obstacles exceed '
                                f'{MAX_BUILDINGS:,}')
    return nx, ny, gap_m


def tile_buildings(buildings: Sequence[Building], nx: int, ny: int,
                   gap_m: float = 50.0) -> tuple:
    """
    Repeat buildings on an nx x ny grid of copies (no cover).

    The copies are the buildings' bounding box apart plus ``gap_m``, row by row (copy
    (i, j) is the i-th along x of the j-th row), and centred on the original: with nx and ny
    odd the middle copy is the original itself, bit for bit. Copy (i, j) of building ``id``
    is ``id@i,j``.

    Parameters
    ----------
    buildings
        The buildings, map frame [m], at least one.
    nx, ny
        Copies along x and y, >= 1.
    gap_m
        Space between neighbouring copies' bounding boxes [m], >= 0.

    Returns
    -------
    tuple of Building
        nx * ny * len(buildings) buildings, copy by copy.

    Raises
    ------
    InvalidInputError
        If there is no building or an argument is out of range.

    """
    buildings = tuple(buildings)
    if not buildings:
        raise InvalidInputError('tile_buildings needs at least one building')
    nx, ny, gap_m = _tile_args(nx, ny, gap_m, len(buildings))
    geoms = np.array([b.footprint for b in buildings], dtype=object)
    offsets = _tile_offsets(shapely.total_bounds(geoms), nx, ny, gap_m)
    out = []
    for k, (ox, oy) in enumerate(offsets):
        i, j = k % nx, k // nx
        moved = geoms if ox == 0.0 and oy == 0.0 else shapely.transform(
            geoms, lambda xy, o=np.array([ox, oy]): xy + o)
        out.extend(Building(f'{b.building_id}@{i},{j}', g, b.base_m, b.top_m, b.height_source)
                   for b, g in zip(buildings, moved))
    return tuple(out)


def tile_map(obstacle_map: ObstacleMap, nx: int, ny: int, gap_m: float = 50.0,
             cover_tolerance: float = 0.15, max_cuboids_per_building: int = 8) -> ObstacleMap:
    """
    Repeat a map on an nx x ny grid of offset copies: a real extract at city size.

    A map with buildings has them copied (:func:`tile_buildings`) and covered anew as an
    importer would (:func:`buildings_map`); a map of cuboids only has its cuboids (and its
    exact prisms, if given apart) copied. Same origin; source ``<source> tiled nx x ny``.

    Parameters
    ----------
    obstacle_map
        The map, with at least one obstacle.
    nx, ny
        Copies along x and y, >= 1.
    gap_m
        Space between neighbouring copies' bounding boxes [m], >= 0.
    cover_tolerance, max_cuboids_per_building
        Cuboid cover of the copied buildings, as ``BuildingsConfig``.

    Returns
    -------
    ObstacleMap
        nx * ny times the obstacles, ids ``id@i,j``.

    Raises
    ------
    InvalidInputError
        If the map is not an ObstacleMap or is empty, or an argument is out of range.

    """
    if not isinstance(obstacle_map, ObstacleMap):
        raise InvalidInputError(
            f'tile_map needs an ObstacleMap, got {type(obstacle_map).__name__}')
    source = f'{obstacle_map.source} tiled {nx} x {ny}'
    if obstacle_map.buildings:
        tiled = tile_buildings(obstacle_map.buildings, nx, ny, gap_m)
        return buildings_map(tiled, obstacle_map.origin, source, cover_tolerance,
                             max_cuboids_per_building)
    cuboids = obstacle_map.cuboids
    if len(cuboids) == 0:
        raise InvalidInputError(f'tile_map: map {obstacle_map.source!r} has no obstacle')
    nx, ny, gap_m = _tile_args(nx, ny, gap_m, len(cuboids))
    offsets = _tile_offsets(obstacle_map.bounds_xy_m(), nx, ny, gap_m)
    k = len(offsets)
    names = [f'@{t % nx},{t // nx}' for t in range(k)]
    ids = tuple(f'{bid}{name}' for name in names for bid in cuboids.building_ids)
    tiled = CuboidSet(
        (cuboids.center_xy_m[None] + offsets[:, None]).reshape(-1, 2),
        np.tile(cuboids.length_m, k), np.tile(cuboids.width_m, k),
        np.tile(cuboids.yaw_rad, k), np.tile(cuboids.base_m, k), np.tile(cuboids.top_m, k), ids)
    exact = None
    if 'prisms' in obstacle_map.__dict__:
        p = obstacle_map.prisms
        v = p.vertex_xy_m.shape[0]
        exact = PrismSet(
            (p.vertex_xy_m[None] + offsets[:, None]).reshape(-1, 2),
            np.concatenate([[0], (p.piece_start[1:][None] + v * np.arange(k)[:, None]).ravel()]),
            np.tile(p.base_m, k), np.tile(p.top_m, k),
            tuple(f'{bid}{name}' for name in names for bid in p.building_ids),
            p.fallbacks * k)
    return ObstacleMap(obstacle_map.origin, tiled, source, exact_prisms=exact)


__all__ = ['CityLayout', 'CityStyle', 'buildings_map', 'city_layout', 'synthetic_city',
           'tile_buildings', 'tile_map']
