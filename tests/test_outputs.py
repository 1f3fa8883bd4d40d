"""Exports, plots and the report: read back by independent readers, pictures that encode the right
numbers, a report that opens offline, and bad input that leaves no partial file."""

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from analytic import spot
from browser import chromium, headless
from typer.testing import CliRunner

from goniorig import api
from goniorig.cli import app
from goniorig.outputs import diagrams
from goniorig.outputs.formats import read_ies, read_ldt, write_ies
from goniorig.photometry.distribution import Symmetry
from goniorig.photometry.quantities import flux
from goniorig.store import Store

pyldt = pytest.importorskip("pyldt")
photompy = pytest.importorskip("photompy")
runner = CliRunner()


@pytest.fixture
def run(sim_run):
    """The shared simulated run (conftest): (dir, db, run_id, flux_lm)."""
    return sim_run


def _decimals(text: str) -> int:
    last = text.split()[-1]
    return len(last.split(".")[1]) if "." in last else 0


def test_ies_export_read_by_photompy_and_by_us(run):
    tmp, db, run_id, run_flux_lm = run
    for fmt in ("ies", "ies2002"):
        out = tmp / f"{fmt}.ies"
        r = runner.invoke(app, ["export", run_id, "--format", fmt, "--out", str(out), "--db", str(db)])
        assert r.exit_code == 0, r.output
        theirs = photompy.IESFile.read(str(out)).photometry
        ours = read_ies(out)
        tol = 0.5 * 10.0 ** -_decimals(out.read_text())
        np.testing.assert_allclose(theirs.thetas, ours.gamma_deg)
        np.testing.assert_allclose(theirs.phis[:-1], ours.expanded()[0])
        np.testing.assert_allclose(theirs.values[:-1], ours.expanded()[1], atol=tol)
        assert theirs.total_optical_power() == pytest.approx(run_flux_lm, rel=5e-3)
        assert flux(ours).flux_lm == pytest.approx(run_flux_lm, rel=5e-4)
        text = out.read_text()
        assert f"[TEST] {run_id}" in text and "[_C0_REFERENCE]" in text and "[_DISTANCE_M] 1" in text
        assert ours.input_watts == pytest.approx(12.0, rel=0.03)
        assert ours.absolute


def test_ldt_export_read_by_pyldt_and_by_us(run):
    tmp, db, run_id, run_flux_lm = run
    out = tmp / "run.ldt"
    r = runner.invoke(app, ["export", run_id, "--format", "ldt", "--out", str(out), "--db", str(db)])
    assert r.exit_code == 0, r.output
    theirs = pyldt.LdtReader.read(out)
    ours = read_ldt(out)
    c, v = ours.expanded()
    np.testing.assert_allclose(theirs.header.c_angles, c)
    np.testing.assert_allclose(theirs.header.g_angles, ours.gamma_deg)
    cdklm = np.array(theirs.intensities) * theirs.header.lamp_flux[0] / 1000.0
    np.testing.assert_allclose(cdklm, v, atol=0.5e-4 * theirs.header.lamp_flux[0] / 1000 * 10)
    assert theirs.header.num_lamps == [-1]
    assert flux(ours).flux_lm == pytest.approx(run_flux_lm, rel=5e-3)


def test_export_resampled_and_symmetrised(run):
    tmp, db, run_id, run_flux_lm = run
    out = tmp / "coarse.ies"
    r = runner.invoke(
        app,
        [
            "export",
            run_id,
            "--format",
            "ies",
            "--out",
            str(out),
            "--grid",
            "30x10",
            "--symmetrise",
            "axial",
            "--db",
            str(db),
        ],
    )
    assert r.exit_code == 0, r.output
    assert "symmetrised (axial): RMS residual" in r.stdout
    d = read_ies(out)
    assert d.symmetry is Symmetry.AXIAL and list(d.gamma_deg) == list(np.arange(0, 91, 10.0))
    # a simulated run's file generation type is "computer simulation" (LM-63-2019 Table 2 has no
    # simulated-and-interpolated code); [_RESAMPLED] says it was interpolated
    assert d.extra["filegen"] == pytest.approx(1.0001)
    assert d.keywords["_RESAMPLED"] == "yes: the simulated run's values were interpolated onto the grid written"
    assert flux(d).flux_lm == pytest.approx(run_flux_lm, rel=0.01)


