"""The records of a run, as the store keeps them and the library reads them (no database here).

A :class:`RunRow` is a run's metadata (its config, plan, status and stabilisation record); a
:class:`PointRecord` one measured point with its :class:`Sample` readings; a :class:`GateRow` one
reading of the warm-up gate; a :class:`Lease` the claim of the process that measures the run.
:class:`RunData` is a whole run read once (:meth:`goniorig.store.Store.load`): what the analysis,
fits, exports and the report are computed from, so that none of them reads the store again.
Angles in degrees, times in rig seconds, illuminance in lux.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import socket
import time
from dataclasses import asdict, dataclass, field
from typing import Any

LEASE_TIMEOUT_S = 300.0  # a lease on another host not renewed for this long is presumed dead


def _now() -> str:
    """The wall clock as an ISO 8601 UTC time to the millisecond."""
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="milliseconds")


@dataclass
class Sample:
    lux: float | None
    ok: bool
    flags: tuple[str, ...]
    t: float
    extra: dict[str, float] | None = None  # the meter's further quantities (Reading.extra)


@dataclass
class PointRecord:
    """One measured point: targets and read-back angles (deg), times (rig s), sample statistics."""

    index: int
    kind: str
    target_c: float
    target_gamma: float
    c: float | None
    gamma: float | None
    t_start: float
    t_end: float
    lux_mean: float | None
    lux_std: float | None
    n_ok: int
    samples: list[Sample] = field(default_factory=list)
    range: str | None = None
    flags: tuple[str, ...] = ()
    power_w: float | None = None
    drift: float | None = None
    wall_end: str = ""
    extra: dict[str, Any] | None = None  # the good samples' further quantities' means; a fly point's path
    session: int | None = None  # the session (1 = the scan, 2 = its first resume …); None if stored before schema 5


@dataclass
class GateRow:
    """One stored reading of the warm-up gate: averaged lux (and power) and the verdict after it."""

    session: int
    t: float
    lux_mean: float
    lux_se: float
    n: int
    power_w: float | None = None
    power_se: float | None = None
    change_pct: float | None = None
    change_u_pct: float | None = None
    spread_pct: float | None = None
    verdict: str = "waiting"


@dataclass
class Lease:
    """The claim of the one process that measures a run: pid, host, when it began, when last renewed.

    A holder on this host is alive while its pid is (a zombie is not); one on another host while it
    has renewed within :data:`LEASE_TIMEOUT_S` (wall seconds).
    """

    pid: int
    host: str
    started: str
    renewed: float

    @classmethod
    def mine(cls) -> Lease:
        return cls(os.getpid(), socket.gethostname(), _now(), time.time())

    @classmethod
    def from_json(cls, text: str | None) -> Lease | None:
        if not text:
            return None
        try:
            d = json.loads(text)
            return cls(int(d["pid"]), str(d["host"]), str(d["started"]), float(d["renewed"]))
        except (TypeError, ValueError, KeyError):
            return None  # an unreadable lease protects nothing

    def to_json(self) -> str:
        return json.dumps(asdict(self))

    def alive(self) -> bool:
        if self.host != socket.gethostname():
            return time.time() - self.renewed < LEASE_TIMEOUT_S
        if self.pid == os.getpid():
            return True
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        try:
            with open(f"/proc/{self.pid}/stat") as f:
                return f.read().rsplit(")", 1)[1].split()[0] != "Z"
        except (OSError, IndexError):
            return True

    def describe(self) -> str:
        return f"pid {self.pid} on {self.host} since {self.started}"


@dataclass
class RunRow:
    run_id: str
    created: str
    updated: str
    status: str
    config: dict
    config_hash: str
    config_source: dict
    plan: list[dict]
    points_planned: int
    points_done: int
    luminaire: str
    operator: str
    software: str
    rig_time_s: float
    gate: list[GateRow] = field(default_factory=list)  # the stabilisation record
    lease: Lease | None = None
    problem: str | None = None  # what an integrity check found wrong (config or plan edited), else None
    _parsed: tuple[Any, Any] | None = field(default=None, init=False, repr=False, compare=False)

    def config_as(self, parse: Any) -> Any:
        """The stored ``config`` through ``parse(config, where)`` (the library's validator:
        :func:`goniorig.config.run_config`), parsed once per row: the readers of a run (its flux, fit,
        colour, exports and report) read one validated config, not the raw mapping."""
        if self._parsed is None or self._parsed[0] is not parse:
            self._parsed = (parse, parse(self.config, f"run {self.run_id}"))
        return self._parsed[1]

    @property
    def stale(self) -> bool:
        """Marked running, but no live process measures it (killed, or its last write failed)."""
        return self.status == "running" and (self.lease is None or not self.lease.alive())

    def summary(self) -> dict:
        """The run's listing; ``status`` is ``stale`` for a run marked running that nobody measures."""
        return {
            "run_id": self.run_id,
            "status": "stale" if self.stale else self.status,
            "created": self.created,
            "points_planned": self.points_planned,
            "points_done": self.points_done,
            "luminaire": self.luminaire,
            "problem": self.problem,
        }


@dataclass(frozen=True)
class RunData:
    """One run as stored, read in one go: the run's row (metadata, config, plan, stabilisation
    record), its points in index order, and its events (dicts: t, kind, message, wall, data)."""

    run: RunRow
    points: list[PointRecord]
    events: list[dict]

    @property
    def run_id(self) -> str:
        return self.run.run_id
