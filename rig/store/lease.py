"""The run lease: the one live process that measures a run. A store holds the leases it took;
a dead holder's lease is taken over (with an event), a live one's refused (RunBusy)."""

from __future__ import annotations

import json
import sqlite3
import time
from dataclasses import asdict

from goniorig.errors import UsageError
from goniorig.records import Lease, _now
from goniorig.store.errors import RunBusy, StoreError


class LeaseHolder:
    """The lease methods of :class:`goniorig.store.store.Store` (its connection ``db``, its path,
    its retried writes ``_write`` and the leases it holds, ``_leases``)."""

    path: str
    write_retries_s: tuple[float, ...]
    _leases: dict[str, Lease]

    def _write(self, fn): ...  # (the store's own)

    def acquire(self, run_id: str) -> None:
        """Take the run's lease, or RunBusy naming the live holder; a dead holder's is taken over (an event)."""
        mine = Lease.mine()

        def take(db):
            row = db.execute("SELECT lease FROM runs WHERE run_id=?", (run_id,)).fetchone()
            if row is None:
                raise UsageError(f"no run '{run_id}' in {self.path}")
            old = Lease.from_json(row[0])
            held = self._leases.get(run_id)
            if old is not None and held is not None and (old.pid, old.started) == (held.pid, held.started):
                return  # this store holds it already (it made the run)
            if old is not None and old.alive():
                raise RunBusy(f"run {run_id} is being measured by {old.describe()}")
            db.execute("UPDATE runs SET lease=? WHERE run_id=?", (mine.to_json(), run_id))
            if old is not None:
                db.execute(
                    "INSERT INTO events (run_id, wall, t, kind, message, data) VALUES (?,?,?,?,?,?)",
                    (
                        run_id,
                        _now(),
                        None,
                        "lease",
                        f"took over the lease of {old.describe()}: its holder is gone",
                        json.dumps(asdict(old)),
                    ),
                )

        self._write(take)
        self._leases.setdefault(run_id, mine)

    def release(self, run_id: str) -> None:
        """Give the run's lease up (if this store holds it). Best effort, without retries: a lease that
        cannot be cleared dies with its process anyway (its pid is gone)."""
        mine = self._leases.pop(run_id, None)
        if mine is None:
            return
        retries, self.write_retries_s = self.write_retries_s, ()
        try:
            self._release(run_id, mine)
        except (StoreError, sqlite3.Error):
            pass
        finally:
            self.write_retries_s = retries

    def _release(self, run_id: str, mine: Lease) -> None:

        def drop(db):
            row = db.execute("SELECT lease FROM runs WHERE run_id=?", (run_id,)).fetchone()
            held = Lease.from_json(row[0]) if row else None
            if held is not None and (held.pid, held.host, held.started) == (mine.pid, mine.host, mine.started):
                db.execute("UPDATE runs SET lease=NULL WHERE run_id=?", (run_id,))

        self._write(drop)

    def _renew(self, db: sqlite3.Connection, run_id: str) -> None:
        lease = self._leases[run_id]
        lease.renewed = time.time()
        db.execute("UPDATE runs SET lease=? WHERE run_id=?", (lease.to_json(), run_id))
