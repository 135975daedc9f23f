"""
The registry store (core, no ROS): rules checked by hand, reload, and crash safety.

The crash test runs a writer in a subprocess that registers batches and prints an
acknowledgement after each call returns; the writer is killed with SIGKILL at a random
moment and the file reopened: every acknowledged batch must be there, exactly once and
intact, and the batch in flight entirely or not at all.
"""

import math
import os
import pathlib
import random
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from registry_v1 import make_v1_database

from uav_priority_planner.core.registry_store import (
    ACCEPTED, Bounds, DUPLICATE, INVALID, MAX_ID_BYTES, NOT_FOUND, RegistryStore,
    RegistryStoreError, STALE, UNCHANGED, UserReport)

#: The package's source folder (holds uav_priority_planner/): the crash test's writer imports
#: the store from there.
PACKAGE_DIR = pathlib.Path(__file__).resolve().parents[2]
S = 1_000_000_000           # ns per s
NOW = 1_700_000_000 * S     # the caller's clock in these tests [ns]


def _report(uid, x=1.0, y=2.0, z=0.0, w=0.5, sec=1_600_000_000, nsec=0, frame='map',
            dwell=0.0):
    return UserReport(uid, x, y, z, w, sec, nsec, frame, dwell)


def _state(store):
    return {r.user_id: (r.user.x_m, r.user.y_m, r.user.z_m, r.user.w, r.stamp_ns, r.version)
            for r in store.users()}


@pytest.fixture
def db(tmp_path):
    return str(tmp_path / 'registry.db')


def test_upsert_versions_and_report_times_by_hand(db):
    store = RegistryStore(db)
    (o,) = store.register([_report('a', x=1.0, sec=100)], NOW)
    assert (o.status, o.version) == (ACCEPTED, 1)
    # Newer: replaces, version 2.
    (o,) = store.register([_report('a', x=2.0, sec=101)], NOW)
    assert (o.status, o.version) == (ACCEPTED, 2)
    # Older: stale, nothing changes.
    (o,) = store.register([_report('a', x=3.0, sec=100, nsec=999_999_999)], NOW)
    assert (o.status, o.version) == (STALE, 2)
    assert 'older than the stored one' in o.reason and not o.accepted
    assert _state(store) == {'a': (2.0, 2.0, 0.0, 0.5, 101 * S, 2)}
    # Same time, identical: acknowledged, nothing written, version unchanged.
    (o,) = store.register([_report('a', x=2.0, sec=101)], NOW)
    assert (o.status, o.version) == (UNCHANGED, 2) and o.accepted
    # Same time, different: the later arrival wins.
    (o,) = store.register([_report('a', x=4.0, sec=101)], NOW)
    assert (o.status, o.version) == (ACCEPTED, 3)
    # Unset time (0 s, 0 ns): stamped with the caller's clock.
    (o,) = store.register([_report('b', sec=0, nsec=0)], NOW)
    assert store.get('b').stamp_ns == NOW
    # "Still here" with the same position but a newer time: a change (version 4).
    (o,) = store.register([_report('a', x=4.0, sec=102)], NOW)
    assert (o.status, o.version) == (ACCEPTED, 4)
    assert _state(store) == {'a': (4.0, 2.0, 0.0, 0.5, 102 * S, 4),
                             'b': (1.0, 2.0, 0.0, 0.5, NOW, 1)}
    store.close()
    assert _state(RegistryStore(db)) == {'a': (4.0, 2.0, 0.0, 0.5, 102 * S, 4),
                                         'b': (1.0, 2.0, 0.0, 0.5, NOW, 1)}


