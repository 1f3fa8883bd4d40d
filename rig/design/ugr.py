"""The UGR table of a luminaire: CIE 117 unified glare rating in the standard rooms of the CIE 190
tabular method.

UGR = 8 log₁₀[(0.25 / L_b)·Σ L² ω / p²] (CIE 117-1995), for each luminaire of a regular array:
L = I(C, γ) / A_p its luminance towards the eye (cd/m²), A_p the luminous area projected towards the
eye (:class:`rig.opening.Opening`), ω = A_p / d² its solid angle, p the Guth position index. So
L² ω / p² = I² / (A_p d² p²).

The position index is CIE 117's Table 4.1 (:data:`GUTH_TABLE`), read by bilinear interpolation in
H/R (the luminaire's height over the eye per its forward distance) and T/R (its lateral offset per
forward distance). A luminaire is summed only where the table holds it: H/R ≤ 1.9, T/R ≤ 3.0, not
next to one of the table's "−" cells (outside the field of view), and γ ≤ 85° (CIE 117 §4.5, as the
public eulumdat-ugr implementation reads it). Luminaires nearly overhead are therefore left out, as
DIALux and Relux leave them out; summing them through Guth's closed-form fit, as this module once
did, over-stated a narrow downlight's UGR by up to 6 against catalogue tables.

Rooms and layout (CIE 190): X across and Y along the line of sight, in units of H, the height of the
luminaires above the eye; reflectances ceiling/walls/floor 70/50/20, 70/30/20, 50/50/20, 50/30/20,
30/30/20 %; luminaires at spacing S = 0.25 H filling the ceiling (the outer rows S/2 from the
walls; DIALux's and Relux's catalogue convention); the observer's eye at the middle of one X wall,
looking horizontally along Y. Crosswise: the line of sight runs along the luminaire's C0–C180 plane
(across the C90–C270 luminaire axis), so the eye sees the C180 side; endwise: along C90–C270, seeing
C270.

Background luminance L_b = E_ind / π, with E_ind the walls' interreflected illuminance from the
zonal cavity flux transfer of the room (:mod:`rig.cu`, RCR = 5 (X + Y)/(X·Y) for the cavity between
the luminaires and the eye, floor cavity reflectance = the floor's). CIE 190 states its own flux
transfer (its Tables 4 and 5); values may differ from a CIE 190 program by a few tenths. Because S,
d and the room scale with H, the table is independent of H; it scales with the flux as 8 log₁₀ Φ and
with the luminous area as −8 log₁₀ A.

The variation with the observer's position (:func:`observer_variation`) follows the catalogue
tables' "variation of the observer position for the luminaire spacings S = 1.0, 1.5 and 2.0 H"; how
CIE 190 moves the observer is UNVERIFIED (its text could not be read): here the eye moves over one
spacing along and across the rows of an array at S in the 4H × 8H room, each UGR against the table's.
For a linear luminaire this gives ±2–5 at S = 1.0–2.0 H, more than catalogue prints usually show, so
CIE 190's procedure probably differs.
"""

from __future__ import annotations

import math

import numpy as np

from goniorig.design.cu import cavity, direct_ratio, ten_degree_fractions
from goniorig.design.opening import Opening
from goniorig.photometry.distribution import Distribution

#: the standard rooms (X, Y) in units of H (CIE 190)
ROOMS_H = (
    (2, 2), (2, 3), (2, 4), (2, 6), (2, 8), (2, 12),
    (4, 2), (4, 3), (4, 4), (4, 6), (4, 8), (4, 12),
    (8, 4), (8, 6), (8, 8), (8, 12),
    (12, 4), (12, 6), (12, 8),
)  # fmt: skip
#: ceiling, walls, floor reflectances (CIE 190)
REFLECTANCES = ((0.7, 0.5, 0.2), (0.7, 0.3, 0.2), (0.5, 0.5, 0.2), (0.5, 0.3, 0.2), (0.3, 0.3, 0.2))
SPACING_H = 0.25
#: the reference value of EN 12464-1: room 4H × 8H, reflectances 70/50/20, S = 0.25 H
REFERENCE_ROOM = (4, 8)


