"""The paper tests' shared fixture: a small downtown map file, written once per test module."""

import pytest

from uav_priority_planner.core.maps import write_cuboid_json
from uav_priority_planner.core.synthetic import synthetic_downtown


@pytest.fixture(scope='module')
def small_map(tmp_path_factory):
    """Return a small downtown written as cuboid JSON: the map of a user's ``--map F``."""
    path = tmp_path_factory.mktemp('map') / 'small.cuboids.json'
    write_cuboid_json(synthetic_downtown(n_cuboids=120, extent_m=700.0, max_height_m=60.0,
                                         seed=3), path)
    return str(path)
