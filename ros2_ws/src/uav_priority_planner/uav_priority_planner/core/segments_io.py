"""
Segment files of ``uav-planner los``: rows ``x0,y0,z0,x1,y1,z1`` [m] in, the same rows flagged out.

The input is CSV: an optional header row (first cell ``x0``), comment lines (first character
other than whitespace ``#``) and blank lines anywhere, then one segment per row, six numbers,
ENU in metres. It is read in one piece: pyarrow's CSV reader takes the whole file on every
core (correctly rounded, as Python's ``float``; a test checks awkward values bit for bit),
and the values are checked per column. Only when that fast path finds something wrong (a
row of the wrong length, a cell that is not a number, a value that is not finite) is the
file read again row by row with the ``csv`` module, to name the first bad row as before:
``segments file {path}, row {i}: ...``, rows counted from 1 after the comments and the header.

The output repeats each data row's own text (so its numbers read back exactly as they were
written; rows that only the slow path could read are written from their values, with
``repr``), followed by ``,0`` or ``,1``, under a comment line and the header
``x0,y0,z0,x1,y1,z1,blocked``, written in one piece.
"""

import csv
from dataclasses import dataclass
import io
import os
from typing import Union

import numba
import numpy as np

from .errors import InvalidInputError

#: The columns of a segment row, as the header names them.
COLUMNS = ('x0', 'y0', 'z0', 'x1', 'y1', 'z1')


@dataclass(frozen=True)
class Segments:
    """
    The segments of a file and the text of their rows.

    Parameters
    ----------
    xyz_m : (n, 6) float
        x0, y0, z0, x1, y1, z1 of each segment, ENU [m], finite.
    text : bytes or memoryview
        The n data rows' text, joined by line feeds (no line feed after the last); a view
        into the file's bytes when they needed no change.

    """

    xyz_m: np.ndarray
    text: Union[bytes, memoryview]


def read_segments(path: os.PathLike) -> Segments:
    """
    Read a segments file.

    Raises
    ------
    InvalidInputError
        If the file cannot be read, or names its first bad row: not 6 cells, a cell that is
        not a number, a value that is not finite.

    """
    try:
        with open(path, 'rb') as src:
            raw = src.read()
    except OSError as err:
        raise InvalidInputError(f'segments file {path}: cannot read: {err.strerror}') from err
    if raw.startswith(b'\xef\xbb\xbf'):
        raw = raw[3:]
    text = _plain_rows(raw)
    if text is None:
        # Comments, blank lines or carriage returns: keep the data rows one by one.
        rows = [r for r in raw.splitlines() if r.strip() and not r.lstrip().startswith(b'#')]
        if rows and _is_header(rows[0]):
            rows = rows[1:]
        text = b'\n'.join(rows)
    xyz = _parse_fast(text)
    if xyz is None:
        # Something the fast path refused but the csv module and float() accept (a quoted
        # cell over two lines, Unicode digits): the rows are then written from the values.
        xyz = _parse_rows(path, raw)
        text = b'\n'.join(','.join(repr(v) for v in r).encode('ascii') for r in xyz.tolist())
    return Segments(xyz, text)


def _is_header(row: bytes) -> bool:
    return row.split(b',', 1)[0].strip().lower() == b'x0'


def _plain_rows(raw: bytes):
    """
    Return the data rows of a file with nothing to drop but its header, else None.

    Such a file (no comment, no blank line, line feeds only: what programs write) is passed
    to the parser as it is, saving a split into rows, and without a copy.
    """
    if b'#' in raw or b'\r' in raw or b'\n\n' in raw or raw[:1] in (b'\n', b''):
        return None
    end = raw.find(b'\n')
    start = end + 1 if end >= 0 and _is_header(raw[:end]) else 0
    return memoryview(raw)[start:len(raw) - 1 if raw.endswith(b'\n') else len(raw)]


