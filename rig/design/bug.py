"""The IES TM-15-11 BUG rating (backlight, uplight, glare) of an outdoor luminaire.

Zones (γ from nadir; the front half is the street side, the back half the house side):

======== =========================== ======== ===========================
zone     solid angle                 zone     solid angle
======== =========================== ======== ===========================
FL / BL  front / back, γ 0–30°       FVH/BVH  front / back, γ 80–90°
FM / BM  front / back, γ 30–60°      UL       all C, γ 90–100°
FH / BH  front / back, γ 60–80°      UH       all C, γ 100–180°
======== =========================== ======== ===========================

The street side follows the data's own convention (:data:`STREET_CENTRE_C`): TM-15's forward solid
angle is "0 to 90 degrees vertical, and 270 to 90 degrees horizontal" in front of the luminaire, so
in an IES LM-63 file it is the half centred on H 0° (Photometric Toolbox: "'Street Side' is
considered to be from 0-90 degrees and 270-360 degrees" in IES files); in EULUMDAT files (the CIE
convention) it is the half centred on C 90°, and so in a run, whose C-γ system is the CIE one.

Each rating is the lowest class whose every zone limit (lm) the luminaire keeps, else 5. Limits:
TM-15-11 Addendum A, as reproduced in California's Title 24 Part 6 Tables 130.2-A and 130.2-B and in
CALGreen 5.106.8:

- backlight B0…B4: BH ≤ 110, 500, 1000, 2500, 5000; BM ≤ 220, 1000, 2500, 5000, 8500;
  BL ≤ 110, 500, 1000, 2500, 5000;
- uplight U0…U4: UH ≤ 0, 10, 50, 500, 1000; UL ≤ 0, 10, 50, 500, 1000;
- glare G0…G4: FVH and BVH ≤ 10, 100, 225, 500, 750; FH ≤ 660, 1800, 5000, 7500, 12000;
  BH ≤ 110, 500, 1000, 2500, 5000.

UNVERIFIED (one secondary source only; the public Title 24 reprint could not be read on it): Type V
and V-square luminaires judge BH in the glare rating with the FH limits (``type_v=True``; not the
default, and never chosen by the rig itself).

Each zone's flux is the exact zonal flux of its γ band (the run's own quadrature) split between the
front and back halves in the ratio of a 2° × 0.5° midpoint quadrature of the interpolated I(C, γ).
"""

from __future__ import annotations

import numpy as np

from goniorig.photometry.distribution import Distribution

B_LIMITS = {"BH": (110, 500, 1000, 2500, 5000), "BM": (220, 1000, 2500, 5000, 8500), "BL": (110, 500, 1000, 2500, 5000)}
U_LIMITS = {"UH": (0, 10, 50, 500, 1000), "UL": (0, 10, 50, 500, 1000)}
G_LIMITS = {
    "FVH": (10, 100, 225, 500, 750),
    "BVH": (10, 100, 225, 500, 750),
    "FH": (660, 1800, 5000, 7500, 12000),
    "BH": (110, 500, 1000, 2500, 5000),
}
#: the glare limits for Type V and V-square luminaires (UNVERIFIED: BH judged with the FH limits)
G_LIMITS_TYPE_V = {**G_LIMITS, "BH": G_LIMITS["FH"]}
#: the C (deg) at the centre of the street side, by the data's convention (``Distribution.extra["format"]``)
STREET_CENTRE_C = {"ies": 0.0, "ldt": 90.0, "run": 90.0}
#: how each convention is named in ``bug_rating.method``
CONVENTION = {
    "ies": "IES LM-63: the street side is H 270-90 deg, centred on H 0",
    "ldt": "EULUMDAT (CIE): the street side is C 0-180 deg, centred on C 90",
    "run": "the run's CIE C-gamma system: the street side is C 0-180 deg, centred on C 90",
}
#: the γ bands (deg) of the front/back zones
BANDS = {"L": (0.0, 30.0), "M": (30.0, 60.0), "H": (60.0, 80.0), "VH": (80.0, 90.0)}


def convention_of(dist: Distribution) -> str:
    """ "ies", "ldt" or "run": whose street-side convention the data follow (a Type B or A file read
    from IES is mapped to C-γ, where the CIE convention applies: "run")."""
    fmt = dist.extra.get("format")
    if fmt == "ies" and "native" not in dist.extra:
        return "ies"
    return "ldt" if fmt == "ldt" else "run"


def zone_lumens(dist: Distribution, zone_lm, street_c: float | None = None) -> dict[str, float]:
    """The ten BUG zone fluxes (lm). ``zone_lm(lo, hi)``: flux between cones γ = lo and hi (deg);
    ``street_c``: the C (deg) at the centre of the street side (default: by :func:`convention_of`)."""
    from goniorig.photometry.quantities import intensity_at  # deferred: would load scipy

    if street_c is None:
        street_c = STREET_CENTRE_C[convention_of(dist)]
    c = np.arange(1.0, 360.0, 2.0)
    in_front = np.abs((c - street_c + 180.0) % 360.0 - 180.0) < 90.0
    out: dict[str, float] = {}
    for band, (lo, hi) in BANDS.items():
        g = np.arange(lo + 0.25, hi, 0.5)
        i = intensity_at(dist, c[:, None], g[None, :]) * np.sin(np.radians(g))[None, :]
        per_c = i.sum(axis=1)
        front, total = float(per_c[in_front].sum()), float(per_c.sum())
        share = front / total if total > 0 else 0.5
        lm = zone_lm(lo, hi)
        out[f"F{band}"], out[f"B{band}"] = lm * share, lm * (1.0 - share)
    out["UL"] = zone_lm(90.0, 100.0)
    out["UH"] = zone_lm(100.0, 180.0)
    return out


def _rating(zones: dict[str, float], limits: dict[str, tuple], tol: float) -> int:
    for k in range(5):
        if all(zones[z] <= lim[k] + tol for z, lim in limits.items()):
            return k
    return 5


def ratings(zones: dict[str, float], tol: float = 0.0, type_v: bool = False) -> tuple[int, int, int]:
    """(B, U, G) of the ten zone fluxes (lm): each the lowest class whose limits every zone keeps
    (within ``tol`` lm), else 5; ``type_v``: the glare limits of Type V luminaires (UNVERIFIED)."""
    g_limits = G_LIMITS_TYPE_V if type_v else G_LIMITS
    b, u, g = (_rating(zones, lim, tol) for lim in (B_LIMITS, U_LIMITS, g_limits))
    return b, u, g


def bug_rating(dist: Distribution, zone_lm, flux_lm: float, type_v: bool = False) -> dict:
    """The ``bug_rating`` key: {"rating": "B1 U0 G1", "b", "u", "g", "zones_lm", "street_side",
    "method"}; ``street_side`` is the convention followed ("ies", "ldt" or "run").

    A zone within 10⁻⁶ Φ of a limit counts as within it (so a cut-off luminaire whose interpolant
    leaves a trace above 90° still rates U0)."""
    convention = convention_of(dist)
    zones = zone_lumens(dist, zone_lm, STREET_CENTRE_C[convention])
    b, u, g = ratings(zones, 1e-6 * flux_lm, type_v)
    glare = "; glare with the Type V limits (UNVERIFIED)" if type_v else ""
    return {
        "rating": f"B{b} U{u} G{g}",
        "b": b,
        "u": u,
        "g": g,
        "zones_lm": zones,
        "street_side": convention,
        "method": f"IES TM-15-11 (Addendum A limits, as in Title 24 Tables 130.2-A/B); {CONVENTION[convention]}{glare}",
    }
