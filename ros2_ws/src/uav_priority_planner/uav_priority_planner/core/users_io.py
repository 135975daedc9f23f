"""
Users files: CSV (header row) or JSON (a list of objects, or {"users": [...]}).

Columns / keys: ``id``; either ``lat``/``lon`` [deg] or ``x_m``/``y_m`` (map frame, ENU)
[m]; optional ``z_m`` [m] (default 0, the ground); ``w`` in (0, 1]; optional ``dwell_s`` [s],
the service dwell time, finite and >= 0 (default 0: instantaneous service; a user with a dwell
time is served at a stop, never on the way). An empty cell (CSV) or a null (JSON) is a missing
value. CSV lines starting with ``#`` are comments (the writer records the frame's origin in
one). A number may be given as text (every CSV cell is; JSON may quote it), never as a bool.
The reader converts the text; :class:`.users.GroundUser` checks the values (lat/lon, which it
does not hold, are checked here), and the message says the file and the row.
"""

import csv
import json
import pathlib
from typing import List

from .errors import InvalidInputError
from .frames import geodetic_to_enu, GeodeticOrigin
from .users import GroundUser
from .validate import parse_number, real


def read_users(path, origin: GeodeticOrigin) -> List[GroundUser]:
    """
    Read a users file; lat/lon rows are converted to the map frame with ``origin``.

    Raises
    ------
    InvalidInputError
        Naming the file and the row (1-based, header excluded) that is wrong.

    """
    path = pathlib.Path(path)
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as err:
        raise InvalidInputError(f'users file {path}: cannot read: {err.strerror}') from err
    if path.suffix.lower() == '.json':
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            raise InvalidInputError(f'users file {path}: not valid JSON: {err}') from err
        rows = data.get('users') if isinstance(data, dict) else data
        if not isinstance(rows, list):
            raise InvalidInputError(f'users file {path}: expected a list of users')
    elif path.suffix.lower() == '.csv':
        rows = list(csv.DictReader(line for line in text.splitlines()
                                   if not line.lstrip().startswith('#')))
    else:
        raise InvalidInputError(f'users file {path}: unknown format (use .csv or .json)')
    users = []
    seen = set()
    for i, row in enumerate(rows, start=1):
        where = f'users file {path}, row {i}'
        if not isinstance(row, dict):
            raise InvalidInputError(f'{where}: expected an object')
        try:
            users.append(_user_from_row(row, origin))
        except InvalidInputError as err:
            raise InvalidInputError(f'{where}: {err}') from err
        if users[-1].user_id in seen:
            raise InvalidInputError(f'{where}: duplicate id {users[-1].user_id!r}')
        seen.add(users[-1].user_id)
    if not users:
        raise InvalidInputError(f'users file {path}: no users')
    return users


def _number(row: dict, key: str):
    """Return the value of ``key``, its text read as a number (GroundUser checks it)."""
    return parse_number(row[key], key)


def _present(row: dict, key: str) -> bool:
    return row.get(key) not in (None, '')


def _user_from_row(row: dict, origin: GeodeticOrigin) -> GroundUser:
    if not _present(row, 'id'):
        raise InvalidInputError('missing id')
    if not _present(row, 'w'):
        raise InvalidInputError('missing w')
    z = _number(row, 'z_m') if _present(row, 'z_m') else 0.0
    dwell = _number(row, 'dwell_s') if _present(row, 'dwell_s') else 0.0
    if _present(row, 'lat') and _present(row, 'lon'):
        if _present(row, 'x_m') or _present(row, 'y_m'):
            raise InvalidInputError('give lat/lon or x_m/y_m, not both')
        lat = real(_number(row, 'lat'), 'lat', lo=-90.0, hi=90.0, unit='deg')
        lon = real(_number(row, 'lon'), 'lon', lo=-180.0, hi=180.0, unit='deg')
        x, y, _ = geodetic_to_enu(lat, lon, origin.alt_m, origin)
        x, y = float(x), float(y)
    elif _present(row, 'x_m') and _present(row, 'y_m'):
        x, y = _number(row, 'x_m'), _number(row, 'y_m')
    else:
        raise InvalidInputError('needs lat/lon or x_m/y_m')
    return GroundUser(str(row['id']), x, y, z, _number(row, 'w'), dwell)


def write_users_csv(path, users, origin: GeodeticOrigin) -> None:
    """
    Write users as a CSV file in the map frame, the origin in a comment.

    Columns: id, x_m, y_m, z_m [m] (to the millimetre), w (6 decimals), dwell_s [s] (to the
    millisecond).
    """
    with open(path, 'w', newline='', encoding='utf-8') as out:
        out.write(f'# map frame ENU [m], origin lat_deg={origin.lat_deg!r} '
                  f'lon_deg={origin.lon_deg!r} alt_m={origin.alt_m!r}\n')
        writer = csv.writer(out)
        writer.writerow(['id', 'x_m', 'y_m', 'z_m', 'w', 'dwell_s'])
        for u in users:
            writer.writerow([u.user_id, f'{u.x_m:.3f}', f'{u.y_m:.3f}', f'{u.z_m:.3f}',
                             f'{u.w:.6f}', f'{u.dwell_s:.3f}'])
