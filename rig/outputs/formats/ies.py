"""IES LM-63 photometric files (1986, 1991, 1995, 2002, 2019): reader and writer.

Layout and rules: IES LM-63 as AGi32's documentation, the LM-63-2002 text excerpt and Radiance's ies2rad.c give it.
Type C photometry (photometric type 1) is read as it is; Types B (2) and A (3) are read in their own
angles (kept in ``extra["native"]``, integrated there: rig.systems) and resampled onto a C-γ grid.
The writer follows the rules that independent readers (photompy, Radiance's ies2rad, AGi32) cope with: space
delimiters, CR LF, ASCII, −1 lumens for absolute photometry, horizontal angles ending at 0, 90, 180
or 360 (360 included for full data), lines under 256 characters.
"""

from __future__ import annotations

import datetime as _dt
import re
from pathlib import Path

import numpy as np

from goniorig.errors import DataError, ParseError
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
    line_tokens,
    number,
    read_lines,
)
from goniorig.photometry.distribution import Distribution, Symmetry

VERSIONS = {
    "IESNA:LM-63-1995": "1995",
    "IESNA:LM-63-2002": "2002",
    "IES:LM-63-2019": "2019",
    "IESNA91": "1991",
}
_KEYWORD = re.compile(r"^\[([^\]]*)\]\s*(.*)$")
_KEY_OK = re.compile(r"^_?[A-Z0-9_]+$")
#: LM-63-2019 file generation type (its §5.13 Table 2, as eulumdat-rs's ``FileGenerationType``
#: reproduces it): a test at an unaccredited lab, the same on an interpolated angle set, and a
#: computer simulation. Each decimal digit is a flag: 0.1 accredited, 0.01 interpolated, 0.001 lumen
#: scaled, 0.0001 simulation (1.00001 is "undefined"). photompy decodes the digits otherwise (its
#: 1.XYZAB puts "simulated" at 0.01), so it reads 1.01000 as simulated; we follow the table.
FILEGEN_MEASURED = 1.00000
FILEGEN_INTERPOLATED = 1.01000
FILEGEN_SIMULATION = 1.00010


def filegen_for(interpolated: bool, simulated: bool = False) -> float:
    """The file generation type of an export: a simulation is one whatever its angle set (Table 2
    has no simulated-and-interpolated code); else a test, interpolated or on its measured grid."""
    if simulated:
        return FILEGEN_SIMULATION
    return FILEGEN_INTERPOLATED if interpolated else FILEGEN_MEASURED


