"""The checks of values where data enters (core/validate.py): what passes, and the wording."""

import math

import numpy as np
import pytest
from uav_priority_planner.core.errors import ConfigError, InvalidInputError
from uav_priority_planner.core.validate import (
    boolean, choice, finite_array, integer, is_integer, is_real, parse_number, real)


@pytest.mark.parametrize('value', [0, 2.5, -1e300, np.float32(1.5), np.int64(3), np.float64(7)])
def test_real_numbers_pass_as_floats(value):
    out = real(value, 'x')
    assert type(out) is float and out == float(value)


@pytest.mark.parametrize('value', [True, False, np.bool_(True), '1.5', None, [1.0], 1j,
                                   math.nan, math.inf, -math.inf, 10 ** 400])
def test_what_is_no_finite_real_number(value):
    with pytest.raises(InvalidInputError, match=r'^x must be a finite number, got '):
        real(value, 'x')


def test_booleans_and_text_are_no_numbers():
    assert is_real(np.float32(1.0)) and is_real(3) and is_real(math.nan)
    assert not any(is_real(v) for v in (True, np.bool_(False), '1', None, 1j))


@pytest.mark.parametrize('kwargs, bad, text', [
    ({'lo': 0.0, 'lo_open': True, 'unit': 's'}, 0.0, '> 0 s'),
    ({'lo': 0.0, 'unit': 'm'}, -1e-9, '>= 0 m'),
    ({'hi': 5}, 5.5, '<= 5'),
    ({'hi': 5.0, 'hi_open': True}, 5.0, '< 5'),
    ({'lo': 0.0, 'hi': 1.0, 'lo_open': True}, 0.0, 'in (0, 1]'),
    ({'lo': -90.0, 'hi': 90.0, 'unit': 'deg'}, 90.5, 'in [-90, 90] deg'),
    ({'lo': 0.0, 'hi': 1e6}, 2e6, 'in [0, 1e+06]'),
    ({'unit': 'm'}, math.nan, '[m]'),
])
def test_real_names_the_bounds_and_the_unit(kwargs, bad, text):
    with pytest.raises(InvalidInputError) as err:
        real(bad, 'value', **kwargs)
    assert str(err.value) == f'value must be a finite number {text}, got {bad!r}'
    edge = kwargs.get('lo', kwargs.get('hi'))
    if not kwargs.get('lo_open') and not kwargs.get('hi_open') and edge is not None:
        assert real(edge, 'value', **kwargs) == edge     # bounds are inclusive by default


def test_real_nan_and_inf_where_allowed():
    assert math.isnan(real(math.nan, 'p', nan_ok=True, lo=0.0))
    assert math.isnan(real(np.float32('nan'), 'p', nan_ok=True))
    with pytest.raises(InvalidInputError, match=r'^p must be a finite number or NaN, got inf'):
        real(math.inf, 'p', nan_ok=True)
    with pytest.raises(InvalidInputError, match=r"^p must be a finite number or NaN, got 'x'"):
        real('x', 'p', nan_ok=True)
    assert real(math.inf, 't', inf_ok=True) == math.inf
    assert real(10 ** 400, 't', inf_ok=True, lo=0.0) == math.inf
    assert real(-math.inf, 't', inf_ok=True) == -math.inf
    with pytest.raises(InvalidInputError, match=r'^t must be a number > 0 s, got -inf'):
        real(-math.inf, 't', inf_ok=True, lo=0.0, lo_open=True, unit='s')
    with pytest.raises(InvalidInputError, match=r'^t must be a number, got nan'):
        real(math.nan, 't', inf_ok=True)


def test_integer():
    assert integer(np.int64(7), 'n', lo=0) == 7 and type(integer(np.int64(7), 'n')) is int
    for bad in (True, np.bool_(False), 3.0, '3', None):
        assert not is_integer(bad)
        with pytest.raises(InvalidInputError, match=r'^n must be an integer, got '):
            integer(bad, 'n')
    with pytest.raises(InvalidInputError,
                       match=r'^seq must be an integer in \[0, 65535\], got 65536$'):
        integer(65536, 'seq', lo=0, hi=0xFFFF)
    with pytest.raises(InvalidInputError, match=r'^k must be an integer >= 1, got 0$'):
        integer(0, 'k', lo=1)
    # JSON has one number type: a whole float is an integer where that is asked for.
    assert integer(3.0, 'n', whole_float=True) == 3
    for bad in (3.5, math.nan, math.inf, True):
        with pytest.raises(InvalidInputError, match=rf'^n must be an integer, got {bad!r}'):
            integer(bad, 'n', whole_float=True)


def test_boolean_and_choice():
    assert boolean(np.bool_(True), 'b') is True and boolean(False, 'b') is False
    for bad in (1, 0, 'true', None):
        with pytest.raises(InvalidInputError, match=rf'^b must be true or false, got {bad!r}$'):
            boolean(bad, 'b')
    assert choice('px4', 'profile', ('px4', 'ardupilot')) == 'px4'
    for bad in ('Px4', None, 12, np.array(['px4'])):
        with pytest.raises(InvalidInputError,
                           match=r"^profile must be one of 'px4', 'ardupilot', got "):
            choice(bad, 'profile', ('px4', 'ardupilot'))
    # Compared with == and by type: the text '1' is not the number 1.
    with pytest.raises(InvalidInputError, match=r"^current must be one of 0, 1, got '1'$"):
        choice('1', 'current', (0, 1))


def test_parse_number_reads_text_only():
    assert parse_number('2.5', 'x') == 2.5 and parse_number(' 1e3 ', 'x') == 1000.0
    assert math.isnan(parse_number('nan', 'x'))
    assert parse_number('12', 'n', int) == 12
    for value in (2.5, True, None, [1]):
        assert parse_number(value, 'x') is value          # left to the check that follows
    with pytest.raises(InvalidInputError, match=r"^x must be a number, got '10 s'$"):
        parse_number('10 s', 'x')
    with pytest.raises(InvalidInputError, match=r"^n must be an integer, got '3.0'$"):
        parse_number('3.0', 'n', int)


def test_finite_array():
    assert finite_array([[1, 2, 3]], 'p', (None, 3)).shape == (1, 3)
    assert finite_array(0.5, 'w', None, lo=0.0, hi=1.0, lo_open=True).shape == ()
    with pytest.raises(InvalidInputError, match=r'^p must be a \(n, 3\) array \[m\], got shape '
                                                r'\(2,\)$'):
        finite_array([1, 2], 'p', (None, 3), unit='m')
    with pytest.raises(InvalidInputError, match=r'^p must be a \(3,\) array of finite numbers, '
                                                r"got 'abc'$"):
        finite_array('abc', 'p', (3,))
    with pytest.raises(InvalidInputError, match=r'^w must hold finite numbers, got'):
        finite_array([0.5, math.nan], 'w', None)
    with pytest.raises(InvalidInputError, match=r'^w must hold numbers in \(0, 1\], got'):
        finite_array(np.array([0.5, 0.0]), 'w', None, lo=0.0, hi=1.0, lo_open=True)
    with pytest.raises(InvalidInputError, match=r'^t must hold numbers >= 0 s, got'):
        finite_array([[0.0, -1.0]], 't', (1, 2), lo=0.0, unit='s')


def test_the_error_class_is_the_callers():
    with pytest.raises(ConfigError):
        real('x', 'a', error=ConfigError)
    with pytest.raises(ValueError) as err:
        integer(0, 'max_rects', lo=1, error=ValueError)
    assert type(err.value) is ValueError
