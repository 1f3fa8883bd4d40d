"""Photometric files from one format to another: IES LM-63 (2002, 2019) and EULUMDAT, Type C, B or A.

What labs and designers do every day, through the readers and writers the rest of the rig uses
(:mod:`rig.formats`), so a converted file is written exactly as an export would be:

- the same photometric system (C to C, or a Type B/A file written as B/A again): the values are
  carried over as read, on their own grid (no interpolation; the file generation type of a 2019
  source is kept);
- another system (Type B → C, C → B): resampled by the distribution's own interpolant
  (:func:`rig.systems.resample_to_c`, :func:`rig.formats.ies.resampled_ab`), and the file
  generation type says "interpolated".

The flux before (the source's, in its own angles, :func:`rig.photometry.stated_flux`) and after (the
written file read back by the same reader) is returned, so a conversion that loses light shows it.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from goniorig.errors import ParameterError, UsageError
from goniorig.files import check_destination, write_atomic

#: ``--to`` → (file suffix, writer family, IES version)
TARGETS = {"ies": (".ies", "ies", "2019"), "ies2002": (".ies", "ies", "2002"), "ldt": (".ldt", "ldt", None)}


def convert(source: str | Path, to: str, out: str | Path, system: str = "C", system_step_deg: float = 2.5) -> dict:
    """Write ``source`` (an .ies or .ldt file) as ``to`` (ies: LM-63-2019, ies2002, ldt) in the
    photometric ``system`` (C; B or A for IES only) at ``out``; returns what was done: the source's
    system and flux, the written file's flux read back, their relative change, and whether the
    values were resampled. UsageError (exit 2) for what cannot be asked, before anything is written."""
    from goniorig.design.figures import stated_flux  # deferred: would load colour, numpy, …
    from goniorig.outputs.exports import check_system_step  # deferred: would load colour, corner, …
    from goniorig.outputs.formats import read_distribution  # deferred: would load numpy, scipy
    from goniorig.outputs.formats.ies import (  # deferred: would load numpy, scipy
        FILEGEN_INTERPOLATED,
        FILEGEN_MEASURED,
        ies_text,
        ies_text_ab,
        resampled_ab,
    )
    from goniorig.outputs.formats.ldt import ldt_text  # deferred: would load numpy, scipy

    if to not in TARGETS:
        raise ParameterError("to", f": '{to}' is not a format; use one of {', '.join(TARGETS)}")
    if system not in ("C", "B", "A"):
        raise ParameterError("system", f": '{system}' is not a photometric system; use C, B or A")
    suffix, family, version = TARGETS[to]
    if system != "C" and family != "ies":
        raise ParameterError("system", f" {system}: only an IES file (ies or ies2002) carries Type {system} photometry")
    if system != "C":
        check_system_step(system_step_deg)
    src, dst = Path(source), Path(out)
    if dst.suffix.lower() != suffix:
        raise UsageError(f"{dst}: a {to} file needs the extension {suffix}")
    if dst.exists() and src.exists() and dst.resolve() == src.resolve():
        raise UsageError(f"{dst}: is the source file; write the conversion to another file")
    check_destination(dst)
    dist = read_distribution(src)
    before, _, src_system = stated_flux(dist)
    native = dist.extra.get("native") if isinstance(dist.extra, dict) else None
    resampled = system != src_system
    if family == "ldt":
        text = ldt_text(dist)
    elif system == "C":
        # a Type B/A source was read onto a C-γ grid by its interpolant: say so in the file
        text = ies_text(_without_native(dist), version, FILEGEN_INTERPOLATED if resampled else None)
    else:
        import numpy as np  # deferred: would load numpy

        if not resampled and native is not None:
            grid = tuple(np.asarray(native[k], dtype=float) for k in ("horizontal", "vertical", "cd"))
            ex = dist.extra
            kept = float(ex["filegen"]) if ex.get("version") == "2019" and "filegen" in ex else FILEGEN_MEASURED
            text = ies_text_ab(_without_native(dist), system, version=version, filegen=kept, grid=grid)
        else:
            h, v, cd = resampled_ab(dist, system, system_step_deg)
            text = ies_text_ab(_without_native(dist), system, version=version, grid=(h, v, cd))
    write_atomic(dst, text.encode("ascii"))
    after, _, written_system = stated_flux(read_distribution(dst))
    return {
        "source": str(src),
        "source_system": src_system,
        "source_flux_lm": before,
        "file": str(dst),
        "format": to,
        "system": written_system,
        "flux_lm": after,
        "flux_change_rel": (after - before) / before if before else None,
        "resampled": resampled,
    }


def _without_native(dist):
    """The distribution without the native Type B/A grid it was read from (a written file states
    its own system; the keyword naming the source's would be stale)."""
    extra = {k: v for k, v in dist.extra.items() if k != "native"}
    keywords = {k: v for k, v in dist.keywords.items() if k != "_PHOTOMETRIC_SYSTEM"}
    return replace(dist, extra=extra, keywords=keywords)
