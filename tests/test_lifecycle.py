"""A run's life (issue 14), with real processes under timeouts: what an incomplete run may say, stored
data checked on read, a clock that never goes backwards, one writer per run and per port, and faults
of the store and of the devices that end in a stated state — never a traceback.
"""

from __future__ import annotations

import json
import math
import os
import random
import resource
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from procs import FAST, assert_windows_known, finish, one_line, run, start, wait_for_points

from goniorig.store import Store

pytestmark = pytest.mark.wire


def config(tmp_path, text=FAST, name="rig.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def only_run(db) -> str:
    rows = json.loads(run("runs", "--json", "--db", db).stdout)
    assert len(rows) == 1
    return rows[0]["run_id"]


def stored(db, run_id):
    c = sqlite3.connect(db)
    try:
        idx = [r[0] for r in c.execute("SELECT idx FROM points WHERE run_id=? ORDER BY idx", (run_id,))]
        status, planned = c.execute("SELECT status, points_planned FROM runs WHERE run_id=?", (run_id,)).fetchone()
        return idx, status, planned
    finally:
        c.close()


#: the kill tests' simulated rig: on its own clock (the virtual transport), each point's transaction
#: held open 40 ms of wall time (GONIORIG_DEBUG_COMMIT_DELAY_S), so that a scan of 121 points lasts
#: about five seconds and a SIGKILL at a random moment often lands inside a transaction; what the
#: rig does between kills is the same under any load
KILL_ENV = {"GONIORIG_DEBUG_COMMIT_DELAY_S": "0.04"}


def kill_and_resume(cfg, db, rng: random.Random, delays: tuple[float, float], kills: int = 10, env=None):
    """Scan, then SIGKILL at a random moment and resume, ``kills`` times (fewer if the run completes
    first); returns (kills made, run id)."""
    made, run_id = 0, None
    while made < kills:
        args = ("resume", run_id) if run_id else ("scan", "--sim", "--config", cfg)
        proc = start(*args, "--db", db, env=env)
        if run_id is None:
            wait_for_points(db, 1, proc)
        time.sleep(rng.uniform(*delays))
        if proc.poll() is not None:
            finish(proc)
            break  # it finished before the kill
        proc.send_signal(signal.SIGKILL)
        finish(proc)
        made += 1
        run_id = run_id or only_run(db)
        if stored(db, run_id)[1] == "complete":
            break
    return made, run_id


def events(db, run_id) -> list[dict]:
    with Store(db, create=False) as st:
        return st.events(run_id)


# ------------------------------------------------------------------ 1. numbers that must not be published


def test_an_interrupted_run_has_no_total_flux_anywhere(tmp_path):
    cfg, db = config(tmp_path, FAST.replace('"pty"', '"virtual"')), tmp_path / "runs.sqlite"
    proc = start("scan", "--sim", "--config", cfg, "--db", db, "--json", env=KILL_ENV)
    wait_for_points(db, 15, proc)
    proc.send_signal(signal.SIGINT)
    rc, out, err = finish(proc)
    assert rc == 130 and "Traceback" not in err
    row = json.loads(out)
    run_id = row["run_id"]
    assert row["status"] == "interrupted" and row["points_done"] < row["points_planned"]
    assert row["flux_lm"] is None and row["flux_u_lm"] is None and "is incomplete" in row["flux_null_reason"]
    assert "incomplete_run" in {w["code"] for w in row["warnings"]}
    show = json.loads(run("show", run_id, "--json", "--db", db).stdout)
    assert show["flux_lm"] is None and show["flux_null_reason"] == row["flux_null_reason"]
    integ = run("integrate", run_id, "--json", "--db", db)
    assert integ.returncode == 0, integ.stderr
    summary = json.loads(integ.stdout)
    assert summary["flux_lm"] is None and "is incomplete" in summary["flux_null_reason"]
    exported = run("export", run_id, "--format", "json", "--out", tmp_path / "x.json", "--db", db)
    assert exported.returncode == 0, exported.stderr
    body = json.loads((tmp_path / "x.json").read_text())["run"]
    assert body["flux_lm"] is None and "is incomplete" in body["flux_null_reason"]
    for args in (
        ("export", run_id, "--format", "ies", "--out", tmp_path / "x.ies"),
        ("report", run_id, "--out", tmp_path / "rep"),
    ):
        r = run(*args, "--db", db)
        assert r.returncode == 2 and "is incomplete" in one_line(r.stderr)
    assert not (tmp_path / "x.ies").exists()
    done = run("resume", run_id, "--json", "--db", db)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["flux_lm"] == pytest.approx(1000.0, rel=0.02)


def test_a_partial_fly_scan_states_only_the_flux_of_its_whole_rings(tmp_path):
    """Rings are whole γ bands: the flux between the first and the last whole ring is stated, labelled,
    and agrees with the Warn spot's analytic zone flux Φ (cos^{s+1} γa − cos^{s+1} γb) within its u."""
    cfg = config(tmp_path, FAST.replace('grid = "45x15"', 'grid = "30x10"\nmode = "fly"'))
    db = tmp_path / "runs.sqlite"
    proc = start("scan", "--sim", "--config", cfg, "--db", db, "--json")
    wait_for_points(db, 60, proc)
    proc.send_signal(signal.SIGINT)
    rc, out, err = finish(proc)
    assert rc == 130, err
    row = json.loads(out)
    zone = row["flux_zone"]
    assert row["flux_lm"] is None and zone is not None, row
    lo, hi = zone["gamma_deg"]
    assert lo == 0 and hi >= 20 and "only" in zone["label"]
    s = 8.0
    truth = 1000.0 * (math.cos(math.radians(lo)) ** (s + 1) - math.cos(math.radians(hi)) ** (s + 1))
    assert abs(zone["flux_lm"] - truth) <= 3 * zone["flux_u_lm"] + 0.01 * truth, (zone, truth)


def test_a_tampered_config_or_plan_is_refused_by_every_reader(sim_run_copy, tmp_path):
    db, run_id = sim_run_copy
    before = run("integrate", run_id, "--json", "--db", db)
    assert before.returncode == 0
    c = sqlite3.connect(db)
    c.execute("UPDATE runs SET config=json_set(config, '$.arm.distance_m', 2.0) WHERE run_id=?", (run_id,))
    c.commit()
    c.close()
    readers = [
        ("show", run_id),
        ("integrate", run_id),
        ("export", run_id, "--format", "csv", "--out", tmp_path / "x.csv"),
        ("fit", run_id),
        ("plot", run_id, "--kind", "polar", "--out", tmp_path / "p.png"),
        ("report", run_id, "--out", tmp_path / "rep"),
        ("resume", run_id),
    ]
    for args in readers:
        r = run(*args, "--db", db)
        line = one_line(r.stderr)
        assert r.returncode == 2, (args, r.stderr)
        assert "arm.distance_m (now 2.0)" in line and "edited" in line, line
    assert not (tmp_path / "x.csv").exists() and not (tmp_path / "p.png").exists()
    listed = json.loads(run("runs", "--json", "--db", db).stdout)  # a listing still lists it, with the problem
    assert listed[0]["problem"] and "arm.distance_m" in listed[0]["problem"]
    c = sqlite3.connect(db)
    c.execute("UPDATE runs SET config=json_set(config, '$.arm.distance_m', 1.0) WHERE run_id=?", (run_id,))
    c.execute("UPDATE runs SET plan=json_set(plan, '$[5].c', 99.0) WHERE run_id=?", (run_id,))
    c.commit()
    c.close()
    r = run("integrate", run_id, "--db", db)
    assert r.returncode == 2 and "plan does not match its hash" in one_line(r.stderr)


def test_ten_kills_and_resumes_keep_the_clock_and_the_flux_of_a_drifting_lamp(tmp_path):
    """A lamp that drifts 3 % while warming up (τ 600 s), killed ten times at random moments and
    resumed each time: stored rig times never go backwards, sessions are numbered, and the flux
    agrees with an uninterrupted run of the same lamp within the stated uncertainties."""
    text = FAST.replace("warmup_flux_rel = 0.0", "warmup_flux_rel = 0.03\nwarmup_tau_s = 600.0")
    text = text.replace('grid = "45x15"', 'grid = "30x10"')  # 121 points: ten kills land before the end
    text = text.replace('transport = "pty"', 'transport = "virtual"')
    text += "[scan.stabilisation]\nspacing_s = 120.0\nwindow_s = 240.0\nmax_spread_pct = 1.0\n"
    cfg = config(tmp_path, text)
    ref_db, db = tmp_path / "ref.sqlite", tmp_path / "runs.sqlite"
    ref = run("scan", "--sim", "--config", cfg, "--db", ref_db, "--json", timeout=300)
    assert ref.returncode == 0, ref.stderr
    ref = json.loads(ref.stdout)
    kills, run_id = kill_and_resume(cfg, db, random.Random(14), (0.2, 1.5), env=KILL_ENV)
    assert kills == 10
    if stored(db, run_id)[1] != "complete":
        r = run("resume", run_id, "--db", db, "--json", timeout=300)
        assert r.returncode == 0, r.stderr
    idx, status, planned = stored(db, run_id)
    assert status == "complete" and idx == list(range(planned))
    c = sqlite3.connect(db)
    rows = c.execute(
        "SELECT session, t_start, t_end FROM points WHERE run_id=? ORDER BY wall_end", (run_id,)
    ).fetchall()
    c.close()
    assert all(a[2] <= b[1] + 1e-9 for a, b in zip(rows, rows[1:], strict=False)), "a stored rig time went backwards"
    sessions = [r[0] for r in rows]
    assert sessions == sorted(sessions) and sessions[0] == 1 and len(set(sessions)) >= 2
    out = json.loads(run("show", run_id, "--json", "--db", db).stdout)
    assert "drift_across_restart" not in {w["code"] for w in out["warnings"]}
    # each run is normalised to its own gate's passing reading, and the lamp still drifts a little
    # after that: the runs agree relative to the luminaire's flux at their own epochs (the simulator's truth)
    # Both runs are single draws, killed at wall-clock moments: a check at k = 2 fails one honest run
    # in twenty (two such checks, one in ten), so a single run is held to 3u, as the fits' single-run
    # tests are; k = 2 coverage is benchmarks/flux_truth.py's to show over many seeds. Each resumed
    # session draws new meter noise (rig.simrig.session_seed), as a real meter does.
    rel, rel_ref = out["flux_lm"] / out["sim_truth_flux_lm"], ref["flux_lm"] / ref["sim_truth_flux_lm"]
    u_rel = math.hypot(out["flux_u_lm"] / out["sim_truth_flux_lm"], ref["flux_u_lm"] / ref["sim_truth_flux_lm"])
    assert abs(rel - rel_ref) <= 3 * u_rel, (out, ref)
    assert abs(out["flux_lm"] - out["sim_truth_flux_lm"]) <= 3 * out["flux_u_lm"]


# ------------------------------------------------------------------ 2. one writer per run, and per port


def test_one_process_measures_a_run_and_a_dead_holder_is_taken_over(tmp_path):
    cfg, db = config(tmp_path), tmp_path / "runs.sqlite"
    slow = {"GONIORIG_DEBUG_COMMIT_DELAY_S": "0.05"}
    proc = start("scan", "--sim", "--config", cfg, "--db", db, env=slow)
    try:
        wait_for_points(db, 3, proc)
        run_id = only_run(db)
        second = run("resume", run_id, "--db", db)  # a resume during the scan
        assert second.returncode == 2
        assert f"run {run_id} is being measured by pid {proc.pid} on " in one_line(second.stderr)
        proc.send_signal(signal.SIGKILL)
    finally:
        finish(proc)
    assert json.loads(run("runs", "--json", "--db", db).stdout)[0]["status"] == "stale"
    # two resumes at once: exactly one measures, the other is refused naming the holder
    a, b = (start("resume", run_id, "--db", db, env=slow) for _ in range(2))
    (rc_a, _, err_a), (rc_b, _, err_b) = finish(a, 120), finish(b, 120)
    assert sorted([rc_a, rc_b]) == [0, 2], (err_a, err_b)
    refused = err_a if rc_a == 2 else err_b
    line = one_line(refused)
    assert "is being measured by pid" in line or "is complete" in line, line
    idx, status, planned = stored(db, run_id)
    assert status == "complete" and idx == list(range(planned))  # every point exactly once
    takeovers = [e for e in events(db, run_id) if e["kind"] == "lease"]
    assert takeovers and f"pid {proc.pid}" in takeovers[0]["message"]


@pytest.fixture
def sim_serve(tmp_path):
    """A ``rig sim serve`` process: (port map, process); stopped with SIGTERM at the end."""
    procs = []

    def serve():
        p = subprocess.Popen(
            [sys.executable, "-m", "goniorig", "sim", "serve", "--speedup", "50"],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        procs.append(p)
        return json.loads(p.stdout.readline()), p

    yield serve
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
        p.stdout.close()


def hardware_config(tmp_path, gantry: str, meter: str, name="rig.toml"):
    return config(
        tmp_path,
        f'[axes.azimuth]\nport = "{gantry}"\n[axes.elevation]\nport = "{gantry}"\n[photometer]\nport = "{meter}"\n'
        '[scan]\ngrid = "45x15"\nreconnect_attempts = 2\nreconnect_backoff_s = 0.2\n'
        "[scan.stabilisation]\nenabled = false\n",
        name,
    )


def test_a_serial_port_in_use_by_another_scan_is_refused_at_open(tmp_path, sim_serve):
    ports, _ = sim_serve()
    cfg = hardware_config(tmp_path, ports["dynamixel"], ports["t10a"])
    first = start("scan", "--config", cfg, "--db", tmp_path / "a.sqlite")
    try:
        wait_for_points(tmp_path / "a.sqlite", 1, first)
        second = run("scan", "--config", cfg, "--db", tmp_path / "b.sqlite")
        assert second.returncode == 2
        assert f"positioner port {ports['dynamixel']} is in use by another scan" in one_line(second.stderr)
        first.send_signal(signal.SIGTERM)
    finally:
        finish(first)
    assert not (tmp_path / "b.sqlite").exists() or not json.loads(
        run("runs", "--json", "--db", tmp_path / "b.sqlite").stdout
    )


# ------------------------------------------------------------------ 3. faults end in a stated state


def _no_park_fault(db, run_id) -> bool:
    return not any("could not park" in e["message"] for e in events(db, run_id))


#: the store's waits for another process's lock, scaled down a fifth from the defaults (SQLite's busy
#: timeout 5 s, then retries after 1, 2, 4, 8 s): 1 s, then 0.2, 0.4, 0.8, 1.6 s (7 s in all)
LOCK_ENV = {"GONIORIG_DEBUG_BUSY_TIMEOUT_S": "1", "GONIORIG_DEBUG_WRITE_RETRIES_S": "0.2,0.4,0.8,1.6"}


def test_a_database_locked_past_the_busy_timeout_is_waited_out_with_the_arm_holding(tmp_path):
    """Another process holds the store for 3 s, three times the busy timeout: the writes fail, are
    retried and shown, and the run goes on (a fifth of the defaults' scale: a 15 s lock)."""
    cfg, db = config(tmp_path), tmp_path / "runs.sqlite"
    proc = start("scan", "--sim", "--config", cfg, "--db", db, "--json", env=LOCK_ENV)
    try:
        wait_for_points(db, 5, proc)
        lock = sqlite3.connect(db, isolation_level=None)
        lock.execute("BEGIN EXCLUSIVE")
        time.sleep(3)
        lock.execute("COMMIT")
        lock.close()
        rc, out, err = finish(proc, 180)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert "Traceback" not in err
    assert "write failed (database is locked); retry" in err  # each retry is shown
    run_id = only_run(db)
    assert rc in (0, 1), err
    if rc == 1:
        assert stored(db, run_id)[1] in ("failed", "running")
        assert run("resume", run_id, "--db", db).returncode == 0
    assert stored(db, run_id)[1] == "complete" and _no_park_fault(db, run_id)
    if rc == 0:  # the retries shown while the lock was held are in the run's log once it could write again
        logged = [e["message"] for e in events(db, run_id) if e["kind"] == "store"]
        assert logged and all("database is locked" in m for m in logged)


def test_a_full_disk_fails_the_run_safely_and_resume_completes_it(tmp_path):
    """``ulimit -f`` caps every file the scan writes: the write-ahead log hits it, checkpoints give room
    for a while, then the writes fail for good. No traceback; the points stored stay intact."""
    cfg, db = (
        config(
            tmp_path,
            FAST.replace("reference_every = 10", "reference_every = 10\n[scan.stabilisation]\nenabled = false").replace(
                '"pty"', '"virtual"'
            ),  # the rig on its own clock: this test is the store's
        ),
        tmp_path / "runs.sqlite",
    )

    def cap():
        resource.setrlimit(resource.RLIMIT_FSIZE, (100_000, 100_000))

    proc = subprocess.Popen(
        [sys.executable, "-m", "goniorig", "scan", "--sim", "--config", str(cfg), "--db", str(db), "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=cap,
        env={**os.environ, "GONIORIG_DEBUG_WRITE_RETRIES_S": "0.2,0.4,0.8"},  # the real pauses add 15 s a cycle
    )
    rc, out, err = finish(proc, 240)
    assert rc in (0, 1) and "Traceback" not in err, err
    run_id = only_run(db)
    idx, status, planned = stored(db, run_id)
    assert len(idx) == len(set(idx))
    if rc == 1:
        assert err.strip().splitlines()[-1].startswith(f"rig: {db}: cannot write the run database")
        assert "3 retries over 1.4 s" in err
        assert status in ("failed", "running")  # running: the failure could not be written; listed as stale
        listed = json.loads(run("runs", "--json", "--db", db).stdout)[0]["status"]
        assert listed in ("failed", "stale")
        r = run("resume", run_id, "--db", db, timeout=180)
        assert r.returncode == 0, r.stderr
    idx_after, status, planned = stored(db, run_id)
    assert status == "complete" and idx_after == list(range(planned)) and set(idx) <= set(idx_after)


def scan_until_gone(tmp_path, gantry_ports, meter_ports, victim) -> tuple[int, str, str, Path]:
    """A hardware scan on the emulators' ports; ``victim`` (a ``rig sim serve``) killed after two
    points. Returns (rc, stdout, stderr, db) once the scan has ended."""
    cfg = hardware_config(tmp_path, gantry_ports["dynamixel"], meter_ports["t10a"])
    db = tmp_path / "runs.sqlite"
    proc = start("scan", "--config", cfg, "--db", db, "--json")
    wait_for_points(db, 2, proc)
    victim.kill()
    victim.wait()
    rc, out, err = finish(proc, 120)
    assert rc == 1 and "Traceback" not in err, err
    return rc, out, err, db


def test_a_vanished_meter_fails_the_run_parked(tmp_path, sim_serve):
    """The meter's emulator dies mid-scan (USB pulled): reconnects with back-off, then ``failed``,
    the arm parked (its bus is still there), one line, no traceback; resume on a new meter completes."""
    gantry_ports, _ = sim_serve()
    meter_ports, meter = sim_serve()
    rc, out, err, db = scan_until_gone(tmp_path, gantry_ports, meter_ports, meter)
    assert "device lost and not recovered" in err.strip().splitlines()[-1]
    row = json.loads(out)
    assert row["status"] == "failed" and row["flux_lm"] is None
    assert _no_park_fault(db, row["run_id"])
    kinds = [e["kind"] for e in events(db, row["run_id"])]
    assert "pause" in kinds and kinds[-1] == "end"


def test_a_vanished_rig_fails_the_run_and_says_it_could_not_park(tmp_path, sim_serve):
    ports, serve = sim_serve()
    rc, out, err, _ = scan_until_gone(tmp_path, ports, ports, serve)
    last = err.strip().splitlines()[-1]
    assert "device lost and not recovered" in last and "not parked" in last
    assert json.loads(out)["status"] == "failed"


def test_sighup_stops_like_sigterm(tmp_path):
    cfg, db = config(tmp_path), tmp_path / "runs.sqlite"
    proc = start("scan", "--sim", "--config", cfg, "--db", db)
    wait_for_points(db, 5, proc)
    proc.send_signal(signal.SIGHUP)
    rc, out, err = finish(proc)
    assert rc == 130 and "Traceback" not in err, err
    run_id = only_run(db)
    assert stored(db, run_id)[1] == "interrupted" and _no_park_fault(db, run_id)
    assert any("stopped on request" in e["message"] for e in events(db, run_id))


def test_a_bad_luminaire_is_refused_before_a_run_exists(tmp_path):
    db = tmp_path / "runs.sqlite"
    r = run("scan", "--sim", "--luminaire", "spot:flux=inf", "--db", db)
    assert r.returncode == 2 and "flux=inf" in one_line(r.stderr)
    assert not db.exists()


def test_a_schema_4_store_opens_migrates_and_is_checked_from_then_on(sim_run_copy):
    """The previous schema (4) had no sessions, hashes of the plan, config digests or leases: its runs
    open, their figures are unchanged, and an edit made after the migration is caught by name."""
    db, run_id = sim_run_copy
    before = json.loads(run("integrate", run_id, "--json", "--db", db).stdout)
    c = sqlite3.connect(db)
    for table, column in (("runs", "plan_hash"), ("runs", "config_digest"), ("runs", "lease"), ("points", "session")):
        c.execute(f"ALTER TABLE {table} DROP COLUMN {column}")
    c.execute("UPDATE meta SET value='4' WHERE key='schema_version'")
    c.commit()
    c.close()
    after = json.loads(run("integrate", run_id, "--json", "--db", db).stdout)
    assert after["flux_lm"] == before["flux_lm"] and after["zonal_lm"] == before["zonal_lm"]
    c = sqlite3.connect(db)
    assert c.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()[0] == "5"
    assert c.execute("SELECT plan_hash IS NOT NULL AND config_digest IS NOT NULL FROM runs").fetchone()[0] == 1
    c.execute("UPDATE runs SET config=json_set(config, '$.scan.grid', '30x10')")
    c.commit()
    c.close()
    r = run("show", run_id, "--db", db)
    assert r.returncode == 2 and "scan.grid (now '30x10')" in one_line(r.stderr)


def test_ten_kills_of_a_fly_scan_and_resumes_lose_and_duplicate_nothing(tmp_path):
    """On the fly the unit of commit is each reading of a ring once its sweep is done: killed at
    random moments ten times and resumed, every index is stored once, every fly reading keeps a
    window whose streamed positions cover it, and the flux is the simulator's within its u."""
    # on the rig's own clock: on ptys at 200× the host's pace left holes in the position stream, and
    # the rings were measured stop-and-go
    text = FAST.replace('grid = "45x15"', 'grid = "30x10"\nmode = "fly"').replace('"pty"', '"virtual"')
    cfg, db = config(tmp_path, text), tmp_path / "runs.sqlite"
    # the unit of commit is a ring's readings: each transaction held 0.4 s, so the scan lasts seconds
    kills, run_id = kill_and_resume(
        cfg, db, random.Random(12), (0.3, 1.5), env={"GONIORIG_DEBUG_COMMIT_DELAY_S": "0.4"}
    )
    assert kills == 10
    r = run("resume", run_id, "--db", db, "--json", timeout=300)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    idx, status, planned = stored(db, run_id)
    assert status == "complete" and idx == list(range(planned))
    with Store(db, create=False) as st:
        flown = [p for p in st.points(run_id) if "fly" in p.flags]
    assert flown
    assert_windows_known(flown)
    # a single run, killed at wall-clock moments, held to 3u as the drifting lamp's is (k = 2 coverage
    # is benchmarks/flux_truth.py's to show over many seeds). Over eight kill patterns on the rig's own
    # clock the error was +0.15 to +2.95 u, every one positive: the drift u of a run whose sessions hold
    # one reference reading each is under suspicion (issue 24)
    assert abs(out["flux_lm"] - out["sim_truth_flux_lm"]) <= 3 * out["flux_u_lm"]
