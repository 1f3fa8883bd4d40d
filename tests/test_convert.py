"""``rig convert`` (issue 27): IES ↔ LDT, LM-63-2002 ↔ 2019 and Type B → C through the same readers
and writers as the exports, with the flux before and after. Round trips hold the flux within 0.1 %,
read back by our reader and by photompy (an independent IES reader, a test-only dependency)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from analytic import spot
from typer.testing import CliRunner

from goniorig.cli import app
from goniorig.design.figures import stated_flux
from goniorig.outputs.formats import read_distribution, write_ies
from goniorig.photometry.distribution import Symmetry

sys.path.insert(0, str(Path(__file__).parent))
from calibration_cases import flood_exact, flood_file  # noqa: E402

photompy = pytest.importorskip("photompy")
runner = CliRunner()


def _convert(*args) -> dict:
    r = runner.invoke(app, ["convert", *map(str, args), "--json"])
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)


@pytest.mark.parametrize("symmetry", [Symmetry.AXIAL, Symmetry.BILATERAL, Symmetry.NONE])
def test_ies_to_ldt_to_ies_keeps_the_flux(tmp_path, symmetry):
    d = spot(6, symmetry, a=0.3, input_watts=12.0, keywords={"TEST": "t1", "MANUFAC": "ACME", "LUMINAIRE": "DL"})
    src = tmp_path / "src.ies"
    write_ies(d, src)
    before = stated_flux(read_distribution(src))[0]
    a = _convert(src, "--out", tmp_path / "mid.ldt")  # the format from the extension
    assert a["format"] == "ldt" and a["resampled"] is False
    assert a["source_flux_lm"] == pytest.approx(before, rel=1e-12)
    b = _convert(tmp_path / "mid.ldt", "--to", "ies", "--out", tmp_path / "back.ies")
    back = read_distribution(tmp_path / "back.ies")
    assert stated_flux(back)[0] == pytest.approx(before, rel=1e-3)
    assert b["flux_lm"] == pytest.approx(stated_flux(back)[0], rel=1e-12)
    assert back.keywords["LUMINAIRE"] == "DL" and back.input_watts == pytest.approx(12.0)
    theirs = photompy.IESFile.read(str(tmp_path / "back.ies")).photometry
    assert theirs.total_optical_power() == pytest.approx(before, rel=2e-3)  # their zonal rule's own error
    # photompy's own rule on the source and on the round-tripped file: the conversion moves it < 0.1 %
    source = photompy.IESFile.read(str(src)).photometry.total_optical_power()
    assert theirs.total_optical_power() == pytest.approx(source, rel=1e-3)


def test_lm63_2019_to_2002_and_back(tmp_path):
    d = spot(4, Symmetry.AXIAL, keywords={"TEST": "t2", "MANUFAC": "ACME"})
    src = tmp_path / "a.ies"
    write_ies(d, src, "2019")
    old = _convert(src, "--to", "ies2002", "--out", tmp_path / "b.ies")
    assert (tmp_path / "b.ies").read_text().startswith("IESNA:LM-63-2002")
    new = _convert(tmp_path / "b.ies", "--to", "ies", "--out", tmp_path / "c.ies")
    assert (tmp_path / "c.ies").read_text().startswith("IES:LM-63-2019")
    assert old["flux_lm"] == pytest.approx(old["source_flux_lm"], rel=1e-6)
    assert new["flux_lm"] == pytest.approx(old["source_flux_lm"], rel=1e-6)


def test_type_b_to_c_keeps_the_flux_and_says_it_was_resampled(tmp_path):
    # a floodlight-like Type B file (I0 cos²H cos⁸V on 2.5° steps) of exactly known flux
    src = flood_file(tmp_path / "flood.ies", 2, 8, 0.0, 2.5)
    exact = flood_exact(2, 8, 0.0)
    out = _convert(src, "--to", "ies", "--system", "C", "--out", tmp_path / "flood_c.ies")
    assert out["source_system"] == "B" and out["system"] == "C" and out["resampled"] is True
    assert out["source_flux_lm"] == pytest.approx(exact, rel=1e-4)
    assert out["flux_lm"] == pytest.approx(exact, rel=1e-3)
    text = (tmp_path / "flood_c.ies").read_text()
    assert text.splitlines()[0] == "IES:LM-63-2019"
    assert "_PHOTOMETRIC_SYSTEM" not in text  # the source's system is not claimed by the written file
    second = [ln for ln in text.splitlines() if ln.strip()][text.splitlines().index("TILT=NONE") + 2]
    assert second.split()[1] == "1.01000"  # LM-63-2019 file generation: interpolated
    theirs = photompy.IESFile.read(str(tmp_path / "flood_c.ies")).photometry
    assert theirs.total_optical_power() == pytest.approx(exact, rel=2e-3)


def test_type_b_to_b_carries_the_values_as_read(tmp_path):
    src = flood_file(tmp_path / "flood.ies", 10, 40, 0.0, 5.0)
    out = _convert(src, "--to", "ies", "--system", "B", "--out", tmp_path / "again.ies")
    assert out["resampled"] is False and out["system"] == "B"
    a, b = (read_distribution(p).extra["native"] for p in (src, tmp_path / "again.ies"))
    assert a["horizontal"] == b["horizontal"] and a["vertical"] == b["vertical"]
    # as read, to the writer's last printed digit (seven significant digits of the peak)
    np.testing.assert_allclose(b["cd"], a["cd"], rtol=1e-6, atol=1e-6 * float(np.max(a["cd"])))
    assert out["flux_lm"] == pytest.approx(out["source_flux_lm"], rel=1e-6)


def test_the_text_line_gives_both_fluxes(tmp_path):
    src = tmp_path / "a.ies"
    write_ies(spot(4, Symmetry.AXIAL), src)
    r = runner.invoke(app, ["convert", str(src), "-o", str(tmp_path / "a.ldt")])
    assert r.exit_code == 0, r.output
    assert r.stdout.startswith(f"wrote {tmp_path / 'a.ldt'} (ldt, Type C, values as read): flux ")
    assert "before" in r.stdout and "after" in r.stdout


@pytest.mark.parametrize(
    "args,says",
    [
        (["{src}", "--to", "pdf", "--out", "{tmp}/x.pdf"], "--to: 'pdf' is not a format"),
        (["{src}", "--out", "{tmp}/x.txt"], "give --to"),
        (["{src}", "--to", "ldt", "--out", "{tmp}/x.ies"], "needs the extension .ldt"),
        (["{src}", "--to", "ldt", "--system", "B", "--out", "{tmp}/x.ldt"], "(ies or ies2002) carries Type B"),
        (["{tmp}/none.ies", "--out", "{tmp}/x.ldt"], "no such photometric file"),
        (["{src}", "--out", "{src}"], "is the source file"),
    ],
)
def test_what_cannot_be_converted_is_refused_in_one_line(tmp_path, args, says):
    src = tmp_path / "a.ies"
    write_ies(spot(4, Symmetry.AXIAL), src)
    before = src.read_bytes()
    r = runner.invoke(app, ["convert", *(a.replace("{src}", str(src)).replace("{tmp}", str(tmp_path)) for a in args)])
    assert r.exit_code == 2, r.output
    assert says in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert src.read_bytes() == before
    assert not (tmp_path / "x.ldt").exists() and not (tmp_path / "x.pdf").exists()


def test_export_of_a_file_points_to_convert(tmp_path):
    src = tmp_path / "a.ies"
    write_ies(spot(4, Symmetry.AXIAL), src)
    r = runner.invoke(app, ["export", str(src), "--format", "ldt", "--out", str(tmp_path / "a.ldt")])
    assert r.exit_code == 2
    assert f"rig convert {src} --to ldt --out FILE" in r.stderr
