"""
What flying between two points costs: the one travel model every optimizer asks.

No optimizer measures a leg itself. Each gets its legs from the problem's travel model
(:attr:`problem.Problem.travel`): as a matrix between service points, the point above the
station and grid nodes (:meth:`StraightLineTravel.matrix_m`, :meth:`StraightLineTravel.times_s`),
or leg by leg for many pairs at once (:meth:`StraightLineTravel.leg_m`, the GA's
population). The compiled kernels receive these matrices.

Today's model, :class:`StraightLineTravel`, flies every leg in a straight line at one
altitude and constant speed (the flight plane is above every building). A model that flies
around obstacles provides the same three methods and ``straight_line = False``: the default
optimizer then refines service points over the grid nodes with this model's legs instead
of its closed-form straight-line refinement (:func:`kernels.refine_points`).
"""

import numpy as np

from ..validate import finite_array, real


class StraightLineTravel:
    """
    Straight legs at constant speed.

    Parameters
    ----------
    speed_mps
        Flight speed [m/s], finite and > 0.

    Raises
    ------
    InvalidInputError
        If the speed is not a finite number > 0.

    """

    #: Legs are straight lines (the default optimizer's closed-form refinement holds).
    straight_line = True

    def __init__(self, speed_mps: float) -> None:
        self.speed_mps = real(speed_mps, 'speed_mps', lo=0.0, lo_open=True, unit='m/s')

    def leg_m(self, a_m: np.ndarray, b_m: np.ndarray) -> np.ndarray:
        """
        Return the length of each leg a[...] -> b[...] [m] (numpy broadcasting).

        Parameters
        ----------
        a_m, b_m : (..., 3) float
            Leg ends [m].

        Returns
        -------
        (...) float
            Leg lengths [m].

        """
        return np.linalg.norm(np.asarray(b_m, dtype=float) - np.asarray(a_m, dtype=float),
                              axis=-1)

    def matrix_m(self, a_m: np.ndarray, b_m: np.ndarray = None) -> np.ndarray:
        """
        Return the (len(a), len(b)) lengths of every leg a[i] -> b[j] [m] (b default: a).

        Parameters
        ----------
        a_m : (n, 3) float
            Start points [m].
        b_m : (m, 3) float, optional
            End points [m]; default ``a_m``.

        """
        a = np.asarray(a_m, dtype=float).reshape(-1, 3)
        b = a if b_m is None else np.asarray(b_m, dtype=float).reshape(-1, 3)
        return self.leg_m(a[:, None, :], b[None, :, :])

    def times_s(self, depot_m, points_m, dwell_s=None) -> np.ndarray:
        """
        Return the (n + 1, n + 1) travel times between a depot and points; index 0 is the depot.

        With dwell times, row k + 1 (leaving point k) includes point k's dwell: the time from
        arriving at k to arriving at the next point (or back at the depot). Every model that
        takes this matrix (the dynamic programmes, both MILPs) then counts the hovering
        exactly: a point's time is still its arrival time, and the last dwell is on the way
        back.

        Parameters
        ----------
        depot_m : (3,) float
            Depot position [m].
        points_m : (n, 3) float
            Points [m].
        dwell_s : (n,) float, optional
            Hover time at each point [s], finite and >= 0 (default none).

        Raises
        ------
        InvalidInputError
            If ``dwell_s`` does not hold n finite numbers >= 0.

        """
        pts = np.vstack([np.asarray(depot_m, dtype=float).reshape(1, 3),
                         np.asarray(points_m, dtype=float).reshape(-1, 3)])
        times = self.matrix_m(pts) / self.speed_mps
        if dwell_s is not None:
            dwell = finite_array(np.asarray(dwell_s, dtype=float).reshape(-1), 'dwell_s',
                                 (len(pts) - 1,), unit='s', lo=0.0)
            times[1:, :] += dwell[:, None]
        return times
