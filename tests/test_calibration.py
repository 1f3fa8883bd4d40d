"""The photometer's calibration (issue 25): applied to the readings, stated with the result, and
applicable afresh to an old run without touching what is stored. The simulator's meter is given a
known calibration error and a known spectral mismatch for the luminaire, so the truth is known."""

import hashlib
import json
import shutil
import sqlite3

import pytest
from typer.testing import CliRunner

from goniorig.cli import app

runner = CliRunner()

#: the simulated meter reads 2 % high for its calibration source and 1 % low for this spectrum
ERRORS = "[sim]\nmeter_calibration_error_rel = 0.02\nmeter_spectral_error_rel = -0.01\n"
GRID = '[scan]\ngrid = "45x15"\n'
#: the certificate that matches: factor 1/1.02, and the lab's spectral mismatch correction 1/0.99
MATCHING = (
    '[photometer.calibration]\nfactor = {factor!r}\nu_rel = 0.004\ncertificate = "CAL-2026-117"\n'
    'calibrated_on = 2026-06-01\ndue = {due}\nserial = "T10A-0042"\nf1_prime = 0.03\n'
    "smcf = {smcf!r}\nsmcf_u_rel = 0.002\n"
).format(factor=1 / 1.02, smcf=1 / 0.99, due="2099-06-01")


def _scan(tmp_path, text: str, name: str = "rig.toml") -> dict:
    cfg = tmp_path / name
    cfg.write_text(GRID + text)
    r = runner.invoke(app, ["scan", "--sim", "--config", str(cfg), "--db", str(tmp_path / "runs.sqlite"), "--json"])
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)


@pytest.fixture(scope="module")
def errors_scan(tmp_path_factory) -> tuple:
    """The scan of the meter with the known errors, made once for this module: (its folder, its
    --json output). The simulated rig on its own clock gives the same run every time, so the tests
    that only read it or give it a calibration afresh take a copy (:func:`_errors_run`)."""
    folder = tmp_path_factory.mktemp("errors-scan")
    return folder, _scan(folder, ERRORS)


def _errors_run(errors_scan, tmp_path) -> dict:
    """A copy of :func:`errors_scan`'s database in this test's folder; its --json output."""
    folder, out = errors_scan
    shutil.copy(folder / "runs.sqlite", tmp_path / "runs.sqlite")
    return out


def test_an_uncalibrated_meter_is_said_so_and_off_by_its_known_error(tmp_path, errors_scan):
    out = _errors_run(errors_scan, tmp_path)
    assert "uncalibrated" in {w["code"] for w in out["warnings"]}
    truth = out["sim_truth_flux_lm"]
    # off by the meter's own errors, (1.02)(0.99) − 1 = +0.98 %, within the measurement's u of that
    assert abs(out["flux_lm"] - truth * 1.02 * 0.99) <= 2 * out["flux_u_lm"]
    assert out["flux_lm"] > truth * 1.005
    db = str(tmp_path / "runs.sqlite")
    show = json.loads(runner.invoke(app, ["show", out["run_id"], "--db", db, "--json"]).stdout)
    assert "calibration" not in show["budget_lm"] and show["budget_lm"]["meter_class"] > 0  # the class alone
    assert "(uncalibrated)" in runner.invoke(app, ["show", out["run_id"], "--db", db]).stdout


def test_the_matching_calibration_brings_the_flux_to_the_truth_with_its_terms_in_the_budget(tmp_path):
    out = _scan(tmp_path, ERRORS + MATCHING)
    codes = {w["code"] for w in out["warnings"]}
    assert "uncalibrated" not in codes and "calibration_expired" not in codes
    assert abs(out["flux_lm"] - out["sim_truth_flux_lm"]) <= 2 * out["flux_u_lm"]
    show = json.loads(
        runner.invoke(app, ["show", out["run_id"], "--db", str(tmp_path / "runs.sqlite"), "--json"]).stdout
    )
    b = show["budget_lm"]
    assert b["calibration"] == pytest.approx(0.004 * out["flux_lm"], rel=1e-9)
    assert b["spectral_mismatch"] == pytest.approx(0.002 * out["flux_lm"], rel=1e-9)  # the correction's own u
    # calibrated, the meter's class no longer stands for its whole error: only its linearity (class B:
    # 2 %, DIN 5032-7) is left beside the certificate's terms
    assert "meter_class" not in b and b["linearity"] == pytest.approx(0.02 / 3**0.5 * out["flux_lm"], rel=1e-9)
    assert show["flux_u_total_lm"] ** 2 == pytest.approx(sum(v**2 for v in b.values()), rel=1e-9)
    measurement = ("noise", "discretisation", "drift", "stabilisation", "blur")
    assert show["flux_u_lm"] ** 2 == pytest.approx(sum(b[k] ** 2 for k in measurement), rel=1e-9)
    assert show["flux_U_lm"] == pytest.approx(show["coverage_factor"] * show["flux_u_total_lm"], rel=1e-12)


