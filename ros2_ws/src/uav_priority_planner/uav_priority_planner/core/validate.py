"""
Checks of values where data enters the program: one wording, the name and unit in every message.

Each function returns the value as it is used from then on (a float, an int, an array) or
raises ``error`` (default :class:`InvalidInputError`) naming what was wrong. Booleans are
never numbers here, although Python counts ``True`` as 1; numpy scalars are numbers (and
numpy booleans are booleans). Text is not a number either: a reader of a text format (CSV
cells, WPL fields) turns a field into a number with :func:`parse_number` first, and the
check of the number follows, once, wherever the value is used (often a dataclass).

The wordings (tests match them with ``pytest.raises(match=...)``):

- :func:`real`: ``'{name} must be a finite number{bounds}, got {value!r}'``, the bounds as
  ``' > 0 s'``, ``' >= 0 m'``, ``' in (0, 1]'``, ``' <= 5'`` or, with none, ``' [m]'``;
  ``' or NaN'`` follows where NaN is allowed, and ``a number`` replaces ``a finite number``
  where infinity is.
- :func:`integer`: ``'{name} must be an integer{bounds}, got {value!r}'``.
- :func:`boolean`: ``'{name} must be true or false, got {value!r}'``.
- :func:`choice`: ``"{name} must be one of 'a', 'b', got {value!r}"``.
- :func:`parse_number`: ``'{name} must be a number, got {text!r}'`` (``an integer``).
"""

import math
from numbers import Integral, Real
from typing import Optional, Sequence, Type

import numpy as np

from .errors import InvalidInputError


def _text(bound) -> str:
    """Return a bound as in a message: an int as it is, a float in %g form (1e+06, 0.5)."""
    return str(bound) if isinstance(bound, Integral) else f'{bound:g}'


def _bounds_text(lo, hi, lo_open: bool, hi_open: bool, unit: str) -> str:
    """Return ' > 0 s', ' in [0, 1]', '' ... for a message."""
    u = f' {unit}' if unit else ''
    if lo is not None and hi is not None:
        return (f' in {"(" if lo_open else "["}{_text(lo)}, {_text(hi)}'
                f'{")" if hi_open else "]"}{u}')
    if lo is not None:
        return f' {">" if lo_open else ">="} {_text(lo)}{u}'
    if hi is not None:
        return f' {"<" if hi_open else "<="} {_text(hi)}{u}'
    return f' [{unit}]' if unit else ''


def is_real(value) -> bool:
    """Return True if ``value`` is a real number (numpy scalars included), not a bool."""
    return isinstance(value, Real) and not isinstance(value, (bool, np.bool_))


def is_integer(value) -> bool:
    """Return True if ``value`` is an integer (numpy integers included), not a bool."""
    return isinstance(value, Integral) and not isinstance(value, (bool, np.bool_))


