"""Adaptive refinement (issue 28, rig.scanning.adaptive): a first pass, then rounds stored before they
are measured, decided from the readings of the rounds before them alone; the flux from the points as
measured, within its stated u of the simulator's truth; a resumed run replays its decisions."""

from __future__ import annotations

import json
import math
import signal
import sqlite3

import numpy as np
import pytest
from procs import finish, start, wait_for_points
from typer.testing import CliRunner

from goniorig import api
from goniorig.cli import app
from goniorig.config import from_dict
from goniorig.design.figures import summary
from goniorig.outputs.formats import read_distribution
from goniorig.photometry.scattered import Interpolant, key
from goniorig.scanning.adaptive import Cell, PlanMismatch, Refiner, first_cells, next_points, serpentine
from goniorig.scanning.plan import Plan
from goniorig.store import Store

runner = CliRunner()

#: a small adaptive scan: a 30° × 10° first pass held to a 7.5° × 5° reference grid, rounds of at
#: most 30 points, a narrow spot (s = 30, 25° wide at half maximum) so that the beam's edge matters
SMALL = {
    "scan": {
        "grid": "30x10",
        "reference_every": 20,
        "stabilisation": {"enabled": False},
        "adaptive": {"enabled": True, "reference_grid": "7.5x5", "round_points": 30},
    },
    "sim": {"luminaire": "spot:flux=1000,s=30", "warmup_flux_rel": 0.0, "seed": 4},
}

SMALL_TOML = """
[scan]
grid = "30x10"
reference_every = 20
[scan.stabilisation]
enabled = false
[scan.adaptive]
enabled = true
reference_grid = "7.5x5"
round_points = 30
[sim]
luminaire = "spot:flux=1000,s=30"
warmup_flux_rel = 0.0
seed = 4
"""


def plan_rows(db, run_id) -> list[tuple]:
    with sqlite3.connect(db) as con:
        plan = json.loads(con.execute("SELECT plan FROM runs WHERE run_id=?", (run_id,)).fetchone()[0])
    return [(r["index"], r["kind"], r["c"], r["gamma"]) for r in plan]


def decisions(db, run_id) -> list[tuple]:
    """(round, points, first plan index) of each adaptive decision the run logged."""
    with Store(db, create=False) as st:
        return [
            (e["data"]["round"], e["data"]["points"], e["data"]["first_index"])
            for e in st.events(run_id)
            if e["kind"] == "adaptive"
        ]


# ---------------------------------------------------------------- cells and decisions, analytically


def test_the_first_pass_cells_tile_the_hemisphere_and_the_sphere():
    for span, omega in (((0.0, 90.0), 2 * math.pi), ((0.0, 180.0), 4 * math.pi), ((90.0, 180.0), 2 * math.pi)):
        cells = first_cells(15.0, 5.0, span)
        assert sum(x.solid_angle() for x in cells) == pytest.approx(omega, rel=1e-12)
    x = Cell(0.0, 30.0, 10.0, 20.0)
    assert sum(q.solid_angle() for q in x.split("both")) == pytest.approx(x.solid_angle(), rel=1e-12)
    assert {q.c1 - q.c0 for q in x.split("C")} == {15.0} and {q.g1 - q.g0 for q in x.split("γ")} == {5.0}


def test_the_cubic_interpolant_reproduces_a_smooth_distribution_between_its_points():
    """Clough-Tocher over a 10° × 5° grid of I = 1000 cos γ (periodic in C, the pole one point):
    within 0.2 % of the truth between the points, and exact at them."""
    values = {key(c, g): 1000 * math.cos(math.radians(g)) for c in range(0, 360, 10) for g in range(0, 91, 5)}
    f = Interpolant(values, (0.0, 90.0))
    c, g = np.meshgrid(np.arange(0.0, 360.0, 3.3), np.arange(0.0, 89.0, 1.7), indexing="ij")
    assert np.allclose(f(c, g), 1000 * np.cos(np.radians(g)), rtol=2e-3, atol=0.5)
    assert float(f(355.0, 45.0)) == pytest.approx(float(f(-5.0, 45.0)))  # periodic in C
    assert float(f(20.0, 45.0)) == pytest.approx(1000 * math.cos(math.radians(45.0)), rel=1e-9)


def _refiner(**adaptive) -> Refiner:
    cfg = from_dict({"scan": {"grid": "15x5", "adaptive": {"enabled": True, **adaptive}}}, "test")
    return Refiner(cfg)


def _values(refiner: Refiner, cd) -> dict:
    return {key(c, g): float(cd(c, g)) for x in refiner.cells for c, g in x.corners()}


def test_a_distribution_without_c_structure_is_refined_along_gamma_only():
    """A Lambertian (I = 600/π cos γ) varies along γ alone: every split is along γ, no new C appears."""
    r = _refiner()
    d = r.decide(_values(r, lambda c, g: 600 / math.pi * math.cos(math.radians(g))), 433, 0.0)
    assert d.directions and {c for c, _ in d.directions} <= {float(c) for c in range(0, 360, 15)}
    assert {round(g % 5.0, 9) for _, g in d.directions} == {2.5}


