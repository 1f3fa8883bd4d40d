"""Our files read by independent readers (pyldt for LDT, photompy for IES), and theirs read by us.

These packages are test-only dependencies; nothing in the project imports them.
"""

import numpy as np
import pytest
from analytic import spot, spot_flux, zonal_constant_flux

from goniorig.outputs.formats import read_ies, read_ldt, write_ies, write_ldt
from goniorig.photometry.distribution import Distribution, Symmetry
from goniorig.photometry.quantities import flux

pyldt = pytest.importorskip("pyldt")
photompy = pytest.importorskip("photompy")

SYMS = list(Symmetry)


def _decimals(tok: str) -> int:
    return len(tok.split(".")[1]) if "." in tok else 0


@pytest.mark.parametrize("symmetry", SYMS)
@pytest.mark.parametrize("version", ["2002", "2019"])
def test_photompy_reads_our_ies(tmp_path, symmetry, version):
    d = spot(4, symmetry, a=0.3, input_watts=20.0, keywords={"TEST": "x", "MANUFAC": "goniorig tests"})
    p = tmp_path / "ours.ies"
    write_ies(d, p, version)
    theirs = photompy.IESFile.read(str(p)).photometry
    ours = read_ies(p)
    last_value = p.read_text().split()[-1]
    tol = 0.5 * 10.0 ** -_decimals(last_value)
    c_written = (
        ours.c_deg
        if symmetry in (Symmetry.AXIAL, Symmetry.QUADRANT, Symmetry.BILATERAL)
        else np.append(ours.expanded()[0], 360)
    )
    np.testing.assert_allclose(theirs.thetas, d.gamma_deg)
    np.testing.assert_allclose(theirs.phis, c_written)
    cd_written = (
        ours.cd if c_written.size == ours.c_deg.size else np.vstack([ours.expanded()[1], ours.expanded()[1][:1]])
    )
    np.testing.assert_allclose(theirs.values, cd_written, atol=tol)
    _, v_true = d.expanded()
    np.testing.assert_allclose(ours.expanded()[1], v_true, atol=tol)
    # their zonal flux is within 0.2 % of ours
    assert theirs.total_optical_power() == pytest.approx(flux(ours).flux_lm, rel=2e-3)


@pytest.mark.parametrize("symmetry", SYMS)
def test_pyldt_reads_our_ldt(tmp_path, symmetry):
    d = spot(4, symmetry, a=0.3, input_watts=20.0)
    p = tmp_path / "ours.ldt"
    write_ldt(d, p)
    theirs = pyldt.LdtReader.read(p)
    h = theirs.header
    ours = read_ldt(p)
    assert h.isym in (0, 1, 2, 4)
    assert h.num_lamps == [-1]
    assert h.lamp_watt == [20.0]
    c_full, v_full = d.expanded()
    c_file = np.arange(0, 360, 15.0) if symmetry is Symmetry.AXIAL else c_full
    np.testing.assert_allclose(h.c_angles, c_file)
    np.testing.assert_allclose(h.g_angles, d.gamma_deg)
    theirs_cd = np.array(theirs.intensities) * h.lamp_flux[0] / 1000.0
    tol = 0.5 * 10.0 ** -_decimals(p.read_text().split()[-1]) * h.lamp_flux[0] / 1000.0
    expect = v_full if symmetry is not Symmetry.AXIAL else np.repeat(v_full, 24, axis=0)
    np.testing.assert_allclose(theirs_cd, expect, atol=tol + 1e-9)
    # zonal flux of their matrix within 0.2 % of ours
    their_dist = Distribution(np.array(h.c_angles), np.array(h.g_angles), theirs_cd, Symmetry.NONE)
    assert zonal_constant_flux(their_dist) == pytest.approx(flux(ours).flux_lm, rel=2e-3)