def read_ies(path: str | Path) -> Distribution:  # noqa: C901 (the LM-63 layout read line by line in the standard's order; each check names its line)
    """Read an IES file into a :class:`Distribution` (absolute candela: values × multiplier)."""
    path = str(path)
    lines = read_lines(path)
    first = lines[0].strip() if lines else ""
    version = VERSIONS.get(first.upper())
    if version is None and first.upper().startswith("IES"):
        raise ParseError(path, 1, f"unknown IES version line '{first[:40]}'")
    i = 1 if version else 0
    version = version or "1986"
    keywords: dict[str, str] = {}
    labels: list[str] = []
    last_key = None
    tilt_line = None
    while i < len(lines):
        text = lines[i].strip()
        if text.upper().startswith("TILT"):
            tilt_line = i + 1
            break
        m = _KEYWORD.match(text)
        if m:
            key, value = m.group(1).strip().upper(), m.group(2).strip()
            if key == "MORE" and last_key is not None:
                keywords[last_key] = f"{keywords[last_key]}\n{value}"
            else:
                if key in keywords:  # repeated keyword: keep both values
                    keywords[key] = f"{keywords[key]}\n{value}"
                else:
                    keywords[key] = value
                last_key = key
        elif text:
            labels.append(text)
        i += 1
    if tilt_line is None:
        raise ParseError(path, len(lines), "no TILT= line: not an IES file, or the file is truncated")
    tilt_text = lines[tilt_line - 1].strip()
    if "=" not in tilt_text:
        raise ParseError(
            path, tilt_line, f"TILT line must read TILT=NONE, TILT=INCLUDE or TILT=<file>, got '{tilt_text[:40]}'"
        )
    tilt = tilt_text.split("=", 1)[1].strip()
    toks = _Tokens(path, lines, tilt_line + 1)
    extra: dict[str, object] = {"format": "ies", "version": version, "labels": labels}
    tilt_factor = 1.0
    if tilt.upper() == "NONE":
        extra["tilt"] = "NONE"
    elif tilt.upper() == "INCLUDE":
        geometry = toks.integer("TILT lamp-to-luminaire geometry")
        if geometry not in (1, 2, 3):
            raise ParseError(path, toks.line, f"TILT lamp-to-luminaire geometry must be 1, 2 or 3, got {geometry}")
        n = toks.integer("number of TILT angle/multiplier pairs")
        if n < 1 or n > 1000:
            raise ParseError(path, toks.line, f"number of TILT pairs must be 1–1000, got {n}")
        angles = [toks.number("TILT angle") for _ in range(n)]
        factors = [toks.number("TILT multiplying factor") for _ in range(n)]
        extra["tilt"] = {"geometry": geometry, "angles": angles, "factors": factors}
        tilt_factor = measured_tilt_factor(path, tilt_line, angles, factors)
    else:
        raise ParseError(
            path,
            tilt_line,
            f"TILT={tilt[:40]} names a separate tilt file, which is not read: its lamp-output multipliers "
            "are unknown; include them (TILT=INCLUDE) or, if they do not apply, write TILT=NONE",
        )

    n_lamps = toks.integer("number of lamps")
    lumens = toks.number("lumens per lamp")
    mult = toks.number("candela multiplier")
    n_v = toks.integer("number of vertical angles")
    n_h = toks.integer("number of horizontal angles")
    ptype_tok = toks.peek()
    ptype = toks.integer("photometric type")
    units = toks.integer("units type")
    width, length, height = (toks.number(w) for w in ("width", "length", "height"))
    ballast = toks.number("ballast factor")
    filegen = toks.number("file generation type" if version == "2019" else "ballast-lamp photometric factor")
    watts = toks.number("input watts")
    line1 = ptype_tok.line
    if n_lamps < 1:
        raise ParseError(path, line1, f"number of lamps must be at least 1, got {n_lamps}")
    if lumens <= 0 and lumens != -1:
        raise ParseError(
            path, line1, f"lumens per lamp must be positive, or -1 for absolute photometry; got {lumens:g}"
        )
    if mult <= 0:
        raise ParseError(path, line1, f"candela multiplier must be positive, got {mult:g}")
    if not 2 <= n_v <= 10000:
        raise ParseError(path, line1, f"number of vertical angles must be 2–10000, got {n_v}")
    if not 1 <= n_h <= 10000:
        raise ParseError(path, line1, f"number of horizontal angles must be 1–10000, got {n_h}")
    check_value_count(path, line1, n_v * n_h, f"{n_v} vertical × {n_h} horizontal angles")
    if ptype not in (1, 2, 3):
        raise ParseError(path, line1, f"photometric type must be 1 (C), 2 (B) or 3 (A), got {ptype}")
    if units not in (1, 2):
        raise ParseError(path, line1, f"units type must be 1 (feet) or 2 (meters), got {units}")
    if watts < 0:
        raise ParseError(path, toks.line, f"input watts must not be negative, got {watts:g}")
    if watts > MAX_WATTS:
        raise ParseError(path, toks.line, f"input watts {watts:g} is beyond any luminaire (at most {MAX_WATTS:g} W)")
    if 0 < watts < MIN_WATTS:
        raise ParseError(
            path, toks.line, f"input watts {watts:g} is below any luminaire (0, or {MIN_WATTS:g} W or more)"
        )
    if not 0 < ballast <= 10:
        raise ParseError(path, toks.line, f"ballast factor must be positive and at most 10, got {ballast:g}")
    if lumens > 1e8 or mult > 1e8:
        raise ParseError(path, line1, f"lumens per lamp ({lumens:g}) and multiplier ({mult:g}) must be at most 1e8")
    for what, size in (("width", width), ("length", length), ("height", height)):
        if abs(size) > MAX_LUMINOUS_SIZE:
            raise ParseError(
                path,
                line1,
                f"luminous {what} {size:g} is beyond any luminaire (at most {MAX_LUMINOUS_SIZE:g} feet or meters)",
            )

    v_toks = toks.take(n_v, "vertical angles")
    h_toks = toks.take(n_h, "horizontal angles")
    v = np.array([number(path, t, "vertical angle") for t in v_toks])
    h = np.array([number(path, t, "horizontal angle") for t in h_toks])
    if ptype == 1:
        check_angles(path, v, v_toks, "vertical", 180.0)
        symmetry = _check_horizontal(path, h, h_toks)
    else:
        _check_ab(path, "B" if ptype == 2 else "A", v, v_toks, h, h_toks)
        symmetry = Symmetry.NONE
    c_toks = toks.take(n_v * n_h, "candela values")
    cd = np.array([number(path, t, "candela value") for t in c_toks]).reshape(n_h, n_v)
    bad = np.argwhere(cd < 0)
    if bad.size:
        t = c_toks[int(bad[0][0] * n_v + bad[0][1])]
        raise ParseError(path, t.line, f"candela value {t.text} is negative")
    left, first = toks.rest()
    if left:
        raise ParseError(
            path,
            first,
            f"{left} values after the last candela value: the counts ({n_v} vertical × {n_h} "
            "horizontal angles) do not match the data",
        )
    cd = cd * mult * tilt_factor
    check_intensities(path, cd, line1, f"the candela multiplier {mult:g}")
    if symmetry is Symmetry.AXIAL:
        h = np.array([0.0])
    if ptype != 1:
        h, v, cd, native = _to_type_c("B" if ptype == 2 else "A", h, v, cd)
        extra["native"] = native
    extra.update(
        n_lamps=n_lamps,
        lumens_per_lamp=lumens,
        multiplier=mult,
        units=units,
        width=width,
        length=length,
        height=height,
        ballast_factor=ballast,
        filegen=filegen,
    )
    return Distribution(
        c_deg=h,
        gamma_deg=v,
        cd=cd,
        symmetry=symmetry,
        lamp_lumens=None if lumens == -1 else n_lamps * lumens,
        input_watts=watts if watts > 0 else None,
        keywords=keywords,
        extra=extra,
    )