@pytest.mark.parametrize("fmt", ["csv", "json"])
def test_raw_exports_carry_every_point(run, fmt):
    tmp, db, run_id, _ = run
    out = tmp / f"raw.{fmt}"
    r = runner.invoke(app, ["export", run_id, "--format", fmt, "--out", str(out), "--db", str(db)])
    assert r.exit_code == 0, r.output
    show = json.loads(runner.invoke(app, ["show", run_id, "--db", str(db), "--json"]).stdout)
    if fmt == "json":
        data = json.loads(out.read_text())
        assert len(data["points"]) == show["points_planned"]
        p = next(p for p in data["points"] if p["kind"] == "measure")
        assert {"flags", "lux_u", "intensity_u_cd", "samples"} <= set(p) and len(p["samples"]) == 3
    else:
        lines = out.read_text().splitlines()
        assert len(lines) == show["points_planned"] + 1 and "intensity_u_cd" in lines[0] and "flags" in lines[0]


DISTS = {
    "spot": spot(20, Symmetry.AXIAL, step=2.5),
    "lambert": spot(1, Symmetry.AXIAL),
    "asymmetric": spot(6, Symmetry.NONE, a=0.6),
}


@pytest.mark.parametrize("name", list(DISTS))
@pytest.mark.parametrize("suffix", [".png", ".svg"])
def test_every_plot_kind_is_a_valid_image(tmp_path, name, suffix):
    dist = DISTS[name]
    for kind, draw in (
        ("polar", diagrams.polar),
        ("cartesian", diagrams.cartesian),
        ("isocandela", diagrams.isocandela),
        ("isolux", diagrams.isolux),
    ):
        out = tmp_path / f"{name}-{kind}{suffix}"
        draw(dist, out)
        data = out.read_bytes()
        if suffix == ".png":
            assert data.startswith(b"\x89PNG\r\n\x1a\n") and len(data) > 5000
        else:
            assert data.lstrip().startswith(b"<?xml") and b"<svg" in data[:500]


@pytest.mark.parametrize("h", [2.0, 3.5])
def test_isolux_encodes_nadir_illuminance_and_labels_its_contours(tmp_path, h):
    dist = spot(8, Symmetry.AXIAL)
    info = diagrams.isolux(dist, tmp_path / "iso.png", height_m=h)
    assert info["nadir_lux"] == pytest.approx(1000.0 / h**2, rel=1e-9)  # E = I(0) / h²
    assert info["labelled_lux"] and set(info["labelled_lux"]) <= set(info["levels_lux"])
    assert max(info["levels_lux"]) < info["nadir_lux"]


def test_isocandela_and_polar_encode_their_numbers(tmp_path):
    dist = spot(8, Symmetry.AXIAL)
    iso = diagrams.isocandela(dist, tmp_path / "c.png")
    assert iso["labelled_cd"] and set(iso["labelled_cd"]) <= set(iso["levels_cd"])
    pol = diagrams.polar(dist, tmp_path / "p.png")
    phi = flux(dist).flux_lm
    assert pol["peak"] == pytest.approx(1000.0 * 1000.0 / phi, rel=1e-3)  # cd/klm
    assert pol["beam_angle_deg"] == pytest.approx(2 * np.degrees(np.arccos(0.5 ** (1 / 8))), abs=0.1)


@pytest.mark.slow
def test_plot_cli_for_runs_files_and_fits(run, tmp_path):
    tmp, db, run_id, _ = run
    for kind in ("polar", "fit", "corner"):
        out = tmp_path / f"{kind}.png"
        r = runner.invoke(app, ["plot", run_id, "--kind", kind, "--out", str(out), "--db", str(db)])
        assert r.exit_code == 0, r.output
        assert out.read_bytes().startswith(b"\x89PNG")
    f = tmp_path / "spot.ies"
    write_ies(spot(6), f)
    r = runner.invoke(app, ["plot", str(f), "--kind", "cartesian", "--out", str(tmp_path / "c.svg")])
    assert r.exit_code == 0, r.output


