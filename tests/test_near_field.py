"""The near field (issue 24): the biases the ``near_field`` warning states, held to a uniform
Lambertian disk's exact illuminance, and the note of a run whose near field could not be checked."""

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from goniorig.cli import app
from goniorig.config import from_dict
from goniorig.photometry.nearfield import FAR_FIELD_BEAM_DEG, axis_bias, beam_angle_deg, relative_intensity
from goniorig.scanning.plan import MEASURE, build
from goniorig.scanning.runner import new_run
from goniorig.sim.luminaires import Disk, WarnSpot, direction
from goniorig.store import PointRecord, Store

runner = CliRunner()


@pytest.mark.parametrize("d_over_r", [1.5, 3.0, 6.0, 20.0])
def test_the_disks_read_intensity_is_exact_on_its_axis_and_the_simulators_off_it(d_over_r):
    # on the axis the closed form π L r² / (r² + d²); off it, the simulator's own integration of the
    # same disk (Gauss-Legendre in r, sim.luminaires.Disk), a different quadrature of the same integral
    assert relative_intensity(0.0, d_over_r)[0] - 1.0 == pytest.approx(axis_bias(d_over_r), abs=2e-5)
    disk, d = Disk(1000.0, radius_m=0.1), 0.1 * d_over_r
    gammas = np.array([0.0, 20.0, 45.0, 70.0, 88.0])
    u = direction(np.zeros_like(gammas), gammas)
    sim = np.array([disk.illuminance(v * d, -v) for v in u]) * d * d / (disk.flux_lm / math.pi)
    np.testing.assert_allclose(relative_intensity(gammas, d_over_r), sim, rtol=2e-4, atol=1e-6)


def test_the_beam_angle_reads_wider_nearer_the_disk_and_120_deg_far_away():
    near = [beam_angle_deg(x) for x in (2.0, 3.0, 5.0, 10.0, 1000.0)]
    assert all(a > b for a, b in zip(near, near[1:], strict=False))
    assert near[-1] == pytest.approx(FAR_FIELD_BEAM_DEG, abs=0.01)
    # d/D = 1.5, the case: the simulator's scan measured 130.3 deg (a 15 deg gamma grid)
    assert near[1] == pytest.approx(130.4, abs=0.05)


def _real_run(folder, luminaire: dict | None = None):
    """A stored run as a real rig makes it (not simulated), of a Warn spot read at 1 m."""
    cfg = from_dict(
        {
            "scan": {"grid": "30x10", "reference_every": 0, "stabilisation": {"enabled": False}},
            "luminaire": luminaire or {},
            # a calibrated meter: the LDT's 78-character report number then has room for the note
            "photometer": {"calibration": {"factor": 1.0, "u_rel": 0.005}},
        }
    )
    plan = build(cfg)
    lum = WarnSpot(800.0, s=3.0)
    rng = np.random.default_rng(7)  # a meter's 0.5 % noise, so that a fit has noise to find
    db = folder / "runs.sqlite"
    with Store(db) as st:
        run_id = new_run(st, cfg, {"file": None, "overrides": {}, "sim": False}, plan)
        for p in plan.points:
            if p.kind == MEASURE:
                u = direction(p.c, p.gamma)
                e = float(lum.illuminance(u, -u)) * (1.0 + 0.005 * rng.standard_normal())
                st.record_point(run_id, PointRecord(p.index, p.kind, p.c, p.gamma, p.c, p.gamma, 0.0, 1.0, e, 0.0, 3))
    return db, run_id


def test_a_run_without_luminous_dimensions_notes_that_its_near_field_is_unchecked(tmp_path):
    db, run_id = _real_run(tmp_path)
    show = json.loads(runner.invoke(app, ["show", run_id, "--db", str(db), "--json"]).stdout)
    (note,) = show["notes"]
    assert note["code"] == "near_field_unchecked" and "could not be checked" in note["message"]
    assert "near_field_unchecked" not in {w["code"] for w in show["warnings"]}  # a note, not a fault
    text = runner.invoke(app, ["show", run_id, "--db", str(db)]).stdout
    assert "note: " in text and "[near_field_unchecked]" in text
    for fmt in ("ies", "ldt"):
        out = tmp_path / f"x.{fmt}"
        r = runner.invoke(app, ["export", run_id, "--format", fmt, "--out", str(out), "--db", str(db)])
        assert r.exit_code == 0, r.output
        raw = out.read_bytes()
        raw.decode("ascii")  # plain ASCII throughout
        assert b"near_field_unchecked" in raw
        back = json.loads(runner.invoke(app, ["integrate", str(out), "--json"]).stdout)
        assert [n["code"] for n in back["notes"]] == ["near_field_unchecked"], back["notes"]
    # with the luminous opening entered, the check is made (and passes at 1 m for 80 mm): no note
    (tmp_path / "dims").mkdir()
    db2, run2 = _real_run(tmp_path / "dims", {"luminous_diameter_m": 0.08})
    show2 = json.loads(runner.invoke(app, ["show", run2, "--db", str(db2), "--json"]).stdout)
    assert show2["notes"] == [] and "near_field" not in {w["code"] for w in show2["warnings"]}


def test_a_simulated_run_knows_its_luminaires_size():
    # the simulator's luminaire is its own: a point-like model has no near field to leave unchecked
    from goniorig.analysis.checks import run_notes

    class SimRun:
        config_source = {"sim": True}

    cfg = from_dict({"sim": {"luminaire": "spot:flux=1000,s=10"}})
    assert run_notes(cfg, SimRun()) == []
    real = type("RealRun", (), {"config_source": {"sim": False}})()
    assert [n["code"] for n in run_notes(cfg, real)] == ["near_field_unchecked"]


@pytest.mark.slow
def test_the_report_of_such_a_run_carries_the_note(tmp_path):
    db, run_id = _real_run(tmp_path)
    r = runner.invoke(app, ["report", run_id, "--out", str(tmp_path / "rep"), "--db", str(db)])
    assert r.exit_code == 0, r.output
    html = (tmp_path / "rep" / f"report-{run_id}.html").read_text()
    notes = html.split("<ul id='notes'>", 1)[1].split("</ul>", 1)[0]
    assert "data-code='near_field_unchecked'" in notes and "could not be checked" in notes
