"""EULUMDAT (.ldt) photometric files: reader and writer.

Layout: EULUMDAT as the helios32 specification, AGi32, DIAL and OSPRay's Eulumdat.h give it. One value per
line; lamp sets are read set by set (six lines each, as pyldt and eulumdat-rs do). Intensities are
stored in cd/klm of the first lamp set's flux: I [cd] = value × conversion factor × Φ_lamps / 1000.
Absolute photometry is a lamp count of −1 with the luminaire flux in the lamp-flux field.

Stored planes by Isym (Mc planes in all): 0 → all; 1 → C0; 2 → C0…C180; 3 → C270…C360…C90
(indices wrap); 4 → C0…C90. The writer never uses Isym 3 (readers disagree on its order), writes
exactly one lamp set, Ityp 1 or 3, all Mc C angles, and CR LF line ends.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from goniorig.errors import ParseError
from goniorig.files import write_atomic
from goniorig.outputs.formats._text import (
    MAX_WATTS,
    MIN_WATTS,
    Token,
    angle_decimals,
    ascii_text,
    check_angles,
    check_intensities,
    check_value_count,
    decimals_for,
    fmt,
    integer,
    number,
    read_lines,
    tokens,
)
from goniorig.photometry.distribution import Distribution, Symmetry
from goniorig.photometry.quantities import flux

_HEADER_NUMBERS = {
    13: "length/diameter of luminaire (mm)",
    14: "width of luminaire (mm)",
    15: "height of luminaire (mm)",
    16: "length/diameter of luminous area (mm)",
    17: "width of luminous area (mm)",
    18: "height of luminous area C0 (mm)",
    19: "height of luminous area C90 (mm)",
    20: "height of luminous area C180 (mm)",
    21: "height of luminous area C270 (mm)",
    22: "downward flux fraction DFF (%)",
    23: "light output ratio LORL (%)",
    24: "conversion factor for luminous intensities",
    25: "tilt of luminaire during measurement (deg)",
}
_DECIMAL_COMMA = re.compile(r"^-?\d+,\d+$")


def _tok(t: Token) -> Token:
    return Token(t.text.replace(",", "."), t.line) if _DECIMAL_COMMA.match(t.text) else t


def read_ldt(path: str | Path) -> Distribution:  # noqa: C901 (the EULUMDAT fields read in their fixed order; each check names its line)
    """Read an EULUMDAT file into a :class:`Distribution` (absolute candela)."""
    path = str(path)
    lines = read_lines(path)
    while lines and not lines[-1].strip():
        lines.pop()

    def text(n: int) -> str:
        if n > len(lines):
            raise ParseError(path, len(lines), f"file ends early at line {len(lines)}: expected line {n}")
        return lines[n - 1].strip()

    def one_number(n: int, what: str) -> float:
        s = text(n)
        parts = s.split()
        if len(parts) != 1:
            raise ParseError(path, n, f"expected one number ({what}), got '{s[:40]}'")
        return number(path, _tok(Token(parts[0], n)), what)

    def one_int(n: int, what: str) -> int:
        s = text(n)
        parts = s.split()
        if len(parts) != 1:
            raise ParseError(path, n, f"expected one whole number ({what}), got '{s[:40]}'")
        return integer(path, _tok(Token(parts[0], n)), what)

    ityp = one_int(2, "type indicator Ityp")
    isym = one_int(3, "symmetry indicator Isym")
    mc = one_int(4, "number of C planes Mc")
    dc = one_number(5, "distance between C planes Dc")
    ng = one_int(6, "number of gamma angles Ng")
    dg = one_number(7, "distance between gamma angles Dg")
    if ityp not in (0, 1, 2, 3):
        raise ParseError(path, 2, f"Ityp must be 0–3, got {ityp}")
    if isym not in (0, 1, 2, 3, 4):
        raise ParseError(path, 3, f"Isym must be 0–4, got {isym}")
    if not 1 <= mc <= 3600:
        raise ParseError(path, 4, f"Mc must be 1–3600, got {mc}")
    if (isym in (3, 4) and mc % 4) or (isym == 2 and mc % 2):
        raise ParseError(path, 4, f"Mc = {mc} does not fit Isym {isym} (needs a multiple of {4 if isym > 2 else 2})")
    if not 2 <= ng <= 3600:
        raise ParseError(path, 6, f"Ng must be 2–3600, got {ng}")
    if dc < 0 or dg < 0:
        raise ParseError(path, 5 if dc < 0 else 7, "angle steps Dc and Dg must not be negative")
    fields = {n: one_number(n, what) for n, what in _HEADER_NUMBERS.items()}
    if not 0 < fields[24] <= 1e6:
        raise ParseError(path, 24, f"conversion factor must be positive and at most 1e6, got {fields[24]:g}")
    n_sets = one_int(26, "number of lamp sets")
    if not 1 <= n_sets <= 20:
        raise ParseError(path, 26, f"number of lamp sets must be 1–20, got {n_sets}")
    sets = []
    ln = 27
    for _ in range(n_sets):
        n_lamps = one_int(ln, "number of lamps")
        lamp_type = text(ln + 1)
        lamp_flux = one_number(ln + 2, "total lamp flux (lm)")
        cct = text(ln + 3)
        cri = text(ln + 4)
        watts = one_number(ln + 5, "wattage including ballast (W)")
        if n_lamps == 0:
            raise ParseError(path, ln, "number of lamps must not be 0 (use -1 for absolute photometry)")
        if not 0 < lamp_flux <= 1e8:
            raise ParseError(path, ln + 2, f"lamp flux must be positive and at most 1e8 lm, got {lamp_flux:g}")
        if not (watts == 0 or MIN_WATTS <= watts <= MAX_WATTS):
            raise ParseError(path, ln + 5, f"wattage must be 0 or {MIN_WATTS:g} to {MAX_WATTS:g} W, got {watts:g}")
        sets.append({"n_lamps": n_lamps, "type": lamp_type, "flux": lamp_flux, "cct": cct, "cri": cri, "watts": watts})
        ln += 6
    dr = [one_number(ln + k, "direct ratio") for k in range(10)]
    ln += 10
    toks = [_tok(t) for t in tokens(lines, ln)]
    n_stored = {0: mc, 1: 1, 2: mc // 2 + 1, 3: mc // 2 + 1, 4: mc // 4 + 1}[isym]
    check_value_count(path, 4, n_stored * ng, f"{n_stored} stored C planes × {ng} gamma angles")
    need = mc + ng + n_stored * ng
    if len(toks) < need:
        got_line = toks[-1].line if toks else len(lines)
        raise ParseError(
            path,
            got_line,
            f"file ends early: expected {mc} C angles, {ng} gamma angles and {n_stored}×{ng} intensities "
            f"({need} values), found {len(toks)}",
        )
    if len(toks) > need:
        raise ParseError(
            path,
            toks[need].line,
            f"{len(toks) - need} values after the last intensity: Mc, Ng or Isym do not match the data",
        )
    c_all = np.array([number(path, t, "C angle") for t in toks[:mc]])
    g = np.array([number(path, t, "gamma angle") for t in toks[mc : mc + ng]])
    check_angles(path, c_all, toks[:mc], "C", 360.0, top_included=False)
    check_angles(path, g, toks[mc : mc + ng], "gamma", 180.0)
    v_toks = toks[mc + ng :]
    vals = np.array([number(path, t, "luminous intensity") for t in v_toks]).reshape(n_stored, ng)
    bad = np.argwhere(vals < 0)
    if bad.size:
        t = v_toks[int(bad[0][0] * ng + bad[0][1])]
        raise ParseError(path, t.line, f"luminous intensity {t.text} is negative")
    c, vals, symmetry = _planes(path, isym, mc, c_all, vals, toks)
    first = sets[0]
    cd = vals * fields[24] * first["flux"] / 1000.0
    check_intensities(path, cd, 24, f"the conversion factor {fields[24]:g} and lamp flux {first['flux']:g} lm")
    keywords = {
        "MANUFAC": text(1),
        "TEST": text(8),
        "LUMINAIRE": text(9),
        "LUMCAT": text(10),
        "_FILENAME": text(11),
        "_DATEUSER": text(12),
        "LAMP": first["type"],
    }
    keywords = {k: v for k, v in keywords.items() if v}
    extra = {
        "format": "ldt",
        "ityp": ityp,
        "isym": isym,
        "mc": mc,
        "dc": dc,
        "ng": ng,
        "dg": dg,
        "header": {n: fields[n] for n in _HEADER_NUMBERS},
        "lamp_sets": sets,
        "direct_ratios": dr,
    }
    return Distribution(
        c_deg=c,
        gamma_deg=g,
        cd=cd,
        symmetry=symmetry,
        lamp_lumens=None if first["n_lamps"] < 0 else first["flux"],
        input_watts=first["watts"] if first["watts"] > 0 else None,
        keywords=keywords,
        extra=extra,
    )


def _planes(path, isym, mc, c_all, vals, toks):
    """(stored C angles, values, symmetry) in the Distribution's convention."""
    if isym == 0:
        return c_all, vals, Symmetry.NONE
    if isym == 1:
        return np.array([0.0]), vals, Symmetry.AXIAL
    if isym == 2:
        c = c_all[: mc // 2 + 1]
        _expect(path, toks, c, 0.0, 180.0, isym)
        return c, vals, Symmetry.BILATERAL
    if isym == 4:
        c = c_all[: mc // 4 + 1]
        _expect(path, toks, c, 0.0, 90.0, isym)
        return c, vals, Symmetry.QUADRANT
    # Isym 3: planes C270 … C360 … C90; mirror C' = 180 − C puts them on 90 … 270
    idx = [(3 * mc // 4 + k) % mc for k in range(mc // 2 + 1)]
    c = c_all[idx]
    if abs(c[0] - 270.0) > 1e-6 or abs(c[-1] - 90.0) > 1e-6:
        raise ParseError(path, toks[0].line, f"Isym 3 needs planes C270 … C90 at indices {idx[0] + 1} … {idx[-1] + 1}")
    mirrored = (180.0 - c) % 360.0
    order = np.argsort(mirrored)
    return mirrored[order], vals[order], Symmetry.BILATERAL90


def _expect(path, toks, c, lo, hi, isym):
    if abs(c[0] - lo) > 1e-6 or abs(c[-1] - hi) > 1e-6:
        raise ParseError(path, toks[0].line, f"Isym {isym} needs the stored planes to run from C{lo:g} to C{hi:g}")


# ------------------------------------------------------------------------------------------ writer


def _report_number(kw: dict) -> str:
    """Line 8, the measurement report number: the run id and, for a run with warnings, "WARN" and as
    many of their codes as the 78 characters hold, then likewise "NOTE" and the codes of its notes
    (what could not be checked), where room is left (EULUMDAT has no other free text). Room for
    the first note is kept while the warnings are written, so that a file says there is a note."""
    text = kw.get("TEST", "")
    notes = [c.strip() for c in kw.get("_NOTE_CODES", "").split(",") if c.strip()]
    keep = len(notes[0]) + len(" NOTE ") if notes else 0
    for key, word in (("_WARNING_CODES", "WARN"), ("_NOTE_CODES", "NOTE")):
        limit = 78 - (keep if key == "_WARNING_CODES" else 0)
        codes = [c.strip() for c in kw.get(key, "").split(",") if c.strip()]
        if not codes or len(text) + len(word) + len(codes[0]) + 2 > limit:
            continue
        text += f" {word}"
        for k, code in enumerate(codes):
            piece = f"{',' if k else ''} {code}"
            if len(text) + len(piece) > limit:
                break
            text += piece
    return text


def ldt_text(dist: Distribution, flux_lm: float | None = None) -> str:
    """The distribution as EULUMDAT text (CR LF).

    ``flux_lm`` is the luminaire flux written for absolute photometry (lamp count −1), to which the
    cd/klm values refer; by default it is computed with :func:`rig.photometry.flux`.
    """
    fr = flux(dist)
    ref = round(dist.lamp_lumens if dist.lamp_lumens is not None else (flux_lm or fr.flux_lm), 3)
    sym = dist.symmetry
    c_full, cd_full = dist.expanded()
    if sym is Symmetry.AXIAL:
        c_full = np.arange(0.0, 360.0, 15.0)
        isym, stored = 1, dist.cd
    elif sym is Symmetry.BILATERAL:
        isym, stored = 2, dist.cd
    elif sym is Symmetry.QUADRANT:
        isym, stored = 4, dist.cd
    else:
        isym, stored = 0, cd_full
    g = dist.gamma_deg
    if g[0] > 0:  # EULUMDAT gamma angles start at 0: pad with zeros
        step = g[1] - g[0]
        pad = np.arange(0.0, g[0] - 1e-9, step) if abs(g[0] / step - round(g[0] / step)) < 1e-9 else np.array([0.0])
        g = np.concatenate([pad, g])
        stored = np.concatenate([np.zeros((stored.shape[0], pad.size)), stored], axis=1)
    ityp = 1 if isym == 1 else 3
    mc, ng = c_full.size, g.size
    dc = _step(np.append(c_full, 360.0))
    dg = _step(g)
    kw = dist.keywords
    sets = dist.extra.get("lamp_sets") or [{}]
    lamp = sets[0] if isinstance(sets[0], dict) else {}
    n_lamps = -1 if dist.lamp_lumens is None else int(dist.extra.get("n_lamps", lamp.get("n_lamps", 1)) or 1)
    dff = 100.0 * fr.down_lm / fr.flux_lm
    lor = 100.0 if dist.lamp_lumens is None else 100.0 * fr.flux_lm / dist.lamp_lumens
    header = dist.extra.get("header") if isinstance(dist.extra.get("header"), dict) else {}
    dims = [float(header.get(n, 0.0)) for n in range(13, 22)]
    cdklm = stored * 1000.0 / ref
    d = decimals_for(cdklm.ravel(), significant=7, most=4)
    out = [
        _t(kw.get("MANUFAC", "goniorig"), 78),
        str(ityp),
        str(isym),
        str(mc),
        _f(dc),
        str(ng),
        _f(dg),
        _t(_report_number(kw), 78),
        _t(kw.get("LUMINAIRE", ""), 78),
        _t(kw.get("LUMCAT", ""), 78),
        _t(kw.get("_FILENAME", ""), 8),
        _t(kw.get("_DATEUSER", kw.get("ISSUEDATE", "")), 78),
        *(_f(x) for x in dims),
        _f(round(dff, 1)),
        _f(round(lor, 1)),
        "1",
        "0",
        "1",
        str(n_lamps),
        _t(kw.get("LAMP", lamp.get("type", "")), 24),
        _f(ref),
        _t(str(lamp.get("cct", "")), 16),
        _t(str(lamp.get("cri", "")), 6),
        _f(dist.input_watts or 0.0),
        *(["0"] * 10),
        *fmt(c_full, 4 if dc == 0 else angle_decimals(c_full)),
        *fmt(g, angle_decimals(g)),
        *fmt(cdklm.ravel(), d),
    ]
    return "\r\n".join(ascii_text(line) for line in out) + "\r\n"


def write_ldt(dist: Distribution, path: str | Path, flux_lm: float | None = None) -> None:
    """Write :func:`ldt_text` to ``path`` (ASCII)."""

    write_atomic(path, ldt_text(dist, flux_lm).encode("ascii"))


def _step(a: np.ndarray) -> float:
    d = np.diff(a)
    if d.size == 0:
        return 0.0
    return float(d[0]) if np.allclose(d, d[0], atol=1e-9) else 0.0


def _t(s: str, width: int) -> str:
    s = ascii_text(str(s).replace("\n", " ")).strip()
    return s[:width]


def _f(v: float) -> str:
    v = float(v)
    if v == int(v):
        return str(int(v))
    return f"{v:.6f}".rstrip("0").rstrip(".")
