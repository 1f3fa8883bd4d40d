"""Analytic test distributions with exactly known flux, beam angle and flux code (derived in each function's docstring).

I(C, γ) = I0·cosˢγ·(1 + a·sin²γ·f(C)) for γ ≤ 90°, 0 beyond, with f of zero mean over C chosen to
respect the file symmetry; exact flux 2π·I0/(s+1). The isotropic source is I0 on the whole sphere,
flux 4π·I0.
"""

from __future__ import annotations

import math

import numpy as np

from goniorig.photometry.distribution import Distribution, Symmetry

SYMMETRIES = {
    # symmetry: (stored C planes, f(C) respecting it)
    Symmetry.AXIAL: (np.array([0.0]), lambda c: 0.0 * c),
    Symmetry.QUADRANT: (np.arange(0.0, 90.01, 15.0), lambda c: np.cos(2 * c)),
    Symmetry.BILATERAL: (np.arange(0.0, 180.01, 15.0), lambda c: np.cos(c)),
    Symmetry.BILATERAL90: (np.arange(90.0, 270.01, 15.0), lambda c: np.sin(c)),
    Symmetry.NONE: (np.arange(0.0, 359.99, 15.0), lambda c: np.cos(c) + 0.5 * np.sin(c)),
}


def spot(
    s: float,
    symmetry: Symmetry = Symmetry.AXIAL,
    step: float = 5.0,
    i0: float = 1000.0,
    a: float = 0.0,
    gamma_max: float = 180.0,
    **kw,
) -> Distribution:
    """Warn spot cosˢ (s = 1: Lambertian) on a γ grid of ``step`` degrees."""
    c, f = SYMMETRIES[symmetry]
    g = np.arange(0.0, gamma_max + 1e-9, step)
    gr, cr = np.radians(g)[None, :], np.radians(c)[:, None]
    cosg = np.cos(np.minimum(gr, np.pi / 2))
    i = i0 * cosg**s * (1 + a * np.sin(gr) ** 2 * f(cr))
    i = np.where(g[None, :] >= 90.0, 0.0, i)
    return Distribution(c, g, i, symmetry, **kw)


def isotropic(symmetry: Symmetry = Symmetry.AXIAL, step: float = 5.0, i0: float = 1000.0 / (4 * math.pi), **kw):
    c, _ = SYMMETRIES[symmetry]
    g = np.arange(0.0, 180.0 + 1e-9, step)
    return Distribution(c, g, np.full((c.size, g.size), i0), symmetry, **kw)


def spot_flux(s: float, i0: float = 1000.0) -> float:
    """Exact flux 2π·I0/(s+1) (lm)."""
    return 2 * math.pi * i0 / (s + 1)


def spot_beam(s: float) -> float:
    """Exact beam angle 2·arccos(0.5^(1/s)) (deg)."""
    return 2 * math.degrees(math.acos(0.5 ** (1 / s)))


def spot_field(s: float) -> float:
    """Exact field angle 2·arccos(0.1^(1/s)) (deg)."""
    return 2 * math.degrees(math.acos(0.1 ** (1 / s)))


def spot_flux_code(s: float) -> list[int]:
    """Exact CIE flux code of a cosˢ downlight: Φ(0..γ)/Φ_down = 1 − cos^(s+1) γ."""
    return [math.floor(100 * (1 - x ** (s + 1)) + 0.5) for x in (0.75, 0.5, 0.25)] + [100, 100]


def zonal_constant_flux(dist: Distribution) -> float:
    """The industry's zonal-constant method (IES LM-63 practice, as AGi32 documents it), for comparison."""
    c, v = dist.expanded()
    g = dist.gamma_deg
    edges = np.clip(np.concatenate([[g[0]], 0.5 * (g[1:] + g[:-1]), [g[-1]]]), 0, 180)
    zc = 2 * np.pi * (np.cos(np.radians(edges[:-1])) - np.cos(np.radians(edges[1:])))
    if c.size == 1:
        w = np.ones(1)
    else:
        cc = np.append(c, c[0] + 360.0)
        widths = np.diff(cc)
        w = 0.5 * (widths + np.roll(widths, 1)) / 360.0
    return float(w @ v @ zc)
