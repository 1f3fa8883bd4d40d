"""Where a key stands in a TOML text: the line that sets a dotted key path, for ``FILE:LINE`` messages.

Python's ``tomllib`` keeps no positions, so the text is scanned line by line: ``[table]`` headers
set the current table, ``key = value`` lines (bare, quoted or dotted keys) set ``table.key``. A key
path inside an inline table or an array is found at the line of the key that holds it; a key that is
not in the file (a default that another key made wrong) is found at the line of its nearest table.
"""

from __future__ import annotations

import re

_HEADER = re.compile(r"^\s*\[\s*([^\[\]]+?)\s*\]\s*(#.*)?$")
_ARRAY_HEADER = re.compile(r"^\s*\[\[\s*([^\[\]]+?)\s*\]\]\s*(#.*)?$")
_KEY = re.compile(r"""^\s*((?:[A-Za-z0-9_-]+|"[^"]*"|'[^']*')(?:\s*\.\s*(?:[A-Za-z0-9_-]+|"[^"]*"|'[^']*'))*)\s*=""")


def _parts(dotted: str) -> list[str]:
    """The parts of a TOML dotted key, quotes removed."""
    out, cur, quote = [], "", None
    for ch in dotted:
        if quote:
            if ch == quote:
                quote = None
            else:
                cur += ch
        elif ch in "\"'":
            quote = ch
        elif ch == ".":
            out.append(cur.strip())
            cur = ""
        else:
            cur += ch
    out.append(cur.strip())
    return out


def line_of(text: str, path: str) -> int | None:
    """The 1-based line that sets ``path`` (e.g. ``axes.azimuth.home_deg``), or the best line for it."""
    target = path.split(".")
    best: tuple[int, int] | None = None  # (how many parts matched, line)
    table: list[str] = []
    for n, raw in enumerate(text.splitlines(), start=1):
        line = raw.lstrip("\ufeff")
        m = _ARRAY_HEADER.match(line) or _HEADER.match(line)
        if m:
            table = _parts(m.group(1))
            full = table
        else:
            k = _KEY.match(line)
            if not k:
                continue
            full = table + _parts(k.group(1))
        depth = 0
        for a, b in zip(full, target, strict=False):
            if a != b:
                break
            depth += 1
        if depth == len(full) and (best is None or depth > best[0]):
            best = (depth, n)
            if depth == len(target):
                return n
    return best[1] if best else None
