"""Seeded scenarios: users on open ground among the buildings, a station on a roof."""

from typing import List

import numpy as np
import shapely
import yaml

from .frames import GeodeticOrigin
from .obstacles import ObstacleMap
from .users import GroundUser

#: Users keep at least this distance from every obstacle footprint [m].
CLEARANCE_M = 3.0


def random_users(obstacle_map: ObstacleMap, n_users: int, seed: int,
                 margin_m: float = 50.0) -> List[GroundUser]:
    """
    Place ``n_users`` users uniformly on open ground (outside every footprint) of the map.

    Priorities are uniform in (0, 1]. Deterministic for a seed.

    Parameters
    ----------
    obstacle_map
        The map.
    n_users
        Number of users.
    seed
        Random seed.
    margin_m
        Keep users this far inside the map's bounding box [m].

    """
    rng = np.random.default_rng(seed)
    xmin, ymin, xmax, ymax = obstacle_map.bounds_xy_m()
    blocked = shapely.union_all(obstacle_map.cuboids.footprints()).buffer(CLEARANCE_M)
    shapely.prepare(blocked)
    users: List[GroundUser] = []
    while len(users) < n_users:
        x, y = rng.uniform([xmin + margin_m, ymin + margin_m], [xmax - margin_m, ymax - margin_m])
        if shapely.contains_xy(blocked, x, y):
            continue
        w = 1.0 - rng.random()
        users.append(GroundUser(f'u{len(users) + 1:02d}', float(x), float(y), 0.0, float(w)))
    return users


def roof_station_xy(obstacle_map: ObstacleMap) -> tuple:
    """Return (x, y) [m]: the centre of the obstacle nearest to the map origin."""
    c = obstacle_map.cuboids.center_xy_m
    i = int(np.argmin(np.hypot(c[:, 0], c[:, 1])))
    return float(c[i, 0]), float(c[i, 1])


def write_scenario_config(path, origin: GeodeticOrigin, station_xy_m: tuple, seed: int) -> None:
    """Write the YAML config of a scenario: the frame's origin, the station and the seed."""
    with open(path, 'w', encoding='utf-8') as out:
        out.write(f'# uav-planner scenario (seed {seed}): load with --config\n')
        yaml.safe_dump({'origin': origin.to_dict(),
                        'station': {'x_m': round(float(station_xy_m[0]), 3),
                                    'y_m': round(float(station_xy_m[1]), 3)},
                        'planner': {'seed': int(seed)}}, out, sort_keys=False)
