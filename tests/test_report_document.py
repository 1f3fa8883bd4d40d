"""The report as a document a lab sends (issue 27): a summary page (the luminaire, its key figures
with U and k, the polar diagram), the intensity table, the luminance table, a cone diagram, the
event log reduced to what a customer needs, typeset by headless Chromium with print CSS."""

from __future__ import annotations

import math
import shutil
import subprocess

import numpy as np
import pytest
from analytic import spot
from typer.testing import CliRunner

from goniorig.cli import app
from goniorig.config import LuminaireConfig
from goniorig.outputs import report_tables as tables
from goniorig.outputs.document import blocks_html
from goniorig.photometry.distribution import Symmetry
from goniorig.photometry.quantities import intensity_at

runner = CliRunner()


def test_the_projected_area_is_the_bottom_and_the_side_seen_from_the_direction():
    disk = LuminaireConfig(luminous_diameter_m=0.2, luminous_height_m=0.05)
    assert tables.projected_area_m2(disk, 0.0, 0.0) == pytest.approx(math.pi * 0.01)
    assert tables.projected_area_m2(disk, 30.0, 90.0) == pytest.approx(0.05 * 0.2)
    box = LuminaireConfig(luminous_length_m=0.6, luminous_width_m=0.2, luminous_height_m=0.1)
    g = math.radians(65.0)
    # C0 along the length: seen from C0 the side is the width's face, from C90 the length's
    assert tables.projected_area_m2(box, 0.0, 65.0) == pytest.approx(0.12 * math.cos(g) + 0.1 * 0.2 * math.sin(g))
    assert tables.projected_area_m2(box, 90.0, 65.0) == pytest.approx(0.12 * math.cos(g) + 0.1 * 0.6 * math.sin(g))
    assert tables.projected_area_m2(LuminaireConfig(), 0.0, 65.0) is None


def test_the_intensity_and_luminance_tables_hold_the_distributions_values():
    dist = spot(4, Symmetry.NONE, a=0.3)
    text = blocks_html(tables.intensity_table(dist))
    assert text.count("<th>C") == len(tables.INTENSITY_PLANES) and "<thead>" in text
    want = round(float(intensity_at(dist, 45.0, 30.0)), 1)
    assert f"<td class='n'>{want:.4g}</td>" in text
    box = LuminaireConfig(luminous_length_m=0.6, luminous_width_m=0.2)
    lum = blocks_html(tables.luminance_table(dist, box))
    expect = round(float(intensity_at(dist, 90.0, 65.0)) / (0.12 * math.cos(math.radians(65.0))))
    assert f"<td class='n'>{expect}</td>" in lum
    assert "no luminous dimensions" in blocks_html(tables.luminance_table(dist, LuminaireConfig()))


def test_the_customer_event_log_keeps_what_a_report_needs_and_counts_the_rest():
    events = [
        {"t": 1.0, "kind": "stabilisation", "message": "stable"},
        {"t": 2.0, "kind": "retry", "message": "bus retry 1"},
        {"t": 3.0, "kind": "retry", "message": "bus retry 2"},
        {"t": 4.0, "kind": "fault", "message": "meter timeout, recovered"},
        {"t": 9.0, "kind": "end", "message": "complete"},
    ]
    text = blocks_html(tables.customer_events(events))
    assert "stable" in text and "complete" in text and "bus retry" not in text
    assert "Also 1 fault, 2 retry events (every event: rig show RUN --json)." in text


def _pdftotext():
    return shutil.which("pdftotext")


