"""
Service on the way: the first point of a flight path from which a user is served.

With the user's exact service region, the entry point is found by segment-polygon
intersection (:func:`core.regions.first_entry`), a centimetre inside, and confirmed with
Algorithm 2; without a region (or should the confirmation fail), the path is sampled.
"""

from typing import Optional

import numpy as np

from ..constants import STEP_INSIDE_M
from ..geometry.los import LosIndex
from ..regions import first_entry, ServiceRegion
from ..service_area import valid_service_points
from ..users import GroundUser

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


def first_service_on_path(path_m: np.ndarray, samples_m: np.ndarray, arc_m: np.ndarray,
                          user: GroundUser, d_max: float, los: LosIndex,
                          region: Optional[ServiceRegion] = None) -> Optional[tuple]:
    """
    Return (arc length [m], point (3,) [m]) where the path first serves ``user``, or None.

    Parameters
    ----------
    path_m : (m, 3) float
        Path vertices in flight order [m].
    samples_m, arc_m
        The path sampled by :func:`sample_path` (used without a region, or as a fallback).
    user
        The user.
    d_max
        Its largest service distance [m].
    los
        Line-of-sight index of the map.
    region
        The user's exact service region at the path's altitude, if known.

    """
    if region is not None:
        hit = first_entry(path_m, region, step_inside_m=STEP_INSIDE_M)
        if hit is None:
            return None
        arc, point = hit
        if valid_service_points(point[None, :], user, d_max, los)[0]:
            return float(arc), np.asarray(point, dtype=float)
        later = arc_m >= arc
        found = first_service_point(samples_m[later], arc_m[later], user, d_max, los)
        return found
    return first_service_point(samples_m, arc_m, user, d_max, los)
