"""`rig scan --sim` end to end: accuracy, crash safety with real processes, Ctrl-C, faults, bad input."""

import json
import math
import os
import random
import signal
import sqlite3
import subprocess
import sys
import time

import pytest
from procs import FAST
from typer.testing import CliRunner

from goniorig.analysis.reduction import run_flux
from goniorig.cli import app
from goniorig.config import from_dict
from goniorig.scanning.runner import execute, new_run, plan_or_refuse
from goniorig.store import Store

runner = CliRunner()
RIG = [sys.executable, "-m", "goniorig"]


def fast_config(tmp_path, extra=""):
    p = tmp_path / "rig.toml"
    p.write_text(FAST + extra)
    return p


def truth_at_epoch(db, run_id):
    """The simulated luminaire's flux at the epoch the drift correction uses (the gate's passing reading)."""
    with Store(db, create=False) as st:
        run = st.run(run_id)
        rf = run_flux(run, st.points(run_id))
    sim = run.config["sim"]
    flux = float(sim["luminaire"].split("flux=")[1].split(",")[0])
    return flux * (1 + sim["warmup_flux_rel"] * math.exp(-rf.epoch_s / sim["warmup_tau_s"])), rf


def test_default_scan_is_within_1_percent_with_an_honest_uncertainty(tmp_path):
    db = tmp_path / "runs.sqlite"
    r = runner.invoke(app, ["scan", "--sim", "--json", "--db", str(db)])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert set(out) >= {"run_id", "status", "points_planned", "points_done", "flux_lm", "flux_u_lm"}
    # 452 directions and references, and a dark point before and after ("auto": the simulator switches)
    assert out["status"] == "complete" and out["points_done"] == out["points_planned"] == 454
    truth, rf = truth_at_epoch(db, out["run_id"])
    assert out["sim_truth_flux_lm"] == pytest.approx(truth, rel=1e-9)  # the world's physics, stated
    assert truth == pytest.approx(1000.0, rel=0.003) and out["stabilised"] and out["warnings"] == []
    assert out["zero_level"]["dark_lx"] == pytest.approx(0.05, abs=0.01)  # the simulated room's light
    assert out["flux_lm"] == pytest.approx(truth, rel=0.01)
    assert abs(out["flux_lm"] - truth) <= 2 * out["flux_u_lm"]  # the stated uncertainty covers the error (k = 2)
    assert "simulated truth" in runner.invoke(app, ["show", out["run_id"], "--db", str(db)]).stdout
    assert out["flux_u_lm"] < 0.01 * truth
    assert rf.method == "grid"


def _db_state(db, run_id):
    c = sqlite3.connect(db)
    try:
        idx = [r[0] for r in c.execute("SELECT idx FROM points WHERE run_id=? ORDER BY idx", (run_id,))]
        status = c.execute("SELECT status, points_planned FROM runs WHERE run_id=?", (run_id,)).fetchone()
        n_samples = c.execute("SELECT COUNT(*) FROM samples WHERE run_id=?", (run_id,)).fetchone()[0]
        return idx, status, n_samples
    finally:
        c.close()


def _runs(db) -> list:
    r = runner.invoke(app, ["runs", "--json", "--db", str(db)])
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)


def _only_run(db):
    r = runner.invoke(app, ["runs", "--json", "--db", str(db)])
    assert r.exit_code == 0, r.output
    rows = json.loads(r.stdout)
    assert len(rows) == 1
    return rows[0]["run_id"]