def test_we_read_photompy_ies(tmp_path):
    g = np.linspace(0, 90, 19)
    phis = np.array([0.0, 45.0, 90.0])
    values = np.tile(1000 * np.cos(np.radians(g)) ** 2, (3, 1))
    ies = photompy.create_ies(
        g, phis, values, manufacturer="M", lumcat="L", test="T", testlab="Lab", issuedate="2026-01-01", input_watts=15
    )
    p = tmp_path / "theirs.ies"
    ies.write(str(p))
    d = read_ies(p)
    assert d.symmetry is Symmetry.QUADRANT
    np.testing.assert_allclose(d.gamma_deg, g)
    np.testing.assert_allclose(d.cd, values, atol=0.01)
    assert d.input_watts == 15
    assert flux(d).flux_lm == pytest.approx(spot_flux(2), rel=1e-3)


def test_we_read_pyldt_ldt(tmp_path):
    g = np.arange(0, 181, 5.0)
    c = np.arange(0, 360, 15.0)
    i = np.where(g < 90, np.cos(np.radians(np.minimum(g, 90))) ** 4, 0.0) * 2000 * 1000 / 2513.27
    header = pyldt.LdtHeader(
        company="pyldt",
        ityp=1,
        isym=1,
        mc=24,
        dc=15,
        ng=37,
        dg=5,
        report_number="r",
        luminaire_name="n",
        n_sets=1,
        num_lamps=[1],
        lamp_types=["LED"],
        lamp_flux=[2513.27],
        lamp_cct=["3000"],
        lamp_cri=["1A"],
        lamp_watt=[25.0],
        direct_ratios=[0.0] * 10,
        c_angles=list(c),
        g_angles=list(g),
        conv_factor=1.0,
        lorl=100,
        dff=100,
    )
    ldt = pyldt.Ldt(header=header, intensities=[list(i)] * 24)
    p = pyldt.LdtWriter.write(ldt, tmp_path / "theirs.ldt")
    d = read_ldt(p)
    assert d.symmetry is Symmetry.AXIAL and d.lamp_lumens == 2513.27 and d.input_watts == 25.0
    np.testing.assert_allclose(d.cd[0], i * 2513.27 / 1000, atol=1e-3)
    assert flux(d).flux_lm == pytest.approx(spot_flux(4, 2000), rel=5e-4)


def test_an_export_of_a_lower_bound_run_carries_its_warning_when_read_back(tmp_path):
    """Issue 24: a hemisphere scan of an isotropic source is a lower bound (``uplight_not_measured``).
    Its IES and LDT exports say so in their own fields ([_WARNING_CODES] and [_WARNINGS] in LM-63, the
    report number's "WARN" in EULUMDAT), in plain ASCII ("gamma", "deg", never "?"); read back,
    ``rig integrate`` states the warning again, and photompy, an independent reader, sees it too."""
    import json

    from typer.testing import CliRunner

    from goniorig.cli import app

    runner = CliRunner()
    cfg = tmp_path / "rig.toml"
    cfg.write_text(
        '[scan]\ngrid = "45x15"\n[scan.stabilisation]\nenabled = false\n[sim]\nluminaire = "iso:flux=1000"\n'
    )
    db = tmp_path / "runs.sqlite"
    r = runner.invoke(app, ["scan", "--sim", "--config", str(cfg), "--db", str(db), "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert "uplight_not_measured" in {w["code"] for w in out["warnings"]}
    for fmt in ("ies", "ldt"):
        path = tmp_path / f"lower.{fmt}"
        r = runner.invoke(app, ["export", out["run_id"], "--format", fmt, "--out", str(path), "--db", str(db)])
        assert r.exit_code == 0, r.output
        raw = path.read_bytes()
        assert raw.isascii() and b"?" not in raw
        back = json.loads(runner.invoke(app, ["integrate", str(path), "--json"]).stdout)
        stated = [w for w in back["warnings"] if w["code"] == "uplight_not_measured"]
        assert stated and "stated in the file" in stated[0]["message"], back["warnings"]
        if fmt == "ies":
            assert b"gamma = 90 deg" in raw
            keywords = photompy.IESFile.read(str(path)).header.keywords
            assert "uplight_not_measured" in keywords["_WARNING_CODES"]
            assert "lower bound" in keywords["_WARNINGS"]