@pytest.mark.slow
def test_report_is_self_contained(run):
    tmp, db, run_id, run_flux_lm = run
    out = tmp / "report"
    stored = api.open_run(run_id, db)  # what `rig report --pdf` calls (the CLI's own: test_report_document)
    path = stored.report(out, pdf=True)
    html = path.read_text()
    assert path == out / f"report-{run_id}.html" and f"Φ = {run_flux_lm:.1f} lm" in html
    _check_pdf(out / f"report-{run_id}.pdf", (595.44, 841.68), tmp)  # A4 by default
    # the same document on Letter, laid out from its blocks (not from the HTML; no second fit)
    from goniorig.outputs.report_pdf import lines_of, write_pdf

    doc = stored.report_document
    pages = write_pdf(doc, tmp / "letter.pdf", "letter", f"goniorig report {run_id}")
    assert pages == _check_pdf(tmp / "letter.pdf", (612.0, 792.0), tmp)
    blocks = lines_of(doc.blocks)
    heads = [b.text for b in blocks if b.kind == "h2"]
    assert {"Luminaire identification", "Test conditions", "Electrical data", "Zonal lumens"} <= set(heads)
    # the designer's tables (the run's config gives an 80 mm round opening, so the UGR table too)
    assert {"Coefficients of utilisation", "Spacing criterion (IES)", "UGR table", "BUG rating (outdoor)"} <= set(heads)
    h3 = [b.text for b in blocks if b.kind == "h3"]
    assert h3[h3.index("Viewed crosswise") + 1] == "Viewed endwise"
    assert "No UGR table" not in html
    assert sum(b.kind == "img" for b in blocks) == 8  # the summary page's polar diagram and the cone too
    assert html.count("<img") == 8 and html.count("data:image/png;base64,") == 8
    assert "http://" not in html and "https://" not in html  # nothing to fetch
    for section in ("Zonal lumens", "CIE flux code", "model comparison", "Event log", "meter_class", "efficacy"):
        assert section.lower() in html.lower()
    assert "Stabilisation record" in html and "The luminaire was stabilised" in html  # light and power judged
    assert "PSIS-LOO" in html
    # a clean run: no warning but, at times, the fit's beam-angle check (its measured side scatters
    # about as much as its 3σ tolerance here: seen 0.38° against 0.34°, issue-13 session notes)
    import re

    codes = set(re.findall(r"data-code='([a-z_]+)'", html))
    assert codes <= {"fit_inadequate"}, codes
    if codes:
        assert "beam angle in" in html and html.count("data-code=") == 1
    # the sections of an LM-79 test report: identification, test conditions, electrical data
    for section in ("Luminaire identification", "Test conditions", "Electrical data"):
        assert f"<h2>{section}</h2>" in html, section
    assert "d / D" in html and "ambient temperature" in html
    with Store(db) as st:
        electrical = [e for e in st.events(run_id) if e["kind"] == "electrical"]
    assert [e["data"]["when"] for e in electrical] == ["before the scan", "after the scan"]
    watts = sum(e["data"]["power_w"] for e in electrical) / 2
    assert all(e["data"]["voltage_v"] > 100 and 0 < e["data"]["power_factor"] <= 1 for e in electrical)
    assert f"Efficacy Φ / P = {run_flux_lm / watts:.1f} lm/W" in html
    show = json.loads(runner.invoke(app, ["show", run_id, "--db", str(db), "--json"]).stdout)
    assert all(g["power_w"] > 0 for g in show["stabilisation"])  # with a power meter, power is judged too
    assert show["stabilised"] is True


def _check_pdf(path: Path, size_pt: tuple[float, float], tmp: Path) -> int:
    """A valid multi-page PDF of the paper size (points); page 1 rendered by pdftoppm (poppler)
    where it is installed, and not blank. Returns the page count."""
    import re

    data = path.read_bytes()
    assert data.startswith(b"%PDF-") and data.rstrip().endswith(b"%%EOF")
    # matplotlib writes "[ 0 0 w h ]", Chromium's Skia "[0 0 w h]"
    boxes = re.findall(rb"/Type /Page\b.*?/MediaBox \[\s*0 0 ([\d.]+) ([\d.]+)\s*\]", data, re.S)
    assert len(boxes) >= 3, "a report of several pages"
    assert all(abs(float(w) - size_pt[0]) < 1 and abs(float(h) - size_pt[1]) < 1 for w, h in boxes), boxes[:2]
    pdftoppm = shutil.which("pdftoppm")
    if pdftoppm:
        stem = tmp / f"{path.stem}-page"
        subprocess.run(
            [pdftoppm, "-png", "-r", "40", "-f", "1", "-l", "1", str(path), str(stem)], check=True, timeout=60
        )
        png = next(tmp.glob(f"{path.stem}-page*.png"))
        import matplotlib.image as mpimg

        img = mpimg.imread(png)
        assert img.shape[0] > img.shape[1] > 100  # portrait
        # not blank (the summary page is mostly white paper: its ink shows in the spread)
        assert float(np.std(img[..., :3])) > 0.02 and float(np.mean(img[..., :3])) < 0.999
    return len(boxes)


