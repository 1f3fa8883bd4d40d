"""The run database's schema (version 5), its migrations from every older version, and the
content hashes a run's config and plan are checked against."""

from __future__ import annotations

import hashlib
import json
import sqlite3

SCHEMA_VERSION = 5
STATUSES = ("running", "interrupted", "complete", "failed")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    run_id TEXT PRIMARY KEY,
    created TEXT NOT NULL,
    updated TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('running', 'interrupted', 'complete', 'failed')),
    config TEXT NOT NULL,
    config_hash TEXT NOT NULL,
    config_source TEXT NOT NULL,
    plan TEXT NOT NULL,
    points_planned INTEGER NOT NULL,
    luminaire TEXT NOT NULL DEFAULT '',
    operator TEXT NOT NULL DEFAULT '',
    software TEXT NOT NULL,
    rig_time_s REAL NOT NULL DEFAULT 0,
    plan_hash TEXT, config_digest TEXT, lease TEXT
);
CREATE TABLE IF NOT EXISTS points (
    run_id TEXT NOT NULL REFERENCES runs(run_id),
    idx INTEGER NOT NULL,
    kind TEXT NOT NULL,
    target_c REAL NOT NULL, target_gamma REAL NOT NULL,
    c REAL, gamma REAL,
    t_start REAL NOT NULL, t_end REAL NOT NULL,
    wall_end TEXT NOT NULL,
    lux_mean REAL, lux_std REAL, n_ok INTEGER NOT NULL, n_samples INTEGER NOT NULL,
    range TEXT, flags TEXT NOT NULL,
    power_w REAL, drift REAL, extra TEXT, session INTEGER,
    PRIMARY KEY (run_id, idx)
);
CREATE TABLE IF NOT EXISTS samples (
    run_id TEXT NOT NULL, idx INTEGER NOT NULL, k INTEGER NOT NULL,
    lux REAL, ok INTEGER NOT NULL, flags TEXT NOT NULL, t REAL NOT NULL, extra TEXT,
    PRIMARY KEY (run_id, idx, k),
    FOREIGN KEY (run_id, idx) REFERENCES points(run_id, idx)
);
CREATE TABLE IF NOT EXISTS events (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    run_id TEXT NOT NULL REFERENCES runs(run_id),
    wall TEXT NOT NULL, t REAL, kind TEXT NOT NULL, message TEXT NOT NULL, data TEXT
);
CREATE INDEX IF NOT EXISTS events_run ON events(run_id, id);
"""

#: saved MCMC chains (schema version 2)
_FITS = """CREATE TABLE IF NOT EXISTS fits (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    run_id TEXT NOT NULL REFERENCES runs(run_id),
    spec TEXT NOT NULL,
    created TEXT NOT NULL,
    n_steps INTEGER NOT NULL,
    chain BLOB NOT NULL
)"""
_SCHEMA += _FITS + ";\n"

#: the stabilisation record: every averaged reading of the warm-up gate (schema version 3)
_STABILITY = """CREATE TABLE IF NOT EXISTS stability (
    run_id TEXT NOT NULL REFERENCES runs(run_id),
    k INTEGER NOT NULL,
    session INTEGER NOT NULL,
    t REAL NOT NULL,
    lux_mean REAL NOT NULL, lux_se REAL NOT NULL, n INTEGER NOT NULL,
    power_w REAL, power_se REAL,
    change_pct REAL, change_u_pct REAL, spread_pct REAL,
    verdict TEXT NOT NULL CHECK (verdict IN ('waiting', 'stable', 'timeout')),
    PRIMARY KEY (run_id, k)
)"""
_SCHEMA += _STABILITY + ";\n"

#: further quantities of a meter (a chroma meter's colour) per sample and per point (schema version 4)
_EXTRA = ("ALTER TABLE points ADD COLUMN extra TEXT", "ALTER TABLE samples ADD COLUMN extra TEXT")


def canonical_json(data) -> str:
    """The canonical JSON of ``data``: keys sorted, no spaces (what the content hashes are taken of)."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"))


def content_hash(data) -> str:
    """SHA-256 of the canonical JSON of ``data`` (first 16 hex digits; :func:`rig.config.dict_hash`'s rule)."""
    return _sha16(canonical_json(data))


def _sha16(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def plan_hash(plan: list[dict]) -> str:
    return content_hash({"plan": plan})


def plan_text_matches(text: bytes, stored_hash: str) -> bool:
    """Whether a plan stored as canonical JSON (runs made since the listing was made fast) has the
    stored hash, from its UTF-8 text alone: the canonical JSON of {"plan": p} is '{"plan":' + text
    + '}', so no parse is needed. False for an edited plan, and for one stored in the older, spaced
    form (whose check then parses it: :func:`_integrity`)."""
    h = hashlib.sha256(b'{"plan":')
    h.update(text)  # (not concatenated: a plan of 13,000 points is a megabyte)
    h.update(b"}")
    return h.hexdigest()[:16] == stored_hash


def config_digest(config: dict, prefix: str = "") -> dict[str, str]:
    """The hash of every leaf of a config mapping, keyed by its dotted path (to name what was edited)."""
    out: dict[str, str] = {}
    for key, value in config.items():
        path = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            out.update(config_digest(value, path + "."))
        else:
            out[path] = content_hash({"v": value})
    return out


def _fill_v5(db: sqlite3.Connection) -> None:
    """Schema 5: the plan hash and config digest of every run stored before (its session stays unknown).

    A digest is only taken from a config that still matches its hash: an edited one stays detectable.
    """
    for run_id, config, config_hash, plan in db.execute(
        "SELECT run_id, config, config_hash, plan FROM runs"
    ).fetchall():
        try:
            cfg, pl = json.loads(config), json.loads(plan)
        except (TypeError, ValueError):
            continue  # left for the reader to refuse, naming the damage
        digest = json.dumps(config_digest(cfg)) if content_hash(cfg) == config_hash else None
        db.execute("UPDATE runs SET plan_hash=?, config_digest=? WHERE run_id=?", (plan_hash(pl), digest, run_id))


#: schema 5: sessions per point, the run's config/plan hashes and its lease
_V5 = (
    "ALTER TABLE runs ADD COLUMN plan_hash TEXT",
    "ALTER TABLE runs ADD COLUMN config_digest TEXT",
    "ALTER TABLE runs ADD COLUMN lease TEXT",
    "ALTER TABLE points ADD COLUMN session INTEGER",
    _fill_v5,
)

#: migrations[n] brings a version-n file to version n+1 (statements, or functions of the connection)
_MIGRATIONS: dict[int, str | tuple] = {1: _FITS, 2: _STABILITY, 3: _EXTRA, 4: _V5}
_TABLES = ("meta", "runs", "points", "samples", "events", "fits", "stability")


#: the run reference that names the run created last (rig show latest)
LATEST = "latest"


def _json_or_none(d: dict | None) -> str | None:
    return json.dumps(d) if d else None
