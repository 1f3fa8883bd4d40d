"""The run store: one SQLite file (WAL, synchronous=FULL) holding runs, points, raw samples and events.

Each finished point is written in one transaction together with its samples, with SIGINT and SIGTERM
held off until it commits (their handlers run right after), so a process killed at any instant
loses at most the point in progress, and every planned index is stored at most once (the primary
key (run, index) makes a second write an error, never a duplicate).

Schema version 5 (each point's session; the hashes that let a reader check a run's config and plan;
the run lease: the one process that measures a run); an older file is migrated, a newer, foreign or
damaged one refused with a one-line message naming the file (exit 2) and left untouched.

Every read checks what it reads: ``PRAGMA quick_check`` on open, the tables and the schema version,
JSON columns that parse, numbers where numbers belong, and a run's config and plan against the
hashes stored when it was created (:meth:`Store.run`; a mismatch names the keys that differ).

Size (over 600 lines): the reads and the writes of every table, on one connection and its
transactions; the schema (goniorig.store.schema), the lease (lease), the integrity checks
(integrity) and the errors (errors) are modules of their own, and the records goniorig.records.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import io
import json
import os
import secrets
import signal
import sqlite3
import stat
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict
from pathlib import Path

from goniorig.errors import DataError, RigError, UsageError
from goniorig.files import remove_orphans
from goniorig.files import umask as _umask
from goniorig.records import GateRow, Lease, PointRecord, RunData, RunRow, Sample, _now
from goniorig.store.errors import DamagedChain, DamagedStore, StoreError
from goniorig.store.integrity import _POINT_NUMBER_COLS, _POINT_NUMBERS, _integrity, _numbers
from goniorig.store.lease import LeaseHolder
from goniorig.store.schema import (
    _MIGRATIONS,
    _SCHEMA,
    LATEST,
    SCHEMA_VERSION,
    STATUSES,
    _json_or_none,
    canonical_json,
    config_digest,
    plan_hash,
    plan_text_matches,
)

BUSY_TIMEOUT_S = 5.0  # SQLite waits this long for another writer's lock before a write fails
WRITE_RETRIES_S = (1.0, 2.0, 4.0, 8.0)  # then a failed write is tried again after each of these pauses


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """Defer SIGINT, SIGTERM and SIGHUP until the block is done, then deliver them to the handlers they had.

    Python runs signal handlers in the main thread between bytecodes, so a signal mask alone
    cannot keep a KeyboardInterrupt out of a transaction; the handlers are swapped for recorders.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received: list[tuple[int, object]] = []
    old = {
        s: signal.signal(s, lambda sig, frame: received.append((sig, frame)))
        for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
    }
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        for sig, frame in received:
            handler = old[sig]
            if callable(handler):
                handler(sig, frame)
            elif handler == signal.SIG_DFL:
                if sig == signal.SIGINT:
                    raise KeyboardInterrupt
                os.kill(os.getpid(), sig)


def _reads(method):
    """A read of the store: damage met on the way (a bad page, bad JSON, a missing column) is one line."""

    def wrapper(self, *args, **kwargs):
        try:
            return method(self, *args, **kwargs)
        except RigError:
            raise
        except sqlite3.DatabaseError as exc:
            what = " ".join(str(exc).split())
        except (ValueError, TypeError, KeyError) as exc:
            what = f"unreadable stored value: {exc}"
        # raised outside the handler, so the error does not hold the failed read's traceback: its
        # frames hold the half-read cursor, and SQLite keeps a closed connection open (its WAL and
        # shared-memory files beside the database) for as long as a statement is alive
        raise DamagedStore(f"{self.path}: damaged run database ({what})")

    wrapper.__name__ = method.__name__
    wrapper.__doc__ = method.__doc__
    return wrapper


