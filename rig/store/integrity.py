"""The checks of what a read returns: numbers where numbers belong, and a run's config and plan
against the hashes stored when it was made (naming the keys that were edited)."""

from __future__ import annotations

import json
from pathlib import Path

from goniorig.store.errors import DamagedStore
from goniorig.store.schema import config_digest, content_hash, plan_hash

_POINT_NUMBERS = (
    "idx",
    "target_c",
    "target_gamma",
    "c",
    "gamma",
    "t_start",
    "t_end",
    "lux_mean",
    "lux_std",
    "n_ok",
    "power_w",
    "drift",
    "session",
)
_POINT_NUMBER_COLS = (0, 2, 3, 4, 5, 6, 7, 8, 9, 10, 13, 14, 17)


def _numbers(path: Path, run_id: str, idx, values: dict, required: tuple[str, ...] = ()) -> None:
    """DamagedStore unless every value is a number (None only where it may be): text in a numeric
    column (SQLite keeps what it cannot convert) would otherwise surface as nonsense far away."""
    for name, v in values.items():
        if v is None and name not in required:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            where = f"point {idx}" if idx is not None else "gate reading"
            raise DamagedStore(f"{path}: run {run_id} {where}: {name} holds {v!r}, not a number")


def _integrity(run_id: str, config: dict, config_hash: str, plan: list, stored_plan_hash, digest_text) -> str | None:
    """What no longer matches the hashes stored with the run, or None: the config (naming the keys
    whose values changed, where the run kept a digest of each) and the plan."""
    problems = []
    if content_hash(config) != config_hash:
        try:
            digest = json.loads(digest_text) if digest_text else None
        except ValueError:
            digest = None
        now = config_digest(config)
        keys = (
            sorted(k for k in set(now) | set(digest) if now.get(k) != digest.get(k)) if isinstance(digest, dict) else []
        )
        if keys:
            values = [f"{k} (now {_leaf(config, k)!r})" if k in now else f"{k} (removed)" for k in keys[:4]]
            more = f" and {len(keys) - 4} more" if len(keys) > 4 else ""
            problems.append(f"its config was edited after the run was made: {', '.join(values)}{more}")
        else:
            problems.append("its stored config does not match its hash (the database was edited)")
    if stored_plan_hash is not None and plan_hash(plan) != stored_plan_hash:
        problems.append("its stored plan does not match its hash (the database was edited)")
    if not problems:
        return None
    return f"run {run_id}: " + "; ".join(problems) + "; refusing to compute from it"


def _leaf(config: dict, dotted: str):
    node = config
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node