#: CIE 117:1995 Table 4.1, the Guth position index p: rows T/R = 0.0 … 3.0, columns H/R = 0.0 … 1.9,
#: both in steps of 0.1; NaN where the table has "−" (outside the field of view). Transcribed as the
#: public eulumdat-ugr package gives it, including the published 7.50 at T/R 2.7, H/R 0.6.
_GUTH_TEXT = """
 1.00  1.26  1.53  1.90  2.35  2.86  3.50  4.20  5.00  6.00  7.00  8.10  9.25 10.35 11.70 13.15 14.70 16.20     -     -
 1.05  1.22  1.46  1.80  2.20  2.75  3.40  4.10  4.80  5.80  6.80  8.00  9.10 10.30 11.60 13.00 14.60 16.10     -     -
 1.12  1.30  1.50  1.80  2.20  2.66  3.18  3.88  4.60  5.50  6.50  7.60  8.75  9.85 11.20 12.70 14.00 15.70     -     -
 1.22  1.38  1.60  1.97  2.25  2.70  3.25  3.90  4.60  5.45  6.45  7.40  8.40  9.50 10.85 12.10 13.70 15.00     -     -
 1.32  1.47  1.70  1.96  2.35  2.80  3.30  3.90  4.60  5.40  6.40  7.30  8.30  9.40 10.60 11.90 13.20 14.60 16.00     -
 1.43  1.60  1.82  2.10  2.48  2.91  3.40  3.98  4.70  5.50  6.40  7.30  8.30  9.40 10.50 11.75 13.00 14.40 15.70     -
 1.55  1.72  1.98  2.30  2.65  3.10  3.60  4.10  4.80  5.50  6.40  7.35  8.40  9.40 10.50 11.70 13.00 14.10 15.40     -
 1.70  1.88  2.12  2.48  2.87  3.30  3.78  4.30  4.88  5.60  6.50  7.40  8.50  9.50 10.50 11.70 12.85 14.00 15.20     -
 1.82  2.00  2.32  2.70  3.08  3.50  3.92  4.50  5.10  5.75  6.60  7.50  8.60  9.50 10.60 11.75 12.80 14.00 15.10     -
 1.96  2.20  2.54  2.90  3.30  3.70  4.20  4.75  5.30  6.00  6.75  7.70  8.70  9.65 10.75 11.80 12.90 14.00 15.00 16.00
 2.11  2.40  2.75  3.10  3.50  3.91  4.40  5.00  5.60  6.20  7.00  7.90  8.80  9.75 10.80 11.90 12.95 14.00 15.00 16.00
 2.30  2.55  2.92  3.30  3.72  4.20  4.70  5.25  5.80  6.55  7.20  8.15  9.00  9.90 10.95 12.00 13.00 14.00 15.00 16.00
 2.40  2.75  3.12  3.50  3.90  4.35  4.85  5.50  6.05  6.70  7.50  8.30  9.20 10.00 11.02 12.10 13.10 14.00 15.00 16.00
 2.55  2.90  3.30  3.70  4.20  4.65  5.20  5.70  6.30  7.00  7.70  8.55  9.35 10.20 11.20 12.25 13.20 14.00 15.00 16.00
 2.70  3.10  3.50  3.90  4.35  4.85  5.35  5.85  6.50  7.25  8.00  8.70  9.50 10.40 11.40 12.40 13.25 14.05 15.00 16.00
 2.85  3.15  3.65  4.10  4.55  5.00  5.50  6.20  6.80  7.50  8.20  8.85  9.70 10.55 11.50 12.50 13.30 14.05 15.02 16.00
 2.95  3.40  3.80  4.25  4.75  5.20  5.75  6.30  7.00  7.65  8.40  9.00  9.80 10.80 11.75 12.60 13.40 14.20 15.10 16.00
 3.10  3.55  4.00  4.50  4.90  5.40  5.95  6.50  7.20  7.80  8.50  9.20 10.00 10.85 11.85 12.75 13.45 14.20 15.10 16.00
 3.25  3.70  4.20  4.65  5.10  5.60  6.10  6.75  7.40  8.00  8.65  9.35 10.10 11.00 11.90 12.80 13.50 14.20 15.10 16.00
 3.43  3.86  4.30  4.75  5.20  5.70  6.30  6.90  7.50  8.17  8.80  9.50 10.20 11.00 12.00 12.82 13.55 14.20 15.10 16.00
 3.50  4.00  4.50  4.90  5.35  5.80  6.40  7.10  7.70  8.30  8.90  9.60 10.40 11.10 12.00 12.85 13.60 14.30 15.10 16.00
 3.60  4.17  4.65  5.05  5.50  6.00  6.60  7.20  7.82  8.45  9.00  9.75 10.50 11.20 12.10 12.90 13.70 14.35 15.10 16.00
 3.75  4.25  4.72  5.20  5.60  6.10  6.70  7.35  8.00  8.55  9.15  9.85 10.60 11.30 12.10 12.90 13.70 14.40 15.15 16.00
 3.85  4.35  4.80  5.25  5.70  6.22  6.80  7.40  8.10  8.65  9.30  9.90 10.70 11.40 12.20 12.95 13.70 14.40 15.20 16.00
 3.95  4.40  4.90  5.35  5.80  6.30  6.90  7.50  8.20  8.80  9.40 10.00 10.80 11.50 12.25 13.00 13.75 14.45 15.20 16.00
 4.00  4.50  4.96  5.40  5.85  6.40  6.95  7.55  8.25  8.85  9.50 10.05 10.85 11.55 12.30 13.00 13.80 14.50 15.25 16.00
 4.07  4.55  5.05  5.47  5.95  6.46  7.00  7.65  8.35  8.95  9.55 10.10 10.90 11.60 12.32 13.00 13.80 14.50 15.25 16.00
 4.10  4.60  5.10  5.53  6.00  6.50  7.50  7.70  8.40  9.00  9.60 10.16 10.92 11.63 12.35 13.00 13.80 14.50 15.25 16.00
 4.15  4.62  5.15  5.56  6.05  6.55  7.08  7.73  8.45  9.05  9.65 10.20 10.95 11.65 12.35 13.00 13.80 14.50 15.25 16.00
 4.20  4.65  5.17  5.60  6.07  6.57  7.12  7.75  8.50  9.10  9.70 10.23 10.95 11.65 12.35 13.00 13.80 14.50 15.25 16.00
 4.22  4.67  5.20  5.65  6.12  6.60  7.15  7.80  8.55  9.12  9.70 10.23 10.95 11.65 12.35 13.00 13.80 14.50 15.25 16.00
"""
GUTH_TABLE = np.array(
    [[np.nan if v == "-" else float(v) for v in row.split()] for row in _GUTH_TEXT.strip().splitlines()]
)
#: the table's steps in T/R and H/R
GUTH_STEP = 0.1
#: the largest γ (deg) at which a luminaire is summed (CIE 117 §4.5)
MAX_GAMMA_DEG = 85.0


