"""Text from a file or a run reaches the diagrams and the PDF as it is (issue 29): a ``$`` in a file
name, a keyword or a ``[luminaire]`` field is not matplotlib mathtext (which raised, and left a
``.pdf.part`` behind); the PDF is written to a new temporary file and never follows a link planted
at a fixed name."""

from __future__ import annotations

import os

import pytest
from typer.testing import CliRunner

from goniorig.cli import app
from goniorig.outputs.document import Document, Heading, para
from goniorig.outputs.report_pdf import write_pdf

IES = """IES:LM-63-2019
[TEST] dollars
[TESTLAB] goniorig
[ISSUEDATE] 2026-12-17
[MANUFAC] ACME $\\frac{1
[LUMINAIRE] $x^{$
TILT=NONE
1 -1 1 4 1 1 2 0 0 0
1 1 10
0 30 60 90
0
1000 800 400 0
"""


@pytest.mark.parametrize("kind", ["polar", "cartesian", "isocandela", "isolux"])
def test_a_dollar_in_a_file_name_and_its_keywords_is_drawn_as_text(tmp_path, kind):
    src = tmp_path / "a$b$.ies"
    src.write_text(IES)
    out = tmp_path / f"{kind}.png"
    r = CliRunner().invoke(app, ["plot", str(src), "--kind", kind, "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert out.stat().st_size > 1000


def test_the_pdf_takes_dollars_as_text_and_follows_no_planted_link(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    out = tmp_path / "report.pdf"
    (tmp_path / "report.pdf.part").symlink_to(victim)  # the fixed name the writer once used
    doc = Document(
        "report", [Heading(1, "Report $x^{$"), para("manufacturer $\\frac{1 and 5 $ a unit"), Heading(2, "$$")]
    )
    pages = write_pdf(doc, out, footer="run $r$")
    assert pages >= 1 and out.read_bytes().startswith(b"%PDF")
    assert victim.read_text() == "keep"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.pdf", "report.pdf.part", "victim.txt"]
    old = os.umask(0o077)  # the user's umask decides the mode, as for any file they write
    try:
        write_pdf(doc, out)
    finally:
        os.umask(old)
    assert os.stat(out).st_mode & 0o777 == 0o600