@pytest.mark.skipif(
    chromium() is None,
    reason="headless Chromium is not installed here (.ci/run installs Debian's chromium with apt-get when it can)",
)
@pytest.mark.slow
def test_report_renders_in_headless_chromium(run, tmp_path):
    """The report in a real browser: no console error or uncaught exception while it loads, every
    image decoded, a sane page width and height, the flux shown; and a screenshot that is a real,
    non-blank image of the window's size."""
    tmp, db, run_id, run_flux_lm = run
    out = tmp / "report-chromium"
    runner.invoke(app, ["report", run_id, "--out", str(out), "--db", str(db)])
    page = out / f"report-{run_id}.html"
    catch = (
        "<script>window.__errors=[];addEventListener('error',e=>__errors.push(String(e.message||e.type)),true);"
        "const __ce=console.error;console.error=(...a)=>{__errors.push(a.join(' '));__ce(...a)};</script>"
    )
    probe = (
        "<script>window.onload=()=>{const im=[...document.images];document.title=JSON.stringify({"
        "images:im.length,decoded:im.filter(i=>i.complete&&i.naturalWidth>0).length,errors:__errors,"
        "width:document.documentElement.scrollWidth,height:document.documentElement.scrollHeight,"
        "flux:document.getElementById('flux').textContent})}</script>"
    )
    text = page.read_text()
    wrapper = tmp_path / "probe.html"
    wrapper.write_text(text.replace("<head>", "<head>" + catch, 1).replace("</body>", probe + "</body>"))
    base = headless(tmp_path / "profile", 5000, "1200,1600")
    r = subprocess.run([*base, "--dump-dom", wrapper.as_uri()], capture_output=True, text=True, timeout=120)
    import html as html_lib
    import re

    m = re.search(r"<title>(\{.*?\})</title>", r.stdout, re.S)
    assert m, r.stdout[:500]
    got = json.loads(html_lib.unescape(m.group(1)))
    assert got["errors"] == [], got["errors"]
    # the summary page's polar diagram, then polar, cartesian, isocandela, isolux, cone, fit, corner
    assert got["images"] == got["decoded"] == 8, got
    assert 600 <= got["width"] <= 2000 and got["height"] > 1600, got
    assert got["flux"].startswith(f"Φ = {run_flux_lm:.1f} lm")
    shot = tmp_path / "shot.png"
    subprocess.run([*base, f"--screenshot={shot}", page.as_uri()], capture_output=True, timeout=120)
    import matplotlib.image as mpimg

    img = mpimg.imread(shot)
    assert img.shape[:2] == (1600, 1200)
    assert float(np.std(img[..., :3])) > 0.02  # a rendered page, not a blank window


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["export", "r-nope", "--format", "ies", "--out", "X.ies"], "no run 'r-nope'"),
        (["export", "RUN", "--format", "pdf", "--out", "X.pdf"], "unsupported format 'pdf'"),
        (["export", "RUN", "--format", "ies", "--out", "X.txt"], "needs the extension .ies"),
        (["plot", "RUN", "--kind", "polar", "--out", "X.jpg"], "unsupported image type '.jpg'"),
        (["plot", "RUN", "--kind", "radar", "--out", "X.png"], "--kind must be one of"),
        (["report", "r-nope", "--out", "DIR"], "no run 'r-nope'"),
    ],
)
def test_bad_input_exits_2_and_leaves_no_file(run, tmp_path, args, message):
    tmp, db, run_id, _ = run
    args = [
        a.replace("RUN", run_id).replace("X.", str(tmp_path / "x.")).replace("DIR", str(tmp_path / "d")) for a in args
    ]
    r = runner.invoke(app, [*args, "--db", str(db)])
    assert r.exit_code == 2, r.output
    assert message in r.stderr
    assert not any(p.name.startswith("x.") for p in tmp_path.iterdir())
    assert not (tmp_path / "d").exists() or not any((tmp_path / "d").iterdir())


def test_empty_run_is_refused(tmp_path):
    from goniorig.config import RigConfig
    from goniorig.scanning.plan import build
    from goniorig.scanning.runner import new_run
    from goniorig.store import Store

    db = tmp_path / "runs.sqlite"
    with Store(db) as st:
        run_id = new_run(st, RigConfig(), {"file": None, "overrides": {}, "sim": True}, build(RigConfig()))
    for args in (
        ["export", run_id, "--format", "ies", "--out", str(tmp_path / "e.ies")],
        ["report", run_id, "--out", str(tmp_path / "rep")],
        ["plot", run_id, "--kind", "polar", "--out", str(tmp_path / "e.png")],
    ):
        r = runner.invoke(app, [*args, "--db", str(db)])
        assert r.exit_code == 2, r.output
        assert "no measured points" in r.stderr
    assert not Path(tmp_path / "e.ies").exists() and not Path(tmp_path / "e.png").exists()
