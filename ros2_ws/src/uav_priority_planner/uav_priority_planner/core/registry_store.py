"""
The user registry's store: validated upserts and removals by id, persisted to SQLite.

The rules (the ``user_registry`` node and the README state the same ones):

- A report is an id, a position in the map frame (ENU) [m], a priority w, a service dwell time
  ``dwell_s`` [s] (0: instantaneous service), a frame id and a report time
  (``builtin_interfaces/Time`` layout: ``stamp_sec``, ``stamp_nanosec``; both 0 means unset,
  and the store stamps the report with the caller's ``now_ns``).
- Each entry of a batch is validated on its own and rejected with a reason naming what is
  wrong: an id that is not a string, empty or only white space, not valid UTF-8 or longer than
  ``MAX_ID_BYTES`` bytes; a frame other than ``map`` (an empty frame id means ``map``); a
  NaN or infinite coordinate, priority or dwell time; w outside (0, 1]; a negative dwell time;
  a position outside the store's ``bounds``; a report time before the epoch, with nanoseconds
  >= 1e9, or more than ``max_future_s`` ahead of ``now_ns``. The valid entries of the batch
  are still applied.
- An id that occurs more than once in one batch is ambiguous: every entry with that id is
  rejected (none of them is stored, nothing stored under that id changes); the other
  entries are applied.
- Registration is an upsert by id. A new id is stored with version 1. A report newer than the
  stored one replaces it and the version goes up by one. An older one is rejected as stale
  and changes nothing. One with the same report time is a duplicate when it is identical
  (acknowledged with the stored version, nothing is written) and replaces the stored entry
  otherwise (the later arrival wins; the version goes up by one). Every field counts,
  ``dwell_s`` included: a report that only changes the dwell time is a change.
- Removal is explicit (:meth:`RegistryStore.remove`). The entry becomes a tombstone that keeps
  its version and a removal time (the later of ``now_ns`` and its report time): a report
  that is not newer than the removal is stale, so a delayed report cannot bring a removed user
  back; a newer one registers the user again and the version count goes on. Versions are
  therefore monotonic per id over the life of the file.
- Durability: every change of one call (one batch, or the several batches of
  :meth:`RegistryStore.register_many`) is written in one SQLite transaction, in WAL mode with
  ``synchronous=FULL`` (the WAL is fsync'd at commit), before the call returns. If the write
  fails, nothing of the call is kept, neither in the file nor in memory, and
  :class:`RegistryStoreError` is raised. On open, every row is reloaded and checked; a row that
  breaks the rules above (other than the bounds, which may have changed) is an error naming it,
  never skipped. Bounds apply to new reports only: stored users outside new bounds are kept.
- One process at a time: the file is locked (``locking_mode=EXCLUSIVE``) while it is open,
  so a second registry on the same file fails to open it instead of diverging from it.
- Layout versions: the ``meta`` table records ``SCHEMA_VERSION``. A file of an older version
  is migrated on open, in the transaction that takes the lock (all of it or nothing): version
  1 (no dwell time) gets the ``dwell_s`` column, 0 for every stored user. A file of a newer
  (or unknown) version is refused, never changed.
"""

import collections
from dataclasses import dataclass
import pathlib
import sqlite3
import threading
import typing

import numpy as np

from .errors import InvalidInputError, PlannerError
from .users import GroundUser
from .validate import integer, real

#: The only frame of positions; an empty frame id means this one.
MAP_FRAME = 'map'

#: Longest user id accepted, in bytes of UTF-8.
MAX_ID_BYTES = 256

#: Version of the database layout written in its ``meta`` table (1: no dwell_s column; read
#: and migrated on open).
SCHEMA_VERSION = 2

#: How long opening waits for a database another connection holds [s].
LOCK_TIMEOUT_S = 0.5

#: Outcome statuses. ACCEPTED: stored (or removed); UNCHANGED: an identical report was
#: already stored (acknowledged, nothing written); the others: rejected, nothing changed.
ACCEPTED = 'accepted'
UNCHANGED = 'unchanged'
INVALID = 'invalid'
DUPLICATE = 'duplicate'
STALE = 'stale'
NOT_FOUND = 'not_found'

