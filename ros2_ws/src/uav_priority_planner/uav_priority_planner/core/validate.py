"""
Checks of values where data enters the program: one wording, the name and unit in every message.

Each function returns the value as it is used from then on (a float, an int, an array) or
raises ``error`` (default :class:`InvalidInputError`) naming what was wrong. Booleans are
never numbers here, although Python counts ``True`` as 1; numpy scalars are numbers.
"""

import math
from numbers import Integral, Real
from typing import Optional, Sequence, Type

import numpy as np

from .errors import InvalidInputError


def _bounds_text(lo, hi, lo_open: bool, hi_open: bool, unit: str) -> str:
    """Return ' > 0 s', ' in [0, 1]', '' ... for a message."""
    u = f' {unit}' if unit else ''
    if lo is not None and hi is not None:
        return f' in {"(" if lo_open else "["}{lo:g}, {hi:g}{")" if hi_open else "]"}{u}'
    if lo is not None:
        return f' {">" if lo_open else ">="} {lo:g}{u}'
    if hi is not None:
        return f' {"<" if hi_open else "<="} {hi:g}{u}'
    return f' [{unit}]' if unit else ''


def is_real(value) -> bool:
    """Return True if ``value`` is a real number (numpy scalars included), not a bool."""
    return isinstance(value, Real) and not isinstance(value, (bool, np.bool_))


def is_integer(value) -> bool:
    """Return True if ``value`` is an integer (numpy integers included), not a bool."""
    return isinstance(value, Integral) and not isinstance(value, (bool, np.bool_))


def real(value, name: str, *, lo: Optional[float] = None, hi: Optional[float] = None,
         lo_open: bool = False, hi_open: bool = False, unit: str = '',
         error: Type[Exception] = InvalidInputError) -> float:
    """
    Return ``value`` as a float if it is a finite real number within the bounds.

    Parameters
    ----------
    value
        The value to check.
    name
        How the message names it (a field, a key, a column).
    lo, hi
        Inclusive bounds, None for none (``lo_open`` / ``hi_open``: exclusive).
    lo_open, hi_open
        Whether a bound itself is excluded.
    unit
        The unit shown in the message ('m', 's', 'm/s').
    error
        The exception class raised.

    Raises
    ------
    error
        ``'{name} must be a finite number{bounds}, got {value!r}'``.

    """
    bad = not is_real(value) or not math.isfinite(value)
    if not bad:
        v = float(value)
        bad = ((lo is not None and (v < lo or (lo_open and v == lo)))
               or (hi is not None and (v > hi or (hi_open and v == hi))))
    if bad:
        raise error(f'{name} must be a finite number'
                    f'{_bounds_text(lo, hi, lo_open, hi_open, unit)}, got {value!r}')
    return float(value)


def integer(value, name: str, *, lo: Optional[int] = None, hi: Optional[int] = None,
            error: Type[Exception] = InvalidInputError) -> int:
    """
    Return ``value`` as an int if it is an integer within [lo, hi].

    Raises
    ------
    error
        ``'{name} must be an integer{bounds}, got {value!r}'``.

    """
    if (not is_integer(value) or (lo is not None and value < lo)
            or (hi is not None and value > hi)):
        raise error(f'{name} must be an integer{_bounds_text(lo, hi, False, False, "")}, '
                    f'got {value!r}')
    return int(value)


def boolean(value, name: str, error: Type[Exception] = InvalidInputError) -> bool:
    """Return ``value`` if it is True or False (numpy booleans included), else raise."""
    if not isinstance(value, (bool, np.bool_)):
        raise error(f'{name} must be true or false, got {value!r}')
    return bool(value)


def finite_array(value, name: str, shape: Sequence[Optional[int]], *, unit: str = '',
                 lo: Optional[float] = None, error: Type[Exception] = InvalidInputError
                 ) -> np.ndarray:
    """
    Return ``value`` as a float array of ``shape`` (None: any length) with finite entries.

    Parameters
    ----------
    value
        Anything numpy turns into an array.
    name
        How the message names it.
    shape
        Expected shape, e.g. ``(3,)`` or ``(None, 3)``.
    unit
        The unit shown in the message.
    lo
        Smallest allowed entry (inclusive), None for none.
    error
        The exception class raised.

    Raises
    ------
    error
        If the value is not numeric, has another shape, or an entry is not finite or is
        below ``lo`` (the message gives the shape wanted and what was found).

    """
    want = '(' + ', '.join('n' if s is None else str(s) for s in shape) + \
        (',)' if len(shape) == 1 else ')')
    u = f' [{unit}]' if unit else ''
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise error(f'{name} must be a {want} array of finite numbers{u}, got {value!r}') \
            from err
    if arr.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, arr.shape)):
        raise error(f'{name} must be a {want} array{u}, got shape {arr.shape}')
    if not np.all(np.isfinite(arr)):
        raise error(f'{name} must hold finite numbers{u}, got {value!r}')
    if lo is not None and np.any(arr < lo):
        raise error(f'{name} must hold numbers >= {lo:g}{u}, got {value!r}')
    return arr