class Store(LeaseHolder):
    """A run database.

    ``create`` False refuses a missing file (and writes nothing into an empty one); nothing is written
    to a file that fails the checks on open. A failed write is retried (``write_retries_s``, each
    pause reported to ``on_write_retry`` and kept in :attr:`write_log`) and then raises
    :class:`StoreError`. ``commit_delay_s`` (debug only) sleeps inside each point's transaction.
    ``busy_timeout_s``: how long SQLite waits for another process's lock before a statement fails.
    """

    def __init__(
        self,
        path: str | Path,
        create: bool = True,
        commit_delay_s: float = 0.0,
        write_retries_s: tuple[float, ...] = WRITE_RETRIES_S,
        pages: str = "all",
        busy_timeout_s: float = BUSY_TIMEOUT_S,
    ):
        if pages not in ("all", "runs"):
            raise ValueError("pages must be 'all' or 'runs'")
        self.pages = pages
        self.path = Path(path)
        self.commit_delay_s = commit_delay_s
        self.write_retries_s = write_retries_s
        self.busy_timeout_s = busy_timeout_s
        self.on_write_retry: Callable[[str], None] | None = None  # called with each retry's one-line message
        self.write_log: list[str] = []
        self._leases: dict[str, Lease] = {}
        self._check_file(create)
        if create and not self.path.exists():
            self._create_whole()
        try:
            self.db = sqlite3.connect(self.path, isolation_level=None, timeout=self.busy_timeout_s)
        except sqlite3.Error as exc:
            raise DamagedStore(f"{self.path}: cannot open the run database ({exc})") from None
        try:
            self._check_content(create)
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.execute("PRAGMA synchronous=FULL")
            self.db.execute("PRAGMA foreign_keys=ON")
            self._schema()
        except sqlite3.DatabaseError as exc:
            self.db.close()
            raise DamagedStore(f"{self.path}: not a readable goniorig run database ({exc})") from None
        except BaseException:
            self.db.close()
            raise

    def _create_whole(self) -> None:
        """A new run database appears under its name only once its schema is written: it is made in a
        temporary file beside it (``.NAME.PID.XXXX.tmp``, with a rollback journal) and linked into place,
        so a process killed while creating it leaves no empty or table-less file that every reader
        would refuse (a kill leaves at most the temporary file, removed by the next writer,
        :func:`rig.files.remove_orphans`). Another process that created it first wins."""

        remove_orphans(self.path)
        fd, tmp = tempfile.mkstemp(dir=self.path.parent, prefix=f".{self.path.name}.{os.getpid()}.", suffix=".tmp")
        os.close(fd)
        try:
            self.db = sqlite3.connect(tmp, isolation_level=None, timeout=self.busy_timeout_s)
            try:
                self.db.execute("PRAGMA synchronous=FULL")
                self.db.execute("PRAGMA foreign_keys=ON")
                self._schema()
            finally:
                self.db.close()
            os.chmod(tmp, 0o666 & ~_umask())
            with contextlib.suppress(FileExistsError):
                os.link(tmp, self.path)  # never over a database another process made meanwhile
        except OSError as exc:
            raise DamagedStore(f"{self.path}: cannot create the run database: {exc.strerror or exc}") from None
        finally:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)

    # ---------------------------------------------------------------- checks on open
    def _check_file(self, create: bool) -> None:
        """The path names a regular, readable, writable file (or nothing, when creating)."""
        p = self.path
        if not p.exists():
            if p.is_symlink():
                raise DamagedStore(f"{p}: a broken symbolic link, not a run database")
            if not create:
                raise UsageError(f"{p}: no such run database")
            self._check_writable(p.parent if str(p.parent) else Path("."))
            return
        if p.is_dir():
            raise DamagedStore(f"{p}: is a directory, not a run database")
        try:
            st = p.stat()
        except OSError as exc:
            raise DamagedStore(f"{p}: cannot read the run database: {exc.strerror}") from None
        if not stat.S_ISREG(st.st_mode):
            raise DamagedStore(f"{p}: not a regular file, so not a run database")
        wal = p.with_name(p.name + "-wal")
        if st.st_size == 0 and not create and not (wal.is_file() and wal.stat().st_size > 0):
            # (an empty file beside a write-ahead log is a database whose pages are all still in the
            # log: a run killed before its first checkpoint; SQLite replays the log on open)
            raise DamagedStore(f"{p}: an empty file, not a run database (left as it is)")
        try:
            with open(p, "rb") as f:
                head = f.read(16)
        except OSError as exc:
            raise DamagedStore(f"{p}: cannot read the run database: {exc.strerror}") from None
        if head and head != b"SQLite format 3\x00":
            raise DamagedStore(f"{p}: not a goniorig run database (not an SQLite file)")
        if 0 < st.st_size < 512:
            raise DamagedStore(f"{p}: truncated ({st.st_size} bytes; an SQLite file has at least one 512-byte page)")
        self._check_writable(p.parent, st)

    def _check_writable(self, folder: Path, st: os.stat_result | None = None) -> None:
        """SQLite writes its journal (-wal, -shm) beside the database: both must be writable (mode bits
        are checked too, so a read-only file is refused also where root could write it)."""
        p = self.path
        if st is not None and (not os.access(p, os.W_OK) or not st.st_mode & 0o222):
            raise DamagedStore(f"{p}: read-only; goniorig needs to write its run database (copy it somewhere writable)")
        try:
            fst = folder.stat()
        except OSError as exc:
            raise DamagedStore(f"{p}: its folder cannot be read: {exc.strerror}") from None
        if not os.access(folder, os.W_OK | os.X_OK) or not fst.st_mode & 0o222:
            raise DamagedStore(
                f"{p}: its folder {folder} is read-only; SQLite keeps its journal beside the run database"
            )

    def _check_content(self, create: bool) -> None:
        """Before anything is written: the file's pages are sound and it is a goniorig database.

        ``pages`` "all" (every command that reads or writes a run) checks every page, which takes
        about 3 s per GB; "runs" (the listing) checks the pages of the runs and meta tables only,
        since a listing reads nothing else but the points' index, whose damage its query then meets
        (one line, like any damage met on a read).
        """
        if self.pages == "runs" and self.db.execute("SELECT 1 FROM sqlite_master WHERE name='runs'").fetchone():
            result = [r[0] for r in self.db.execute("PRAGMA quick_check(runs)")]
            result = result if result != ["ok"] else [r[0] for r in self.db.execute("PRAGMA quick_check(meta)")]
        else:
            result = [r[0] for r in self.db.execute("PRAGMA quick_check")]
        if result != ["ok"]:
            first = " ".join(str(result[0]).replace("*** in database main ***", "").split())
            raise DamagedStore(f"{self.path}: damaged run database (quick_check: {first})")
        tables = {r[0] for r in self.db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        if not tables:
            if not create:
                raise DamagedStore(f"{self.path}: an empty SQLite file, not a run database (left as it is)")
            return
        if "meta" not in tables:
            raise DamagedStore(f"{self.path}: an SQLite file, but not a goniorig run database")
        row = self.db.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()
        if row is None:
            raise DamagedStore(f"{self.path}: damaged run database (no schema_version in its meta table)")
        try:
            version = int(row[0])
        except (TypeError, ValueError):
            version = None
        if version is None or version < 1 or str(row[0]).strip() != str(version):
            raise DamagedStore(f"{self.path}: damaged run database (schema_version {row[0]!r} is not a version)")
        if version > SCHEMA_VERSION:
            raise DamagedStore(
                f"{self.path}: run database schema version {version} is newer than this goniorig "
                f"understands ({SCHEMA_VERSION}); upgrade goniorig"
            )
        need = {"meta", "runs", "points", "samples", "events"} | ({"fits"} if version >= 2 else set())
        need |= {"stability"} if version >= 3 else set()
        missing = sorted(need - tables)
        if missing:
            raise DamagedStore(f"{self.path}: damaged run database (table {', '.join(missing)} missing)")
        self.version = version

    def _schema(self) -> None:
        version = getattr(self, "version", None)
        if version is not None and version < SCHEMA_VERSION:
            with self.transaction():
                for v in range(version, SCHEMA_VERSION):
                    steps = _MIGRATIONS[v]
                    for step in (steps,) if isinstance(steps, str) else steps:
                        if callable(step):
                            step(self.db)
                        elif not self._has_column(step):
                            self.db.execute(step)
                self.db.execute("UPDATE meta SET value=? WHERE key='schema_version'", (str(SCHEMA_VERSION),))
            return
        if version is None:
            with self.transaction():
                for stmt in _SCHEMA.strip().split(";"):
                    if stmt.strip():
                        self.db.execute(stmt)
                self.db.execute("INSERT OR REPLACE INTO meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),))

    def _has_column(self, stmt: str) -> bool:
        """Whether an ``ALTER TABLE t ADD COLUMN c …`` statement's column is there already."""
        words = stmt.split()
        if words[:2] != ["ALTER", "TABLE"] or words[3:5] != ["ADD", "COLUMN"]:
            return False
        return any(r[1] == words[5] for r in self.db.execute(f"PRAGMA table_info({words[2]})"))

    def close(self) -> None:
        for run_id in list(self._leases):
            with contextlib.suppress(RigError, sqlite3.Error):
                self.release(run_id)
        self.db.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @contextlib.contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        with signals_held():
            self.db.execute("BEGIN IMMEDIATE")
            try:
                yield self.db
            except BaseException:
                if self.db.in_transaction:
                    with contextlib.suppress(sqlite3.Error):
                        self.db.execute("ROLLBACK")
                raise
            self.db.execute("COMMIT")

    def _write(self, fn):
        """Run ``fn(db)`` in one transaction; a failed write (locked, disk full, I/O error) is retried
        after each pause of ``write_retries_s``, each retry reported; then StoreError."""
        last: Exception | None = None
        for k, pause in enumerate((0.0, *self.write_retries_s)):
            if pause:
                message = f"{self.path}: write failed ({last}); retry {k}/{len(self.write_retries_s)} in {pause:g} s"
                self.write_log.append(message)
                if self.on_write_retry is not None:
                    with contextlib.suppress(Exception):
                        self.on_write_retry(message)
                time.sleep(pause)
            try:
                with self.transaction() as db:
                    out = fn(db)
                    for run_id in self._leases:
                        self._renew(db, run_id)
                    return out
            except sqlite3.IntegrityError:
                raise
            except sqlite3.OperationalError as exc:
                last = exc
                self._checkpoint()
            except sqlite3.DatabaseError as exc:
                raise StoreError(f"{self.path}: cannot write the run database ({exc})") from None
        waited = sum(self.write_retries_s)
        raise StoreError(
            f"{self.path}: cannot write the run database ({last}), "
            f"{len(self.write_retries_s)} retries over {waited:g} s"
        ) from None

    def _checkpoint(self) -> None:
        """After a failed write: move the write-ahead log into the database and empty it, when the
        lock allows. A WAL that hit a size limit or filled the disk then has room again."""
        with contextlib.suppress(sqlite3.Error):
            self.db.execute("PRAGMA wal_checkpoint(TRUNCATE)")

    # ---------------------------------------------------------------- runs
    def create_run(
        self,
        config: dict,
        config_hash: str,
        source: dict,
        plan: list[dict],
        luminaire: str,
        operator: str,
        software: str,
    ) -> str:
        """A new run, its lease held by this process, with the hashes that let every reader check it."""
        run_id = _dt.datetime.now().strftime("r%Y%m%d-%H%M%S-") + secrets.token_hex(2)
        now = _now()
        mine = Lease.mine()

        def insert(db):
            db.execute(
                "INSERT INTO runs (run_id, created, updated, status, config, config_hash, config_source, plan, "
                "points_planned, luminaire, operator, software, plan_hash, config_digest, lease) "
                "VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)",
                (
                    run_id,
                    now,
                    now,
                    "running",
                    json.dumps(config),
                    config_hash,
                    json.dumps(source),
                    canonical_json(plan),  # so that a listing checks its hash without parsing it
                    len(plan),
                    luminaire,
                    operator,
                    software,
                    plan_hash(plan),
                    json.dumps(config_digest(config)),
                    mine.to_json(),
                ),
            )

        self._write(insert)
        self._leases[run_id] = mine
        return run_id

    def extend_plan(self, run_id: str, rows: list[dict]) -> None:
        """Append ``rows`` to a run's plan (an adaptive round, :mod:`rig.scanning.adaptive`), with its
        count and hash, in one transaction: stored before any of them is measured. Only the process
        holding the run's lease extends it; the rows' indices must continue the plan's."""
        if run_id not in self._leases:
            raise StoreError(f"run {run_id}: its plan is extended only by the process measuring it")

        def extend(db):
            text = db.execute("SELECT plan FROM runs WHERE run_id=?", (run_id,)).fetchone()[0]
            plan = json.loads(text) + list(rows)
            if [r["index"] for r in plan] != list(range(len(plan))):
                raise ValueError(f"run {run_id}: a plan's rows must be indexed 0…n−1 in order")
            db.execute(
                "UPDATE runs SET plan=?, points_planned=?, plan_hash=?, updated=? WHERE run_id=?",
                (canonical_json(plan), len(plan), plan_hash(plan), _now(), run_id),
            )
            self._renew(db, run_id)

        self._write(extend)

    def set_status(self, run_id: str, status: str, rig_time_s: float | None = None) -> None:
        if status not in STATUSES:
            raise ValueError(status)

        def update(db):
            if rig_time_s is None:
                db.execute("UPDATE runs SET status=?, updated=? WHERE run_id=?", (status, _now(), run_id))
            else:
                db.execute(
                    "UPDATE runs SET status=?, updated=?, rig_time_s=MAX(rig_time_s, ?) WHERE run_id=?",
                    (status, _now(), rig_time_s, run_id),
                )

        self._write(update)

    def load(self, run_id: str) -> RunData:
        """The whole run, read once: its row (checked as :meth:`run` checks it), its points and its
        events. What the library computes a run's numbers, files and report from."""
        return RunData(self.run(run_id), self.points(run_id), self.events(run_id))

    @_reads
    def run(self, run_id: str, check: bool = True) -> RunRow:
        """The stored run. ``check`` (the default) refuses one whose config or plan no longer matches
        the hash stored when it was made (DataError, exit 2, naming what differs)."""
        row = self.db.execute(
            "SELECT run_id, created, updated, status, config, config_hash, config_source, plan, points_planned, "
            "luminaire, operator, software, rig_time_s, plan_hash, config_digest, lease FROM runs WHERE run_id=?",
            (run_id,),
        ).fetchone()
        if row is None:
            raise UsageError(f"no run '{run_id}' in {self.path}")
        done = self.db.execute("SELECT COUNT(*) FROM points WHERE run_id=?", (run_id,)).fetchone()[0]
        config, source, plan = (
            self._json(run_id, name, row[k]) for name, k in (("config", 4), ("config_source", 6), ("plan", 7))
        )
        self._check_row(
            run_id,
            row[3],
            isinstance(config, dict) and isinstance(source, dict) and isinstance(plan, list),
            {"points_planned": (row[8], int), "rig_time_s": (row[12], (int, float))},
        )
        run = RunRow(
            row[0],
            row[1],
            row[2],
            row[3],
            config,
            row[5],
            source,
            plan,
            row[8],
            done,
            row[9],
            row[10],
            row[11],
            float(row[12]),
            self.gate_readings(run_id),
            Lease.from_json(row[15]),
            _integrity(run_id, config, row[5], plan, row[13], row[14]),
        )
        if check and run.problem:
            raise DataError(run.problem)
        return run

    def _check_row(self, run_id: str, status, shapes_ok: bool, numbers: dict) -> None:
        """What every reading of a run's row checks (DamagedStore otherwise): its JSON columns of the
        right shape, ``numbers`` {column: (value, type)} numbers, and a known status."""
        if not shapes_ok:
            raise DamagedStore(f"{self.path}: run {run_id}: its config, source or plan has the wrong shape")
        for name, (value, kind) in numbers.items():
            if not isinstance(value, kind) or isinstance(value, bool):
                raise DamagedStore(f"{self.path}: run {run_id}: {name} holds {value!r}, not a number")
        if status not in STATUSES:
            raise DamagedStore(f"{self.path}: run {run_id}: unknown status {status!r}")

    def _json(self, run_id: str, name: str, text):
        try:
            return json.loads(text)
        except (TypeError, ValueError):
            raise DamagedStore(f"{self.path}: run {run_id}: column {name} holds bad JSON") from None

    @_reads
    def listing(self) -> list[dict]:
        """Every run's :meth:`RunRow.summary`, without reading its points, samples or gate readings.

        The points are counted in one query; the config is parsed (it is small) and its hash
        checked; the plan's hash is checked from its stored text (:func:`plan_text_matches`), and
        only a plan that fails that is parsed and checked in full. So a problem shows here as in
        :meth:`runs`, at the cost of hashing each plan's text once.
        """
        done = dict(self.db.execute("SELECT run_id, COUNT(*) FROM points GROUP BY run_id"))
        rows = self.db.execute(
            "SELECT run_id, created, status, config, config_hash, CAST(plan AS BLOB), points_planned, luminaire, "
            "plan_hash, config_digest, lease FROM runs ORDER BY created, run_id"
        ).fetchall()
        out = []
        for run_id, created, status, config_text, config_hash, plan_text, planned, lum, p_hash, digest, lease in rows:
            config = self._json(run_id, "config", config_text)
            if p_hash is not None and isinstance(plan_text, bytes) and plan_text_matches(plan_text, p_hash):
                plan, p_hash = [], None  # intact: nothing more to check
            else:
                plan = self._json(run_id, "plan", plan_text)
            shapes_ok = isinstance(config, dict) and isinstance(plan, list)
            self._check_row(run_id, status, shapes_ok, {"points_planned": (planned, int)})
            row = RunRow(
                run_id,
                created,
                "",
                status,
                config,
                config_hash,
                {},
                plan,
                planned,
                done.get(run_id, 0),
                lum,
                "",
                "",
                0.0,
                [],
                Lease.from_json(lease),
                _integrity(run_id, config, config_hash, plan, p_hash, digest),
            )
            out.append(row.summary())
        return out

    @_reads
    def resolve(self, ref: str) -> str:
        """The run id ``ref`` names: the id itself, a prefix that only one run's id starts with, or
        ``latest`` (the run created last). UsageError (exit 2) when none or several match, naming
        them, so a shortened id is never taken for the wrong run."""
        if self.db.execute("SELECT 1 FROM runs WHERE run_id=?", (ref,)).fetchone():
            return ref
        if ref == LATEST:
            row = self.db.execute("SELECT run_id FROM runs ORDER BY created DESC, run_id DESC LIMIT 1").fetchone()
            if row is None:
                raise UsageError(f"no runs in {self.path}, so none is the latest")
            return row[0]
        ids = [
            r[0]
            for r in self.db.execute(
                "SELECT run_id FROM runs WHERE substr(run_id, 1, ?) = ? ORDER BY created, run_id", (len(ref), ref)
            )
        ]
        if len(ids) == 1:
            return ids[0]
        if not ids:
            raise UsageError(f"no run '{ref}' in {self.path} (no id is or starts with it; see 'rig runs')")
        shown = ", ".join(ids[:5]) + (f" and {len(ids) - 5} more" if len(ids) > 5 else "")
        raise UsageError(f"'{ref}' is the start of {len(ids)} run ids in {self.path} ({shown}): give more of it")

    @_reads
    def runs(self) -> list[RunRow]:
        """Every run, unchecked (a listing shows an edited run with its problem rather than refusing all)."""
        ids = [r[0] for r in self.db.execute("SELECT run_id FROM runs ORDER BY created, run_id")]
        return [self.run(i, check=False) for i in ids]

    def last_time(self, run_id: str) -> float:
        """The latest rig time (s) the run has stored (points, gate readings, events, its own): where a
        resumed session's clock starts, so a run's times never go backwards."""
        q = (
            "SELECT MAX(t) FROM (SELECT rig_time_s AS t FROM runs WHERE run_id=:r "
            "UNION ALL SELECT MAX(t_end) FROM points WHERE run_id=:r "
            "UNION ALL SELECT MAX(t) FROM stability WHERE run_id=:r "
            "UNION ALL SELECT MAX(t) FROM events WHERE run_id=:r)"
        )
        value = self.db.execute(q, {"r": run_id}).fetchone()[0]
        return float(value) if isinstance(value, (int, float)) else 0.0

    # ---------------------------------------------------------------- points
    def record_point(self, run_id: str, rec: PointRecord) -> None:
        """Write a point and its samples in one transaction, with the run's rig time (persisted with
        every point, so a killed run resumes its clock from its last committed point)."""
        self.record_points(run_id, [rec])

    def record_points(self, run_id: str, recs: list[PointRecord]) -> None:
        """Write several points (a ring swept on the fly) in one transaction: all or none of them."""
        for rec in recs:
            rec.wall_end = rec.wall_end or _now()

        def insert(db):
            for rec in recs:
                insert_one(db, rec)
            if self.commit_delay_s:
                time.sleep(self.commit_delay_s)
            db.execute(
                "UPDATE runs SET updated=?, rig_time_s=MAX(rig_time_s, ?) WHERE run_id=?",
                (max(r.wall_end for r in recs), max(r.t_end for r in recs), run_id),
            )

        def insert_one(db, rec):
            db.execute(
                "INSERT INTO points (run_id, idx, kind, target_c, target_gamma, c, gamma, t_start, t_end, wall_end, "
                "lux_mean, lux_std, n_ok, n_samples, range, flags, power_w, drift, extra, session) "
                "VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)",
                (
                    run_id,
                    rec.index,
                    rec.kind,
                    rec.target_c,
                    rec.target_gamma,
                    rec.c,
                    rec.gamma,
                    rec.t_start,
                    rec.t_end,
                    rec.wall_end,
                    rec.lux_mean,
                    rec.lux_std,
                    rec.n_ok,
                    len(rec.samples),
                    rec.range,
                    json.dumps(list(rec.flags)),
                    rec.power_w,
                    rec.drift,
                    _json_or_none(rec.extra),
                    rec.session,
                ),
            )
            db.executemany(
                "INSERT INTO samples (run_id, idx, k, lux, ok, flags, t, extra) VALUES (?,?,?,?,?,?,?,?)",
                [
                    (run_id, rec.index, k, s.lux, int(s.ok), json.dumps(list(s.flags)), s.t, _json_or_none(s.extra))
                    for k, s in enumerate(rec.samples)
                ],
            )

        if recs:
            self._write(insert)

    @_reads
    def points(self, run_id: str) -> list[PointRecord]:
        rows = self.db.execute(
            "SELECT idx, kind, target_c, target_gamma, c, gamma, t_start, t_end, lux_mean, lux_std, n_ok, range, "
            "flags, power_w, drift, wall_end, extra, session FROM points WHERE run_id=? ORDER BY idx",
            (run_id,),
        ).fetchall()
        samples: dict[int, list[Sample]] = {}
        for idx, lux, ok, flags, t, extra in self.db.execute(
            "SELECT idx, lux, ok, flags, t, extra FROM samples WHERE run_id=? ORDER BY idx, k", (run_id,)
        ):
            _numbers(self.path, run_id, idx, {"sample lux": lux, "sample t": t}, required=("sample t",))
            samples.setdefault(idx, []).append(
                Sample(lux, bool(ok), tuple(json.loads(flags)), t, json.loads(extra) if extra else None)
            )
        out = []
        for r in rows:
            _numbers(
                self.path,
                run_id,
                r[0],
                dict(zip(_POINT_NUMBERS, (r[k] for k in _POINT_NUMBER_COLS), strict=True)),
                required=("idx", "target_c", "target_gamma", "t_start", "t_end", "n_ok"),
            )
            out.append(
                PointRecord(
                    r[0],
                    r[1],
                    r[2],
                    r[3],
                    r[4],
                    r[5],
                    r[6],
                    r[7],
                    r[8],
                    r[9],
                    r[10],
                    samples.get(r[0], []),
                    r[11],
                    tuple(json.loads(r[12])),
                    r[13],
                    r[14],
                    r[15],
                    json.loads(r[16]) if r[16] else None,
                    r[17],
                )
            )
        return out

    @_reads
    def done_indices(self, run_id: str) -> set[int]:
        return {r[0] for r in self.db.execute("SELECT idx FROM points WHERE run_id=?", (run_id,))}

    # ---------------------------------------------------------------- stabilisation record
    def record_gate(self, run_id: str, row: GateRow) -> None:
        """Append one averaged reading of the warm-up gate (its own transaction)."""

        def insert(db):
            k = db.execute("SELECT COUNT(*) FROM stability WHERE run_id=?", (run_id,)).fetchone()[0]
            db.execute(
                "INSERT INTO stability (run_id, k, session, t, lux_mean, lux_se, n, power_w, power_se, "
                "change_pct, change_u_pct, spread_pct, verdict) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?)",
                (
                    run_id,
                    k,
                    row.session,
                    row.t,
                    row.lux_mean,
                    row.lux_se,
                    row.n,
                    row.power_w,
                    row.power_se,
                    row.change_pct,
                    row.change_u_pct,
                    row.spread_pct,
                    row.verdict,
                ),
            )
            db.execute("UPDATE runs SET rig_time_s=MAX(rig_time_s, ?) WHERE run_id=?", (row.t, run_id))

        self._write(insert)

    @_reads
    def gate_readings(self, run_id: str) -> list[GateRow]:
        rows = self.db.execute(
            "SELECT session, t, lux_mean, lux_se, n, power_w, power_se, change_pct, change_u_pct, spread_pct, "
            "verdict FROM stability WHERE run_id=? ORDER BY k",
            (run_id,),
        ).fetchall()
        for r in rows:
            _numbers(
                self.path,
                run_id,
                None,
                dict(zip(("session", "t", "lux_mean", "lux_se", "n"), r[:5], strict=True)),
                required=("session", "t", "lux_mean", "lux_se", "n"),
            )
        return [GateRow(*r) for r in rows]

    @_reads
    def sessions(self, run_id: str) -> int:
        """How many times the run has been started or resumed."""
        return self.db.execute(
            "SELECT COUNT(*) FROM events WHERE run_id=? AND kind IN ('start', 'resume')", (run_id,)
        ).fetchone()[0]

    # ---------------------------------------------------------------- events
    def event(self, run_id: str, kind: str, message: str, t: float | None = None, data: dict | None = None) -> None:
        self._write(
            lambda db: db.execute(
                "INSERT INTO events (run_id, wall, t, kind, message, data) VALUES (?,?,?,?,?,?)",
                (run_id, _now(), t, kind, message, json.dumps(data) if data else None),
            )
        )

    @_reads
    def events(self, run_id: str) -> list[dict]:
        rows = self.db.execute("SELECT wall, t, kind, message, data FROM events WHERE run_id=? ORDER BY id", (run_id,))
        return [
            {"wall": w, "t": t, "kind": k, "message": m, "data": json.loads(d) if d else None} for w, t, k, m, d in rows
        ]


def save_chain(store: Store, run_id: str, spec: dict, chain, log_prob) -> None:
    """Keep an MCMC chain (steps × walkers × parameters) with the run, replacing one of the same spec."""

    import numpy as np  # deferred: would load numpy

    buf = io.BytesIO()
    np.savez_compressed(buf, chain=chain, log_prob=log_prob)
    key = json.dumps(spec, sort_keys=True)

    def write(db) -> None:
        db.execute("DELETE FROM fits WHERE run_id=? AND spec=?", (run_id, key))
        db.execute(
            "INSERT INTO fits (run_id, spec, created, n_steps, chain) VALUES (?,?,?,?,?)",
            (run_id, key, _now(), int(chain.shape[0]), buf.getvalue()),
        )

    store._write(write)  # a store another process holds is retried, then StoreError (one line)


def load_chain(store: Store, run_id: str, spec: dict):
    """(chain, log_prob) saved for this run and spec, or None."""

    import numpy as np  # deferred: would load numpy

    row = store.db.execute(
        "SELECT chain FROM fits WHERE run_id=? AND spec=? ORDER BY id DESC LIMIT 1",
        (run_id, json.dumps(spec, sort_keys=True)),
    ).fetchone()
    if row is None:
        return None
    try:
        z = np.load(io.BytesIO(row[0]))
        chain, log_prob = z["chain"], z["log_prob"]
    except Exception as exc:  # noqa: BLE001 - any damage to the stored bytes
        raise DamagedChain(f"run {run_id}: the saved {spec.get('model', '')} chain cannot be read ({exc})") from None
    if chain.ndim != 3 or log_prob.shape != chain.shape[:2] or not np.all(np.isfinite(chain)):
        raise DamagedChain(f"run {run_id}: the saved {spec.get('model', '')} chain has the wrong shape or values")
    return chain, log_prob


def default_db() -> str:
    """``$RIG_DB``, or ./rig-runs.sqlite."""
    return os.environ.get("RIG_DB", "rig-runs.sqlite")


def record_dict(rec: PointRecord) -> dict:
    d = asdict(rec)
    d["flags"] = list(rec.flags)
    return d