@pytest.fixture(scope="module")
def reference_flux(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ref")
    cfg = fast_config(tmp)
    db = tmp / "ref.sqlite"
    r = runner.invoke(app, ["scan", "--sim", "--config", str(cfg), "--json", "--db", str(db)])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    return out["flux_lm"], out["flux_u_lm"]


def _kill_and_resume(tmp_path, delay_s, env=None, after_points=0):
    cfg = fast_config(tmp_path)
    db = tmp_path / "runs.sqlite"
    proc = subprocess.Popen(
        [*RIG, "scan", "--sim", "--config", str(cfg), "--db", str(db), "--json"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, **(env or {})},
    )
    try:
        if after_points:
            _wait_for_points(db, after_points, proc)
        time.sleep(delay_s)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(timeout=60)
    if not db.exists() or not _runs(db):
        return None  # killed before the run existed (devices still opening): nothing to resume, nothing lost
    run_id = _only_run(db)
    idx_before, (status, planned), _ = _db_state(db, run_id)
    assert len(idx_before) == len(set(idx_before))
    if status != "complete":
        r = runner.invoke(app, ["resume", run_id, "--db", str(db), "--json"])
        assert r.exit_code == 0, r.output
    idx, (status, planned), n_samples = _db_state(db, run_id)
    assert status == "complete"
    assert idx == list(range(planned))  # every planned index exactly once
    assert set(idx_before) <= set(idx)
    with Store(db, create=False) as st:
        assert n_samples == sum(len(p.samples) for p in st.points(run_id))
        return run_flux(st.run(run_id), st.points(run_id))


@pytest.mark.parametrize("seed", range(10))
@pytest.mark.wire
def test_sigkill_at_random_moments_then_resume(tmp_path, seed, reference_flux):
    delay = random.Random(seed).uniform(0.8, 3.0)
    rf = _kill_and_resume(tmp_path, delay)
    if rf is None:
        return
    ref, ref_u = reference_flux
    assert rf.flux_lm == pytest.approx(ref, abs=4 * math.hypot(ref_u, rf.flux_u_lm))


@pytest.mark.parametrize("delay", [0.1, 0.45])
@pytest.mark.wire
def test_sigkill_during_a_commit(tmp_path, delay, reference_flux):
    # every point's transaction is held open for 0.3 s, so a kill after the first point lands inside one
    rf = _kill_and_resume(tmp_path, delay, env={"GONIORIG_DEBUG_COMMIT_DELAY_S": "0.3"}, after_points=1)
    assert rf is not None
    ref, ref_u = reference_flux
    assert rf.flux_lm == pytest.approx(ref, abs=4 * math.hypot(ref_u, rf.flux_u_lm))


def _wait_for_points(db, n, proc, timeout=60):
    t = time.monotonic()
    while time.monotonic() - t < timeout:
        assert proc.poll() is None, "the scan ended before it could be interrupted"
        if db.exists():
            try:
                c = sqlite3.connect(db)
                done = c.execute("SELECT COUNT(*) FROM points").fetchone()[0]
                c.close()
                if done >= n:
                    return
            except sqlite3.OperationalError:
                pass
        time.sleep(0.05)
    raise AssertionError("no progress")


@pytest.mark.parametrize(
    ("signals", "after"),
    [
        ([signal.SIGINT], 3),
        ([signal.SIGINT], 30),
        ([signal.SIGTERM], 10),
        ([signal.SIGINT, signal.SIGINT], 5),
        ([signal.SIGINT, signal.SIGINT], 25),
    ],
)
@pytest.mark.wire
def test_interrupt_parks_marks_interrupted_and_resumes(tmp_path, signals, after):
    cfg = fast_config(tmp_path)
    db = tmp_path / "runs.sqlite"
    proc = subprocess.Popen(
        [*RIG, "scan", "--sim", "--config", str(cfg), "--db", str(db)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        _wait_for_points(db, after, proc)
        for s in signals:
            proc.send_signal(s)
            time.sleep(0.01)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    run_id = _only_run(db)
    idx, (status, planned), _ = _db_state(db, run_id)
    assert status == "interrupted" and after <= len(idx) < planned
    assert f"rig resume {run_id}" in out
    with Store(db, create=False) as st:
        kinds = [e["message"] for e in st.events(run_id) if e["kind"] == "interrupt"]
    if len(signals) == 2:  # the second press stops the motion, unless the arm had already parked
        assert any("second Ctrl-C" in m or "stopped on request" in m for m in kinds)
    else:
        assert any("stopped on request" in m for m in kinds)
    r = runner.invoke(app, ["resume", run_id, "--db", str(db), "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["status"] == "complete"
    assert _db_state(db, run_id)[0] == list(range(planned))


def test_faults_at_1_percent_complete_and_every_retry_is_logged(tmp_path):
    cfg = from_dict(
        {
            "scan": {"grid": "30x15", "reference_every": 10},
            "sim": {
                "speedup": 100,
                "warmup_flux_rel": 0.0,
                "faults": {"dynamixel": 0.01, "t10a": 0.01, "modbus": 0.01},
            },
            "power": {"driver": "sdm120", "every_points": 3},
        }
    )
    with Store(tmp_path / "runs.sqlite") as st:
        run_id = new_run(st, cfg, {"file": None, "overrides": {}, "sim": True}, plan_or_refuse(cfg))
        result = execute(st, run_id, cfg, sim=True)
        events = st.events(run_id)
        run = st.run(run_id)
    assert result.outcome.status == "complete" and run.points_done == run.points_planned
    injected = sum(result.injected.values())
    assert injected > 0
    driver_retries = [e for e in events if e["kind"] == "retry" and not e["message"].startswith("point ")]
    assert result.driver_retries > 0
    assert len(driver_retries) == result.driver_retries  # every retry the drivers made is in the log
    assert result.flux.flux_lm == pytest.approx(1000.0, rel=0.02)
    assert 12.0 <= result.flux.power_w <= 12.0 * 1.02  # 12 W stable, up to 2 % more while warming up


def test_dry_run_prints_the_plan(tmp_path):
    r = runner.invoke(app, ["scan", "--dry-run", "--json"])
    assert r.exit_code == 0
    out = json.loads(r.stdout)
    assert out["points"] == 452 and out["violations"] == [] and out["lower_bound_s"] < out["duration_s"]
    # on the fly the meter reads all the time: the bound is every reading × 0.5 s (travel at 180°/s is 36 s)
    assert out["fly_bound_s"] == pytest.approx(452 * 0.5) and out["fly_velocity_deg_s"] == pytest.approx(30.0)
    assert out["fly_bound_s"] < out["duration_fly_s"] < 0.4 * out["duration_s"]
    r = runner.invoke(app, ["scan", "--dry-run", "--mode", "fly-by"])
    assert r.exit_code == 2 and "scan.mode: must be one of fly, step, got 'fly-by'" in r.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text("[axes.elevation]\nlimits_deg = [0, 60]\n")
    r = runner.invoke(app, ["scan", "--dry-run", "--config", str(bad)])
    assert r.exit_code == 2 and "soft-limit violations; nothing would move" in r.stdout


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--config", "/nonexistent/rig.toml"], "config file not found"),
        (["--luminaire", "laser:flux=3"], "unknown luminaire 'laser'"),
        (["--luminaire", "spot:flux=1000,q=3"], "unknown key(s) q"),
        (["--grid", "7x5"], "scan.grid: ΔC = 7° must divide 360°"),
        (["--grid", "0x0"], "scan.grid"),
    ],
)
def test_bad_input_exits_2_and_stores_nothing(tmp_path, args, message):
    db = tmp_path / "runs.sqlite"
    r = runner.invoke(app, ["scan", "--sim", "--db", str(db), *args])
    assert r.exit_code == 2, r.output
    assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not db.exists()


def test_invalid_config_and_plan_outside_limits_store_nothing(tmp_path):
    db = tmp_path / "runs.sqlite"
    cfg = tmp_path / "rig.toml"
    cfg.write_text("[arm]\ndistance = 2\n")
    r = runner.invoke(app, ["scan", "--sim", "--config", str(cfg), "--db", str(db)])
    assert r.exit_code == 2 and "arm.distance: unknown key" in r.stderr
    cfg.write_text("[axes.elevation]\nlimits_deg = [0, 60]\n")
    r = runner.invoke(app, ["scan", "--sim", "--config", str(cfg), "--db", str(db)])
    assert r.exit_code == 2 and "plan refused before any motion" in r.stderr
    assert not db.exists()


def test_unreadable_database_is_refused_untouched(tmp_path):
    db = tmp_path / "runs.sqlite"
    db.write_bytes(b"not a database\n" * 100)
    before = db.read_bytes()
    for args in (["scan", "--sim"], ["runs"], ["show", "x"], ["resume", "x"]):
        r = runner.invoke(app, [*args, "--db", str(db)])
        assert r.exit_code == 2, r.output
        assert "not a goniorig run database" in r.stderr
    assert db.read_bytes() == before


def test_resume_of_a_finished_run_and_of_a_changed_config(tmp_path):
    cfg = fast_config(tmp_path)
    db = tmp_path / "runs.sqlite"
    r = runner.invoke(app, ["scan", "--sim", "--config", str(cfg), "--db", str(db), "--json"])
    run_id = json.loads(r.stdout)["run_id"]
    before = _db_state(db, run_id)
    r = runner.invoke(app, ["resume", run_id, "--db", str(db)])
    assert r.exit_code == 2 and f"run {run_id} is complete; nothing to resume" in r.stderr
    with Store(db) as st:  # pretend it was interrupted, then change the config file
        st.set_status(run_id, "interrupted")
    cfg.write_text(FAST.replace("45x15", "30x15"))
    r = runner.invoke(app, ["resume", run_id, "--db", str(db)])
    assert r.exit_code == 2 and "config hash no longer matches" in r.stderr
    after = _db_state(db, run_id)
    assert after[0] == before[0] and after[2] == before[2]
    r = runner.invoke(app, ["resume", "r-nope", "--db", str(db)])
    assert r.exit_code == 2 and "no run 'r-nope'" in r.stderr


def test_runs_show_and_integrate_a_run(tmp_path):
    gate = (
        "[scan.stabilisation]\nenabled = true\nspacing_s = 5.0\nwindow_s = 10.0\nreadings = 3\nmax_spread_pct = 2.0\n"
    )
    cfg = fast_config(tmp_path, gate)
    db = tmp_path / "runs.sqlite"
    r = runner.invoke(app, ["scan", "--sim", "--config", str(cfg), "--db", str(db), "--json"])
    assert r.exit_code == 0, r.output
    run_id = json.loads(r.stdout)["run_id"]
    r = runner.invoke(app, ["show", run_id, "--db", str(db), "--json"])
    out = json.loads(r.stdout)
    assert out["status"] == "complete" and out["points_done"] == out["points_planned"]
    assert out["event_counts"]["stabilisation"] == 2 and out["event_counts"]["reference"] >= 2  # waiting, stable
    assert out["stabilised"] and [g["verdict"] for g in out["stabilisation"]][-1] == "stable"
    assert out["rig_time_s"] > 0 and out["flux_lm"] > 0
    r = runner.invoke(app, ["integrate", run_id, "--db", str(db), "--json"])
    assert r.exit_code == 0, r.output
    summary = json.loads(r.stdout)
    assert summary["flux_lm"] == pytest.approx(out["flux_lm"], rel=1e-9)
    assert summary["beam_angle_deg"]["C0-C180"] == pytest.approx(2 * math.degrees(math.acos(0.5 ** (1 / 8))), abs=2.0)
    r = runner.invoke(app, ["show", run_id, "--db", str(db)])
    assert r.exit_code == 0 and "events" in r.stdout


def test_uplight_scan_over_a_gamma_range(tmp_path):
    db = tmp_path / "runs.sqlite"
    cfg = tmp_path / "rig.toml"
    cfg.write_text(
        FAST.replace('grid = "45x15"', 'grid = "45x15"\ngamma_range_deg = [90.0, 180.0]\nreference_deg = [0.0, 180.0]')
        + 'luminaire = "spot:flux=800,s=4,tilt=180"\n'
    )
    r = runner.invoke(app, ["scan", "--sim", "--config", str(cfg), "--db", str(db), "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["status"] == "complete"
    assert out["flux_lm"] == pytest.approx(800.0, rel=0.03)  # 15° steps on a cos⁴ beam


def test_the_simulators_switch_is_refused_on_hardware_before_any_device_opens(tmp_path):
    """Dark points on real hardware ask the operator (tests/test_stray_light.py); a switch only the
    simulator has is refused before anything opens or moves."""
    cfg = tmp_path / "rig.toml"
    cfg.write_text('[scan]\ndark_points = 2\nlight_switch = "simulator"\n')
    db = tmp_path / "runs.sqlite"
    r = runner.invoke(app, ["scan", "--config", str(cfg), "--db", str(db)])
    assert r.exit_code == 2 and "scan.light_switch" in r.stderr and "real hardware has no luminaire switch" in r.stderr
    assert not db.exists()


def test_dark_points_on_the_simulator_are_subtracted(tmp_path):
    cfg = tmp_path / "rig.toml"
    cfg.write_text(FAST.replace("reference_every = 10", "reference_every = 10\ndark_points = 2") + "ambient_lx = 5.0\n")
    db = tmp_path / "runs.sqlite"
    r = runner.invoke(app, ["scan", "--sim", "--config", str(cfg), "--db", str(db), "--json"])
    assert r.exit_code == 0, r.output
    run_id = json.loads(r.stdout)["run_id"]
    truth, rf = truth_at_epoch(db, run_id)
    assert rf.dark_lx == pytest.approx(5.0, rel=0.05)
    assert rf.flux_lm == pytest.approx(truth, rel=0.03)  # a coarse 45° × 15° grid


def test_an_absent_device_leaves_no_run_behind(tmp_path):
    cfg = tmp_path / "rig.toml"
    cfg.write_text('[axes.azimuth]\nport = "/dev/no-such-bus"\n[axes.elevation]\nport = "/dev/no-such-bus"\n')
    db = tmp_path / "runs.sqlite"
    r = runner.invoke(app, ["scan", "--config", str(cfg), "--db", str(db)])
    assert r.exit_code == 2 and "serial port /dev/no-such-bus does not exist" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    r = runner.invoke(app, ["runs", "--json", "--db", str(db)])
    assert json.loads(r.stdout) == []


@pytest.mark.wire
def test_second_press_raises_only_while_the_arm_may_move():
    from goniorig.scanning.engine import Interrupts

    it = Interrupts()
    it._handler(signal.SIGINT, None)
    assert it.stop_requested
    with pytest.raises(KeyboardInterrupt):
        it._handler(signal.SIGINT, None)
    it.motion = False
    it._handler(signal.SIGINT, None)  # noted, not raised
    assert it.presses == 3
    it2 = Interrupts()
    it2._handler(signal.SIGTERM, None)
    it2._handler(signal.SIGTERM, None)  # SIGTERM always behaves like the first press
    assert it2.stop_requested
