"""Service on the way: the first point of a flight path from which a user is served."""

from typing import Optional

import numpy as np

from ..geometry.los import LosIndex
from ..service_area import GroundUser, valid_service_points

#: Path samples evaluated per batch while looking for the first valid one.
_BATCH = 512


def sample_path(path_m: np.ndarray, spacing_m: float) -> tuple:
    """
    Sample a polyline every ``spacing_m`` or closer, keeping every vertex.

    Parameters
    ----------
    path_m : (m, 3) float
        Polyline vertices [m].
    spacing_m
        Largest distance between consecutive samples [m].

    Returns
    -------
    tuple
        (samples (k, 3) [m], arc length of each sample from the path start (k,) [m]).

    """
    pts = [path_m[:1]]
    arc = [np.zeros(1)]
    s0 = 0.0
    for a, b in zip(path_m[:-1], path_m[1:]):
        length = float(np.linalg.norm(b - a))
        n = max(1, int(np.ceil(length / spacing_m)))
        f = np.arange(1, n + 1) / n
        pts.append(a + f[:, None] * (b - a))
        arc.append(s0 + f * length)
        s0 += length
    return np.vstack(pts), np.concatenate(arc)


def first_service_point(samples_m: np.ndarray, arc_m: np.ndarray, user: GroundUser,
                        d_max: float, los: LosIndex) -> Optional[tuple]:
    """
    Return (arc length [m], point (3,) [m]) of the first sample that serves ``user``, or None.

    Each sample is checked exactly with Algorithm 2 (distance and line of sight).

    Parameters
    ----------
    samples_m : (k, 3) float
        Path samples in flight order [m].
    arc_m : (k,) float
        Their arc lengths from the path start [m].
    user
        The user.
    d_max
        Its largest service distance [m].
    los
        Line-of-sight index of the map.

    """
    near = np.flatnonzero(np.linalg.norm(samples_m - user.position(), axis=1) <= d_max)
    for start in range(0, near.size, _BATCH):
        idx = near[start:start + _BATCH]
        ok = valid_service_points(samples_m[idx], user, d_max, los)
        if ok.any():
            i = int(idx[np.argmax(ok)])
            return float(arc_m[i]), samples_m[i].copy()
    return None