class _Tokens:
    """A cursor over the numeric tokens, read from the lines as they are asked for (a file's counts
    are checked before its values are split), raising ParseError with the right line when they run out."""

    def __init__(self, path: str, lines: list[str], first_line: int):
        self.path, self.n_lines = path, len(lines)
        self._lines = lines
        self._next_line = first_line  # 1-based number of the next line to split
        self._buf: list[Token] = []
        self._last = first_line - 1

    def _fill(self, n: int) -> bool:
        """At least ``n`` tokens buffered, if the file has them."""
        while len(self._buf) < n and self._next_line <= self.n_lines:
            k = self._next_line
            self._buf.extend(line_tokens(self._lines[k - 1], k))
            self._next_line += 1
        return len(self._buf) >= n

    @property
    def line(self) -> int:
        if self._fill(1):
            return self._buf[0].line
        return self._last if self._last >= 1 else self.n_lines

    def peek(self) -> Token:
        if not self._fill(1):
            raise ParseError(self.path, self.line, "file ends early: the numeric header is incomplete")
        return self._buf[0]

    def _next(self, what: str) -> Token:
        if not self._fill(1):
            raise ParseError(self.path, self.line, f"file ends early: expected {what}")
        tok = self._buf.pop(0)
        self._last = tok.line
        return tok

    def number(self, what: str) -> float:
        return number(self.path, self._next(what), what)

    def integer(self, what: str) -> int:
        return integer(self.path, self._next(what), what)

    def take(self, n: int, what: str) -> list[Token]:
        if not self._fill(n):
            raise ParseError(self.path, self.line, f"file ends early: expected {n} {what}, found {len(self._buf)}")
        out, self._buf = self._buf[:n], self._buf[n:]
        if out:
            self._last = out[-1].line
        return out

    def rest(self) -> tuple[int, int]:
        """(how many tokens are left, the line of the first of them), without splitting them all."""
        if not self._fill(1):
            return 0, self.line
        first = self._buf[0].line
        left = len(self._buf) + sum(len(line_tokens(line, 0)) for line in self._lines[self._next_line - 1 :])
        return left, first


#: the C-γ grid (deg) that Type B and Type A files are resampled onto for everything but their flux
AB_GRID_DEG = 2.5


