"""
A registry file as the schema version 1 user registry wrote it, for the migration tests.

Used by the registry store's tests (core/test_registry_store.py) and the user_registry
node's (ros/test_user_registry.py). A helper of the tests (not a test file): import it by
name, the package tests' conftest.py puts this folder on sys.path.
"""

import sqlite3

#: Schema version 1 as released (before dwell_s), copied from git (``git show
#: 6216127:.../core/registry_store.py``, ``_SCHEMA`` and the version row ``_open`` wrote):
#: files that registry wrote must still open.
V1_SCHEMA = (
    """CREATE TABLE IF NOT EXISTS meta (
    key TEXT PRIMARY KEY NOT NULL,
    value TEXT NOT NULL
)""",
    """CREATE TABLE IF NOT EXISTS users (
    id TEXT PRIMARY KEY NOT NULL
        CHECK (length(CAST(id AS BLOB)) BETWEEN 1 AND 256),
    removed INTEGER NOT NULL CHECK (removed IN (0, 1)),
    x_m REAL,
    y_m REAL,
    z_m REAL,
    w REAL,
    stamp_ns INTEGER NOT NULL CHECK (stamp_ns >= 0),
    version INTEGER NOT NULL CHECK (version >= 1),
    CHECK (removed = 1 OR (x_m IS NOT NULL AND y_m IS NOT NULL AND z_m IS NOT NULL
                           AND w > 0 AND w <= 1))
)""",
    """CREATE TRIGGER IF NOT EXISTS users_version_increases BEFORE UPDATE ON users
WHEN NEW.version <= OLD.version
BEGIN
    SELECT RAISE(ABORT, 'user version must increase');
END""",
    "INSERT INTO meta (key, value) VALUES ('schema_version', '1')",
)


def make_v1_database(path, rows):
    """Write a registry file as the schema version 1 registry did; ``rows``: its users rows."""
    conn = sqlite3.connect(path)
    conn.execute('PRAGMA journal_mode=WAL')
    for statement in V1_SCHEMA:
        conn.execute(statement)
    conn.executemany('INSERT INTO users (id, removed, x_m, y_m, z_m, w, stamp_ns, version) '
                     'VALUES (?, ?, ?, ?, ?, ?, ?, ?)', rows)
    conn.commit()
    conn.close()