def real(value, name: str, *, lo: Optional[float] = None, hi: Optional[float] = None,
         lo_open: bool = False, hi_open: bool = False, unit: str = '', nan_ok: bool = False,
         inf_ok: bool = False, error: Type[Exception] = InvalidInputError) -> float:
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
    nan_ok
        Whether NaN (an unset value, e.g. a MAVLink param) is accepted too; it is returned
        as ``math.nan`` without a bound check.
    inf_ok
        Whether an infinite value (no limit, e.g. ``t_max_s``) is accepted too, within the
        bounds; the message then says ``a number`` instead of ``a finite number``.
    error
        The exception class raised.

    Raises
    ------
    error
        ``'{name} must be a finite number{bounds}[ or NaN], got {value!r}'``; an integer too
        large for a float counts as infinite.

    """
    v = math.nan
    if is_real(value):
        try:
            v = float(value)
        except OverflowError:               # an int beyond the float range
            v = math.inf if value > 0 else -math.inf
    if nan_ok and is_real(value) and math.isnan(v):
        return math.nan
    bad = math.isnan(v) or (math.isinf(v) and not inf_ok)
    if not bad:
        bad = ((lo is not None and (v < lo or (lo_open and v == lo)))
               or (hi is not None and (v > hi or (hi_open and v == hi))))
    if bad:
        raise error(f'{name} must be a {"number" if inf_ok else "finite number"}'
                    f'{_bounds_text(lo, hi, lo_open, hi_open, unit)}'
                    f'{" or NaN" if nan_ok else ""}, got {value!r}')
    return v


def integer(value, name: str, *, lo: Optional[int] = None, hi: Optional[int] = None,
            whole_float: bool = False, error: Type[Exception] = InvalidInputError) -> int:
    """
    Return ``value`` as an int if it is an integer within [lo, hi].

    Parameters
    ----------
    value
        The value to check.
    name
        How the message names it.
    lo, hi
        Inclusive bounds, None for none.
    whole_float
        Also accept a float without a fractional part (``3.0``): JSON has one number type,
        and a writer may give an integer field that way.
    error
        The exception class raised.

    Raises
    ------
    error
        ``'{name} must be an integer{bounds}, got {value!r}'``.

    """
    number = value
    if whole_float and isinstance(value, (float, np.floating)) and float(value).is_integer():
        number = int(value)
    if (not is_integer(number) or (lo is not None and number < lo)
            or (hi is not None and number > hi)):
        raise error(f'{name} must be an integer{_bounds_text(lo, hi, False, False, "")}, '
                    f'got {value!r}')
    return int(number)


def boolean(value, name: str, error: Type[Exception] = InvalidInputError) -> bool:
    """Return ``value`` if it is True or False (numpy booleans included), else raise."""
    if not isinstance(value, (bool, np.bool_)):
        raise error(f'{name} must be true or false, got {value!r}')
    return bool(value)


def choice(value, name: str, choices: Sequence, error: Type[Exception] = InvalidInputError):
    """
    Return ``value`` if it equals one of ``choices`` (names such as 'px4' or 'land').

    Raises
    ------
    error
        ``"{name} must be one of 'a', 'b', got {value!r}"``.

    """
    try:
        known = any(value == c and isinstance(value, type(c)) for c in choices)
    except (TypeError, ValueError):     # e.g. an array: no single truth value
        known = False
    if not known:
        raise error(f'{name} must be one of {", ".join(repr(c) for c in choices)}, '
                    f'got {value!r}')
    return value


def parse_number(value, name: str, kind: type = float,
                 error: Type[Exception] = InvalidInputError):
    """
    Return the number a text field spells (a CSV cell, a WPL field), as ``kind``.

    Only the text is read here: a value that is not a str (a number read from JSON, or
    anything else) is returned unchanged, and what the number must be (finite, in range) is
    checked where it is used, by :func:`real`, :func:`integer` or a dataclass.

    Parameters
    ----------
    value
        The field.
    name
        How the message names it.
    kind
        ``float`` (``'2.5'``, ``'1e3'``, ``'nan'``) or ``int`` (``'12'``, not ``'12.0'``).
    error
        The exception class raised.

    Raises
    ------
    error
        ``'{name} must be a number, got {value!r}'`` (``an integer`` for int) if the text
        spells none.

    """
    if not isinstance(value, str):
        return value
    try:
        return kind(value)
    except ValueError:
        raise error(f'{name} must be {"an integer" if kind is int else "a number"}, '
                    f'got {value!r}') from None


def finite_array(value, name: str, shape: Optional[Sequence[Optional[int]]], *,
                 unit: str = '', lo: Optional[float] = None, hi: Optional[float] = None,
                 lo_open: bool = False, error: Type[Exception] = InvalidInputError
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
        Expected shape, e.g. ``(3,)`` or ``(None, 3)``; None: any shape, a scalar included.
    unit
        The unit shown in the message.
    lo, hi
        Smallest and largest allowed entry (inclusive; ``lo`` exclusive when ``lo_open``),
        None for none.
    lo_open
        Whether ``lo`` itself is excluded.
    error
        The exception class raised.

    Raises
    ------
    error
        If the value is not numeric, has another shape, or an entry is not finite or is out
        of bounds (the message gives the shape wanted and what was found, or the bounds).

    """
    u = f' [{unit}]' if unit else ''
    want = 'an array' if shape is None else 'a (' + ', '.join(
        'n' if s is None else str(s) for s in shape) + (',)' if len(shape) == 1 else ')') + \
        ' array'
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise error(f'{name} must be {want} of finite numbers{u}, got {value!r}') from err
    if shape is not None and (arr.ndim != len(shape) or any(
            s is not None and s != d for s, d in zip(shape, arr.shape))):
        raise error(f'{name} must be {want}{u}, got shape {arr.shape}')
    if not np.all(np.isfinite(arr)):
        raise error(f'{name} must hold finite numbers{u}, got {value!r}')
    if ((lo is not None and np.any((arr <= lo) if lo_open else (arr < lo)))
            or (hi is not None and np.any(arr > hi))):
        raise error(f'{name} must hold numbers{_bounds_text(lo, hi, lo_open, False, unit)}, '
                    f'got {value!r}')
    return arr