def test_a_flat_distribution_needs_no_round_and_a_beam_gets_its_points_at_its_edge():
    flat = _refiner()
    d = flat.decide(_values(flat, lambda c, g: 100.0), 433, 0.0)
    assert d.directions == [] and d.e_lm == 0.0 and "every edge resolved" in d.reason
    spot = _refiner()
    s = 30.0  # half maximum at 12.4°
    d = spot.decide(_values(spot, lambda c, g: 1000 * math.cos(math.radians(g)) ** s), 433, 0.0)
    gammas = [g for _, g in d.directions]
    assert d.directions and max(gammas) < 40.0  # where the light is, not where it is dark
    assert d.open_edges > 0 and any(10.0 <= g <= 15.0 for g in gammas)  # the beam's edge, at 12.4°


def test_noise_within_the_readings_u_moves_no_decision():
    """The same spot with and without noise of its stated u (0.3 %): a gap within twice the corners'
    u is none, so the decisions are the same."""
    a, b = _refiner(), _refiner()
    truth = _values(a, lambda c, g: 1000 * math.cos(math.radians(g)) ** 12)
    rng = np.random.default_rng(1)
    u = {k: 0.003 * v + 0.01 for k, v in truth.items()}
    noisy = {k: v + rng.normal(0.0, 0.5 * u[k]) for k, v in truth.items()}
    assert a.decide(truth, 433, 0.0, u).directions == b.decide(noisy, 433, 0.0, u).directions


def test_the_new_points_are_in_a_travel_saving_order():
    dirs = [(30.0, 5.0), (0.0, 10.0), (30.0, 2.5), (0.0, 2.5)]
    assert serpentine(dirs) == [(0.0, 2.5), (0.0, 10.0), (30.0, 5.0), (30.0, 2.5)]


# ---------------------------------------------------------------- on the simulated rig


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """The small adaptive scan, uninterrupted: (db, run_id, result)."""
    db = tmp_path_factory.mktemp("adaptive") / "runs.sqlite"
    run = api.scan(cfg=from_dict(SMALL, "test"), sim=True, db=db)
    return db, run.run_id, run.result()


def test_an_adaptive_scan_refines_in_stored_rounds_and_its_flux_holds_the_truth(small_run):
    db, run_id, r = small_run
    assert r["status"] == "complete"
    rows = plan_rows(db, run_id)
    assert [i for i, *_ in rows] == list(range(len(rows)))
    made = decisions(db, run_id)
    assert len(made) >= 3 and made[-1][1] == 0  # rounds, then the end of the refinement
    assert all(n > 0 for _, n, _ in made[:-1]) and [k for k, _, _ in made[:-1]] == list(range(1, len(made)))
    # each round was stored before it was measured: its points come after every point measured before
    with sqlite3.connect(db) as con:
        t_of = dict(con.execute("SELECT idx, t_start FROM points WHERE run_id=?", (run_id,)).fetchall())
    for _, _, first in made[:-1]:
        assert min(t_of[i] for i in t_of if i >= first) > max(t_of[i] for i in t_of if i < first)
    # the dark point after the scan comes after the last round, as a uniform plan's does
    assert rows[-1][1] == "dark" and rows[0][1] == "dark"
    measured = [x for x in rows if x[1] == "measure"]
    reference_grid = 48 * 18 + 1
    assert 109 < len(measured) < reference_grid  # more than the first pass, fewer than the reference grid
    assert abs(r["flux_lm"] - r["sim_truth_flux_lm"]) <= 2 * r["flux_u_lm"]
    assert r["flux_u_lm"] < 0.01 * r["sim_truth_flux_lm"]
    assert "adaptive_resampled" in {n["code"] for n in r["notes"]}


def test_a_finished_adaptive_run_replays_to_its_plan_and_an_edited_round_does_not(small_run):
    db, run_id, _ = small_run
    with Store(db, create=False) as st:
        run, points = st.run(run_id), st.points(run_id)
    cfg = from_dict(run.config, "stored")
    plan = Plan.from_json(run.plan, cfg.scan.steps(), cfg.scan.coverage)
    nxt = next_points(run, points, plan, cfg)
    assert nxt.points == [] and nxt.decision is None  # done: its closing points are stored
    k = next(i for i, p in enumerate(plan.points) if i > 120 and p.kind == "measure")
    edited = Plan(
        plan.points[:k]
        + (type(plan.points[k])(k, "measure", plan.points[k].c + 1.0, plan.points[k].gamma),)
        + plan.points[k + 1 :],
        plan.grid,
        plan.coverage,
    )
    with pytest.raises(PlanMismatch, match="round"):
        next_points(run, points, edited, cfg)


