"""
A deterministic synthetic downtown for benchmarks and tests: a "West Bay-like" tower grid.

Square blocks separated by streets, each holding a few oriented cuboids (podiums and towers,
some overlapping, as 3D city exports model a building with several boxes). With the defaults:
3150 cuboids over about 2 km x 2 km, heights up to 250 m.
"""

import math

import numpy as np

from .frames import GeodeticOrigin
from .obstacles import CuboidSet, ObstacleMap

#: The paper's West Bay, Doha (approximate centre), as the synthetic map's origin.
WEST_BAY_ORIGIN = GeodeticOrigin(25.3215, 51.5310, 0.0)


def synthetic_downtown(n_cuboids: int = 3150, extent_m: float = 2000.0, block_m: float = 80.0,
                       street_m: float = 20.0, max_height_m: float = 250.0,
                       seed: int = 0) -> ObstacleMap:
    """
    Return a synthetic downtown of exactly ``n_cuboids`` cuboids centred on the origin.

    Parameters
    ----------
    n_cuboids
        Number of cuboids.
    extent_m
        Side of the square area [m].
    block_m, street_m
        Block side and street width [m].
    max_height_m
        Tallest cuboid [m]; heights are log-normal, clipped to [4, max_height_m].
    seed
        Random seed (same seed, same map).

    """
    rng = np.random.default_rng(seed)
    pitch = block_m + street_m
    n_side = max(1, int(extent_m // pitch))
    corners = (np.arange(n_side) * pitch - n_side * pitch / 2.0 + street_m / 2.0)
    bx, by = np.meshgrid(corners, corners, indexing='ij')
    blocks = np.column_stack([bx.ravel(), by.ravel()])
    per_block = np.full(len(blocks), n_cuboids // len(blocks))
    per_block[rng.choice(len(blocks), n_cuboids - per_block.sum(), replace=False)] += 1
    block_of = np.repeat(np.arange(len(blocks)), per_block)
    n = block_of.size
    length = rng.uniform(10.0, 0.45 * block_m, n)
    width = rng.uniform(10.0, 0.45 * block_m, n)
    yaw = rng.normal(0.0, math.radians(8.0), n)
    # Keep each footprint inside its block: the half-diagonal bounds the rotated extent.
    half = np.hypot(length, width) / 2.0
    lo = blocks[block_of] + half[:, None]
    hi = blocks[block_of] + block_m - half[:, None]
    center = rng.uniform(lo, np.maximum(lo, hi))
    top = np.clip(rng.lognormal(math.log(35.0), 0.8, n), 4.0, max_height_m)
    top[np.argmax(top)] = max_height_m
    cuboids = CuboidSet(center, length, width, yaw, np.zeros(n), top,
                        tuple(f'synthetic/{i}' for i in range(n)))
    return ObstacleMap(WEST_BAY_ORIGIN, cuboids, f'synthetic_downtown(seed={seed})')