def test_a_recalibration_changes_the_result_and_not_the_stored_readings(tmp_path, errors_scan):
    out = _errors_run(errors_scan, tmp_path)
    db = tmp_path / "runs.sqlite"

    def points_bytes() -> list:
        with sqlite3.connect(db) as con:
            return con.execute("SELECT * FROM points ORDER BY run_id, idx").fetchall()

    before = points_bytes()
    file_before = hashlib.sha256(db.read_bytes()).hexdigest()
    cal = tmp_path / "cal.toml"
    cal.write_text(MATCHING)
    r = runner.invoke(app, ["integrate", out["run_id"], "--db", str(db), "--calibration", str(cal), "--json"])
    assert hashlib.sha256(db.read_bytes()).hexdigest() == file_before  # the database's bytes, untouched
    assert r.exit_code == 0, r.output
    again = json.loads(r.stdout)
    assert "uncalibrated" not in {w["code"] for w in again["warnings"]}
    assert again["flux_lm"] == pytest.approx(out["flux_lm"] / (1.02 * 0.99), rel=1e-9)  # the factors, exactly
    assert abs(again["flux_lm"] - out["sim_truth_flux_lm"]) <= 2 * out["flux_u_lm"] / (1.02 * 0.99)
    assert points_bytes() == before
    stored = json.loads(runner.invoke(app, ["integrate", out["run_id"], "--db", str(db), "--json"]).stdout)
    assert stored["flux_lm"] == pytest.approx(out["flux_lm"], rel=1e-12)  # the stored run is as it was


def test_an_expired_calibration_warns_and_the_export_says_so(tmp_path):
    out = _scan(tmp_path, ERRORS + MATCHING.replace("due = 2099-06-01", "due = 2026-07-01"))
    (w,) = [w for w in out["warnings"] if w["code"] == "calibration_expired"]
    assert "CAL-2026-117" in w["message"] and "2026-07-01" in w["message"]
    ies = tmp_path / "x.ies"
    r = runner.invoke(
        app, ["export", out["run_id"], "--format", "ies", "--out", str(ies), "--db", str(tmp_path / "runs.sqlite")]
    )
    assert r.exit_code == 0, r.output
    assert "calibration_expired" in ies.read_text()


@pytest.mark.parametrize(
    "text, what",
    [("factor = 7\n", "factor"), ("u_rel = -1\n", "u_rel"), ('due = "soon"\n', "due"), ("factor = [\n", "TOML syntax")],
)
def test_a_bad_calibration_file_is_one_line_and_exit_2(tmp_path, errors_scan, text, what):
    out = _errors_run(errors_scan, tmp_path)
    cal = tmp_path / "bad.toml"
    cal.write_text(text)
    r = runner.invoke(
        app, ["integrate", out["run_id"], "--db", str(tmp_path / "runs.sqlite"), "--calibration", str(cal)]
    )
    assert r.exit_code == 2
    lines = [x for x in r.stderr.splitlines() if x.strip() and not x.startswith("rig: warning:")]
    assert len(lines) == 1 and str(cal) in lines[0] and what in lines[0], r.stderr


def test_the_export_and_the_report_of_a_run_take_a_recalibration_too(tmp_path, errors_scan):
    out = _errors_run(errors_scan, tmp_path)
    db = tmp_path / "runs.sqlite"
    cal = tmp_path / "cal.toml"
    cal.write_text(MATCHING)
    with sqlite3.connect(db) as con:
        before = con.execute("SELECT * FROM points ORDER BY run_id, idx").fetchall()
    ies = tmp_path / "x.ies"
    args = ["--db", str(db), "--calibration", str(cal)]
    r = runner.invoke(app, ["export", out["run_id"], "--format", "ies", "--out", str(ies), *args])
    assert r.exit_code == 0, r.output
    text = ies.read_text()
    assert "certificate CAL-2026-117" in text and "uncalibrated" not in text
    assert f"{out['flux_lm'] / (1.02 * 0.99):.1f} lm, expanded uncertainty U" in text  # the recalibrated flux
    r = runner.invoke(app, ["report", out["run_id"], "--out", str(tmp_path / "rep"), *args])
    assert r.exit_code == 0, r.output
    html = next((tmp_path / "rep").glob("*.html")).read_text()
    assert "CAL-2026-117" in html and "data-code='uncalibrated'" not in html
    with sqlite3.connect(db) as con:
        assert con.execute("SELECT * FROM points ORDER BY run_id, idx").fetchall() == before


def test_a_correction_per_range_brings_a_meter_with_one_bad_range_to_the_truth(tmp_path):
    """The simulated T-10A reads 3 % high in range 3 (300–2999 lx: the beam's core at 1 m). The
    certificate's range table corrects it; without the table the flux is high by that range's share."""
    bad = '[sim]\nmeter_range_errors_rel = { "3" = 0.03 }\n'
    off = _scan(tmp_path, bad, "off.toml")
    assert "uncalibrated" in {w["code"] for w in off["warnings"]}
    assert off["flux_lm"] > off["sim_truth_flux_lm"] * 1.015  # range 3 holds most of the flux
    fix = repr(1 / 1.03)
    table = (
        '[photometer.calibration]\nu_rel = 0.002\ncertificate = "CAL-R"\n'
        f'range_factors = {{ "1" = 1.0, "2" = 1.0, "3" = {fix} }}\n'
    )
    on = _scan(tmp_path, bad + table, "on.toml")
    codes = {w["code"] for w in on["warnings"]}
    assert "uncalibrated" not in codes and "calibration_range_missing" not in codes
    assert abs(on["flux_lm"] - on["sim_truth_flux_lm"]) <= 2 * on["flux_u_lm"]
    # a table without the range the points were read in says so
    partial = _scan(tmp_path, bad + table.replace(f', "3" = {fix}', ""), "partial.toml")
    (w,) = [w for w in partial["warnings"] if w["code"] == "calibration_range_missing"]
    assert "range 3" in w["message"]
