"""The report's PDF: the HTML report printed by headless Chromium (print CSS: a summary page, tables
that repeat their header and never split a row, "page k of n" in the margin), or, where no
Chromium is installed, laid out by matplotlib from the report's blocks (:mod:`goniorig.outputs.report_pdf`,
plain tables) with a warning.

Why Chromium: the PDF is then the very document the HTML is (one source, one layout engine that
labs already have), its tables are typeset by a browser, and the tests already drive it (the
browser test of the report). WeasyPrint would add a large dependency with system libraries of its
own (Pango) for the same result.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from goniorig.errors import DataError
from goniorig.files import write_atomic
from goniorig.outputs.document import Document, to_html

#: the browsers tried, in order
BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
#: CSS paper sizes
PAPER = {"a4": "A4", "letter": "letter"}


def chromium() -> str | None:
    """The path of a headless-capable Chromium, or None."""
    for name in BROWSERS:
        if found := shutil.which(name):
            return found
    return None


def _page_css(paper: str, footer: str) -> str:
    footer = footer.replace("\\", "").replace('"', "'")
    return (
        f"<style>@page {{ size: {PAPER[paper]}; margin: 16mm 14mm 18mm 14mm;"
        f' @bottom-left {{ content: "{footer}"; font: 8pt system-ui, sans-serif; color: #666 }}'
        ' @bottom-right { content: "page " counter(page) " of " counter(pages);'
        " font: 8pt system-ui, sans-serif; color: #666 } }</style>"
    )


def print_pdf(doc: Document, pdf_path: str | Path, paper: str = "a4", footer: str = "") -> str:
    """Write the report ``doc`` as a PDF at ``pdf_path`` for ``paper`` ("a4", "letter"): its HTML
    printed by Chromium, or its blocks laid out by matplotlib where none is installed. Returns the
    engine ("chromium" or "matplotlib")."""

    exe = chromium()
    if exe is None:
        from goniorig.outputs.report_pdf import write_pdf  # deferred: would load matplotlib

        write_pdf(doc, pdf_path, paper, footer)
        return "matplotlib"
    html_text = to_html(doc)
    with tempfile.TemporaryDirectory() as tmp:
        page = Path(tmp) / "report.html"
        page.write_text(html_text.replace("</head>", _page_css(paper, footer) + "</head>", 1), encoding="utf-8")
        out = Path(tmp) / "report.pdf"
        cmd = [
            exe,
            "--headless",
            "--disable-gpu",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-first-run",
            f"--user-data-dir={Path(tmp) / 'profile'}",
            "--no-pdf-header-footer",
            f"--print-to-pdf={out}",
            page.as_uri(),
        ]
        if hasattr(os, "geteuid") and os.geteuid() == 0:  # Chromium refuses to run as root with its sandbox
            cmd.insert(2, "--no-sandbox")
        try:
            r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        except subprocess.TimeoutExpired:
            raise DataError(f"{exe} did not print the report within 300 s") from None
        if r.returncode != 0 or not out.exists() or out.stat().st_size == 0:
            last = (r.stderr.strip().splitlines() or ["no message"])[-1]
            raise DataError(f"{exe} could not print the report (exit {r.returncode}): {last[:200]}")
        write_atomic(pdf_path, out.read_bytes())
    return "chromium"