_NS_PER_S = 1_000_000_000

_SCHEMA = (
    """CREATE TABLE IF NOT EXISTS meta (
    key TEXT PRIMARY KEY NOT NULL,
    value TEXT NOT NULL
)""",
    f"""CREATE TABLE IF NOT EXISTS users (
    id TEXT PRIMARY KEY NOT NULL
        CHECK (length(CAST(id AS BLOB)) BETWEEN 1 AND {MAX_ID_BYTES}),
    removed INTEGER NOT NULL CHECK (removed IN (0, 1)),
    x_m REAL,
    y_m REAL,
    z_m REAL,
    w REAL,
    stamp_ns INTEGER NOT NULL CHECK (stamp_ns >= 0),
    version INTEGER NOT NULL CHECK (version >= 1),
    dwell_s REAL NOT NULL DEFAULT 0 CHECK (dwell_s >= 0),
    CHECK (removed = 1 OR (x_m IS NOT NULL AND y_m IS NOT NULL AND z_m IS NOT NULL
                           AND w > 0 AND w <= 1))
)""",
    """CREATE TRIGGER IF NOT EXISTS users_version_increases BEFORE UPDATE ON users
WHEN NEW.version <= OLD.version
BEGIN
    SELECT RAISE(ABORT, 'user version must increase');
END""",
)

#: Schema migrations: from version k to k + 1 (run in order, in one transaction). Each
#: leaves the file as ``_SCHEMA`` creates it (the same columns, in the same order).
_MIGRATIONS = {
    1: ('ALTER TABLE users ADD COLUMN dwell_s REAL NOT NULL DEFAULT 0 CHECK (dwell_s >= 0)',),
}

_UPSERT = """
INSERT INTO users (id, removed, x_m, y_m, z_m, w, stamp_ns, version, dwell_s)
VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)
ON CONFLICT (id) DO UPDATE SET
    removed = excluded.removed, x_m = excluded.x_m, y_m = excluded.y_m, z_m = excluded.z_m,
    w = excluded.w, stamp_ns = excluded.stamp_ns, version = excluded.version,
    dwell_s = excluded.dwell_s
"""


class RegistryStoreError(PlannerError):
    """The registry database cannot be opened, read or written; the message names the file."""


def short_id(user_id: typing.Any, limit: int = 40) -> str:
    """Return ``user_id`` quoted for a message, cut to ``limit`` characters with its size."""
    if not isinstance(user_id, str):
        return repr(user_id)
    if len(user_id) <= limit:
        return repr(user_id)
    return f'{user_id[:limit]!r}... ({len(user_id.encode("utf-8", "replace"))} bytes)'


def _axis_violation(name: str, value: float, lo: float, hi: float) -> typing.Optional[str]:
    if lo <= value <= hi:
        return None
    return f'{name} = {value:g} m is outside [{lo:g}, {hi:g}] m'


