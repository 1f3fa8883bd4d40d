"""The report as a paginated PDF (A4 or Letter), drawn with matplotlib's PDF backend.

The report is one document (:mod:`goniorig.outputs.document`, built by :mod:`goniorig.outputs.report`); this module
lays its blocks out page by page: headings and wrapped paragraphs, tables in a fixed-width face
(split across pages with their header repeated), figures scaled to the text width, and a footer with
the run and "page k of n" on every page. It reads the blocks themselves, not the HTML made of them;
nothing is fetched or rendered by a browser.
"""

from __future__ import annotations

import io
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

from goniorig.files import write_atomic
from goniorig.outputs.document import Document, Figure, Heading, Notices, Para, Summary, Table, cell_text, plain

#: paper sizes (inches)
PAPERS = {"a4": (8.27, 11.69), "letter": (8.5, 11.0)}
MARGIN_IN = 0.7
#: line heights (inches) by kind
LINE = {"h1": 0.34, "h2": 0.28, "h3": 0.22, "p": 0.17, "table": 0.145}
SIZE = {"h1": 15, "h2": 12, "h3": 10, "p": 8.5, "table": 7.0}


@dataclass
class Line:
    """One laid-out block of the plain PDF: a heading, paragraph, table or image."""

    kind: str  # h1, h2, h3, p, table, img
    text: str = ""
    rows: list[list[str]] = field(default_factory=list)
    header: bool = False  # the table's first row is its header
    png: bytes = b""
    caption: str = ""


def lines_of(blocks) -> list[Line]:
    """The document's blocks (:mod:`goniorig.outputs.document`, the summary page's included) as the kinds
    this layout draws: a list of warnings or notes becomes one paragraph an item."""
    out: list[Line] = []
    for b in blocks:
        if isinstance(b, Summary):
            out += lines_of(b.blocks)
        elif isinstance(b, Heading):
            out.append(Line(f"h{min(max(b.level, 1), 3)}", text=b.text))
        elif isinstance(b, Para):
            out.append(Line("p", text=" ".join(plain(b.parts).split())))
        elif isinstance(b, Table):
            rows = [[cell_text(v) for v in r] for r in b.rows]
            out.append(Line("table", rows=([list(b.head)] if b.head else []) + rows, header=bool(b.head)))
        elif isinstance(b, Figure):
            out.append(Line("img", png=b.png, caption=b.caption))
        elif isinstance(b, Notices):
            out += [Line("p", text=f"• {n.code}: {n.message}") for n in b.items]
    return out


