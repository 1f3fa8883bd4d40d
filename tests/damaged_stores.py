"""A generated corpus of damaged run databases (issue 14): each entry damages a copy of a good store.

``DAMAGES`` maps a name to a function ``damage(path, run_id)`` that breaks the file at ``path`` in one
way: bad JSON or text where numbers belong, missing tables, bad schema versions, flipped, zeroed or
truncated pages, a file that is not a file, or one that cannot be written. Add an entry to grow it.
``RUN_LEVEL`` names the damages confined to one run's rows: the file itself opens, so a new run may be
appended to it; every other damage fails the checks on open, and nothing is ever written to it.
"""

from __future__ import annotations

import os
import sqlite3
from pathlib import Path

PAGE = 4096


def _sql(*statements: str, checks_off: bool = False):
    def damage(path: Path, run_id: str) -> None:
        c = sqlite3.connect(path)
        if checks_off:
            c.execute("PRAGMA ignore_check_constraints=ON")
        for stmt in statements:
            c.execute(stmt.replace("RUN", run_id))
        c.commit()
        c.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        c.close()

    return damage


def _column(table: str, column: str, value: str, where: str = "run_id='RUN'"):
    return _sql(f"UPDATE {table} SET {column}={value} WHERE {where}", checks_off=True)


def _bytes(offset: int, data: bytes | None = None, length: int = 0, flip: bool = False):
    def damage(path: Path, run_id: str) -> None:
        raw = bytearray(path.read_bytes())
        if flip:
            for k in range(offset, min(offset + length, len(raw))):
                raw[k] ^= 0xFF
        else:
            raw[offset : offset + len(data)] = data
        path.write_bytes(bytes(raw))

    return damage


def _truncate(size: int | None = None, fraction: float | None = None):
    def damage(path: Path, run_id: str) -> None:
        n = size if size is not None else int(path.stat().st_size * fraction)
        with open(path, "r+b") as f:
            f.truncate(n)

    return damage


def _replace(kind: str):
    def damage(path: Path, run_id: str) -> None:
        path.unlink()
        if kind == "dir":
            path.mkdir()
        elif kind == "fifo":
            os.mkfifo(path)
        elif kind == "empty":
            path.write_bytes(b"")
        elif kind == "garbage":
            path.write_bytes(bytes(range(256)) * 64)
        elif kind == "text":
            path.write_text("run_id,status\nr1,complete\n")
        elif kind == "broken-link":
            path.symlink_to(path.parent / "nowhere.sqlite")
        elif kind == "other-sqlite":
            c = sqlite3.connect(path)
            c.execute("CREATE TABLE notes (x TEXT)")
            c.commit()
            c.close()
        elif kind == "empty-sqlite":
            c = sqlite3.connect(path)
            c.execute("PRAGMA user_version=1")
            c.commit()
            c.close()

    return damage


def _read_only(folder: bool):
    def damage(path: Path, run_id: str) -> None:
        (path.parent if folder else path).chmod(0o555 if folder else 0o444)

    return damage


DAMAGES = {
    # bad JSON in stored columns
    "config-bad-json": _column("runs", "config", "'{not json'"),
    "plan-bad-json": _column("runs", "plan", "'[{\"index\": 0,'"),
    "source-bad-json": _column("runs", "config_source", "'nope'"),
    "config-a-list": _column("runs", "config", "'[1, 2]'"),
    "plan-a-dict": _column("runs", "plan", "'{}'"),
    "point-flags-bad-json": _column("points", "flags", "'[oops'", "run_id='RUN' AND idx=3"),
    "sample-flags-bad-json": _column("samples", "flags", "'{'", "run_id='RUN' AND idx=2 AND k=0"),
    "point-extra-bad-json": _column("points", "extra", "'{x'", "run_id='RUN' AND idx=4"),
    "event-data-bad-json": _column("events", "data", "'{'", "run_id='RUN' AND id=(SELECT MIN(id) FROM events)"),
    # text where numbers belong
    "lux-text": _column("points", "lux_mean", "'abc'", "run_id='RUN' AND idx=5"),
    "t-start-text": _column("points", "t_start", "'noon'", "run_id='RUN' AND idx=6"),
    "n-ok-text": _column("points", "n_ok", "'three'", "run_id='RUN' AND idx=7"),
    "target-text": _column("points", "target_gamma", "'down'", "run_id='RUN' AND idx=8"),
    "readback-blob": _column("points", "c", "x'00ff'", "run_id='RUN' AND idx=9"),
    "sample-lux-text": _column("samples", "lux", "'bright'", "run_id='RUN' AND idx=10 AND k=0"),
    "sample-t-text": _column("samples", "t", "'soon'", "run_id='RUN' AND idx=10 AND k=1"),
    "rig-time-text": _column("runs", "rig_time_s", "'late'"),
    "planned-text": _column("runs", "points_planned", "'many'"),
    "gate-lux-text": _column("stability", "lux_mean", "'x'"),
    "status-unknown": _column("runs", "status", "'weird'"),
    # tables and the schema version
    "no-points-table": _sql("DROP TABLE samples", "DROP TABLE points"),
    "no-events-table": _sql("DROP TABLE events"),
    "no-stability-table": _sql("DROP TABLE stability"),
    "no-meta-table": _sql("DROP TABLE meta"),
    "no-schema-version": _sql("DELETE FROM meta WHERE key='schema_version'"),
    "schema-version-0": _sql("UPDATE meta SET value='0' WHERE key='schema_version'"),
    "schema-version-minus-5": _sql("UPDATE meta SET value='-5' WHERE key='schema_version'"),
    "schema-version-abc": _sql("UPDATE meta SET value='abc' WHERE key='schema_version'"),
    "schema-version-99": _sql("UPDATE meta SET value='99' WHERE key='schema_version'"),
    "schema-version-float": _sql("UPDATE meta SET value='4.5' WHERE key='schema_version'"),
    # pages
    "page-2-zeroed": _bytes(PAGE, bytes(PAGE)),
    "page-3-flipped": _bytes(2 * PAGE, length=PAGE, flip=True),
    "page-2-header-flipped": _bytes(PAGE, length=64, flip=True),
    "page-5-flipped": _bytes(4 * PAGE, length=PAGE, flip=True),
    "header-zeroed": _bytes(0, bytes(100)),
    "header-page-size-bad": _bytes(16, b"\x00\x03"),
    "truncated-300": _truncate(size=300),
    "truncated-half": _truncate(fraction=0.5),
    "truncated-one-page": _truncate(size=PAGE),
    # not a run database at all
    "a-directory": _replace("dir"),
    "a-fifo": _replace("fifo"),
    "empty-file": _replace("empty"),
    "garbage": _replace("garbage"),
    "a-csv": _replace("text"),
    "broken-link": _replace("broken-link"),
    "other-sqlite": _replace("other-sqlite"),
    "empty-sqlite": _replace("empty-sqlite"),
    # cannot be written
    "read-only-file": _read_only(folder=False),
    "read-only-folder": _read_only(folder=True),
}

#: an empty file (or an SQLite file with no tables) is not a run database to a reader, but a scan may
#: make one in it
INITIALISABLE = {"empty-file", "empty-sqlite"}

RUN_LEVEL = {
    name
    for name in DAMAGES
    if name.endswith(("-json", "-text", "-blob", "-a-list", "-a-dict")) or name == "status-unknown"
}