def position_index(t, r, h):
    """Guth position index p (CIE 117 Table 4.1, :data:`GUTH_TABLE`, bilinear) of a source at lateral
    offset t, forward distance r and height h above the eye (any one length unit); NaN where the
    table does not hold it (r ≤ 0, H/R > 1.9, T/R > 3.0, or next to a "−" cell)."""
    t, r, h = (np.asarray(v, dtype=float) for v in (t, r, h))
    with np.errstate(divide="ignore", invalid="ignore"):
        tr = np.where(r > 0, np.abs(t) / r, np.inf) / GUTH_STEP
        hr = np.where(r > 0, np.abs(h) / r, np.inf) / GUTH_STEP
    n_t, n_h = GUTH_TABLE.shape
    inside = (tr <= n_t - 1 + 1e-9) & (hr <= n_h - 1 + 1e-9)
    tr, hr = np.where(inside, np.minimum(tr, n_t - 1), 0.0), np.where(inside, np.minimum(hr, n_h - 1), 0.0)
    i0, j0 = np.minimum(np.floor(tr).astype(int), n_t - 2), np.minimum(np.floor(hr).astype(int), n_h - 2)
    ft, fh = tr - i0, hr - j0
    p = np.zeros(np.broadcast(tr, hr).shape)
    for di, wi in ((0, 1.0 - ft), (1, ft)):
        for dj, wj in ((0, 1.0 - fh), (1, fh)):
            w = wi * wj
            cell = GUTH_TABLE[i0 + di, j0 + dj]
            p = p + np.where(w > 1e-12, w * cell, 0.0)  # a "−" cell with weight: NaN
            p = np.where((w > 1e-12) & np.isnan(cell), np.nan, p)
    return np.where(inside, p, np.nan)