def _check_ab(path: str, system: str, v: np.ndarray, v_toks, h: np.ndarray, h_toks) -> None:
    """The angles of a Type B or Type A file (rig.systems): ascending; the latitude (B: horizontal H,
    A: vertical α) within ±90°, the longitude within ±180°; a horizontal set from 0 is laterally
    symmetric (mirrored). ParseError naming the line otherwise."""
    lat_name, lon_name = ("horizontal", "vertical") if system == "B" else ("vertical", "horizontal")
    for name, vals, toks in (("vertical", v, v_toks), ("horizontal", h, h_toks)):
        top = 90.0 if name == lat_name else 180.0
        for k, x in enumerate(vals):
            if not -top <= x <= top:
                raise ParseError(
                    path, toks[k].line, f"{name} angle {toks[k].text} is out of range for Type {system} (±{top:g}°)"
                )
            if k and x <= vals[k - 1]:
                raise ParseError(
                    path, toks[k].line, f"{name} angles must ascend: {toks[k].text} follows {toks[k - 1].text}"
                )
    if h[0] < 0 < h[-1] or h[0] == 0 or h.size == 1:
        return
    raise ParseError(
        path,
        h_toks[0].line,
        f"Type {system} horizontal angles must start at 0 (laterally symmetric) or span 0; "
        f"got {h_toks[0].text} to {h_toks[-1].text}",
    )


def _to_type_c(system: str, h: np.ndarray, v: np.ndarray, cd: np.ndarray):
    """A Type B or A grid (cd[i][j] at horizontal i, vertical j) on the C-γ grid of
    ``AB_GRID_DEG`` (rig.systems.resample_to_c), and the native grid it came from (laterally
    symmetric data mirrored): (c_deg, gamma_deg, cd, native)."""
    from goniorig.photometry.systems import resample_to_c  # deferred: would load scipy

    if h[0] == 0 and h.size > 1:  # laterally symmetric: I(−h, v) = I(h, v)
        h = np.concatenate([-h[:0:-1], h])
        cd = np.concatenate([cd[:0:-1], cd])
    elif h.size == 1:  # one horizontal angle: the same at every horizontal angle of the latitude range
        h = np.array([-90.0, 0.0, 90.0]) if system == "B" else np.array([-180.0, 0.0, 180.0])
        cd = np.repeat(cd, 3, axis=0)
    c = np.arange(0.0, 360.0 - 1e-9, AB_GRID_DEG)
    g = np.arange(0.0, 180.0 + 1e-9, AB_GRID_DEG)
    cd_c = resample_to_c(system, h, v, cd, c, g)
    native = {"system": system, "horizontal": h.tolist(), "vertical": v.tolist(), "cd": cd.tolist()}
    return c, g, cd_c, native


def _check_horizontal(path: str, h: np.ndarray, toks: list[Token]) -> Symmetry:
    check_angles(path, h, toks, "horizontal", 360.0)
    if h.size == 1:
        return Symmetry.AXIAL
    first, last = h[0], h[-1]
    if first == 90 and last == 270:
        return Symmetry.BILATERAL90
    if first != 0:
        raise ParseError(
            path, toks[0].line, f"the first horizontal angle must be 0 (or 90 for 90–270 data), got {toks[0].text}"
        )
    if last == 90:
        return Symmetry.QUADRANT
    if last == 180:
        return Symmetry.BILATERAL
    if 180 < last <= 360:
        step = float(np.max(np.diff(h)))
        if 360 - last > step + 1e-9:
            raise ParseError(
                path,
                toks[-1].line,
                f"the horizontal angles end at {toks[-1].text}, {360 - last:g}° short of 360 with steps of at most "
                f"{step:g}°: C {last:g}–360° is not measured (a full distribution ends at 360)",
            )
        return Symmetry.NONE
    raise ParseError(
        path,
        toks[-1].line,
        f"the last horizontal angle must be 0, 90, 180, or above 180 up to 360; got {toks[-1].text}",
    )


# ------------------------------------------------------------------------------------------ writer

_REQUIRED = ("TEST", "TESTLAB", "ISSUEDATE", "MANUFAC")


