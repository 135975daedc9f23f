"""Segment files: read in one piece and bit for bit, bad rows named, rows echoed with a flag."""

import csv
import io

from hypothesis import event, given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.segments_io import read_segments, write_blocked

#: Awkward decimals: their nearest doubles are what Python's float() gives.
AWKWARD = ['0.1', '1e-300', '-0.0', '123456789.123456789', '2.2250738585072014e-308',
           '5e-324', '9007199254740993', '0.30000000000000004', '1.7976931348623157e308',
           '-12.5e+3', '+7', '3.', '.5', '1E2', '0.1000000000000000055511151231257827']


def _write(path, text):
    path.write_bytes(text.encode('utf-8') if isinstance(text, str) else text)
    return path


def _rows(n, seed=0):
    """Return n rows of six awkward or random decimals, as text and as Python floats."""
    rng = np.random.default_rng(seed)
    cells = [[AWKWARD[int(rng.integers(len(AWKWARD)))] if rng.random() < 0.3
              else repr(float(rng.uniform(-5e3, 5e3))) for _ in range(6)] for _ in range(n)]
    return [','.join(c) for c in cells], [[float(v) for v in c] for c in cells]


@pytest.mark.parametrize('layout', ['plain', 'header', 'comments', 'crlf', 'blank_lines',
                                    'no_final_newline', 'spaces'])
def test_values_read_bit_for_bit_and_rows_come_back_flagged(tmp_path, layout):
    lines, values = _rows(300)
    if layout == 'header':
        text = 'x0,y0,z0,x1,y1,z1\n' + '\n'.join(lines) + '\n'
    elif layout == 'comments':
        text = ('# made by hand\nX0, y0,z0,x1,y1,z1\n  # in the middle\n'
                + '\n'.join(lines[:100]) + '\n# again\n' + '\n'.join(lines[100:]) + '\n')
    elif layout == 'crlf':
        text = '\r\n'.join(['x0,y0,z0,x1,y1,z1'] + lines) + '\r\n'
    elif layout == 'blank_lines':
        text = '\n\n' + '\n\n'.join(lines) + '\n   \n'
    elif layout == 'no_final_newline':
        text = '\n'.join(lines)
    elif layout == 'spaces':
        lines = [' ' + line.replace(',', ' , ') + '\t' for line in lines]
        text = '\n'.join(lines) + '\n'
    else:
        text = '\n'.join(lines) + '\n'
    seg = read_segments(_write(tmp_path / 'in.csv', text))
    assert seg.xyz_m.shape == (300, 6)
    assert seg.xyz_m.tobytes() == np.array(values).tobytes()      # bit for bit, -0.0 too
    blocked = np.arange(300) % 3 == 0
    write_blocked(tmp_path / 'out.csv', 'map frame ENU [m], origin here', seg, blocked)
    with open(tmp_path / 'out.csv', newline='', encoding='utf-8') as src:
        first = src.readline()
        back = list(csv.reader(src))
    assert first == '# map frame ENU [m], origin here\n'
    assert back[0] == ['x0', 'y0', 'z0', 'x1', 'y1', 'z1', 'blocked']
    assert [[float(v) for v in r[:6]] for r in back[1:]] == values
    assert [r[6] for r in back[1:]] == ['1' if b else '0' for b in blocked]


def test_an_empty_file_or_only_comments_is_zero_segments(tmp_path):
    for text in ('', '# nothing\n', 'x0,y0,z0,x1,y1,z1\n', '\n\n'):
        seg = read_segments(_write(tmp_path / 'in.csv', text))
        assert seg.xyz_m.shape == (0, 6)
        write_blocked(tmp_path / 'out.csv', 'c', seg, np.zeros(0, dtype=bool))
        assert (tmp_path / 'out.csv').read_text() == '# c\nx0,y0,z0,x1,y1,z1,blocked\n'


