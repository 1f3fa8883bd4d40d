"""Photometry of a measured or file distribution: intensity, flux, zones, beam, flux code, isolux.

Conventions (docs/reference.md, Conventions): Type C coordinates, γ = 0 at nadir; I in cd, Φ in lm, E in lx, angles in
degrees at the interface. Formulas:

- intensity from illuminance: I = E·d² / cos θᵢ (photometric distance law, CIE ILV 17-25-104);
- total flux: Φ = ∫₀^2π ∫ I(C, γ) sin γ dγ dC;
- horizontal illuminance at height h: E_h = I(C, γ)·cos³γ / h².

Flux quadrature. The industry's zonal-constant method gives each sample the ring between the
midpoints to its neighbours; on a 5° grid it errs by +0.6 % for cos²⁰ and +2.9 % for cos¹⁰⁰.
Here each γ row is first integrated over C with a periodic cubic spline, J(γ) = ∫ I dC, then J is
interpolated in γ with a kink-aware cubic (:mod:`rig.interp`, zero slope at the poles where J is
even) and J·sin γ is integrated exactly. Two interpolants are tried, of I and of log I; the one whose
flux changes least when every other γ sample is dropped is used.

Its stated discretisation uncertainty combines, in quadrature: Richardson's estimate of the error
from halving the γ grid and, separately, the C planes (:func:`richardson_u`: the order the grids
show, Roache's safety factor); the spread of the admissible readings of the same data (the other
cubic, straight lines between the samples, the trapezoid over C; a reading the data show inferior
is left out), as a rectangular bound; and, where the beam is narrower than the grid, the flux the
interpolant puts in the peak's cell (:func:`_unresolved_u`). benchmarks/u_calibration.py measures
it against 57 distributions of known flux on grids of 1° to 22.5°.

Size (over 600 lines): the flux quadrature and its uncertainty terms share the γ and C interpolants
and their halvings; split, each would recompute them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from goniorig.errors import DataError
from goniorig.photometry.distribution import Distribution
from goniorig.photometry.interp import Piecewise, gamma_profile, zero_breaks

#: Zones of the zonal lumen summary (deg), as IES test reports print them (0–30 … 0–180, with the
#: 60–90 glare zone and the 70–100 and 90–120 zones around the horizontal), then the 10° zones.
SUMMARY_ZONES = (
    (0, 30),
    (0, 40),
    (0, 60),
    (0, 90),
    (60, 90),
    (70, 100),
    (90, 120),
    (90, 130),
    (90, 150),
    (90, 180),
    (0, 180),
)
TEN_DEGREE_ZONES = tuple((a, a + 10) for a in range(0, 180, 10))

#: CIE 52 flux-code cone half-angles: arccos 0.75, 0.5, 0.25 (equal solid-angle quarters), deg.
CIE_CONES_DEG = tuple(math.degrees(math.acos(x)) for x in (0.75, 0.5, 0.25))


def intensity_from_illuminance(illuminance_lx, distance_m, cos_incidence=1.0):
    """Luminous intensity I = E·d² / cos θᵢ (cd) from illuminance E (lx) at distance d (m).

    ``cos_incidence`` is the cosine of the angle between the meter's normal and the direction to
    the photometric centre. Valid in the far field (d ≥ 5× the luminous dimension).
    """
    e = np.asarray(illuminance_lx, dtype=float)
    d = np.asarray(distance_m, dtype=float)
    c = np.asarray(cos_incidence, dtype=float)
    if np.any(d <= 0):
        raise DataError("distance must be positive")
    if np.any(c <= 0):
        raise DataError("cosine of incidence must be positive (the meter must face the source)")
    return e * d**2 / c


def horizontal_illuminance(intensity_cd, gamma_deg, height_m):
    """Horizontal illuminance E_h = I·cos³γ / h² (lx) on a plane a height h (m) below the source."""
    if np.any(np.asarray(height_m) <= 0):
        raise DataError("mounting height must be positive")
    g = np.radians(np.asarray(gamma_deg, dtype=float))
    return np.asarray(intensity_cd, dtype=float) * np.cos(g) ** 3 / np.asarray(height_m, dtype=float) ** 2


def illuminance_on_plane(dist: Distribution, x_m, y_m, height_m: float):
    """E_h (lx) at points (x, y) of a horizontal plane h below the luminaire (aimed down, no tilt).

    r = √(x²+y²), γ = atan(r/h), C = atan2(y, x) (counter-clockwise from C0), E_h = I(C, γ) cos³γ / h².
    """
    x, y = np.broadcast_arrays(np.asarray(x_m, dtype=float), np.asarray(y_m, dtype=float))
    gamma = np.degrees(np.arctan2(np.hypot(x, y), height_m))
    c = np.degrees(np.arctan2(y, x)) % 360.0
    return horizontal_illuminance(intensity_at(dist, c, gamma), gamma, height_m)


# ---------------------------------------------------------------- integration over C


def _periodic_c_spline(c_deg: np.ndarray, v: np.ndarray):
    """Periodic cubic spline over C (radians) of rows v (shape nc × ...), or None if too few planes."""
    if c_deg.size < 3:
        return None
    c = np.radians(np.append(c_deg, c_deg[0] + 360.0))
    vv = np.concatenate([v, v[:1]], axis=0)
    from scipy.interpolate import CubicSpline  # (here: importing scipy costs a second at every start)

    return CubicSpline(c, vv, bc_type="periodic", axis=0)


def c_weights(c_full: np.ndarray) -> np.ndarray:
    """Each plane's weight (rad) in the periodic trapezoid over C: half the gaps to its neighbours."""
    widths = np.radians(np.diff(np.append(c_full, c_full[0] + 360.0)))
    return 0.5 * (widths + np.roll(widths, 1))