@dataclass(frozen=True)
class Bounds:
    """
    Box of accepted positions in the map frame (ENU) [m], bounds included.

    A box whose minimum exceeds its maximum on an axis is empty (no position is accepted):
    it arises when a map's extent does not overlap the configured box. :meth:`check` rejects
    it for configured values.

    Raises
    ------
    InvalidInputError
        If a bound is not a finite number.

    """

    x_min_m: float = -10000.0
    x_max_m: float = 10000.0
    y_min_m: float = -10000.0
    y_max_m: float = 10000.0
    z_min_m: float = -100.0
    z_max_m: float = 1000.0

    def __post_init__(self) -> None:
        for name in ('x_min_m', 'x_max_m', 'y_min_m', 'y_max_m', 'z_min_m', 'z_max_m'):
            object.__setattr__(self, name, real(getattr(self, name), f'bounds: {name}',
                                                unit='m'))

    def check(self) -> None:
        """Raise InvalidInputError unless min < max on every axis (the message names it)."""
        for axis in 'xyz':
            lo, hi = getattr(self, f'{axis}_min_m'), getattr(self, f'{axis}_max_m')
            if not lo < hi:
                raise InvalidInputError(
                    f'bounds: {axis}_min_m ({lo} m) must be less than {axis}_max_m ({hi} m)')

    def is_empty(self) -> bool:
        """Return whether no position is inside."""
        return (self.x_min_m > self.x_max_m or self.y_min_m > self.y_max_m
                or self.z_min_m > self.z_max_m)

    def violation(self, x_m: float, y_m: float, z_m: float) -> typing.Optional[str]:
        """Return why (x, y, z) [m] is outside, or None if it is inside."""
        for name, value, lo, hi in (('x', x_m, self.x_min_m, self.x_max_m),
                                    ('y', y_m, self.y_min_m, self.y_max_m),
                                    ('z', z_m, self.z_min_m, self.z_max_m)):
            reason = _axis_violation(name, value, lo, hi)
            if reason:
                return reason
        return None

    def contains(self, x_m: float, y_m: float, z_m: float) -> bool:
        """Return whether (x, y, z) [m] is inside."""
        return self.violation(x_m, y_m, z_m) is None

    def around_map(self, corners_xy: np.ndarray, margin_m: float) -> 'Bounds':
        """
        Return this box cut, horizontally, to a map's extent grown by a margin.

        Parameters
        ----------
        corners_xy : (..., 2) float
            Footprint corners of the map's obstacles, ENU [m] (``CuboidSet.corners_xy()``).
            None of them: this box unchanged.
        margin_m
            Distance added on each side of the corners' bounding box [m], >= 0.

        Returns
        -------
        Bounds
            The intersection; it may be empty (see the class).

        """
        margin_m = real(margin_m, 'bounds: map margin', lo=0.0, unit='m')
        pts = np.asarray(corners_xy, dtype=float).reshape(-1, 2)
        if pts.shape[0] == 0:
            return self
        lo = pts.min(axis=0) - margin_m
        hi = pts.max(axis=0) + margin_m
        return Bounds(max(self.x_min_m, float(lo[0])), min(self.x_max_m, float(hi[0])),
                      max(self.y_min_m, float(lo[1])), min(self.y_max_m, float(hi[1])),
                      self.z_min_m, self.z_max_m)

    def describe(self) -> str:
        """Return the box as text, e.g. ``x [-10, 10] m, y [...] m, z [...] m``."""
        return (f'x [{self.x_min_m:g}, {self.x_max_m:g}] m, y [{self.y_min_m:g}, '
                f'{self.y_max_m:g}] m, z [{self.z_min_m:g}, {self.z_max_m:g}] m')


@dataclass(frozen=True)
class UserReport:
    """
    One entry of a registration as it was received: any field may be malformed.

    Parameters
    ----------
    user_id
        The user's id.
    x_m, y_m, z_m
        Position in ``frame_id`` [m].
    w
        Priority [-], valid in (0, 1].
    stamp_sec, stamp_nanosec
        Report time since the clock's epoch [s] and [ns] (0 <= nanosec < 1e9); both 0:
        unset (the store uses its caller's ``now_ns``).
    frame_id
        Frame of the position: ``map`` or empty (meaning ``map``).
    dwell_s
        Service dwell time [s], valid finite and >= 0; 0: instantaneous service (last, so
        that positional reports of the fields above keep their meaning).

    """

    user_id: typing.Any
    x_m: typing.Any
    y_m: typing.Any
    z_m: typing.Any
    w: typing.Any
    stamp_sec: typing.Any = 0
    stamp_nanosec: typing.Any = 0
    frame_id: typing.Any = MAP_FRAME
    dwell_s: typing.Any = 0.0


@dataclass(frozen=True)
class StoredUser:
    """
    A registered user as stored: the user, its report time [ns] and its version (1..).

    ``user`` holds every field of the report, its dwell time (``user.dwell_s`` [s]) included.
    The version goes up by one at each accepted change of the id (removals included).
    """

    user: GroundUser
    stamp_ns: int
    version: int

    @property
    def user_id(self) -> str:
        """Return the user's id."""
        return self.user.user_id