def _table_lines(rows: list[list[str]], width_chars: int, header: bool) -> list[str]:
    """A table as fixed-width lines: columns as wide as their widest cell, the widest shortened so
    that the line fits, numbers aligned right; a rule under the header row if it has one."""
    n = max(len(r) for r in rows)
    cells = [[(r[k] if k < len(r) else "") for k in range(n)] for r in rows]
    widths = [max(len(r[k]) for r in cells) for k in range(n)]
    while sum(widths) + 3 * (n - 1) > width_chars and max(widths) > 8:
        widths[widths.index(max(widths))] -= 1

    def fit(s: str, w: int) -> str:
        return s if len(s) <= w else s[: max(w - 1, 0)] + "…"

    body = cells[1:] if header else cells
    numeric = [all(_is_number(r[k]) or not r[k] for r in body) for k in range(n)]  # right-aligned

    def line(r: list[str]) -> str:
        parts = [
            fit(c, w).rjust(w) if num else fit(c, w).ljust(w) for c, w, num in zip(r, widths, numeric, strict=True)
        ]
        return " | ".join(parts).rstrip()

    lines = [line(r) for r in cells]
    if header and len(lines) > 1:
        return [lines[0], "-" * min(width_chars, max(len(x) for x in lines)), *lines[1:]]
    return lines


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def write_pdf(doc: Document, out: str | Path, paper: str = "a4", footer: str = "") -> int:  # noqa: C901 (the plain PDF's layout: one branch per kind of block of the report)
    """Write the report ``doc`` as a PDF on ``paper`` ("a4" or "letter"); returns the page count."""
    import matplotlib  # deferred: would load matplotlib

    matplotlib.use("Agg")
    import matplotlib.image as mpimg  # deferred: would load matplotlib

    if paper not in PAPERS:
        raise ValueError(f"paper must be one of {', '.join(PAPERS)}, got {paper!r}")
    w_in, h_in = PAPERS[paper]
    text_w = w_in - 2 * MARGIN_IN
    # lay out first (pages of placed items), then draw: the footer needs the page count
    pages: list[list[tuple]] = [[]]
    y = h_in - MARGIN_IN

    def room(h: float) -> None:
        nonlocal y
        if y - h < MARGIN_IN + 0.3 and pages[-1]:
            pages.append([])
            y = h_in - MARGIN_IN

    for b in lines_of(doc.blocks):
        if b.kind in ("h1", "h2", "h3", "p"):
            chars = int(text_w * 72 / (SIZE[b.kind] * 0.55))
            lines = textwrap.wrap(b.text, chars) or [""]
            gap = 0.12 if b.kind != "p" else 0.04
            room(LINE[b.kind] * min(len(lines), 3) + gap + (0.6 if b.kind == "h2" else 0.0))
            y -= gap
            for line in lines:
                room(LINE[b.kind])
                pages[-1].append(("text", b.kind, line, y))
                y -= LINE[b.kind]
        elif b.kind == "table" and b.rows:
            chars = int(text_w * 72 / (SIZE["table"] * 0.6))
            lines = _table_lines(b.rows, chars, b.header)
            head = lines[:2] if b.header and len(lines) > 2 else []
            y -= 0.05
            for k, line in enumerate(lines):
                if y - LINE["table"] < MARGIN_IN + 0.3:
                    room(1e9)
                    for h in head if k >= 2 else []:
                        pages[-1].append(("text", "table", h, y))
                        y -= LINE["table"]
                pages[-1].append(("text", "table", line, y))
                y -= LINE["table"]
            y -= 0.08
        elif b.kind == "img":
            img = mpimg.imread(io.BytesIO(b.png), format="png")
            ih, iw = img.shape[:2]
            w = text_w * 0.9
            h = min(w * ih / iw, h_in - 2 * MARGIN_IN - 0.8)
            w = h * iw / ih
            room(h + 0.35)
            pages[-1].append(("img", img, (w_in - w) / 2, y - h, w, h))
            y -= h + 0.05
            if b.caption:
                pages[-1].append(("text", "p", b.caption, y - 0.08))
                y -= 0.3
    pages = [p for p in pages if p] or [[]]

    def write(f) -> None:
        _pages(f, pages, footer, w_in, h_in)

    # written whole to a new temporary file beside it (never a fixed name a link could be planted
    # at), then put in place: no half-written report
    write_atomic(Path(out), write)
    return len(pages)


def _pages(f, pages, footer: str, w_in: float, h_in: float) -> None:
    """Draw the laid-out pages into the PDF file object ``f`` (text drawn as it is: no mathtext)."""
    import matplotlib.pyplot as plt  # (deferred: matplotlib is heavy, and write_pdf set the Agg backend)
    from matplotlib.backends.backend_pdf import PdfPages  # deferred: would load matplotlib

    with PdfPages(f, metadata={"Title": footer or "goniorig report", "Creator": "goniorig"}) as pdf:
        for k, items in enumerate(pages, start=1):
            fig = plt.figure(figsize=(w_in, h_in))
            for item in items:
                if item[0] == "text":
                    _, kind, line, yy = item
                    fig.text(
                        MARGIN_IN / w_in,
                        yy / h_in,
                        line,
                        fontsize=SIZE[kind],
                        family="monospace" if kind == "table" else "sans-serif",
                        weight="bold" if kind in ("h1", "h2", "h3") else "normal",
                        va="top",
                        parse_math=False,
                    )
                else:
                    _, img, x, yy, w, h = item
                    ax = fig.add_axes((x / w_in, yy / h_in, w / w_in, h / h_in))
                    ax.imshow(img)
                    ax.set_axis_off()
            fig.text(
                MARGIN_IN / w_in,
                0.4 / h_in,
                footer,
                fontsize=7,
                color="#555",
                va="bottom",
                family="sans-serif",
                parse_math=False,
            )
            fig.text(
                1 - MARGIN_IN / w_in,
                0.4 / h_in,
                f"page {k} of {len(pages)}",
                fontsize=7,
                color="#555",
                ha="right",
                va="bottom",
            )
            pdf.savefig(fig)
            plt.close(fig)
