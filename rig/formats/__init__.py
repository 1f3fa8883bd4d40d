"""Photometric file formats: IES LM-63 and EULUMDAT, read into and written from one Distribution."""

from __future__ import annotations

from pathlib import Path

from rig.distribution import Distribution
from rig.errors import ParseError
from rig.formats.ies import ies_text, read_ies, write_ies
from rig.formats.ldt import ldt_text, read_ldt, write_ldt

__all__ = ["read_distribution", "read_ies", "read_ldt", "write_ies", "write_ldt", "ies_text", "ldt_text"]


def read_distribution(path: str | Path) -> Distribution:
    """Read an .ies or .ldt file (chosen by extension)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".ies":
        return read_ies(path)
    if suffix in (".ldt", ".eul"):
        return read_ldt(path)
    raise ParseError(str(path), None, f"unknown file type '{suffix or '(none)'}'; expected .ies or .ldt")
