"""The run store (one SQLite file): its schema and migrations, the run lease, the integrity checks
and the store itself; the records it keeps are :mod:`goniorig.records`. The names below are the
package's (importable as ``goniorig.store.X`` as before it became a package)."""

from goniorig.records import LEASE_TIMEOUT_S, GateRow, Lease, PointRecord, RunData, RunRow, Sample
from goniorig.store.errors import DamagedChain, DamagedStore, RunBusy, StoreError
from goniorig.store.schema import (
    LATEST,
    SCHEMA_VERSION,
    STATUSES,
    canonical_json,
    config_digest,
    content_hash,
    plan_hash,
    plan_text_matches,
)
from goniorig.store.store import (
    BUSY_TIMEOUT_S,
    WRITE_RETRIES_S,
    Store,
    default_db,
    load_chain,
    record_dict,
    save_chain,
    signals_held,
)

__all__ = [
    "BUSY_TIMEOUT_S",
    "DamagedChain",
    "DamagedStore",
    "GateRow",
    "LATEST",
    "LEASE_TIMEOUT_S",
    "Lease",
    "PointRecord",
    "RunBusy",
    "RunData",
    "RunRow",
    "SCHEMA_VERSION",
    "STATUSES",
    "Sample",
    "Store",
    "StoreError",
    "WRITE_RETRIES_S",
    "canonical_json",
    "config_digest",
    "content_hash",
    "default_db",
    "load_chain",
    "plan_hash",
    "plan_text_matches",
    "record_dict",
    "save_chain",
    "signals_held",
]