@pytest.mark.parametrize('bad,reason', [
    (_report('nan', x=math.nan), 'user nan: x_m must be a finite number [m], got nan'),
    (_report('inf', y=math.inf), 'user inf: y_m must be a finite number [m], got inf'),
    (_report('-inf', z=-math.inf), 'user -inf: z_m must be a finite number [m], got -inf'),
    (_report('obj', x=object()), 'user obj: x_m must be a finite number [m], got <object'),
    (_report('text', x='1.0'), "user text: x_m must be a finite number [m], got '1.0'"),
    (_report('bool', y=True), 'user bool: y_m must be a finite number [m], got True'),
    (_report('w0', w=0.0), 'priority w must be a finite number in (0, 1], got 0.0'),
    (_report('w-', w=-0.5), 'priority w must be a finite number in (0, 1], got -0.5'),
    (_report('w15', w=1.5), 'priority w must be a finite number in (0, 1], got 1.5'),
    (_report('wnan', w=math.nan), 'priority w must be a finite number in (0, 1], got nan'),
    (_report(''), 'non-empty'),
    (_report('   '), 'non-empty'),
    (_report(None), 'non-empty'),
    (_report('\ud800'), 'not valid UTF-8'),
    (_report('e' * (MAX_ID_BYTES + 1)), f'more than the {MAX_ID_BYTES} bytes allowed'),
    (_report('\u00e9' * (MAX_ID_BYTES // 2 + 1)), f'{MAX_ID_BYTES + 2} bytes long'),
    (_report('odom', frame='odom'), "frame 'odom' is not accepted"),
    (_report('frame-none', frame=None), 'is not accepted'),
    (_report('east', x=10000.5), 'x = 10000.5 m is outside [-10000, 10000] m'),
    (_report('deep', z=-100.5), 'z = -100.5 m is outside [-100, 1000] m'),
    (_report('huge', y=1e308), 'y = 1e+308 m is outside'),
    (_report('negative-time', sec=-1), 'report time stamp_sec must be an integer >= 0, got -1'),
    (_report('nsec', nsec=S), 'report time stamp_nanosec must be an integer in [0, 999999999], '
                              'got 1000000000'),
    (_report('future', sec=NOW // S + 61), 'ahead of the registry clock'),
    (_report('float-time', sec=1.5), 'stamp_sec must be an integer >= 0, got 1.5'),
    (_report('bool-time', nsec=True), 'stamp_nanosec must be an integer in [0, 999999999], '
                                      'got True'),
    (_report('dwell-neg', dwell=-1.0), 'dwell_s must be a finite number >= 0 s, got -1.0'),
    (_report('dwell-neg0', dwell=-1e-9), 'dwell_s must be a finite number >= 0 s, got -1e-09'),
    (_report('dwell-nan', dwell=math.nan), 'dwell_s must be a finite number >= 0 s, got nan'),
    (_report('dwell-inf', dwell=math.inf), 'dwell_s must be a finite number >= 0 s, got inf'),
    (_report('dwell-obj', dwell='long'), "dwell_s must be a finite number >= 0 s, got 'long'"),
])
def test_each_bad_entry_is_rejected_with_its_reason_and_the_rest_is_stored(db, bad, reason):
    store = RegistryStore(db)
    store.register([_report('keep', x=7.0, sec=50)], NOW)
    before = _state(store)
    good = _report('good', x=-3.0)
    outcomes = store.register([good, bad, _report('keep', x=8.0, sec=49)], NOW)
    assert [o.index for o in outcomes] == [0, 1, 2]
    assert outcomes[0].status == ACCEPTED
    assert outcomes[2].status == STALE
    assert outcomes[1].status == INVALID and reason in outcomes[1].reason, outcomes[1].reason
    after = _state(store)
    assert after.pop('good') == (-3.0, 2.0, 0.0, 0.5, 1_600_000_000 * S, 1)
    assert after == before
    store.close()
    reopened = _state(RegistryStore(db))
    reopened.pop('good')
    assert reopened == before


def test_exactly_max_id_bytes_is_accepted_and_long_ids_are_cut_in_reasons(db):
    store = RegistryStore(db)
    longest = '\u00e9' * (MAX_ID_BYTES // 2)       # 256 bytes in UTF-8
    (o,) = store.register([_report(longest)], NOW)
    assert o.status == ACCEPTED
    (o,) = store.register([_report('x' * 10_000, w=2.0)], NOW)
    assert o.status == INVALID and o.user_id == 'x' * 10_000
    assert '(10000 bytes)' in o.reason and len(o.reason) < 200
    store.close()
    assert [r.user_id for r in RegistryStore(db).users()] == [longest]


def test_duplicate_ids_in_one_batch_are_all_rejected(db):
    store = RegistryStore(db)
    store.register([_report('d', x=1.0, sec=10)], NOW)
    outcomes = store.register([_report('d', x=2.0, sec=20), _report('new'),
                               _report('d', x=3.0, sec=30), _report('e', w=9.0),
                               _report('e')], NOW)
    assert [o.status for o in outcomes] == [DUPLICATE, ACCEPTED, DUPLICATE, INVALID, DUPLICATE]
    assert 'appears 2 times in this batch' in outcomes[0].reason
    assert 'also appears 1 more time' in outcomes[3].reason
    assert outcomes[0].version == 1     # the stored version, unchanged
    assert _state(store) == {'d': (1.0, 2.0, 0.0, 0.5, 10 * S, 1),
                             'new': (1.0, 2.0, 0.0, 0.5, 1_600_000_000 * S, 1)}


def test_separate_batches_of_one_call_apply_in_order(db):
    store = RegistryStore(db)
    results = store.register_many([[_report('t', x=1.0, sec=1)], [_report('t', x=2.0, sec=2)],
                                   [_report('t', x=0.0, sec=1)]], NOW)
    assert [r[0].status for r in results] == [ACCEPTED, ACCEPTED, STALE]
    assert [r[0].version for r in results] == [1, 2, 2]
    assert _state(store) == {'t': (2.0, 2.0, 0.0, 0.5, 2 * S, 2)}


def test_removal_is_explicit_keeps_the_version_and_blocks_older_reports(db):
    store = RegistryStore(db)
    store.register([_report('r', sec=10), _report('s', sec=10)], NOW)
    outcomes = store.remove(['r', 'r', 'nobody', '', 'x' * 300], NOW)
    assert [o.status for o in outcomes] == [ACCEPTED, ACCEPTED, NOT_FOUND, INVALID, INVALID]
    assert outcomes[0].version == outcomes[1].version == 2
    assert "'nobody' is not registered" in outcomes[2].reason
    assert store.get('r') is None and store.version('r') == 2 and len(store) == 1
    (o,) = store.remove(['r'], NOW)
    assert o.status == NOT_FOUND and o.version == 2
    # A delayed report older than the removal does not bring the user back ...
    (o,) = store.register([_report('r', sec=NOW // S - 1)], NOW)
    assert o.status == STALE and 'not newer than its removal' in o.reason
    # ... and neither does one as old as the removal; a newer one does, with version 3.
    (o,) = store.register([_report('r', sec=NOW // S)], NOW)
    assert o.status == STALE
    (o,) = store.register([_report('r', sec=NOW // S, nsec=1)], NOW)
    assert (o.status, o.version) == (ACCEPTED, 3)
    store.remove(['s'], NOW)
    store.close()
    again = RegistryStore(db)
    assert _state(again) == {'r': (1.0, 2.0, 0.0, 0.5, NOW + 1, 3)}
    assert again.version('s') == 2 and again.get('s') is None
    (o,) = again.register([_report('s', sec=NOW // S - 5)], NOW)
    assert o.status == STALE


def test_reload_keeps_every_entry_and_ignores_new_bounds(db):
    store = RegistryStore(db)
    reports = [_report(f'u{i}', x=float(i), y=-float(i), z=0.5 * i, w=(i + 1) / 50.0,
                       sec=1000 + i, nsec=i) for i in range(50)]
    assert all(o.status == ACCEPTED for o in store.register(reports, NOW))
    store.register([_report('u3', x=9.0, sec=2000)], NOW)
    before = _state(store)
    store.close()
    with pytest.raises(RegistryStoreError, match='closed'):
        store.register([_report('late')], NOW)
    tight = Bounds(-1.0, 1.0, -1.0, 1.0, 0.0, 1.0)
    again = RegistryStore(db, tight)
    assert _state(again) == before and len(again) == 50
    assert before['u3'] == (9.0, 2.0, 0.0, 0.5, 2000 * S, 2)
    (o,) = again.register([_report('u49', x=49.0, y=-49.0, sec=5000)], NOW)
    assert o.status == INVALID and 'outside' in o.reason


def test_the_file_is_wal_fsynced_and_locked_against_a_second_registry(db):
    store = RegistryStore(db)
    assert store._conn.execute('PRAGMA journal_mode').fetchone()[0] == 'wal'
    assert store._conn.execute('PRAGMA synchronous').fetchone()[0] == 2      # FULL
    with pytest.raises(RegistryStoreError, match='another user_registry'):
        RegistryStore(db)
    store.close()
    RegistryStore(db).close()


def test_unreadable_and_corrupt_files_are_errors_naming_them(tmp_path):
    text = tmp_path / 'notes.db'
    text.write_text('not a database, just a long enough text to look like a header ' * 20)
    with pytest.raises(RegistryStoreError, match='notes.db'):
        RegistryStore(str(text))
    bad = tmp_path / 'bad.db'
    RegistryStore(str(bad)).close()
    conn = sqlite3.connect(bad)
    conn.execute("INSERT INTO users VALUES ('broken', 0, 1e999, 0, 0, 0.5, 1, 1, 0)")  # x = inf
    conn.commit()
    conn.close()
    with pytest.raises(RegistryStoreError, match=r"row of user 'broken' is corrupt.*finite"):
        RegistryStore(str(bad))
    other = tmp_path / 'other.db'
    RegistryStore(str(other)).close()
    conn = sqlite3.connect(other)
    conn.execute("UPDATE meta SET value = '99' WHERE key = 'schema_version'")
    conn.commit()
    conn.close()
    with pytest.raises(RegistryStoreError, match='schema version 99'):
        RegistryStore(str(other))


def test_the_schema_refuses_what_validation_would(db):
    RegistryStore(db).close()
    conn = sqlite3.connect(db)
    conn.execute("INSERT INTO users VALUES ('v', 0, 0, 0, 0, 0.5, 1, 5, 0)")
    conn.commit()
    for row in ["('nanx', 0, NULL, 0, 0, 0.5, 1, 1, 0)", "('w', 0, 0, 0, 0, 1.5, 1, 1, 0)",
                "('', 0, 0, 0, 0, 0.5, 1, 1, 0)", "('t', 0, 0, 0, 0, 0.5, -1, 1, 0)",
                "('d', 0, 0, 0, 0, 0.5, 1, 1, -0.5)", "('dn', 0, 0, 0, 0, 0.5, 1, 1, NULL)"]:
        with pytest.raises(sqlite3.IntegrityError):
            conn.execute(f'INSERT INTO users VALUES {row}')
    with pytest.raises(sqlite3.IntegrityError, match='version must increase'):
        conn.execute("UPDATE users SET version = 5 WHERE id = 'v'")
    conn.close()


class _FailingCommit:
    """A connection whose COMMIT fails, as on a full disk."""

    def __init__(self, conn):
        self._conn = conn

    def execute(self, sql, *args):
        if sql == 'COMMIT':
            raise sqlite3.OperationalError('database or disk is full (injected)')
        return self._conn.execute(sql, *args)

    def __getattr__(self, name):
        return getattr(self._conn, name)


def test_a_failed_write_keeps_nothing_of_the_call(db):
    store = RegistryStore(db)
    store.register([_report('a', x=1.0, sec=1)], NOW)
    before = _state(store)
    real = store._conn
    store._conn = _FailingCommit(real)
    with pytest.raises(RegistryStoreError, match='nothing of this call was stored.*full'):
        store.register([_report('a', x=2.0, sec=2), _report('b')], NOW)
    with pytest.raises(RegistryStoreError, match='nothing of this call was stored'):
        store.remove(['a'], NOW)
    assert _state(store) == before and store.version('b') == 0
    store._conn = real
    (o,) = store.register([_report('a', x=2.0, sec=2)], NOW)
    assert o.version == 2
    store.close()
    assert _state(RegistryStore(db)) == {'a': (2.0, 2.0, 0.0, 0.5, 2 * S, 2)}


def test_bounds_around_a_map_and_their_checks():
    box = Bounds(-1000.0, 1000.0, -1000.0, 1000.0, -10.0, 100.0)
    corners = np.array([[[-50.0, -20.0], [30.0, -20.0]], [[30.0, 40.0], [-50.0, 40.0]]])
    cut = box.around_map(corners, 10.0)
    assert cut == Bounds(-60.0, 40.0, -30.0, 50.0, -10.0, 100.0)
    assert cut.contains(-60.0, 50.0, 100.0) and not cut.contains(40.001, 0.0, 0.0)
    assert box.around_map(np.zeros((0, 4, 2)), 10.0) is box
    far = box.around_map(corners + 5000.0, 0.0)
    assert far.is_empty()
    store = RegistryStore('', far)
    (o,) = store.register([_report('anywhere', x=0.0, y=0.0)], NOW)
    assert o.status == INVALID and 'outside' in o.reason
    with pytest.raises(Exception, match='x_min_m .* must be less than x_max_m'):
        Bounds(5.0, 5.0).check()
    with pytest.raises(Exception, match='y_max_m must be a finite number'):
        Bounds(y_max_m=math.nan)
    with pytest.raises(Exception, match='map margin must be a finite number >= 0 m, got -1.0'):
        box.around_map(corners, -1.0)


# -- dwell time, and files of the previous schema -----------------------------------------

def _dwells(store):
    return {r.user_id: (r.user.dwell_s, r.stamp_ns, r.version) for r in store.users()}


def _raw(path, sql):
    conn = sqlite3.connect(path)
    try:
        return conn.execute(sql).fetchall()
    finally:
        conn.close()


V1_ROWS = [('a', 0, 1.0, 2.0, 3.0, 0.5, 100 * S, 3),
           ('b', 0, -4.0, 5.0, 0.0, 1.0, 200 * S, 1),
           ('gone', 1, None, None, None, None, 300 * S, 2)]


def test_a_schema_version_1_file_opens_keeps_its_users_and_reads_dwell_0(tmp_path):
    path = str(tmp_path / 'v1.db')
    make_v1_database(path, V1_ROWS)
    store = RegistryStore(path)
    assert _state(store) == {'a': (1.0, 2.0, 3.0, 0.5, 100 * S, 3),
                             'b': (-4.0, 5.0, 0.0, 1.0, 200 * S, 1)}
    assert _dwells(store) == {'a': (0.0, 100 * S, 3), 'b': (0.0, 200 * S, 1)}
    # The tombstone kept its version and removal time.
    assert store.get('gone') is None and store.version('gone') == 2
    (o,) = store.register([_report('gone', sec=300)], NOW)
    assert (o.status, o.version) == (STALE, 2)
    # A migrated user takes a dwell time: same report time, only the dwell differs: a change.
    (o,) = store.register([_report('a', 1.0, 2.0, 3.0, 0.5, sec=100, dwell=45.0)], NOW)
    assert (o.status, o.version) == (ACCEPTED, 4)
    store.close()
    # The file is now of version 2, laid out as a new file is, its rules in force.
    assert _raw(path, "SELECT value FROM meta WHERE key = 'schema_version'") == [('2',)]
    fresh = str(tmp_path / 'fresh.db')
    RegistryStore(fresh).close()
    assert _raw(path, 'PRAGMA table_info(users)') == _raw(fresh, 'PRAGMA table_info(users)')
    assert _raw(path, 'SELECT id, removed, dwell_s, version FROM users ORDER BY id') == [
        ('a', 0, 45.0, 4), ('b', 0, 0.0, 1), ('gone', 1, 0.0, 2)]
    conn = sqlite3.connect(path)
    with pytest.raises(sqlite3.IntegrityError):
        conn.execute("INSERT INTO users VALUES ('neg', 0, 0, 0, 0, 0.5, 1, 1, -1)")
    with pytest.raises(sqlite3.IntegrityError, match='version must increase'):
        conn.execute("UPDATE users SET version = 1 WHERE id = 'a'")
    conn.close()
    again = RegistryStore(path)
    assert _dwells(again) == {'a': (45.0, 100 * S, 4), 'b': (0.0, 200 * S, 1)}
    again.close()


def test_a_failed_migration_leaves_the_version_1_file_as_it_was(tmp_path, monkeypatch):
    from uav_priority_planner.core import registry_store
    path = str(tmp_path / 'v1.db')
    make_v1_database(path, V1_ROWS)
    before = (_raw(path, 'PRAGMA table_info(users)'), _raw(path, 'SELECT * FROM users'))
    # The real step runs, then one fails: the transaction must take the first one back.
    steps = registry_store._MIGRATIONS[1] + ('INSERT INTO no_such_table VALUES (1)',)
    monkeypatch.setitem(registry_store._MIGRATIONS, 1, steps)
    with pytest.raises(RegistryStoreError,
                       match=r'v1.db: migrating schema version 1 to 2 failed.*no_such_table'):
        RegistryStore(path)
    assert _raw(path, "SELECT value FROM meta WHERE key = 'schema_version'") == [('1',)]
    assert (_raw(path, 'PRAGMA table_info(users)'), _raw(path, 'SELECT * FROM users')) == before
    monkeypatch.undo()
    store = RegistryStore(path)
    assert _dwells(store) == {'a': (0.0, 100 * S, 3), 'b': (0.0, 200 * S, 1)}
    store.close()


def test_a_newer_schema_version_is_refused_and_left_unchanged(tmp_path):
    path = str(tmp_path / 'v3.db')
    RegistryStore(path).close()
    conn = sqlite3.connect(path)
    conn.execute("UPDATE meta SET value = '3' WHERE key = 'schema_version'")
    conn.execute("INSERT INTO users VALUES ('u', 0, 0, 0, 0, 0.5, 1, 1, 2.0)")
    conn.commit()
    conn.close()
    before = (_raw(path, 'SELECT * FROM meta'), _raw(path, 'SELECT * FROM users'))
    with pytest.raises(RegistryStoreError,
                       match=r'v3.db: schema version 3, this registry reads version 2'):
        RegistryStore(path)
    assert (_raw(path, 'SELECT * FROM meta'), _raw(path, 'SELECT * FROM users')) == before


def test_dwell_round_trips_and_a_dwell_only_change_is_a_new_version(db):
    store = RegistryStore(db)
    third = 1.0 / 3.0                          # not a short decimal: stored without loss
    outcomes = store.register([_report('d', sec=10, dwell=30.0), _report('neg', dwell=-2.0),
                               _report('nan', dwell=math.nan), _report('z', sec=10),
                               _report('t', sec=10, dwell=third)], NOW)
    assert [(o.status, o.version) for o in outcomes] == [
        (ACCEPTED, 1), (INVALID, 0), (INVALID, 0), (ACCEPTED, 1), (ACCEPTED, 1)]
    assert 'user neg: dwell_s must be a finite number >= 0 s, got -2.0' in outcomes[1].reason
    assert 'user nan: dwell_s must be a finite number >= 0 s, got nan' in outcomes[2].reason
    # Same time, identical, dwell included: acknowledged, nothing written.
    (o,) = store.register([_report('d', sec=10, dwell=30.0)], NOW)
    assert (o.status, o.version) == (UNCHANGED, 1)
    # Same time, only the dwell differs: the later arrival wins.
    (o,) = store.register([_report('d', sec=10, dwell=12.5)], NOW)
    assert (o.status, o.version) == (ACCEPTED, 2)
    # Newer, only the dwell differs: a change too (back to instantaneous, then 1 ms).
    (o,) = store.register([_report('d', sec=11, dwell=0.0)], NOW)
    assert (o.status, o.version) == (ACCEPTED, 3)
    (o,) = store.register([_report('d', sec=12, dwell=1e-3)], NOW)
    assert (o.status, o.version) == (ACCEPTED, 4)
    # Older, with another dwell: stale, nothing changes.
    (o,) = store.register([_report('d', sec=11, dwell=99.0)], NOW)
    assert (o.status, o.version) == (STALE, 4)
    # A removed user registered again takes the dwell of the new report.
    store.remove(['z'], NOW)
    (o,) = store.register([_report('z', sec=NOW // S + 1, dwell=7.25)], NOW)
    assert (o.status, o.version) == (ACCEPTED, 3)
    expected = {'d': (1e-3, 12 * S, 4), 't': (third, 10 * S, 1), 'z': (7.25, NOW + S, 3)}
    assert _dwells(store) == expected
    store.close()
    again = RegistryStore(db)
    assert _dwells(again) == expected
    assert again.get('t').user.dwell_s == third                # bit for bit
    again.close()
    assert _raw(db, 'SELECT id, dwell_s FROM users ORDER BY id') == [
        ('d', 1e-3), ('t', third), ('z', 7.25)]


@pytest.mark.parametrize('value,reason', [
    ('1e999', 'dwell_s must be a finite number >= 0 s, got inf'),
    ("'long'", "dwell_s must be a finite number >= 0 s, got 'long'")])
def test_a_stored_dwell_that_breaks_the_rules_is_an_error_naming_it(tmp_path, value, reason):
    path = str(tmp_path / 'dwell.db')
    RegistryStore(path).close()
    conn = sqlite3.connect(path)
    conn.execute(f"INSERT INTO users VALUES ('slow', 0, 0, 0, 0, 0.5, 1, 1, {value})")
    conn.commit()
    conn.close()
    with pytest.raises(RegistryStoreError, match=f"dwell.db: the row of user 'slow' is "
                                                 f'corrupt: .*{reason}'):
        RegistryStore(path)


# -- crash safety ------------------------------------------------------------------------

#: Batches: BATCH_NEW new users each, plus an update of one of HOT users.
BATCH_NEW = 20
HOT = 5
CRASH_RUNS = 6

_WRITER = textwrap.dedent("""
    import sys
    from uav_priority_planner.core.registry_store import RegistryStore, UserReport
    path, first, n_new, hot = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
    store = RegistryStore(path)
    print('OPEN', len(store), flush=True)
    k = first
    while True:
        batch = [UserReport(f'b{k}-{j}', float(k), float(j), 0.0, (j + 1) / n_new, k, 0)
                 for j in range(n_new)]
        batch.append(UserReport(f'hot-{k % hot}', float(k), -1.0, 0.0, 1.0, k, 0))
        outcomes = store.register(batch, 10**18)
        assert all(o.status == 'accepted' for o in outcomes), outcomes
        # One write per line: a kill can then cut a line only at its end.
        sys.stdout.write(f'ACK {k}\\n')
        sys.stdout.flush()
        k += 1
""")


def _expected(last):
    """Return the state after batches 1..last of the writer."""
    state = {}
    for k in range(1, last + 1):
        for j in range(BATCH_NEW):
            state[f'b{k}-{j}'] = (float(k), float(j), 0.0, (j + 1) / BATCH_NEW, k * S, 1)
        version = sum(1 for i in range(1, k + 1) if i % HOT == k % HOT)
        state[f'hot-{k % HOT}'] = (float(k), -1.0, 0.0, 1.0, k * S, version)
    return state


def test_sigkill_during_a_stream_of_batches_loses_no_acknowledged_batch(tmp_path):
    path = str(tmp_path / 'crash.db')
    rng = random.Random(6)
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(
        [str(PACKAGE_DIR)] + [p for p in [env.get('PYTHONPATH')] if p])
    committed = 0
    report = []
    for run in range(CRASH_RUNS):
        kill_after = rng.randint(3, 40)
        proc = subprocess.Popen([sys.executable, '-c', _WRITER, path, str(committed + 1),
                                 str(BATCH_NEW), str(HOT)], env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        acked = committed
        try:
            opened = proc.stdout.readline().split()
            assert opened[:1] == ['OPEN'], proc.stderr.read()
            assert int(opened[1]) == len(_expected(committed)), 'reload lost users'
            deadline = time.monotonic() + 30.0
            while acked < committed + kill_after and time.monotonic() < deadline:
                words = proc.stdout.readline().split()
                assert words[:1] == ['ACK'], (words, proc.stderr.read())
                acked = int(words[1])
            # Land the kill anywhere in the next batch's write (one takes about 1 ms).
            time.sleep(rng.random() * 0.002)
            os.kill(proc.pid, signal.SIGKILL)
        finally:
            proc.kill()
            proc.wait(timeout=10)
        assert proc.returncode == -signal.SIGKILL
        # Acknowledgements printed after the last one read were acknowledged too; a line
        # the kill cut short (no newline yet) is left out: the in-flight check covers it.
        for line in proc.stdout.read().split('\n')[:-1]:
            if line.startswith('ACK'):
                acked = int(line.split()[1])
        store = RegistryStore(path)
        state = _state(store)
        store.close()
        # The batch in flight at the kill is there entirely or not at all.
        in_flight = f'b{acked + 1}-0' in state
        committed = acked + 1 if in_flight else acked
        assert state == _expected(committed), f'run {run}: acknowledged {acked}'
        report.append((acked - (report[-1][1] if report else 0), committed, in_flight))
    print(f'\n[crash] {CRASH_RUNS} SIGKILLs: (batches acknowledged in the run, batches stored '
          f'in total, in-flight batch stored) = {report}')
    assert committed >= CRASH_RUNS * 3