def ies_text(dist: Distribution, version: str = "2019", filegen: float | None = None) -> str:
    """The distribution as IES LM-63-2019 (default) or -2002 text, with CR LF line ends.

    ``filegen``: the 2019 file generation type (default: the value read from a 2019 file, else
    1.00000, "test at an unaccredited lab"; use :data:`FILEGEN_INTERPOLATED` for resampled data).
    """
    if version not in ("2002", "2019"):
        raise ValueError("version must be '2002' or '2019'")
    g = dist.gamma_deg
    if not ((g[0] == 0 or g[0] == 90) and (g[-1] == 90 or g[-1] == 180)):
        raise DataError(
            "an IES Type C file needs vertical angles from 0 or 90 to 90 or 180; "
            f"this distribution spans {g[0]:g}–{g[-1]:g}"
        )
    c, cd = _planes_for_ies(dist)
    kw = {k: v for k, v in dist.keywords.items() if _KEY_OK.match(k) and k != "MORE"}
    defaults = {
        "TEST": "unnamed",
        "TESTLAB": "unknown",
        "ISSUEDATE": _dt.date.today().isoformat(),
        "MANUFAC": "unknown",
    }
    out = ["IES:LM-63-2019" if version == "2019" else "IESNA:LM-63-2002"]
    for key in _REQUIRED:
        out.extend(_keyword_lines(key, kw.pop(key, "") or defaults[key]))
    for key, value in kw.items():
        if key == "FILEGENINFO" and version != "2019":
            continue
        out.extend(_keyword_lines(key, value))
    ex = dist.extra
    out.extend(_tilt_lines(ex.get("tilt")))
    n_lamps = int(ex.get("n_lamps", 1)) if dist.lamp_lumens is not None else 1
    lumens = -1 if dist.lamp_lumens is None else dist.lamp_lumens / n_lamps
    units = int(ex.get("units", 2))
    dims = [float(ex.get(k, 0.0)) for k in ("width", "length", "height")]
    if filegen is None:
        filegen = float(ex["filegen"]) if ex.get("version") == "2019" and "filegen" in ex else FILEGEN_MEASURED
    second = f"{filegen:.5f}" if version == "2019" else "1"
    watts = dist.input_watts or 0.0
    out.append(
        " ".join([str(n_lamps), _num(lumens), "1", str(g.size), str(c.size), "1", str(units), *(_num(d) for d in dims)])
    )
    out.append(" ".join([_num(float(ex.get("ballast_factor", 1.0))), second, _num(watts)]))
    return _with_data(out, g, c, cd)


def _with_data(head: list[str], vertical: np.ndarray, horizontal: np.ndarray, cd: np.ndarray) -> str:
    """The file's text: its header lines, then the vertical and horizontal angles and the candela
    values (one row per horizontal angle), CR LF line ends."""
    out = [*head, *_rows(fmt(vertical, angle_decimals(vertical))), *_rows(fmt(horizontal, angle_decimals(horizontal)))]
    d = decimals_for(cd.ravel())
    for row in cd:
        out.extend(_rows(fmt(row, d)))
    return "\r\n".join(ascii_text(line) for line in out) + "\r\n"


#: the largest luminous width, length or height of a file (feet or meters, either sign: LM-63's
#: negative values name round and other shapes)
MAX_LUMINOUS_SIZE = 1000.0


def _tilt_lines(tilt) -> list[str]:
    """The TILT line, and a TILT=INCLUDE block read from a file (its factors divided by the factor at
    0°, which the reader applied to the intensities, so that reading the written file again does not
    apply it twice)."""
    if not isinstance(tilt, dict) or "factors" not in tilt:
        return ["TILT=NONE"]
    a, f = np.asarray(tilt["angles"], dtype=float), np.asarray(tilt["factors"], dtype=float)
    f0 = float(np.interp(0.0, a, f))
    return [
        "TILT=INCLUDE",
        str(int(tilt["geometry"])),
        str(a.size),
        " ".join(f"{x:g}" for x in a),
        " ".join(f"{x / f0:.6g}" for x in f),
    ]


def measured_tilt_factor(path: str, line: int, angles: list[float], factors: list[float]) -> float:
    """The lamp-output multiplier of TILT=INCLUDE data at the orientation the file's candela values
    describe, the luminaire as photometered (tilt 0°), interpolated linearly in the table: applied to
    the intensities, so a table not normalised to 1 there is not silently ignored (in a well-formed
    file it is 1 and nothing changes). The file is refused where the table does not reach 0°, its
    angles do not ascend, or a factor is not positive. Reading 0° as the photometered orientation is
    our reading of LM-63's TILT block, UNVERIFIED against the standard's text (not available here)."""
    a = np.asarray(angles, dtype=float)
    f = np.asarray(factors, dtype=float)
    if a.size > 1 and np.any(np.diff(a) <= 0):
        raise ParseError(path, line, "TILT angles must ascend")
    if np.any(f <= 0) or np.any(f > 10):
        raise ParseError(path, line, "TILT multiplying factors must be positive and at most 10")
    if not a[0] - 1e-9 <= 0.0 <= a[-1] + 1e-9:
        raise ParseError(path, line, f"TILT angles {a[0]:g}–{a[-1]:g}° do not reach 0°, the luminaire as photometered")
    return float(np.interp(0.0, a, f))