@dataclass(frozen=True)
class Outcome:
    """
    What a call did with one entry.

    Parameters
    ----------
    index
        Position of the entry in its batch.
    user_id
        The entry's id as given (``str()`` of it if it was not a string).
    status
        ACCEPTED, UNCHANGED, INVALID, DUPLICATE, STALE or NOT_FOUND.
    version
        The id's stored version after the call; 0 if it was never stored.
    reason
        Why the entry was rejected; empty if it was not.

    """

    index: int
    user_id: str
    status: str
    version: int
    reason: str = ''

    @property
    def accepted(self) -> bool:
        """Return whether the entry is stored as given (ACCEPTED or UNCHANGED)."""
        return self.status in (ACCEPTED, UNCHANGED)


@dataclass(frozen=True)
class _Entry:
    """A row: a live user, or a tombstone (``user`` None) keeping the version and time."""

    user_id: str
    user: typing.Optional[GroundUser]
    stamp_ns: int
    version: int


def check_user_id(user_id: typing.Any) -> str:
    """
    Return ``user_id`` if it is a valid id, else raise InvalidInputError saying why.

    Valid: a string that is not empty or only white space, valid UTF-8 and at most
    ``MAX_ID_BYTES`` bytes long in UTF-8.
    """
    if not isinstance(user_id, str) or not user_id.strip():
        raise InvalidInputError(f'user id must be a non-empty string, got {short_id(user_id)}')
    try:
        size = len(user_id.encode('utf-8'))
    except UnicodeEncodeError as err:
        raise InvalidInputError(f'user {short_id(user_id)}: id is not valid UTF-8') from err
    if size > MAX_ID_BYTES:
        raise InvalidInputError(f'user {short_id(user_id)}: id is {size} bytes long, more than '
                                f'the {MAX_ID_BYTES} bytes allowed')
    return user_id


def _stamp_ns(report: UserReport, now_ns: int, max_future_ns: int) -> int:
    uid = short_id(report.user_id)
    sec = integer(report.stamp_sec, f'user {uid}: report time stamp_sec', lo=0)
    nsec = integer(report.stamp_nanosec, f'user {uid}: report time stamp_nanosec', lo=0,
                   hi=_NS_PER_S - 1)
    stamp = sec * _NS_PER_S + nsec
    if stamp == 0:
        return now_ns
    if stamp > now_ns + max_future_ns:
        raise InvalidInputError(
            f'user {uid}: report time {stamp / _NS_PER_S:.9f} s is '
            f'{(stamp - now_ns) / _NS_PER_S:.3f} s ahead of the registry clock, more than '
            f'max_future_s = {max_future_ns / _NS_PER_S:g} s')
    return stamp


def validate_report(report: UserReport, bounds: Bounds, now_ns: int,
                    max_future_s: float) -> typing.Tuple[GroundUser, int]:
    """
    Validate one report; return (user, report time [ns]).

    Parameters
    ----------
    report
        The entry.
    bounds
        Accepted positions.
    now_ns
        The registry clock [ns]; also the time of a report whose time is unset.
    max_future_s
        How far the report time may be ahead of ``now_ns`` [s].

    Raises
    ------
    InvalidInputError
        Naming the user and the bad field (see the module docstring for the rules).

    """
    uid = check_user_id(report.user_id)
    frame = report.frame_id
    if not isinstance(frame, str) or frame not in ('', MAP_FRAME):
        raise InvalidInputError(f'user {short_id(uid)}: frame {short_id(frame)} is not '
                                f"accepted: positions must be in the '{MAP_FRAME}' frame "
                                f'(an empty frame id means {MAP_FRAME})')
    user = GroundUser(uid, report.x_m, report.y_m, report.z_m, report.w, report.dwell_s)
    outside = bounds.violation(user.x_m, user.y_m, user.z_m)
    if outside:
        raise InvalidInputError(f'user {short_id(uid)}: position {outside} (the registry '
                                f'bounds: {bounds.describe()})')
    return user, _stamp_ns(report, now_ns, int(round(max_future_s * _NS_PER_S)))


