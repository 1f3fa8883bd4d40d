"""Reading photometric text files safely: size limit, binary refusal, tokens with line numbers."""

from __future__ import annotations

import math
import os
import re
import stat
import sys
import unicodedata
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from goniorig.errors import ParseError

#: Files larger than this are refused before they are read (the largest real IES/LDT files are ~1 MB).
MAX_BYTES = 16 * 1024 * 1024

_CONTROL_OK = {9, 10, 12, 13}  # tab, LF, FF, CR (a DOS EOF 0x1a is allowed only at the end)


def read_lines(path: str | Path) -> list[str]:
    """The file's lines (no line ends), refusing missing, huge and binary files with a ParseError.

    Only a regular file is read (a FIFO would block, a device never end), and at most
    :data:`MAX_BYTES` + 1 bytes of it, whatever its size claims.
    """
    p = Path(path)
    try:
        st = os.stat(p)
    except (OSError, ValueError) as exc:
        raise ParseError(_short(str(p), 200), None, f"cannot read: {getattr(exc, 'strerror', None) or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise ParseError(str(p), None, "is a directory, not a photometric file")
    if not stat.S_ISREG(st.st_mode):
        raise ParseError(str(p), None, "not a regular file (a device, FIFO or socket), not a photometric file")
    if st.st_size > MAX_BYTES:
        raise ParseError(
            str(p), None, f"file is {st.st_size} bytes; files over {MAX_BYTES // (1024 * 1024)} MiB are refused"
        )
    try:
        with open(p, "rb") as f:
            raw = f.read(MAX_BYTES + 1)
    except OSError as exc:
        raise ParseError(str(p), None, f"cannot read: {exc.strerror or exc}") from None
    if len(raw) > MAX_BYTES:
        raise ParseError(str(p), None, f"file is over {MAX_BYTES // (1024 * 1024)} MiB; refused")
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    raw = raw.rstrip(b"\x1a\r\n")
    for i, byte in enumerate(raw):
        if byte < 32 and byte not in _CONTROL_OK:
            line = raw.count(b"\n", 0, i) + 1
            raise ParseError(str(p), line, f"binary data (byte 0x{byte:02x}): not a text photometric file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")  # what EULUMDAT and older IES files use in practice
    return text.replace("\r\n", "\n").replace("\r", "\n").split("\n")


@dataclass(frozen=True)
class Token:
    """One number-to-be with the 1-based line it stands on."""

    text: str
    line: int


_SPLIT = re.compile(r"[\s,]+")


def tokens(lines: list[str], first_line: int) -> list[Token]:
    """Whitespace- or comma-separated tokens of lines[first_line-1:], with their line numbers."""
    out: list[Token] = []
    for n, line in enumerate(lines[first_line - 1 :], start=first_line):
        out.extend(line_tokens(line, n))
    return out


def line_tokens(line: str, n: int) -> list[Token]:
    """The tokens of one line, numbered ``n``."""
    return [Token(t, n) for t in _SPLIT.split(line.strip()) if t]


#: a number as LM-63 and EULUMDAT write them: sign, digits with one decimal point, an exponent —
#: not Python's wider float syntax (``1_000``, ``inf``, ``nan``, ``0x1p3``)
_NUMBER = re.compile(r"^[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?$")  # ASCII digits only


def number(path: str, tok: Token, what: str) -> float:
    """The token as a finite, normal float, or a ParseError naming its line and what was expected."""
    if not _NUMBER.match(tok.text):
        raise ParseError(path, tok.line, f"expected a number for {what}, got '{_short(tok.text)}'")
    v = float(tok.text)
    if not math.isfinite(v):
        raise ParseError(path, tok.line, f"{what} is not a finite number: '{_short(tok.text)}'")
    if v != 0 and abs(v) < sys.float_info.min:
        raise ParseError(path, tok.line, f"{what} {_short(tok.text)} is too small to compute with (denormal)")
    return v


#: no luminaire draws more (W); a larger input wattage is a wrong field, not a lamp
MAX_WATTS = 1e6
#: the least input power a file may state when it states one (W): below it an efficacy is nonsense
#: (a 1e-300 W input gave 2.7e303 lm/W)
MIN_WATTS = 1e-3

#: the brightest luminaires (searchlights) reach about 1e9 cd
MAX_CD = 1e10
MIN_PEAK_CD = 1e-6


def check_intensities(path: str, cd, line: int | None, how: str) -> None:
    """The intensities (cd) after scaling (``how`` says by what): finite, at most :data:`MAX_CD`,
    and a peak of at least :data:`MIN_PEAK_CD` unless all are zero; else a ParseError."""

    peak = float(np.max(cd)) if np.size(cd) else 0.0
    if not np.all(np.isfinite(cd)) or peak > MAX_CD:
        raise ParseError(path, line, f"intensities × {how} exceed {MAX_CD:g} cd: the scale is wrong")
    if 0 < peak < MIN_PEAK_CD:
        raise ParseError(path, line, f"the largest intensity is {peak:.3g} cd (× {how}): below 1 µcd, not a luminaire")


def integer(path: str, tok: Token, what: str) -> int:
    """The token as an integer (a decimal point is allowed if the value is whole, as LM-63-1986 does)."""
    v = number(path, tok, what)
    if v != int(v):
        raise ParseError(path, tok.line, f"{what} must be a whole number, got '{_short(tok.text)}'")
    return int(v)


#: the most intensity values a photometric file may hold (1° × 1° over the sphere is 65,341; the
#: designer tables evaluate a file at many directions, so this bounds their time and memory)
MAX_FILE_VALUES = 100_000


def check_value_count(path: str, line: int, n: int, what: str) -> None:
    """ParseError when a file's counts give more than :data:`MAX_FILE_VALUES` intensities."""
    if n > MAX_FILE_VALUES:
        raise ParseError(
            path,
            line,
            f"{what} give {n:,} intensities; a file may hold at most {MAX_FILE_VALUES:,} "
            "(1° × 1° over the sphere is 65,341)",
        )


#: the closest two angles of a file may be (deg): closer ones are a typo or a crafted file, and they
#: make the interpolants' steps (and their divisions) meaningless
MIN_ANGLE_STEP_DEG = 1e-3


def check_angles(path: str, values, toks: list[Token], name: str, top: float, top_included: bool = True) -> None:
    """Angles must be ≥ 0, ≤ top (or < top), and strictly ascending at least :data:`MIN_ANGLE_STEP_DEG`
    apart; else a ParseError naming the line."""
    for k, x in enumerate(values):
        t = toks[k]
        if x < 0:
            raise ParseError(path, t.line, f"{name} angle {t.text} is negative: Type C angles run 0 to {top:g}")
        if x > top or (not top_included and x >= top):
            raise ParseError(path, t.line, f"{name} angle {t.text} is out of range (0 to {top:g})")
        if k and x <= values[k - 1]:
            raise ParseError(path, t.line, f"{name} angles must ascend: {t.text} follows {toks[k - 1].text}")
        if k and x - values[k - 1] < MIN_ANGLE_STEP_DEG:
            raise ParseError(
                path,
                t.line,
                f"{name} angles {toks[k - 1].text} and {t.text} are closer than {MIN_ANGLE_STEP_DEG:g}°: "
                "a typo, or not a photometric file",
            )


def _short(s: str, n: int = 40) -> str:
    s = s.strip()
    return s if len(s) <= n else s[: n - 1] + "…"


#: the symbols our own messages use, spelt out in ASCII for the files' headers
ASCII_WORDS = {
    "γ": "gamma", "Φ": "Phi", "φ": "phi", "°": " deg", "≥": ">=", "≤": "<=", "±": "+/-", "×": "x",
    "−": "-", "–": "-", "—": "-", "…": "...", "′": "'", "²": "^2", "³": "^3", "√": "sqrt", "Δ": "delta",
    "≈": "~", "→": "->", "·": "*", "µ": "u", "μ": "u", "σ": "sigma", "τ": "tau", "’": "'", "“": '"', "”": '"',
}  # fmt: skip


def ascii_text(s: str) -> str:
    """Text made plain ASCII for writers: the symbols of :data:`ASCII_WORDS` spelt out ("gamma",
    " deg"), accents dropped, other characters replaced by '?'."""
    s = "".join(ASCII_WORDS.get(ch, ch) for ch in s)
    s = unicodedata.normalize("NFKD", s)
    s = "".join(ch for ch in s if not unicodedata.combining(ch))
    s = s.encode("ascii", "replace").decode("ascii")
    return "".join(ch if 32 <= ord(ch) < 127 else " " for ch in s)


def decimals_for(values, significant: int = 7, most: int = 6) -> int:
    """Decimal places that give the largest |value| about ``significant`` significant digits."""
    big = max((abs(float(v)) for v in values), default=0.0)
    if big <= 0:
        return 1
    return max(0, min(most, significant - 1 - math.floor(math.log10(big))))


def angle_decimals(values) -> int:
    """Fewest decimal places (0–4) that represent every angle exactly (to 1e-9)."""
    for d in range(5):
        if all(abs(round(float(v), d) - float(v)) < 1e-9 for v in values):
            return d
    return 6


def fmt(values, decimals: int) -> list[str]:
    """Fixed-point strings, with −0 written as 0."""
    out = []
    for v in values:
        s = f"{float(v):.{decimals}f}"
        if s.startswith("-") and float(s) == 0:
            s = s[1:]
        out.append(s)
    return out