@pytest.mark.slow
@pytest.mark.skipif(
    shutil.which("chromium") is None or _pdftotext() is None,
    reason="needs Chromium and poppler-utils (.ci/run installs both with apt-get when it can)",
)
def test_the_pdf_is_a_document_typeset_by_chromium(sim_run, tmp_path):
    _, db, run_id, flux_lm = sim_run
    out = tmp_path / "report"
    r = runner.invoke(app, ["report", run_id, "-o", str(out), "--pdf", "--db", str(db)])
    assert r.exit_code == 0, r.output
    assert "pdf_plain" not in r.stderr  # Chromium laid it out
    html = (out / f"report-{run_id}.html").read_text()
    pdf = out / f"report-{run_id}.pdf"
    data = pdf.read_bytes()
    assert b"Chromium" in data[:4000] or b"Skia" in data  # the producer
    pages = subprocess.run([_pdftotext(), "-layout", str(pdf), "-"], capture_output=True, text=True, timeout=60)
    text = pages.stdout
    first = text.split("\f")[0]
    assert "ACME Lighting DL-100" in first and f"{flux_lm:.1f} lm" in first
    assert "expanded uncertainty" in first and "(k = 2" in first and "page 1 of" in first
    for heading in ("Intensity table", "Luminance table", "Event log", "Luminous flux"):
        assert heading in text, heading
    assert "Cone diagram" in html and "<thead>" in html
    n = len(text.split("\f")) - 1
    assert n >= 5 and f"page {n} of {n}" in text
    # two diagrams to a page (print CSS): each of these pairs of captions shares a page
    page_of = lambda caption: next(i for i, p in enumerate(text.split("\f")) if caption in p)  # noqa: E731
    assert page_of("Intensity against γ in both plane pairs") == page_of("Isocandela contours")
    assert page_of("Isolux on the floor") == page_of("Cone diagram: the illuminance")
    # every page rendered by poppler is a real page, not blank
    subprocess.run(["pdftoppm", "-png", "-r", "30", str(pdf), str(tmp_path / "pg")], check=True, timeout=120)
    import matplotlib.image as mpimg

    shots = sorted(tmp_path.glob("pg*.png"))
    assert len(shots) == n
    for shot in shots:
        img = mpimg.imread(shot)
        assert img.shape[0] > img.shape[1] and float(np.std(img[..., :3])) > 0.01


@pytest.mark.skipif(_pdftotext() is None, reason="needs poppler-utils (.ci/run installs it with apt-get when it can)")
def test_the_html_and_the_plain_pdf_are_rendered_from_the_same_blocks(tmp_path):
    """Issue 26: the report is one list of blocks; the HTML is rendered from it, and so is the plain
    (matplotlib) PDF, which no longer parses the HTML back. Every kind of block, marks included,
    reaches both: the HTML with its marks and ids, the PDF as its text."""
    import io

    from matplotlib.figure import Figure as MplFigure

    from goniorig.outputs.document import (
        Document,
        Heading,
        Notice,
        Notices,
        Summary,
        Text,
        figure,
        para,
        table,
        to_html,
    )
    from goniorig.outputs.report_pdf import write_pdf

    buf = io.BytesIO()
    fig = MplFigure(figsize=(2, 1.5))
    fig.add_subplot().plot([0, 1], [1, 0])
    fig.savefig(buf, format="png")
    doc = Document(
        "a report",
        [
            Summary((Heading(1, "Lamp <A&B>"), para("first page", small=True), table([("flux", "10 lm")], ["q", "v"]))),
            Heading(2, "Warnings", warn=True),
            Notices((Notice("odd_thing", "a warning's words", warn=True),), "warnings"),
            para(
                Text("Φ = 10.0 lm", bold=True, id="flux"),
                ", ν",
                Text("eff", sub=True),
                " = ∞; ",
                Text("late", warn=True),
            ),
            table([("C0", 1.23456, 7), ("C90", "—", 0.5)], ["plane", "cd", "n"]),
            figure(buf.getvalue(), "a small figure"),
        ],
    )
    page = to_html(doc)
    assert "<section class='summary' id='summary'><h1>Lamp &lt;A&amp;B&gt;</h1><p class='small'>first page</p>" in page
    assert "<h2 class='warn'>Warnings</h2><ul id='warnings'>" in "".join(page.split("\n"))
    assert "<li class='warn' data-code='odd_thing'><b>odd_thing</b>: a warning&#x27;s words</li>" in page
    assert "<b id='flux'>Φ = 10.0 lm</b>, ν<sub>eff</sub> = ∞; <span class='warn'>late</span>" in page
    assert "<td class='n'>1.235</td>" in page and "<td>—</td>" in page and "<thead><tr><th>plane</th>" in page
    assert page.count("data:image/png;base64,") == 1 and "<figcaption>a small figure</figcaption>" in page
    pdf = tmp_path / "plain.pdf"
    assert write_pdf(doc, pdf, "a4", "footer words") >= 1
    text = subprocess.run([_pdftotext(), "-layout", str(pdf), "-"], capture_output=True, text=True, timeout=60).stdout
    for words in (
        "Lamp <A&B>",
        "first page",
        "Warnings",
        "odd_thing: a warning's words",
        "Φ = 10.0 lm, νeff = ∞; late",
    ):
        assert words in text, words
    assert "1.235" in text and "a small figure" in text and "footer words" in text and "page 1 of" in text