def resampled_ab(dist: Distribution, system: str, step_deg: float = 2.5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(horizontal, vertical, cd[i][j]) of a C-γ distribution on the standard grid of a Type B or
    A file: B with H and V each from −90° to 90° (the hemisphere about the photometric axis), A with
    A and α the same, in steps of ``step_deg``; by the distribution's own interpolant."""
    from goniorig.photometry.quantities import intensity_at  # deferred: would load scipy
    from goniorig.photometry.systems import resample_from_c  # deferred: would load scipy

    if not 0 < step_deg <= 45 or abs(90.0 / step_deg - round(90.0 / step_deg)) > 1e-9:
        raise ValueError(f"the Type {system} step must divide 90°, got {step_deg:g}°")
    n = int(round(90.0 / step_deg))
    ang = np.linspace(-90.0, 90.0, 2 * n + 1)
    cd = resample_from_c(lambda c, g: intensity_at(dist, c, g), system, ang, ang)
    return ang, ang, np.maximum(cd, 0.0)


def ies_text_ab(
    dist: Distribution,
    system: str,
    step_deg: float = 2.5,
    version: str = "2019",
    filegen: float | None = None,
    grid: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> str:
    """The distribution as an IES file of photometric type 2 (``system`` "B") or 3 ("A"), resampled
    (:func:`resampled_ab`, or ``grid`` when the caller already has it); the header as
    :func:`ies_text` writes it, the file generation type that of interpolated data unless given."""
    if system not in ("B", "A"):
        raise ValueError(f"system must be 'B' or 'A', got {system!r}")
    h, v, cd = grid if grid is not None else resampled_ab(dist, system, step_deg)
    # the C-γ writer's header and layout, then the photometric type and the angle sets replaced
    as_c = Distribution(
        c_deg=np.array([0.0, 180.0]),
        gamma_deg=np.array([0.0, 180.0]),
        cd=np.zeros((2, 2)),
        symmetry=Symmetry.BILATERAL,
        lamp_lumens=dist.lamp_lumens,
        input_watts=dist.input_watts,
        keywords={**dist.keywords, "_PHOTOMETRIC_SYSTEM": f"Type {system}, resampled from Type C"},
        extra={k: val for k, val in dist.extra.items() if k != "native"},
    )
    lines = ies_text(as_c, version, FILEGEN_INTERPOLATED if filegen is None else filegen).split("\r\n")
    k = next(i for i, line in enumerate(lines) if line.startswith("TILT="))
    k += 4 if lines[k] == "TILT=INCLUDE" else 0  # past the tilt block (geometry, count, angles, factors)
    first = lines[k + 1].split()
    first[3], first[4], first[5] = str(v.size), str(h.size), "2" if system == "B" else "3"
    return _with_data([*lines[: k + 1], " ".join(first), lines[k + 2]], v, h, cd)


def write_ies(dist: Distribution, path: str | Path, version: str = "2019", filegen: float | None = None) -> None:
    """Write :func:`ies_text` to ``path`` (ASCII)."""

    write_atomic(path, ies_text(dist, version, filegen).encode("ascii"))


def _planes_for_ies(dist: Distribution) -> tuple[np.ndarray, np.ndarray]:
    if dist.symmetry in (Symmetry.AXIAL, Symmetry.QUADRANT, Symmetry.BILATERAL):
        return dist.c_deg, dist.cd
    c, cd = dist.expanded()  # full data (the 1995 90–270 form is not written)
    return np.append(c, 360.0), np.concatenate([cd, cd[:1]], axis=0)


def _keyword_lines(key: str, value: str) -> list[str]:
    parts = [p.strip() for p in str(value).split("\n")] or [""]
    chunks: list[str] = []
    for p in parts:
        while len(p) > 200:
            cut = p.rfind(" ", 0, 200)
            cut = cut if cut > 0 else 200
            chunks.append(p[:cut])
            p = p[cut:].strip()
        chunks.append(p)
    return [f"[{key}] {chunks[0]}".rstrip()] + [f"[MORE] {c}".rstrip() for c in chunks[1:]]


def _rows(items: list[str], per_line: int = 10) -> list[str]:
    return [" ".join(items[k : k + per_line]) for k in range(0, len(items), per_line)]


def _num(v: float) -> str:
    return f"{v:.6f}".rstrip("0").rstrip(".") if v != int(v) else str(int(v))
