"""
The paper's Algorithm 1, literally: LoS against axis-aligned cuboids by their four side faces.

Kept as a reference implementation to check the exact test against. Each cuboid is given by
its four upper vertices (the paper's r'_n1..r'_n4) and stands on z = 0. Only side faces are
tested, as in the paper, so it agrees with the exact test when neither endpoint is inside
or on top of a cuboid (the UAV flies above every roof and users stand outside).
"""

import numpy as np


def paper_algorithm1_los(uav_m, user_m, upper_vertices_m) -> bool:
    """
    Return True when the UAV-user segment crosses no side face (the paper's "In LoS").

    Parameters
    ----------
    uav_m : (3,) float
        UAV service point (x_u, y_u, z_u) [m].
    user_m : (3,) float
        User position (x_i, y_i, z_i) [m].
    upper_vertices_m : (N_b, 4, 3) float
        The four upper vertices of each axis-aligned cuboid [m].

    """
    xu, yu, zu = (float(v) for v in uav_m)
    xi, yi, zi = (float(v) for v in user_m)
    for cub in np.asarray(upper_vertices_m, dtype=float):
        x_lo, x_hi = cub[:, 0].min(), cub[:, 0].max()
        y_lo, y_hi = cub[:, 1].min(), cub[:, 1].max()
        z_top = cub[0, 2]
        # Faces in the x-z plane (constant y): eqs. (b_y), (x_b), (z_b).
        for y_face in (y_lo, y_hi):
            if yi != yu:
                b = (y_face - yu) / (yi - yu)
                if 0.0 <= b <= 1.0:
                    x = (1 - b) * xu + b * xi
                    z = (1 - b) * zu + b * zi
                    if x_lo <= x <= x_hi and 0.0 <= z <= z_top:
                        return False
        # Faces in the y-z plane (constant x): eqs. (b_x), (y_b), (z_b_2).
        for x_face in (x_lo, x_hi):
            if xi != xu:
                b = (x_face - xu) / (xi - xu)
                if 0.0 <= b <= 1.0:
                    y = (1 - b) * yu + b * yi
                    z = (1 - b) * zu + b * zi
                    if y_lo <= y <= y_hi and 0.0 <= z <= z_top:
                        return False
    return True