def _parse_fast(text: Union[bytes, memoryview]):
    """Return the (n, 6) values if every row is six finite numbers (pyarrow), else None."""
    if not text:
        return np.zeros((0, 6))
    import pyarrow
    import pyarrow.csv
    # Every cell must be a float64: a cell that is not a number fails the conversion, and
    # a row of another length fails the parse. Nothing is read as missing: an empty cell,
    # "NA" or "nan" fails too, or gives a NaN that the finite check refuses.
    names = [f'c{i}' for i in range(len(COLUMNS))]
    try:
        table = pyarrow.csv.read_csv(
            pyarrow.BufferReader(text),
            read_options=pyarrow.csv.ReadOptions(column_names=names),
            parse_options=pyarrow.csv.ParseOptions(newlines_in_values=False,
                                                   ignore_empty_lines=False),
            convert_options=pyarrow.csv.ConvertOptions(
                column_types={name: pyarrow.float64() for name in names},
                null_values=[], strings_can_be_null=False, quoted_strings_can_be_null=False))
    except (pyarrow.ArrowInvalid, pyarrow.ArrowTypeError):
        return None
    if table.num_rows != np.count_nonzero(np.frombuffer(text, dtype=np.uint8) == 10) + 1:
        return None
    values = np.empty((table.num_rows, len(COLUMNS)))
    for i, column in enumerate(table.columns):
        if column.null_count:
            return None
        values[:, i] = column.to_numpy()
    if not np.all(np.isfinite(values)):
        return None
    return values


def _parse_rows(path: os.PathLike, raw: bytes) -> np.ndarray:
    """Parse row by row with the csv module, raising on the first bad row (the slow path)."""
    text = raw.decode('utf-8', errors='replace')
    rows = [r for r in csv.reader(io.StringIO(text))
            if r and ''.join(r).strip() and not r[0].lstrip().startswith('#')]
    if rows and rows[0][0].strip().lower() == 'x0':
        rows = rows[1:]
    out = np.zeros((len(rows), 6))
    for i, row in enumerate(rows, start=1):
        if len(row) != 6:
            raise InvalidInputError(f'segments file {path}, row {i}: expected 6 numbers '
                                    f'x0,y0,z0,x1,y1,z1, got {len(row)}')
        try:
            out[i - 1] = [float(v) for v in row]
        except ValueError as err:
            raise InvalidInputError(f'segments file {path}, row {i}: {err}') from err
        if not np.all(np.isfinite(out[i - 1])):
            raise InvalidInputError(f'segments file {path}, row {i}: coordinates must be finite')
    return out


def write_blocked(path: os.PathLike, comment: str, segments: Segments,
                  blocked: np.ndarray) -> None:
    """
    Write each segment's row followed by its blocked flag (0 or 1).

    Parameters
    ----------
    path
        Output file.
    comment
        The first line, without its leading ``# `` and line ending.
    segments
        The segments as read.
    blocked : (n,) bool
        Whether each segment is blocked.

    """
    body = flag_rows(segments.text, blocked)
    with open(path, 'wb') as out:
        out.write(f'# {comment}\n{",".join(COLUMNS)},blocked\n'.encode('utf-8'))
        out.write(body)


def flag_rows(text: Union[bytes, memoryview], blocked: np.ndarray) -> np.ndarray:
    """
    Return rows joined by line feeds, each followed by ``,0`` or ``,1`` and a line feed.

    Parameters
    ----------
    text
        n rows joined by line feeds (none after the last).
    blocked : (n,) bool
        The flags.

    Returns
    -------
    (m,) uint8
        The bytes to write (empty when n = 0).

    """
    flag = np.ascontiguousarray(blocked, dtype=bool)
    if flag.size == 0:
        return np.zeros(0, dtype=np.uint8)
    return _flagged(np.frombuffer(text, dtype=np.uint8), flag.view(np.uint8))


@numba.njit(cache=True, nogil=True)
def _flagged(text, flag):
    """Return the rows of ``text`` (joined by line feeds), each ending in ``,0`` or ``,1``."""
    n = flag.size
    out = np.empty(text.size + 3 * n - (n - 1), dtype=np.uint8)
    row = 0
    j = 0
    for i in range(text.size):
        c = text[i]
        if c == 10:
            out[j] = 44
            out[j + 1] = 48 + flag[row]
            j += 2
            row += 1
        out[j] = c
        j += 1
    out[j] = 44
    out[j + 1] = 48 + flag[row]
    out[j + 2] = 10
    return out