@pytest.mark.parametrize('bad, message', [
    ('1,2,3,4,5', r'row 3: expected 6 numbers x0,y0,z0,x1,y1,z1, got 5'),
    ('1,2,3,4,5,6,7', r'row 3: expected 6 numbers x0,y0,z0,x1,y1,z1, got 7'),
    ('1,2,3,4,5,six', r"row 3: could not convert string to float: 'six'"),
    ('1,2,3,4,5,', r"row 3: could not convert string to float: ''"),
    ('1,2,nan,4,5,6', r'row 3: coordinates must be finite'),
    ('1,2,3,inf,5,6', r'row 3: coordinates must be finite'),
    ('1,2,3,4,5,6 # a note', r"row 3: could not convert string to float: '6 # a note'"),
    ('1,2,3,NA,5,6', r"row 3: could not convert string to float: 'NA'"),
])
def test_the_first_bad_row_is_named(tmp_path, bad, message):
    lines, _ = _rows(5)
    text = '# c\nx0,y0,z0,x1,y1,z1\n' + '\n'.join(lines[:2] + [bad] + lines[2:] + ['x']) + '\n'
    path = _write(tmp_path / 'in.csv', text)
    with pytest.raises(InvalidInputError, match=rf'^segments file {path}, {message}$'):
        read_segments(path)


def test_an_unreadable_file_is_named(tmp_path):
    with pytest.raises(InvalidInputError, match=r'segments file .*missing.csv: cannot read: '
                                                r'No such file'):
        read_segments(tmp_path / 'missing.csv')


def test_rows_only_the_csv_module_reads_are_written_from_their_values(tmp_path):
    # A quoted cell with a line break inside: one row to csv, two lines of text.
    text = 'x0,y0,z0,x1,y1,z1\n1,2,3,4,5,6\n"7\n",8,9,10,11,12\n'
    seg = read_segments(_write(tmp_path / 'in.csv', text))
    assert seg.xyz_m.tolist() == [[1, 2, 3, 4, 5, 6], [7, 8, 9, 10, 11, 12]]
    write_blocked(tmp_path / 'out.csv', 'c', seg, np.array([True, False]))
    assert (tmp_path / 'out.csv').read_text().splitlines()[2:] == [
        '1.0,2.0,3.0,4.0,5.0,6.0,1', '7.0,8.0,9.0,10.0,11.0,12.0,0']


def _csv_and_float(text):
    """Read rows as the csv module and float() do (the reference), or None if one fails."""
    rows = [r for r in csv.reader(io.StringIO(text)) if ''.join(r).strip()]   # blank rows
    if rows and rows[0][0].strip().lower() == 'x0':
        rows = rows[1:]                                                      # a header
    try:
        values = [[float(v) for v in row] for row in rows]
    except ValueError:
        return None
    if any(len(row) != 6 for row in values) or not np.all(np.isfinite(values)):
        return None
    return np.array(values).reshape(-1, 6)


#: Characters of numbers, of near-numbers and of CSV quoting.
_CELL_CHARS = '0123456789.eE+-_ \t"xinfaNd'


#: A cell: mostly numbers as people and programs write them, sometimes anything near one.
_CELL = st.one_of(st.sampled_from(AWKWARD), st.floats().map(repr),
                  st.floats(width=32).map(lambda v: f'{v:.6g}'),
                  st.integers(-10**20, 10**20).map(str), st.text(_CELL_CHARS, max_size=6))


@settings(max_examples=400, deadline=None)
@given(st.lists(st.lists(_CELL, min_size=6, max_size=6), min_size=1, max_size=3))
def test_the_one_piece_read_agrees_with_csv_and_float(tmp_path_factory, cells):
    # Whatever the fast path accepts, it reads as the csv module and float() would; what
    # they refuse is refused, with a row named.
    text = '\n'.join(','.join(row) for row in cells) + '\n'
    path = _write(tmp_path_factory.mktemp('seg') / 'in.csv', text)
    expected = _csv_and_float(text)
    event('refused' if expected is None else 'read')
    if expected is None:
        with pytest.raises(InvalidInputError, match=r', row \d+: '):
            read_segments(path)
    else:
        assert read_segments(path).xyz_m.tobytes() == expected.tobytes()