def c_integrated(c_full: np.ndarray, cd_full: np.ndarray) -> np.ndarray:
    """J(γ) = ∫₀^2π I(C, γ) dC (cd·rad) for each γ, from planes on the full circle.

    One plane: 2π·I. Two: the periodic trapezoid. Three or more: the exact integral of the periodic
    cubic spline through them (non-uniform C allowed).
    """
    if c_full.size == 1:
        return 2 * np.pi * cd_full[0]
    spl = _periodic_c_spline(c_full, cd_full)
    if spl is None:
        return c_weights(c_full) @ cd_full
    return spl.integrate(np.radians(c_full[0]), np.radians(c_full[0]) + 2 * np.pi)


#: the values :func:`intensity_at` holds at once (the planes' weights and values at each direction):
#: larger requests go in chunks, so a fine grid's memory stays bounded (about 16 MB a chunk)
INTENSITY_CHUNK_VALUES = 2_000_000


def intensity_at(dist: Distribution, c_deg, gamma_deg):
    """I(C, γ) in cd at arbitrary directions: periodic cubic in C, kink-aware cubic in γ.

    Each plane's γ interpolant is evaluated at the distinct γ asked (a grid asks few), then the
    periodic cubic through the planes at each C (its weights, :attr:`Distribution.c_basis`)."""
    c, g = np.broadcast_arrays(np.asarray(c_deg, dtype=float) % 360.0, np.asarray(gamma_deg, dtype=float))
    shape = c.shape
    c, g = c.ravel(), g.ravel()
    profiles = dist.gamma_profiles
    chunk = max(256, INTENSITY_CHUNK_VALUES // (2 * profiles.planes))
    gu, inv = np.unique(g, return_inverse=True)
    shared = gu.size <= chunk  # the planes at every distinct γ at once, else chunk by chunk
    cols_u = profiles(gu) if shared else None
    out = np.empty(c.size)
    for k in range(0, c.size, chunk):
        part = slice(k, k + chunk)
        cols = cols_u[:, inv[part]] if shared else profiles(g[part])
        out[part] = _across_c(dist, c[part], cols)
    return np.maximum(out, 0.0).reshape(shape)


def _across_c(dist: Distribution, c: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """I at each C (deg, in [0, 360)) from every plane's value at that direction's γ (``cols``,
    planes × directions): the periodic cubic through the planes, or linear between two."""
    if cols.shape[0] == 1:
        return cols[0]
    c_full, _ = dist.expanded()
    cr = np.where(c < c_full[0], c + 360.0, c)
    basis = dist.c_basis
    if basis is None:  # two planes: linear between them, periodic
        cc = np.append(c_full, c_full[0] + 360.0)
        idx = np.clip(np.searchsorted(cc, cr, side="right") - 1, 0, cc.size - 2)
        pts = np.arange(c.size)
        vv = np.concatenate([cols, cols[:1]], axis=0)
        frac = (cr - cc[idx]) / (cc[idx + 1] - cc[idx])
        return vv[idx, pts] * (1 - frac) + vv[idx + 1, pts] * frac
    weights = basis(np.radians(cr))  # (directions, planes)
    return np.einsum("pj,jp->p", weights, cols)


def plane(dist: Distribution, c_deg: float) -> np.ndarray:
    """Intensities (cd) at every stored γ of the half-plane at azimuth C (interpolated in C if needed)."""
    c_full, cd_full = dist.expanded()
    c = c_deg % 360.0
    hit = np.nonzero(np.abs(c_full - c) < 1e-9)[0]
    if hit.size:
        return cd_full[hit[0]].copy()
    if c_full.size == 1:
        return cd_full[0].copy()
    spl = _periodic_c_spline(c_full, cd_full)
    if spl is None:
        cc = np.append(c_full, c_full[0] + 360.0)
        vv = np.concatenate([cd_full, cd_full[:1]], axis=0)
        return np.array([np.interp(c, cc, vv[:, j]) for j in range(vv.shape[1])])
    cr = np.radians(c if c >= c_full[0] else c + 360.0)
    return np.maximum(spl(cr), 0.0)


# ---------------------------------------------------------------- flux


def _gamma_profile(gamma_deg, values, mode: str) -> Piecewise:
    return gamma_profile(gamma_deg, values, mode)


def _half_indices(values: np.ndarray) -> np.ndarray:
    """Every other sample, always keeping the ends and the kink (zero-boundary) samples."""
    n = values.size
    keep = set(range(0, n, 2)) | set(zero_breaks(values))
    return np.array(sorted(keep))


def _sin(t):
    return np.sin(t)


@dataclass(frozen=True)
class FluxResult:
    """Total flux and its parts.

    Attributes:
        flux_lm: Φ over the sampled γ range (lm).
        u_lm: discretisation uncertainty (lm), None when the grid is too coarse to halve.
        down_lm, up_lm: flux below / above γ = 90°.
        mode: the γ interpolant used ('linear' or 'log').
        profile: the interpolant of J(γ) = ∫ I dC, for zonal integrals.
    """

    flux_lm: float
    u_lm: float | None
    down_lm: float
    up_lm: float
    mode: str
    profile: Piecewise

    def zone(self, lo_deg: float, hi_deg: float) -> float:
        """Flux (lm) emitted between cones γ = lo and γ = hi."""
        return self.profile.integral(lo_deg, hi_deg, _sin)


def _flux_of(gamma_deg, j, mode) -> tuple[float, Piecewise]:
    p = _gamma_profile(gamma_deg, j, mode)
    return p.integral(0.0, 180.0, _sin), p


#: Richardson's estimate of a quadrature's error from its change e on halving the grid, e/(2^p − 1),
#: with the order p that three successive grids show, log₂(e_2h / e_h), within ORDER_BOUNDS (1: far
#: from resolving the distribution; 4: the cubics' order on a grid that resolves it); p =
#: ORDER_UNOBSERVED with two grids only, and at most that where the coarsest of the three has a step
#: beyond COARSEST_RESOLVING_DEG (its change tells nothing of the asymptotic order); times
#: SAFETY_FACTOR, Roache's 1.25 for three grids (the grid convergence index, P. J. Roache, "Quantification
#: of uncertainty in computational fluid dynamics", Annu. Rev. Fluid Mech. 29, 1997). The values are
#: the ones benchmarks/u_calibration.py measures calibrated.
ORDER_BOUNDS = (1.0, 4.0)
ORDER_UNOBSERVED = 2.0
COARSEST_RESOLVING_DEG = 20.0
SAFETY_FACTOR = 1.25
#: the third grid (a quarter of the samples) is used only with at least this many γ samples
MIN_THIRD_SAMPLES = 5


def richardson_u(levels: list[float], coarsest_deg: float = 0.0) -> float | None:
    """The discretisation uncertainty (lm) of the first of Φ on successively halved grids
    [Φ_h, Φ_2h, Φ_4h] (the last may be missing): SAFETY_FACTOR·e/(2^p − 1) with e = |Φ_h − Φ_2h| and
    p as :data:`ORDER_BOUNDS` says; ``coarsest_deg``: the largest step of the coarsest grid. None
    with fewer than two levels."""
    if len(levels) < 2:
        return None
    e = abs(levels[0] - levels[1])
    if e == 0:
        return 0.0
    lo, hi = ORDER_BOUNDS
    p = ORDER_UNOBSERVED
    if len(levels) >= 3 and levels[2] != levels[1]:
        p = min(max(math.log2(abs(levels[1] - levels[2]) / e), lo), hi)
        if coarsest_deg > COARSEST_RESOLVING_DEG:
            p = min(p, ORDER_UNOBSERVED)
    return SAFETY_FACTOR * e / (2**p - 1)


def _gamma_levels(g, j, mode: str) -> tuple[list[float], float]:
    """Φ (lm) of J(γ) on the γ grid and on its successive halvings (every other sample, the ends and
    the kinks kept, :func:`_half_indices`) while a halving leaves three or more samples (five for
    the third grid) and drops one; and the largest γ step of the coarsest grid (deg)."""
    idx = np.arange(g.size)
    levels = [_flux_of(g, j, mode)[0]]
    while len(levels) < 3:
        half = idx[_half_indices(j[idx])]
        if half.size < 3 or half.size >= idx.size or (len(levels) == 2 and half.size < MIN_THIRD_SAMPLES):
            break
        idx = half
        levels.append(_flux_of(g[idx], j[idx], mode)[0])
    return levels, float(np.max(np.diff(g[idx])))


def _c_levels(g, c_full, cd_full, mode: str, phi: float) -> list[float]:
    """Φ (lm) from the C planes (``phi``, already integrated) and from every other plane, then every
    fourth (down to one plane)."""
    sel = np.arange(c_full.size)
    levels = [phi]
    while len(levels) < 3 and sel.size >= 2:
        sel = sel[::2]
        levels.append(_flux_of(g, c_integrated(c_full[sel], cd_full[sel]), mode)[0])
    return levels


def _unresolved_u(g, c_full, cd_full, j, prof) -> float:
    """Where the grid does not resolve the beam (the brightest sample's neighbours on the grid all
    below half of it, as :func:`rig.checks.resolution_warning` judges), the flux the interpolant puts
    between the peak's neighbouring γ nodes, in the peak plane's share of the C circle, is not
    determined by the samples: anything from about none of it to all of it. Its standard
    uncertainty, as a rectangular spread over that range: Φ_cell/√3 (lm). 0 for a resolved beam."""
    i, k = np.unravel_index(int(np.argmax(cd_full)), cd_full.shape)
    peak = float(cd_full[i, k])
    if peak <= 0:
        return 0.0
    near = [cd_full[i, m] for m in (k - 1, k + 1) if 0 <= m < g.size]
    if g[k] not in (0.0, 180.0) and c_full.size > 2:
        near += [cd_full[(i - 1) % c_full.size, k], cd_full[(i + 1) % c_full.size, k]]
    if not near or max(near) >= 0.5 * peak:
        return 0.0
    lo, hi = float(g[max(k - 1, 0)]), float(g[min(k + 1, g.size - 1)])
    share = 1.0
    if c_full.size > 1 and j[k] > 0:
        share = min(1.0, float(c_weights(c_full)[i] * peak / j[k]))
    return prof.integral(lo, hi, _sin) * share / math.sqrt(3)


def flux(dist: Distribution, measured: bool = False) -> FluxResult:
    """Total luminous flux Φ = ∫ I dΩ (lm) of a gridded distribution; see the module docstring.

    ``measured``: the intensities are a scan's, each with its reading noise. The changes on halving
    the grid then carry that noise (which the run's budget states apart), so no order of convergence
    can be read from them: the discretisation term is the former rule, the change on halving γ and,
    with 8 planes or more, C, each divided by 2² − 1, with the spread of the other γ cubic and the C
    trapezoid. (Its calibration against scans of known truth is issue 24's scan budget.)"""
    g = dist.gamma_deg
    c_full, cd_full = dist.expanded()
    j = c_integrated(c_full, cd_full)
    if not np.any(j > 0):
        raise DataError("the distribution has no light: every intensity is zero")
    tried = {}  # mode: (change on halving γ, Φ, profile, Φ on the halvings), for each admissible γ interpolant
    rings = {}  # modes whose interpolant dips below zero (a cubic ringing across a coarse grid)
    fine = np.linspace(g[0], g[-1], 721)
    for mode in ("linear", "log"):
        phi, prof = _flux_of(g, j, mode)
        if mode == "log" and not prof.log_ok:
            continue
        levels = _gamma_levels(g, j, mode)
        tried[mode] = (abs(levels[0][0] - levels[0][1]) if len(levels[0]) > 1 else math.inf, phi, prof, levels)
        rings[mode] = float(np.min(prof(fine))) < -1e-3 * float(np.max(j))
    if any(not r for r in rings.values()):  # an interpolant that stays non-negative is preferred
        tried = {m: v for m, v in tried.items() if not rings[m]}
    mode = min(tried, key=lambda m: tried[m][0])
    change, phi, prof, levels = tried[mode]
    u = None
    if len(levels[0]) > 1:
        c_levels = _c_levels(g, c_full, cd_full, mode, phi)
        spread = _interpolant_spread(g, j, c_full, cd_full, mode, tried, c_levels, measured)
    if measured and len(levels[0]) > 1:
        u_c = abs(phi - c_levels[1]) / 3 if c_full.size >= 8 else 0.0
        u = math.sqrt((change / 3) ** 2 + u_c**2 + spread**2 / 3)
    elif len(levels[0]) > 1:
        u_g = richardson_u(*levels)
        u_c = richardson_u(c_levels) or 0.0
        u = math.sqrt(u_g**2 + u_c**2 + spread**2 / 3 + _unresolved_u(g, c_full, cd_full, j, prof) ** 2)
        u = max(u, 1e-9 * abs(phi))  # the quadrature's own rounding
    down = prof.integral(0.0, 90.0, _sin)
    return FluxResult(flux_lm=phi, u_lm=u, down_lm=down, up_lm=phi - down, mode=mode, profile=prof)


def _interpolant_spread(g, j, c_full, cd_full, mode: str, tried: dict, c_levels: list[float], measured: bool) -> float:
    """The largest change of Φ (lm) when an admissible interpolant replaces the one used.

    Candidates: in γ the other cubic (of I, or of log I where I > 0) and straight lines between the
    samples; in C the periodic trapezoid (piecewise linear between planes) instead of the periodic
    cubic spline. A candidate is admissible unless the data show it inferior: its own change on
    halving the grid is more than 3 × the used interpolant's. So where the grid leaves the reading of
    the data open (a coarse γ step, 45° C planes), the readings' spread shows in the stated
    uncertainty (taken as a rectangular bound, /√3, by :func:`flux`), while a grid that resolves the
    distribution keeps it small. ``tried``: {mode: (change on halving γ, Φ, profile, levels)} of the
    γ cubics :func:`flux` tried; ``j``: J(γ) of the C planes; ``c_levels``: Φ of the planes and of
    their halvings (:func:`_c_levels`). ``measured`` (:func:`flux`): no straight lines, and the
    trapezoid judged only with 8 planes or more.
    """
    change, phi = tried[mode][0], tried[mode][1]
    floor = max(change, 1e-12 * phi)
    candidates = [(v[0], v[1]) for m, v in tried.items() if m != mode]
    lines = [] if measured else _gamma_levels(g, j, "lines")[0]
    if len(lines) > 1:
        candidates.append((abs(lines[0] - lines[1]), lines[0]))
    spread = max((abs(p - phi) for ch, p in candidates if ch <= 3 * floor), default=0.0)
    if c_full.size >= 3:
        trap = _c_trapezoid_levels(g, c_full, cd_full, mode)
        admissible = (
            len(trap) < 2
            or (measured and c_full.size < 8)
            or abs(trap[0] - trap[1]) <= 3 * max(abs(c_levels[0] - c_levels[1]), 1e-12 * phi)
        )
        if admissible:
            spread = max(spread, abs(trap[0] - phi))
    return spread


def _c_trapezoid_levels(g, c_full, cd_full, mode: str) -> list[float]:
    """Φ (lm) by the periodic trapezoid over C: from every plane, and from every other plane."""
    levels = [_flux_of(g, c_weights(c_full) @ cd_full, mode)[0]]
    sel = np.arange(c_full.size)[::2]
    if sel.size >= 2:
        levels.append(_flux_of(g, c_weights(c_full[sel]) @ cd_full[sel], mode)[0])
    return levels


def flux_scattered(directions, intensity_cd, hemisphere: bool = False) -> float:
    """Flux (lm) from intensities at scattered unit directions, weighted by spherical Voronoi cells.

    ``directions``: (n, 3) vectors (normalised here). With ``hemisphere=True`` the points are taken to
    cover one hemisphere (z ≤ 0, or z ≥ 0) and the flux is that hemisphere's: each point is mirrored
    through the equator so the cells end at it; points on the equator keep half their cell.
    """
    p = np.asarray(directions, dtype=float)
    i = np.asarray(intensity_cd, dtype=float).reshape(-1)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] != i.size:
        raise DataError("directions must be (n, 3) with one intensity per direction")
    if p.shape[0] < 4:
        raise DataError("need at least 4 directions")
    p = p / np.linalg.norm(p, axis=1, keepdims=True)
    weight = np.ones(i.size)
    pts = p
    if hemisphere:
        z = p[:, 2]
        if np.any(z > 1e-9) and np.any(z < -1e-9):
            raise DataError("hemisphere=True needs every direction on one side of the equator")
        on_eq = np.abs(z) <= 1e-9
        mirror = p[~on_eq] * np.array([1.0, 1.0, -1.0])
        pts = np.vstack([p, mirror])
        weight = np.where(on_eq, 0.5, 1.0)
    _check_distinct(pts)
    return float(np.sum(weight * voronoi_areas(pts)[: i.size] * i))


def voronoi_areas(points: np.ndarray) -> np.ndarray:
    """Solid angle (sr) of each unit vector's spherical Voronoi cell; DataError if degenerate."""
    from scipy.spatial import SphericalVoronoi  # deferred: would load scipy

    try:
        return SphericalVoronoi(points, radius=1.0).calculate_areas()
    except ValueError as exc:  # e.g. all directions in one plane
        raise DataError(f"the directions cannot be weighted: {exc}") from None


def _check_distinct(pts: np.ndarray) -> None:
    key = np.round(pts, 9)
    if np.unique(key, axis=0).shape[0] != key.shape[0]:
        raise DataError("directions must be distinct (a repeated direction has no Voronoi cell)")


# ---------------------------------------------------------------- zones, beam, flux code


def zonal_lumens(fr: FluxResult) -> dict[str, float]:
    """Zonal lumen summary (:data:`SUMMARY_ZONES`) and the 10° zones, keyed "lo-hi", in lm:
    Φ(γ₁, γ₂) = ∫_{γ₁}^{γ₂} J(γ) sin γ dγ with J(γ) = ∫ I dC."""
    zones = {f"{a}-{b}": fr.zone(a, b) for a, b in SUMMARY_ZONES}
    zones.update({f"{a}-{b}": fr.zone(a, b) for a, b in TEN_DEGREE_ZONES})
    return zones


def zonal_percent(zones: dict[str, float], flux_lm: float, lamp_lumens: float | None) -> dict[str, dict]:
    """Each zone's share (%) of the luminaire's flux, and of the lamps' rated flux where the file
    gives one (relative photometry, as the "% lamp" column of a zonal lumen summary), else None."""
    lamp = lamp_lumens if lamp_lumens and lamp_lumens > 0 else None
    return {
        z: {
            "luminaire": 100.0 * lm / flux_lm if flux_lm > 0 else None,
            "lamp": 100.0 * lm / lamp if lamp else None,
        }
        for z, lm in zones.items()
    }


def cie_flux_code(fr: FluxResult, lamp_lumens: float | None) -> list[int]:
    """CIE 52 flux code N1…N5 (integers, %).

    N1, N2, N3: downward flux within cones of 41.41°, 60°, 75.52° as % of the downward flux;
    N4 = DLOR/LOR (% of the luminaire flux that goes down); N5 = LOR (% of lamp flux; 100 for absolute
    photometry).
    """
    if fr.down_lm <= 0:
        n123 = [0, 0, 0]
    else:
        n123 = [_round(100 * fr.zone(0.0, a) / fr.down_lm) for a in CIE_CONES_DEG]
    n4 = _round(100 * fr.down_lm / fr.flux_lm)
    n5 = 100 if lamp_lumens is None else _round(100 * fr.flux_lm / lamp_lumens)
    return [*n123, n4, n5]


def _round(x: float) -> int:
    return int(math.floor(x + 0.5))


def efficacy(flux_lm: float, input_watts: float | None) -> float | None:
    """Luminous efficacy Φ / P (lm/W); None when the input power is unknown or zero."""
    if input_watts is None or input_watts <= 0:
        return None
    return flux_lm / input_watts


@dataclass(frozen=True)
class BeamAngles:
    """Beam (50 %) and field (10 %) full angles in deg, per plane pair; None where undefined.

    ``reasons`` says why an angle is None, keyed "beam C0-C180", "field C90-C270" and so on.
    Every angle is in [0°, 360°].
    """

    beam: dict[str, float | None]
    field: dict[str, float | None]
    reasons: dict[str, str] = dataclasses.field(default_factory=dict)


PLANE_PAIRS = {"C0-C180": (0.0, 180.0), "C90-C270": (90.0, 270.0)}


def beam_angles(dist: Distribution, definition: str = "IES", mode: str = "linear") -> BeamAngles:
    """Beam and field angles in the C0–C180 and C90–C270 planes.

    IES: the full angle between the directions where I falls to 50 % (beam) or 10 % (field) of the
    plane pair's maximum. CIE (S 017, 17-27-077): of the centre-beam intensity (on the axis).
    The axis is nadir, or zenith for a luminaire that sends most of its flux up. On each side of
    the axis the edge is the first crossing below the threshold beyond that side's maximum (within
    90° of the axis), found on a 0.005° grid of the cubic interpolant. The angle is None, with the
    reason, when a side never drops below the threshold, or when the side's maximum within 90° of
    the axis is already below it (the light is not a beam about this axis).
    """
    if definition not in ("IES", "CIE"):
        raise ValueError("definition must be 'IES' or 'CIE'")
    c_full, cd_full = dist.expanded()
    j = c_integrated(c_full, cd_full)
    g = dist.gamma_deg
    down = _gamma_profile(g, j, "linear").integral(0, 90, _sin)
    up = _gamma_profile(g, j, "linear").integral(90, 180, _sin)
    zenith_axis = up > down
    beam, fld, reasons = {}, {}, {}
    for name, (c1, c2) in PLANE_PAIRS.items():
        t, prof = _great_circle_profile(g, plane(dist, c1), plane(dist, c2), zenith_axis, mode)
        fine = np.arange(t[0], t[-1] + 1e-9, 0.005)
        v = prof(fine)
        ref = float(v.max()) if definition == "IES" else float(prof(np.array([0.0]))[0])
        for label, frac, out in (("beam", 0.5, beam), ("field", 0.1, fld)):
            if not ref > 0:
                out[name] = None
                reasons[f"{label} {name}"] = (
                    "no intensity on the axis" if definition == "CIE" else "no intensity in this plane pair"
                )
                continue
            out[name], why = _full_angle(fine, v, frac * ref, (c1, c2))
            if why:
                reasons[f"{label} {name}"] = why.replace("THRESHOLD", f"{100 * frac:.0f} %")
    return BeamAngles(beam=beam, field=fld, reasons=reasons)


def plane_pair_profile(dist: Distribution, c_a: float, c_b: float):
    """(signed γ samples, interpolant) along the great circle of planes C = c_a (γ ≥ 0) and c_b (γ < 0)."""
    mode = flux(dist).mode
    return _great_circle_profile(dist.gamma_deg, plane(dist, c_a), plane(dist, c_b), False, mode)


def _great_circle_profile(g, side_a, side_b, zenith_axis: bool, mode: str):
    """Profile along the great circle through the axis: t ≥ 0 on plane a, t < 0 on plane b (deg)."""
    alpha = 180.0 - g[::-1] if zenith_axis else g
    a = side_a[::-1] if zenith_axis else side_a
    b = side_b[::-1] if zenith_axis else side_b
    if alpha[0] < 1e-9:  # both planes meet on the axis: one sample there
        t = np.concatenate([-alpha[:0:-1], alpha])
        y = np.concatenate([b[:0:-1], [0.5 * (a[0] + b[0])], a[1:]])
    else:
        t = np.concatenate([-alpha[::-1], alpha])
        y = np.concatenate([b[::-1], a])
    prof = Piecewise(t, y, mode="linear")
    if mode == "log":
        lp = Piecewise(t, y, mode="log")
        if lp.log_ok:
            prof = lp
    return t, prof


def _full_angle(t: np.ndarray, v: np.ndarray, threshold: float, planes=(0.0, 180.0)):
    """(full angle in [0°, 360°] or None, the reason when None)."""
    centre = int(np.argmin(np.abs(t)))
    right, why_r = _edge(t[centre:], v[centre:], threshold)
    left, why_l = _edge(-t[centre::-1], v[centre::-1], threshold)
    if why_r or why_l:
        side, why = (planes[0], why_r) if why_r else (planes[1], why_l)
        return None, f"C{side:g} side: {why}"
    return min(360.0, max(0.0, right + left)), None


def _edge(a: np.ndarray, v: np.ndarray, threshold: float) -> tuple[float | None, str | None]:
    """First a beyond the side maximum (within 90°) where v drops below threshold (linear crossing).

    Returns (angle from the axis in [0°, 180°], None), or (None, why).
    """
    within = a <= 90.0 + 1e-9
    k = int(np.argmax(np.where(within, v, -np.inf)))
    if v[k] < threshold:
        return None, "the intensity within 90° of the axis never reaches THRESHOLD of the reference"
    below = np.nonzero(v[k:] < threshold)[0]
    if below.size == 0:
        return None, f"the intensity does not fall below THRESHOLD of the reference within {a[-1]:g}° of the axis"
    i = k + int(below[0])
    v0, v1 = v[i - 1], v[i]  # i > k ≥ 0: v0 ≥ threshold > v1, so the crossing lies between them
    return float(a[i - 1] + (a[i] - a[i - 1]) * (v0 - threshold) / (v0 - v1)), None


# ---------------------------------------------------------------- summary


def coverage_gap(dist: Distribution) -> str | None:
    """Why the distribution's γ range cannot give a total flux, or None: a total needs γ from 0 to 90°
    (a downlight, nothing emitted above), 90 to 180° (an uplight) or 0 to 180°."""
    lo, hi = float(dist.gamma_deg[0]), float(dist.gamma_deg[-1])
    if (abs(lo) < 1e-9 and (abs(hi - 90) < 1e-9 or abs(hi - 180) < 1e-9)) or (
        abs(lo - 90) < 1e-9 and abs(hi - 180) < 1e-9
    ):
        return None
    return (
        f"the vertical angles cover only γ {lo:g}–{hi:g}°: a total flux needs 0–90°, 90–180° or 0–180°, "
        "so none is stated"
    )
