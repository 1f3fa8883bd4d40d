"""The report as a document: one list of blocks (headings, paragraphs, tables, figures, notices, the
summary page), built once from the data a run's analysis hands over and rendered to HTML here and to
a PDF by :mod:`goniorig.outputs.report_pdf` (or by a browser from the HTML). Neither renderer reads the
other's output: the PDF is laid out from these blocks, not from the HTML.

A paragraph is a sequence of inline parts: plain strings, and :class:`Text` for what the HTML marks
(bold, a warning's colour, a subscript, an id a reader can find it by). A table's cells are strings
or numbers; numbers are printed to 4 significant figures and aligned right.
"""

from __future__ import annotations

import base64
import html
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Text:
    """An inline run of text with its marks."""

    text: str
    bold: bool = False
    warn: bool = False
    sub: bool = False
    id: str | None = None


Inline = str | Text


@dataclass(frozen=True)
class Heading:
    level: int  # 1, 2 or 3
    text: str
    warn: bool = False
    id: str | None = None


@dataclass(frozen=True)
class Para:
    parts: tuple[Inline, ...]
    small: bool = False


@dataclass(frozen=True)
class Table:
    rows: tuple[tuple, ...]
    head: tuple[str, ...] | None = None  # repeated on each page a printed table runs over


@dataclass(frozen=True)
class Figure:
    png: bytes
    caption: str


@dataclass(frozen=True)
class Notice:
    """One item of a list of warnings or notes: its code and its message."""

    code: str
    message: str
    warn: bool = False


@dataclass(frozen=True)
class Notices:
    items: tuple[Notice, ...]
    id: str


@dataclass(frozen=True)
class Summary:
    """The first page (printed on its own): the luminaire, its key figures, the polar diagram."""

    blocks: tuple[Block, ...]


Block = Heading | Para | Table | Figure | Notices | Summary


@dataclass
class Document:
    title: str
    blocks: list[Block] = field(default_factory=list)
    css: str = ""

    def add(self, *blocks: Block) -> None:
        self.blocks.extend(blocks)


def para(*parts: Inline, small: bool = False) -> Para:
    return Para(tuple(parts), small)


def table(rows, head=None) -> Table:
    return Table(tuple(tuple(r) for r in rows), tuple(head) if head else None)


def figure(png: bytes, caption: str) -> Figure:
    return Figure(bytes(png), caption)


def plain(parts: tuple[Inline, ...]) -> str:
    """A paragraph's text without its marks (the PDF's lines)."""
    return "".join(p if isinstance(p, str) else p.text for p in parts)


def cell_text(v) -> str:
    """A table cell as printed: floats to 4 significant figures, everything else as it is."""
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


# ---------------------------------------------------------------------------------------- HTML


def _inline(p: Inline) -> str:
    if isinstance(p, str):
        return html.escape(p)
    out = html.escape(p.text)
    if p.sub:
        out = f"<sub>{out}</sub>"
    if p.bold:
        ident = f" id='{html.escape(p.id)}'" if p.id else ""
        out = f"<b{ident}>{out}</b>"
        if p.warn:
            out = f"<span class='warn'>{out}</span>"
    elif p.warn or p.id:
        cls = " class='warn'" if p.warn else ""
        ident = f" id='{html.escape(p.id)}'" if p.id else ""
        out = f"<span{cls}{ident}>{out}</span>"
    return out


NUMBER = " class='n'"  # a number's cell: right-aligned, tabular figures


def _table_html(t: Table) -> str:
    out = ["<table>"]
    if t.head:  # in <thead>: a printed table that runs over a page repeats it
        out.append("<thead><tr>" + "".join(f"<th>{html.escape(str(h))}</th>" for h in t.head) + "</tr></thead>")
    out.append("<tbody>")
    for r in t.rows:
        cells = [f"<td{NUMBER if is_number(v) else ''}>{html.escape(cell_text(v))}</td>" for v in r]
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</tbody></table>")
    return "\n".join(out)


def _block_html(b: Block) -> str:
    if isinstance(b, Heading):
        attrs = (" class='warn'" if b.warn else "") + (f" id='{html.escape(b.id)}'" if b.id else "")
        return f"<h{b.level}{attrs}>{html.escape(b.text)}</h{b.level}>"
    if isinstance(b, Para):
        cls = " class='small'" if b.small else ""
        return f"<p{cls}>{''.join(map(_inline, b.parts))}</p>"
    if isinstance(b, Table):
        return _table_html(b)
    if isinstance(b, Figure):
        data = base64.b64encode(b.png).decode("ascii")
        cap = html.escape(b.caption)
        return f"<figure><img alt='{cap}' src='data:image/png;base64,{data}'><figcaption>{cap}</figcaption></figure>"
    if isinstance(b, Notices):
        warn = " class='warn'"
        items = "".join(
            f"<li{warn if n.warn else ''} data-code='{html.escape(n.code)}'>"
            f"<b>{html.escape(n.code)}</b>: {html.escape(n.message)}</li>"
            for n in b.items
        )
        return f"<ul id='{html.escape(b.id)}'>{items}</ul>"
    if isinstance(b, Summary):
        return "<section class='summary' id='summary'>" + "".join(map(_block_html, b.blocks)) + "</section>"
    raise TypeError(f"not a block: {b!r}")


def blocks_html(blocks) -> str:
    """Blocks as HTML, one after another (a part of a page)."""
    return "\n".join(map(_block_html, blocks))


def to_html(doc: Document) -> str:
    """The document as one self-contained HTML page (its figures inlined as base64 PNG)."""
    head = (
        f"<!doctype html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(doc.title)}</title>"
        f"<style>{doc.css}</style></head><body>"
    )
    return "\n".join([head, *map(_block_html, doc.blocks), "</body></html>"])