def test_the_export_of_an_adaptive_run_is_resampled_and_says_so(small_run, tmp_path):
    db, run_id, r = small_run
    out = tmp_path / "x.ies"
    res = runner.invoke(app, ["export", run_id, "--format", "ies", "--out", str(out), "--db", str(db)])
    assert res.exit_code == 0, res.output
    back = read_distribution(out)  # the file read back: the notes' long line is continued with [MORE]
    assert "adaptive_resampled" in back.keywords["_NOTE_CODES"]
    notes = " ".join(back.keywords["_NOTES"].split())  # the file is ASCII: ° and γ spelled out
    assert "resampled onto a 7.5 deg x 0.5 deg C-gamma grid" in notes
    assert summary(back)["flux_lm"] == pytest.approx(r["flux_lm"], rel=2e-3)  # the file's own flux


def test_a_fit_of_the_adaptive_points_holds_the_simulators_truth(small_run):
    """The fits use the points as measured (not the resampled grid): a cos³⁰ spot of 1000 lm, the
    Warn spot's 95 % intervals hold s = 30 and the true flux."""
    db, run_id, r = small_run
    fitted = api.open_run(run_id, db).fit("spot", seed=1, max_steps=4000)
    p = fitted.summary["params"]
    measured = sum(x[1] == "measure" for x in plan_rows(db, run_id))
    assert fitted.data is not None and len(fitted.data.lux) == measured  # every point, none resampled
    assert p["s"]["lo95"] <= 30.0 <= p["s"]["hi95"]
    assert p["flux_lm"]["lo95"] <= r["sim_truth_flux_lm"] <= p["flux_lm"]["hi95"]


def test_fly_and_adaptive_together_are_refused_in_one_line(tmp_path):
    cfg = tmp_path / "rig.toml"
    cfg.write_text('[scan]\nmode = "fly"\n[scan.adaptive]\nenabled = true\n')
    r = runner.invoke(app, ["config", "check", str(cfg)])
    assert r.exit_code == 2
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and "scan.adaptive.enabled" in lines[0] and "stop-and-go" in lines[0]


def test_the_dry_run_states_the_first_pass_and_the_budget(tmp_path):
    cfg = tmp_path / "rig.toml"
    cfg.write_text(SMALL_TOML.replace("round_points = 30", "round_points = 30\nmax_points = 400"))
    r = runner.invoke(app, ["scan", "--sim", "--dry-run", "--config", str(cfg)])
    assert r.exit_code == 0, r.output
    assert "adaptive" in r.output and "first pass" in r.output and "400" in r.output


# ---------------------------------------------------------------- killed twice, resumed


@pytest.mark.wire
def test_an_adaptive_scan_killed_twice_mid_round_resumes_to_the_same_points_and_decisions(tmp_path):
    """SIGKILL in the first round and again in the second, ``rig resume`` after each: every planned
    point stored once, and the plan and the decisions those of the uninterrupted run.

    The simulated meter and encoders here have no noise: a resumed session reads new noise (as a real rig does),
    and a decision made from new readings may differ where it is near its threshold; without noise
    the readings are those of the uninterrupted run, so this holds the replay to exact equality."""
    quiet = SMALL_TOML + "noise_rel = 0.0\nnoise_abs_lx = 0.0\nencoder_noise_ticks = 0.0\n"
    cfg, db, db0 = tmp_path / "rig.toml", tmp_path / "runs.sqlite", tmp_path / "whole.sqlite"
    cfg.write_text(quiet)
    whole = runner.invoke(app, ["scan", "--sim", "--config", str(cfg), "--db", str(db0), "--json"])
    assert whole.exit_code == 0, whole.output
    run0 = json.loads(whole.stdout)["run_id"]
    want_rows, want_made = plan_rows(db0, run0), decisions(db0, run0)
    starts = [first for _, n, first in want_made if n > 0]
    assert len(starts) >= 2
    env = {"GONIORIG_DEBUG_COMMIT_DELAY_S": "0.01"}  # so that a kill lands inside a round
    run_id = None
    for at in (starts[0] + 8, starts[1] + 8):
        args = ("resume", run_id) if run_id else ("scan", "--sim", "--config", cfg)
        proc = start(*args, "--db", db, env=env)
        wait_for_points(db, at, proc)
        proc.send_signal(signal.SIGKILL)
        finish(proc)
        with sqlite3.connect(db) as con:
            run_id, planned = con.execute("SELECT run_id, points_planned FROM runs").fetchone()
            done = con.execute("SELECT COUNT(*) FROM points").fetchone()[0]
        assert done < planned  # killed inside a round that was stored before it was measured
    proc = start("resume", run_id, "--db", db, "--json")
    rc, out, err = finish(proc, 120)
    assert rc == 0, err
    assert json.loads(out)["status"] == "complete"
    with sqlite3.connect(db) as con:
        idx = [r[0] for r in con.execute("SELECT idx FROM points WHERE run_id=? ORDER BY idx", (run_id,))]
    rows = plan_rows(db, run_id)
    assert idx == list(range(len(rows)))  # each planned point once
    assert [x[1:] for x in rows] == [x[1:] for x in want_rows]
    assert [d for d in decisions(db, run_id) if d[1] > 0] == [d for d in want_made if d[1] > 0]
    assert decisions(db, run_id)[-1][1] == 0  # and the refinement ended where it did
