"""`rig integrate` end to end: JSON keys and values, the table, and the installed console script."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from analytic import isotropic, spot, spot_beam, spot_flux, spot_flux_code
from typer.testing import CliRunner

from goniorig.cli import app
from goniorig.outputs.formats import write_ies, write_ldt
from goniorig.photometry.distribution import Symmetry

runner = CliRunner()
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "downlight.ies"


@pytest.mark.parametrize("writer,suffix", [(write_ies, ".ies"), (write_ldt, ".ldt")])
@pytest.mark.parametrize("symmetry", list(Symmetry))
@pytest.mark.parametrize("s", [1, 4, 20, 100])
def test_integrate_json(tmp_path, writer, suffix, symmetry, s):
    p = tmp_path / f"spot{suffix}"
    writer(spot(s, symmetry, input_watts=10.0), p)
    r = runner.invoke(app, ["integrate", str(p), "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["flux_lm"] == pytest.approx(spot_flux(s), rel=5e-4)
    assert 0 < out["flux_u_lm"] < 5e-4 * out["flux_lm"]
    assert out["max_cd"] == pytest.approx(1000.0, rel=1e-6)
    for plane in ("C0-C180", "C90-C270"):
        assert out["beam_angle_deg"][plane] == pytest.approx(spot_beam(s), abs=0.1)
        assert out["field_angle_deg"][plane] > out["beam_angle_deg"][plane]
    assert set(out["zonal_lm"]) >= {"0-30", "0-40", "0-60", "0-90", "90-120", "90-130", "90-150", "90-180", "0-180"}
    assert "170-180" in out["zonal_lm"]
    assert out["cie_flux_code"] == spot_flux_code(s)
    assert out["efficacy_lm_per_w"] == pytest.approx(out["flux_lm"] / 10.0)


@pytest.mark.parametrize("writer,suffix", [(write_ies, ".ies"), (write_ldt, ".ldt")])
@pytest.mark.parametrize("symmetry", list(Symmetry))
def test_integrate_isotropic(tmp_path, writer, suffix, symmetry):
    p = tmp_path / f"iso{suffix}"
    writer(isotropic(symmetry), p)
    out = json.loads(runner.invoke(app, ["integrate", str(p), "--json"]).stdout)
    assert out["flux_lm"] == pytest.approx(1000.0, rel=5e-4)
    assert out["cie_flux_code"] == [25, 50, 75, 50, 100]
    assert out["beam_angle_deg"] == {"C0-C180": None, "C90-C270": None}


def test_integrate_json_efficacy_null_without_watts(tmp_path):
    p = tmp_path / "x.ies"
    write_ies(spot(4), p)
    out = json.loads(runner.invoke(app, ["integrate", str(p), "--json"]).stdout)
    assert out["efficacy_lm_per_w"] is None


def test_integrate_table_on_the_shipped_example():
    r = runner.invoke(app, ["integrate", str(EXAMPLE)])
    assert r.exit_code == 0, r.output
    assert "total flux" in r.stdout and "lm" in r.stdout and "CIE flux code" in r.stdout
    assert "zonal lumens" in r.stdout


@pytest.mark.wire
def test_console_script_runs():
    beside = Path(sys.executable).with_name("rig")
    exe = str(beside) if beside.exists() else shutil.which("rig")
    if exe is None:
        pytest.skip("the rig console script is not installed in this environment")
    r = subprocess.run([exe, "integrate", str(EXAMPLE), "--json"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["flux_lm"] == pytest.approx(1200.0, rel=1e-3)
    r = subprocess.run([exe, "units", "1", "footlambert", "nit"], capture_output=True, text=True, timeout=60)
    assert r.stdout.strip() == "3.426"
