"""
Compile every numba kernel of the core once, so that its on-disk cache is filled.

``python -m uav_priority_planner.core.warm_up`` (run by ``scripts/setup.sh`` after each
build): the first process after a change then loads the kernels instead of compiling them
inside a planning time limit.
"""

import numpy as np

from .geometry.los import LosIndex
from .geometry.visibility import PlanarVisibility
from .obstacles import CuboidSet
from .optimize import fleet_kernels, kernels
from .segments_io import flag_rows


def main() -> int:
    """Compile the line-of-sight, transit-graph, optimizer, fleet and segment-file kernels."""
    box = CuboidSet(np.array([[0.0, 0.0]]), np.array([2.0]), np.array([2.0]), np.zeros(1),
                    np.zeros(1), np.array([5.0]))
    LosIndex(box).blocked(np.array([[-5.0, 0.0, 1.0]]), np.array([[5.0, 0.0, 1.0]]))
    graph = PlanarVisibility(box.corners_xy())
    ends = np.array([[-5.0, 0.0], [5.0, 0.0]])
    graph.distances(ends)
    graph.path(ends[0], ends[1])
    kernels.warm_up()
    fleet_kernels.warm_up()
    flag_rows(b'0,0,0,1,1,1', np.ones(1, dtype=bool))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
