"""
The benches' one timing helper: the median wall time of repeated calls.

Imported by name by the scripts beside it (``python bench/<script>.py`` puts this folder
first on the path).
"""

import statistics
import time
from typing import Callable


def median_time(fn: Callable, repeat: int) -> tuple:
    """
    Return (median wall time of ``repeat`` calls of ``fn`` [s], the last call's result).

    Parameters
    ----------
    fn
        Function of no argument.
    repeat
        Number of timed calls, >= 1.

    """
    times = []
    result = None
    for _ in range(repeat):
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), result