class RegistryStore:
    """
    The registered users, kept in memory and persisted to a SQLite file (see the module).

    Parameters
    ----------
    path
        Database file (created with its folder if missing); empty: in memory only, lost
        when closed (tests and the demo).
    bounds
        Accepted positions (applied to new reports; settable).
    max_future_s
        How far a report time may be ahead of the caller's clock [s], >= 0 (settable).

    Raises
    ------
    RegistryStoreError
        If the file cannot be created, opened, locked or read, is not a registry database,
        or holds a row that breaks the rules (the message names the file and the row).

    """

    def __init__(self, path: str = '', bounds: Bounds = Bounds(),
                 max_future_s: float = 60.0) -> None:
        self.path = str(path)
        self.bounds = bounds
        self.max_future_s = real(max_future_s, 'max_future_s', lo=0.0, unit='s')
        self._lock = threading.Lock()
        self._entries: typing.Dict[str, _Entry] = {}
        self._live = 0
        self._conn = self._open()

    def _where(self) -> str:
        return f'registry database {self.path}' if self.path else 'registry database (memory)'

    def _open(self) -> sqlite3.Connection:
        if self.path:
            try:
                pathlib.Path(self.path).parent.mkdir(parents=True, exist_ok=True)
            except OSError as err:
                raise RegistryStoreError(f'{self._where()}: cannot create its folder: '
                                         f'{err}') from err
        conn = None
        try:
            conn = sqlite3.connect(self.path or ':memory:', timeout=LOCK_TIMEOUT_S,
                                   isolation_level=None, check_same_thread=False)
            conn.execute('PRAGMA locking_mode=EXCLUSIVE')
            mode = conn.execute('PRAGMA journal_mode=WAL').fetchone()[0]
            if self.path and str(mode).lower() != 'wal':
                raise RegistryStoreError(f'{self._where()}: cannot use WAL mode (got {mode})')
            conn.execute('PRAGMA synchronous=FULL')
            # Takes the exclusive lock now: a second registry on this file fails here.
            conn.execute('BEGIN EXCLUSIVE')
            for statement in _SCHEMA:
                conn.execute(statement)
            row = conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
            if row is None:
                conn.execute("INSERT INTO meta (key, value) VALUES ('schema_version', ?)",
                             (str(SCHEMA_VERSION),))
            elif row[0] != str(SCHEMA_VERSION):
                self._migrate(conn, row[0])
            conn.execute('COMMIT')
            check = conn.execute('PRAGMA quick_check').fetchall()
            if check != [('ok',)]:
                raise RegistryStoreError(f'{self._where()}: integrity check failed: '
                                         + '; '.join(str(r[0]) for r in check[:5]))
            rows = conn.execute('SELECT id, removed, x_m, y_m, z_m, w, stamp_ns, version, '
                                'dwell_s FROM users').fetchall()
        except sqlite3.Error as err:
            if conn is not None:
                conn.close()
            hint = ' (is another user_registry using it?)' if 'locked' in str(err) else ''
            raise RegistryStoreError(f'{self._where()}: {err}{hint}') from err
        except RegistryStoreError:
            conn.close()
            raise
        try:
            for row in rows:
                entry = self._entry_from_row(row)
                self._entries[entry.user_id] = entry
        except RegistryStoreError:
            conn.close()
            raise
        self._live = sum(1 for e in self._entries.values() if e.user is not None)
        return conn

    def _migrate(self, conn: sqlite3.Connection, found: str) -> None:
        """
        Bring a file of schema version ``found`` to SCHEMA_VERSION (caller's transaction).

        Raises RegistryStoreError for a version this registry cannot migrate (newer, or
        unknown) or if a step fails; the caller then rolls back: the file is unchanged.
        """
        try:
            version = int(found)
        except (TypeError, ValueError):
            version = None
        if version not in _MIGRATIONS:
            raise RegistryStoreError(
                f'{self._where()}: schema version {found}, this registry reads version '
                f'{SCHEMA_VERSION} and migrates versions {", ".join(map(str, _MIGRATIONS))}')
        start = version
        try:
            while version < SCHEMA_VERSION:
                for statement in _MIGRATIONS[version]:
                    conn.execute(statement)
                version += 1
            conn.execute("UPDATE meta SET value = ? WHERE key = 'schema_version'",
                         (str(SCHEMA_VERSION),))
        except sqlite3.Error as err:
            raise RegistryStoreError(
                f'{self._where()}: migrating schema version {start} to {SCHEMA_VERSION} '
                f'failed at version {version}, the file is unchanged: {err}') from err

    def _entry_from_row(self, row: tuple) -> _Entry:
        uid, removed, x, y, z, w, stamp, version, dwell = row
        try:
            check_user_id(uid)
            integer(stamp, 'stamp_ns', lo=0)
            integer(version, 'version', lo=1)
            user = None if removed else GroundUser(uid, x, y, z, w, dwell)
        except InvalidInputError as err:
            raise RegistryStoreError(
                f'{self._where()}: the row of user {short_id(uid)} is corrupt: {err}') from err
        return _Entry(uid, user, stamp, version)

    # -- reading ------------------------------------------------------------------------

    def users(self) -> typing.List[StoredUser]:
        """Return the registered (not removed) users, sorted by id."""
        with self._lock:
            return [StoredUser(e.user, e.stamp_ns, e.version)
                    for _, e in sorted(self._entries.items()) if e.user is not None]

    def get(self, user_id: str) -> typing.Optional[StoredUser]:
        """Return the registered user ``user_id``, or None (never stored, or removed)."""
        with self._lock:
            e = self._entries.get(user_id)
        return None if e is None or e.user is None else StoredUser(e.user, e.stamp_ns,
                                                                   e.version)

    def version(self, user_id: str) -> int:
        """Return the stored version of ``user_id``, removals included; 0 if never stored."""
        with self._lock:
            e = self._entries.get(user_id)
        return 0 if e is None else e.version

    def __len__(self) -> int:
        """Return the number of registered (not removed) users."""
        return self._live

    # -- writing ------------------------------------------------------------------------

    def register(self, reports: typing.Sequence[UserReport],
                 now_ns: int) -> typing.List[Outcome]:
        """
        Validate and upsert one batch in one transaction; return one Outcome per entry.

        Parameters
        ----------
        reports
            The batch.
        now_ns
            The registry clock [ns] (time of the reports whose time is unset).

        Raises
        ------
        RegistryStoreError
            If the write fails; then nothing of the batch is stored.

        """
        return self.register_many([reports], now_ns)[0]

    def register_many(self, batches: typing.Sequence[typing.Sequence[UserReport]],
                      now_ns: int) -> typing.List[typing.List[Outcome]]:
        """
        Apply several batches in order, in one transaction (one fsync for all).

        Each batch follows the rules of :meth:`register` on its own (the duplicate-id rule
        applies within a batch, not across batches: a later batch sees the earlier ones).
        Returns the outcomes per batch; raises RegistryStoreError, with nothing stored, if
        the write fails.
        """
        with self._lock:
            self._check_open()
            work: typing.Dict[str, _Entry] = {}
            results = [self._plan_batch(batch, now_ns, work) for batch in batches]
            self._commit(work)
            return results

    def remove(self, user_ids: typing.Sequence[str], now_ns: int) -> typing.List[Outcome]:
        """
        Remove users by id in one transaction; return one Outcome per entry.

        An id given twice is removed once (both entries are ACCEPTED). An id that is not
        registered (never, or already removed) is NOT_FOUND; a malformed one INVALID.

        Raises
        ------
        RegistryStoreError
            If the write fails; then nothing is removed.

        """
        with self._lock:
            self._check_open()
            work: typing.Dict[str, _Entry] = {}
            outcomes = []
            for i, uid in enumerate(user_ids):
                label = uid if isinstance(uid, str) else str(uid)
                try:
                    check_user_id(uid)
                except InvalidInputError as err:
                    outcomes.append(Outcome(i, label, INVALID, 0, str(err)))
                    continue
                current = work.get(uid) or self._entries.get(uid)
                if uid in work:
                    outcomes.append(Outcome(i, uid, ACCEPTED, current.version))
                elif current is None or current.user is None:
                    outcomes.append(Outcome(i, uid, NOT_FOUND, 0 if current is None
                                            else current.version,
                                            f'user {short_id(uid)} is not registered'))
                else:
                    tomb = _Entry(uid, None, max(now_ns, current.stamp_ns), current.version + 1)
                    work[uid] = tomb
                    outcomes.append(Outcome(i, uid, ACCEPTED, tomb.version))
            self._commit(work)
            return outcomes

    def close(self) -> None:
        """Close the database (idempotent); later calls raise RegistryStoreError."""
        with self._lock:
            if self._conn is not None:
                self._conn.close()
                self._conn = None

    def _check_open(self) -> None:
        if self._conn is None:
            raise RegistryStoreError(f'{self._where()} is closed')

    def _plan_batch(self, batch: typing.Sequence[UserReport], now_ns: int,
                    work: typing.Dict[str, _Entry]) -> typing.List[Outcome]:
        """Decide each entry of one batch; put the changes into ``work``."""
        labels = [r.user_id if isinstance(r.user_id, str) else str(r.user_id) for r in batch]
        counts = collections.Counter(labels)
        bounds, max_future_s = self.bounds, self.max_future_s
        outcomes = []
        for i, (report, label) in enumerate(zip(batch, labels)):
            current = work.get(label) or self._entries.get(label)
            version = 0 if current is None else current.version
            try:
                user, stamp = validate_report(report, bounds, now_ns, max_future_s)
            except InvalidInputError as err:
                reason = str(err)
                if counts[label] > 1:
                    reason += f'; its id also appears {counts[label] - 1} more time(s) in ' \
                              'this batch'
                outcomes.append(Outcome(i, label, INVALID, version, reason))
                continue
            if counts[label] > 1:
                outcomes.append(Outcome(
                    i, label, DUPLICATE, version,
                    f'user {short_id(label)}: id appears {counts[label]} times in this batch '
                    '(none of them is stored)'))
                continue
            outcomes.append(self._decide(i, user, stamp, current, work))
        return outcomes

    @staticmethod
    def _decide(index: int, user: GroundUser, stamp: int, current: typing.Optional[_Entry],
                work: typing.Dict[str, _Entry]) -> Outcome:
        uid = user.user_id
        if current is None:
            work[uid] = _Entry(uid, user, stamp, 1)
            return Outcome(index, uid, ACCEPTED, 1)
        if current.user is None and stamp <= current.stamp_ns:
            return Outcome(index, uid, STALE, current.version,
                           f'user {short_id(uid)}: report time {stamp / _NS_PER_S:.9f} s is '
                           f'not newer than its removal at {current.stamp_ns / _NS_PER_S:.9f} '
                           f's (version {current.version})')
        if current.user is not None and stamp < current.stamp_ns:
            return Outcome(index, uid, STALE, current.version,
                           f'user {short_id(uid)}: report time {stamp / _NS_PER_S:.9f} s is '
                           f'older than the stored one, {current.stamp_ns / _NS_PER_S:.9f} s '
                           f'(version {current.version})')
        if current.user == user and stamp == current.stamp_ns:
            return Outcome(index, uid, UNCHANGED, current.version)
        work[uid] = _Entry(uid, user, stamp, current.version + 1)
        return Outcome(index, uid, ACCEPTED, current.version + 1)

    def _commit(self, work: typing.Dict[str, _Entry]) -> None:
        """Write ``work`` in one transaction, then apply it in memory (caller holds the lock)."""
        if not work:
            return
        rows = []
        for e in work.values():
            u = e.user
            if u is None:
                rows.append((e.user_id, 1, None, None, None, None, e.stamp_ns, e.version, 0.0))
            else:
                rows.append((e.user_id, 0, u.x_m, u.y_m, u.z_m, u.w, e.stamp_ns, e.version,
                             u.dwell_s))
        conn = self._conn
        try:
            conn.execute('BEGIN IMMEDIATE')
            conn.executemany(_UPSERT, rows)
            conn.execute('COMMIT')
        except sqlite3.Error as err:
            try:
                if conn.in_transaction:
                    conn.execute('ROLLBACK')
            except sqlite3.Error:
                pass
            raise RegistryStoreError(f'{self._where()}: write failed, nothing of this call was '
                                     f'stored: {err}') from err
        for uid, e in work.items():
            before = self._entries.get(uid)
            self._live += (e.user is not None) - (before is not None and before.user is not None)
            self._entries[uid] = e