def layout(
    x_h: float, y_h: float, spacing_h: float = SPACING_H, shift_t: float = 0.0, shift_r: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """(T, R) of every luminaire of the array, relative to the eye, in units of H; ``shift_t`` and
    ``shift_r`` move the eye across and along the rows (units of H)."""
    nx, ny = round(x_h / spacing_h), round(y_h / spacing_h)
    t = -x_h / 2 + spacing_h * (np.arange(nx) + 0.5) - shift_t
    r = spacing_h * (np.arange(ny) + 0.5) - shift_r
    tt, rr = np.meshgrid(t, r, indexing="ij")
    return tt.ravel(), rr.ravel()


#: the spacings (units of H) of the observer-position variation (CIE 190; DIALux and Relux print it)
VARIATION_SPACINGS_H = (1.0, 1.5, 2.0)
#: the eye's positions over one spacing: across the rows (0 … S/2, by symmetry) × along them (0 … S)
VARIATION_STEPS = (5, 8)


def observer_variation(dist: Distribution, opening: Opening, zone_lm, flux_lm: float) -> dict:
    """How far the UGR departs from the tabulated value (S = 0.25 H) when the luminaires are at
    S = 1.0, 1.5 or 2.0 H and the eye anywhere within one spacing, in the reference room (4H × 8H,
    70/50/20): for each S and view, [max, min] of the difference (UGR, 0.1) over the eye's positions (across the
    rows 0 … S/2, along them 0 … S), each against the table's UGR, the background that of the array
    at S. UNVERIFIED: CIE 190's own procedure could not be read (module docstring)."""
    x_h, y_h = REFERENCE_ROOM
    fractions = ten_degree_fractions(zone_lm, flux_lm)
    out: dict[str, object] = {"spacings_h": list(VARIATION_SPACINGS_H), "room_h": [x_h, y_h]}
    for view in ("crosswise", "endwise"):
        endwise = view == "endwise"
        table = ugr(
            glare_sum(dist, opening, *layout(x_h, y_h), endwise),
            _background(fractions, flux_lm, x_h, y_h, REFLECTANCES[0]),
        )
        rows = []
        for s in VARIATION_SPACINGS_H:
            e = _background(fractions, flux_lm, x_h, y_h, REFLECTANCES[0], s)
            values = []
            for dt in np.linspace(0.0, s / 2, VARIATION_STEPS[0]):
                for dr in np.linspace(0.0, s, VARIATION_STEPS[1], endpoint=False):
                    v = ugr(glare_sum(dist, opening, *layout(x_h, y_h, s, dt, dr), endwise), e)
                    if v is not None and table is not None:
                        values.append(v - table)
            rows.append([_r1(max(values)), _r1(min(values))] if values else [None, None])
        out[view] = rows
    out["method"] = (
        "UGR at S = 1.0/1.5/2.0H with the eye anywhere within one spacing, against the table value "
        "(S = 0.25H), 4H x 8H room, 70/50/20; UNVERIFIED against CIE 190's procedure"
    )
    return out


def glare_sum(dist: Distribution, opening: Opening, t, r, endwise: bool) -> float:
    """Σ I² / (A_p d² p²) over the luminaires at (t, r) that CIE 117's table holds (see the module
    docstring), H = 1 m above the eye (cd²/m⁴ · … per m²)."""
    from goniorig.photometry.quantities import intensity_at  # deferred: would load scipy

    t, r = np.asarray(t, dtype=float), np.asarray(r, dtype=float)
    h = 1.0
    gamma = np.degrees(np.arctan2(np.hypot(t, r), h))
    p = position_index(t, r, h)
    keep = np.isfinite(p) & (gamma <= MAX_GAMMA_DEG)
    t, r, gamma, p = t[keep], r[keep], gamma[keep], p[keep]
    d2 = t**2 + r**2 + h**2
    # the direction from the luminaire to the eye is (−t, −r); C0 runs along the line of sight
    # (crosswise) or across it (endwise), C90 a quarter turn from it
    c = np.degrees(np.arctan2(-r, -t)) if endwise else np.degrees(np.arctan2(-t, -r))
    i = intensity_at(dist, c % 360.0, gamma)
    ap = opening.projected_area_m2(c, gamma)
    return float(np.sum(i**2 / (ap * d2 * p**2)))


def background_illuminance(
    zone_lm, flux_lm: float, x_h: float, y_h: float, refl: tuple[float, float, float], spacing_h: float = SPACING_H
) -> float:
    """E_ind (lx) at H = 1 m: the walls' interreflected illuminance from N = XY/S² luminaires of flux Φ."""
    return _background(ten_degree_fractions(zone_lm, flux_lm), flux_lm, x_h, y_h, refl, spacing_h)


def _background(fractions, flux_lm: float, x_h: float, y_h: float, refl, spacing_h: float = SPACING_H) -> float:
    """:func:`background_illuminance` from the zone fractions (:func:`rig.cu.ten_degree_fractions`)."""
    down, phi_d, phi_u = fractions
    rcr = 5.0 * (x_h + y_h) / (x_h * y_h)
    rc, rw, rf = refl
    cav = cavity(rcr, rw, rc, rf, phi_d, phi_u, direct_ratio(down, rcr))
    return cav.wall_indirect(rw) * flux_lm / spacing_h**2


def ugr(glare: float, e_ind: float) -> float | None:
    """UGR = 8 log₁₀(0.25 π Σ / E_ind), None when the background or the glare sum is zero."""
    if not (e_ind > 0 and glare > 0):
        return None
    return 8.0 * math.log10(0.25 * math.pi * glare / e_ind)


def ugr_table(dist: Distribution, zone_lm, flux_lm: float, opening: Opening) -> dict:
    """The ``ugr_table`` key: UGR (rounded to 0.1) per room (:data:`ROOMS_H`) × reflectances
    (:data:`REFLECTANCES`), crosswise and endwise, with the 4H × 8H reference values."""
    out = {"crosswise": [], "endwise": []}
    fractions = ten_degree_fractions(zone_lm, flux_lm)  # the same for every room
    for x_h, y_h in ROOMS_H:
        t, r = layout(x_h, y_h)
        sums = {k: glare_sum(dist, opening, t, r, k == "endwise") for k in out}
        e = [_background(fractions, flux_lm, x_h, y_h, refl) for refl in REFLECTANCES]
        for k in out:
            out[k].append([_r1(ugr(sums[k], ei)) for ei in e])
    ref = ROOMS_H.index(REFERENCE_ROOM)
    return {
        "rooms_h": [list(xy) for xy in ROOMS_H],
        "reflectances": [[round(100 * v) for v in refl] for refl in REFLECTANCES],
        "spacing_h": SPACING_H,
        "crosswise": out["crosswise"],
        "endwise": out["endwise"],
        "reference": {
            "room_h": list(REFERENCE_ROOM),
            "reflectances": [70, 50, 20],
            "crosswise": out["crosswise"][ref][0],
            "endwise": out["endwise"][ref][0],
        },
        "observer_variation": observer_variation(dist, opening, zone_lm, flux_lm),
        "flux_lm": flux_lm,
        "luminous_area_m2": opening.bottom_area_m2,
        "method": (
            "CIE 117 UGR in the CIE 190 standard rooms, S = 0.25H; position index from CIE 117 Table 4.1, "
            "luminaires outside it (H/R > 1.9, T/R > 3, gamma > 85 deg) not summed; "
            "L_b from the zonal cavity flux transfer"
        ),
    }


def format_variation(pair) -> str:
    """[max, min] of an observer-position variation as catalogue tables print it: "+0.1/-0.2"."""
    up, down = pair
    return "—" if up is None else f"{up:+.1f}/{down:+.1f}"


def format_ugr(v: float | None) -> str:
    """A UGR as tables print it: one decimal, "—" where undefined."""
    return "—" if v is None else f"{v:.1f}"


def _r1(x: float | None) -> float | None:
    return None if x is None else math.floor(10.0 * x + 0.5) / 10.0
