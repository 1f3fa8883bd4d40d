"""The IES spacing criterion: how far apart, in mounting heights, the luminaires of a regular array
can be before the work plane's direct illuminance sags between them.

With luminaires at mounting height h above the work plane, the horizontal illuminance from one
luminaire at horizontal offset (x, y) is E = I(C, γ)·cos³γ / h² with tan γ = √(x² + y²)/h and C the
azimuth of (x, y) from C0. SC is the smallest S/h at which the illuminance at the test point, from
the luminaires around it, falls to the illuminance directly below one, from that one, I(0, 0):

- 0–180 (and 90–270): two luminaires a distance S apart along the C0–C180 (C90–C270) direction,
  the test point midway, tan γ = S/(2h);
- diagonal: four luminaires on the corners of a square of side S (sides along C0 and C90), the test
  point at its centre: the four directions C = 45°, 135°, 225°, 315°, tan γ = S/(√2 h).

Two conventions for the two-luminaire planes (:data:`CONVENTIONS`):

- ``"toolbox"`` (the default): the convention of the values the industry's tables print. Photometric
  Toolbox reproduces its published spacing criteria by doubling one half-plane, 2·I(C0, γ) for
  0–180 and 2·I(C90, γ) for 90–270 (the diagonal from its four directions), and stepping the result
  up to the next 0.02 (worked out against its printed values);
- ``"both_halves"``: the two opposite half-planes, I(C0, γ) + I(C180, γ) (and C90 + C270), as the
  physical two-luminaire array has it, rounded to 0.01 (``spacing_criterion_both_halves``).

On a symmetric luminaire the two agree up to the step. A bare Lambertian downlight,
I = I₀ cos γ, gives 2√(√2 − 1) = 1.287 in both planes (1.30 stepped) and √2 = 1.414 on the
diagonal (1.42 stepped), derived in the tests.
"""

from __future__ import annotations

import math

import numpy as np

from goniorig.photometry.distribution import Distribution

#: the largest spacing-to-mounting-height ratio searched
MAX_RATIO = 4.0
_STEP = 0.001
#: the step the toolbox convention rounds up to
TOOLBOX_STEP = 0.02

#: per convention, for each plane: (C angles of the luminaires seen from the test point, each with
#: its weight; distance to the point per unit S)
CONVENTIONS = {
    "toolbox": {
        "0-180": (((0.0, 2.0),), 0.5),
        "90-270": (((90.0, 2.0),), 0.5),
        "diagonal": (((45.0, 1.0), (135.0, 1.0), (225.0, 1.0), (315.0, 1.0)), 1.0 / math.sqrt(2.0)),
    },
    "both_halves": {
        "0-180": (((0.0, 1.0), (180.0, 1.0)), 0.5),
        "90-270": (((90.0, 1.0), (270.0, 1.0)), 0.5),
        "diagonal": (((45.0, 1.0), (135.0, 1.0), (225.0, 1.0), (315.0, 1.0)), 1.0 / math.sqrt(2.0)),
    },
}
#: how ``spacing_criterion_notes`` names each convention
CONVENTION_NOTES = {
    "toolbox": (
        "Photometric Toolbox's convention (the industry's printed tables): one half-plane doubled, "
        "2*I(C0) and 2*I(C90), stepped up to the next 0.02"
    ),
    "both_halves": "both opposite half-planes, I(C0) + I(C180) and I(C90) + I(C270), rounded to 0.01",
}


def spacing_criterion(
    dist: Distribution, convention: str = "toolbox"
) -> tuple[dict[str, float | None], dict[str, str]]:
    """({"0-180": SC, "90-270": SC, "diagonal": SC}, notes): the notes give the reason for any None
    and, under ``"convention"``, the convention used (:data:`CONVENTIONS`)."""
    from goniorig.photometry.quantities import intensity_at  # deferred: would load scipy

    below = float(intensity_at(dist, 0.0, 0.0))
    ratios = np.arange(_STEP, MAX_RATIO + _STEP / 2, _STEP)
    out: dict[str, float | None] = {}
    notes: dict[str, str] = {}
    for name, (dirs, reach) in CONVENTIONS[convention].items():
        if not below > 0:
            out[name] = None
            notes[name] = "no intensity at nadir, so the illuminance below a luminaire is zero"
            continue
        e = _between(dist, dirs, reach, ratios, below)
        low = np.nonzero(e < below)[0]
        if low.size == 0:
            out[name] = None
            notes[name] = f"the illuminance between the luminaires stays above that below one up to S/h = {MAX_RATIO:g}"
            continue
        i = int(low[0])
        if i > 0:
            r0, r1, e0, e1 = ratios[i - 1], ratios[i], e[i - 1], e[i]
        else:  # at S = 0 the luminaires coincide: the point gets Σ w times the nadir illuminance
            r0, r1, e0, e1 = 0.0, ratios[0], sum(w for _, w in dirs) * below, e[0]
        sc = float(r0 + (r1 - r0) * (e0 - below) / (e0 - e1))
        out[name] = _stepped(sc) if convention == "toolbox" else round(sc, 2)
    notes["convention"] = CONVENTION_NOTES[convention]
    return out, notes


#: the S/h values whose illuminance :func:`_between` computes at once, from the smallest up
RATIO_CHUNK = 250


def _between(dist: Distribution, dirs, reach: float, ratios: np.ndarray, below: float) -> np.ndarray:
    """The illuminance at the test point (relative: Σ w·I(C, γ)·cos³γ, tan γ = reach·S/h) for the
    first of ``ratios`` up to the chunk of :data:`RATIO_CHUNK` in which it first falls below
    ``below``, or for all of them: the values beyond are never read, and a typical criterion (S/h
    1–2) needs a third to a half of the search. Each value is computed as over the whole range."""
    from goniorig.photometry.quantities import intensity_at  # deferred: would load scipy

    cs, ws = np.array([c for c, _ in dirs], dtype=float), np.array([w for _, w in dirs], dtype=float)
    parts: list[np.ndarray] = []
    for k in range(0, ratios.size, RATIO_CHUNK):
        gamma = np.degrees(np.arctan(reach * ratios[k : k + RATIO_CHUNK]))
        # every direction's intensities in one call: the planes' γ interpolants are evaluated once
        e = np.sum(ws[:, None] * intensity_at(dist, cs[:, None], gamma[None, :]), axis=0)
        e = e * np.cos(np.radians(gamma)) ** 3
        parts.append(e)
        if np.any(e < below):
            break
    return np.concatenate(parts)


def _stepped(sc: float) -> float:
    """Up to the next multiple of :data:`TOOLBOX_STEP` (a value on a step stays)."""
    k = math.ceil(round(sc / TOOLBOX_STEP, 6))
    return round(k * TOOLBOX_STEP, 2)
