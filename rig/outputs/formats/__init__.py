"""Photometric file formats: IES LM-63 and EULUMDAT, read into and written from one Distribution.

Each format is one entry of a registry: :data:`READERS` by file suffix, :data:`WRITERS` by export
name (with its suffix). A new format is a module with a reader and a writer, and one line in each.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from goniorig.errors import ParseError
from goniorig.outputs.formats.ies import filegen_for, ies_text, read_ies, write_ies
from goniorig.outputs.formats.ldt import ldt_text, read_ldt, write_ldt
from goniorig.photometry.distribution import Distribution

__all__ = [
    "READERS",
    "WRITERS",
    "Writer",
    "read_distribution",
    "read_ies",
    "read_ldt",
    "write_ies",
    "write_ldt",
    "ies_text",
    "ldt_text",
]

#: file suffix → reader of that format
READERS: dict[str, Callable[[str | Path], Distribution]] = {".ies": read_ies, ".ldt": read_ldt, ".eul": read_ldt}


@dataclass(frozen=True)
class Writer:
    """An export format: its file suffix, and ``text(dist, interpolated, simulated)`` giving the
    file's text (``interpolated``: resampled or symmetrised, not the measured grid itself;
    ``simulated``: from the simulated rig, not a measurement), and its encoding."""

    suffix: str
    text: Callable[[Distribution, bool, bool], str]
    encoding: str = "ascii"


def _ies(version: str):
    return lambda dist, interpolated, simulated=False: ies_text(
        dist, version, filegen=filegen_for(interpolated, simulated)
    )


#: export name → writer
WRITERS: dict[str, Writer] = {
    "ies": Writer(".ies", _ies("2019")),
    "ies2002": Writer(".ies", _ies("2002")),
    "ldt": Writer(".ldt", lambda dist, interpolated, simulated=False: ldt_text(dist)),
}


def read_distribution(path: str | Path) -> Distribution:
    """Read a photometric file, the reader chosen by its suffix (:data:`READERS`)."""
    suffix = Path(path).suffix.lower()
    reader = READERS.get(suffix)
    if reader is None:
        known = ", ".join(sorted(set(READERS)))
        raise ParseError(str(path), None, f"unknown file type '{suffix or '(none)'}'; expected {known}")
    return reader(path)
