"""Real `rig` processes for the lifecycle tests: start one, wait for its progress in the store, stop it."""

from __future__ import annotations

import os
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

RIG = [sys.executable, "-m", "goniorig"]

#: a small, fast simulated scan (55 points at 200× speed, the lamp already warm), on ptys: these
#: tests are about real processes, signals and transports, and stop a scan while it runs
FAST = """
[scan]
grid = "45x15"
reference_every = 10
[sim]
speedup = 200
warmup_flux_rel = 0.0
transport = "pty"
"""


def start(*args, env: dict | None = None, **kw) -> subprocess.Popen:
    """``python -m rig ARGS`` with text stdout/stderr pipes."""
    return subprocess.Popen(
        [*RIG, *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, **(env or {})},
        **kw,
    )


def run(*args, timeout: float = 120, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*RIG, *map(str, args)], capture_output=True, text=True, timeout=timeout, env={**os.environ, **(env or {})}
    )


def points(db: Path) -> int:
    """How many points the store holds (0 while it does not exist yet)."""
    if not Path(db).exists():
        return 0
    try:
        c = sqlite3.connect(db, timeout=0.5)
        try:
            return c.execute("SELECT COUNT(*) FROM points").fetchone()[0]
        finally:
            c.close()
    except sqlite3.OperationalError:
        return 0


def wait_for_points(db: Path, n: int, proc: subprocess.Popen | None = None, timeout: float = 90) -> int:
    """Wait until the store holds at least ``n`` points (AssertionError if the process ends first)."""
    t = time.monotonic()
    while time.monotonic() - t < timeout:
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"the process ended (rc {proc.returncode}) before {n} points: {proc.stderr.read()}")
        done = points(db)
        if done >= n:
            return done
        time.sleep(0.05)
    raise AssertionError(f"no progress to {n} points in {timeout} s")


def finish(proc: subprocess.Popen, timeout: float = 90) -> tuple[int, str, str]:
    """(rc, stdout, stderr) once the process ends; killed if it outlives ``timeout``."""
    try:
        out, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return proc.returncode, out, err


def one_line(err: str) -> str:
    """The one stderr line of an exit-2 refusal (AssertionError if there are more, or a traceback)."""
    lines = [line for line in err.splitlines() if line.strip()]
    assert "Traceback" not in err, err
    assert len(lines) == 1, err
    return lines[0]


def assert_windows_known(flown) -> None:
    """Every fly reading's stored positions bracket its window: on the move with no hole over T/2
    (0.25 s; the cruise line bridges up to that, rig.strategies.fly), at rest with the arm in the
    same place before and after it (within the axes' default tolerance, 0.2°: a tick or two of
    encoder noise)."""
    for p in flown:
        pos = p.extra["fly_positions"]
        ts = [s[0] for s in pos]
        assert ts[0] <= p.t_start + 1e-3 and ts[-1] >= p.t_end - 1e-3, p.index
        if p.extra["fly_arc_deg"]:
            assert max(b - a for a, b in zip(ts, ts[1:], strict=False)) <= 0.25, p.index
        else:
            # two reads (before and after), or three for a window back to back with one at rest in the
            # same place (its first read, before both, then this window's)
            assert len(pos) in (2, 3), p.index
            assert all(abs(q[1] - pos[0][1]) <= 0.2 and abs(q[2] - pos[0][2]) <= 0.2 for q in pos), p.index
