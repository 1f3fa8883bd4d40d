"""Photometric coordinate systems: C-γ (Type C), B-β (Type B, floodlights) and A-α (Type A), after
IES LM-75: the three are spherical coordinates about different polar axes.

The frame is the rig's: the photometric (aiming) axis is the nadir, γ = 0; C0 lies along +x and C90
along +y; a direction is u(C, γ) = (sin γ cos C, sin γ sin C, −cos γ).

- **Type C** (C, γ): the polar axis is the photometric axis; C is the longitude (the planes share the
  vertical axis), γ the colatitude from the nadir.
- **Type B** (H, V): the polar axis is the luminaire's horizontal transverse axis, here C90–C270
  (a floodlight's trunnion). V (the "vertical" angle of an IES Type B file) is the longitude: the
  tilt of a plane through that axis, 0 on the photometric axis, positive toward C0; H (the
  "horizontal" angle) is the latitude within it, positive toward C90. So
  u·nadir = cos H cos V = cos γ,  u·C90 = sin H = sin γ sin C,  u·C0 = cos H sin V = sin γ cos C.
- **Type A** (A, α): the polar axis is the luminaire's vertical axis, here C0–C180. The horizontal
  angle A is the longitude (0 on the photometric axis, positive toward C90), the vertical angle α
  the latitude (positive toward C0):
  cos α cos A = cos γ,  cos α sin A = sin γ sin C,  sin α = sin γ cos C.

The solid angle is dΩ = cos(latitude) d(latitude) d(longitude) in B and A, sin γ dγ dC in C; a
rotation preserves it, so the flux is the same in every system (tested to 0.05 %).
"""

from __future__ import annotations

import math

import numpy as np

SYSTEMS = ("C", "B", "A")


def to_c(system: str, horizontal, vertical) -> tuple[np.ndarray, np.ndarray]:
    """(C, γ) in degrees (C in [0, 360)) of directions given in ``system`` by its IES horizontal and
    vertical angles (deg): (H, V) for B, (A, α) for A, (C, γ) for C."""
    h, v = np.radians(np.asarray(horizontal, dtype=float)), np.radians(np.asarray(vertical, dtype=float))
    if system == "C":
        return np.degrees(h) % 360.0, np.degrees(v)
    if system == "B":
        down, side, front = np.cos(h) * np.cos(v), np.sin(h), np.cos(h) * np.sin(v)
    elif system == "A":
        down, side, front = np.cos(v) * np.cos(h), np.cos(v) * np.sin(h), np.sin(v)
    else:
        raise ValueError(f"unknown photometric system {system!r}; known: {', '.join(SYSTEMS)}")
    gamma = np.degrees(np.arctan2(np.hypot(side, front), down))
    c = np.degrees(np.arctan2(side, front)) % 360.0
    return c, gamma


def from_c(system: str, c_deg, gamma_deg) -> tuple[np.ndarray, np.ndarray]:
    """The IES (horizontal, vertical) angles in ``system`` (deg) of the directions (C, γ)."""
    c, g = np.radians(np.asarray(c_deg, dtype=float)), np.radians(np.asarray(gamma_deg, dtype=float))
    down, side, front = np.cos(g), np.sin(g) * np.sin(c), np.sin(g) * np.cos(c)
    if system == "C":
        return np.degrees(c) % 360.0, np.degrees(g)
    if system == "B":  # H latitude toward C90, V longitude toward C0
        return np.degrees(np.arcsin(np.clip(side, -1, 1))), np.degrees(np.arctan2(front, down))
    if system == "A":  # A longitude toward C90, α latitude toward C0
        return np.degrees(np.arctan2(side, down)), np.degrees(np.arcsin(np.clip(front, -1, 1)))
    raise ValueError(f"unknown photometric system {system!r}; known: {', '.join(SYSTEMS)}")


def latitude_longitude(system: str, horizontal, vertical):
    """(latitude, longitude) node arrays of a B or A grid given by its horizontal and vertical angles."""
    if system == "B":
        return np.asarray(horizontal, dtype=float), np.asarray(vertical, dtype=float)
    if system == "A":
        return np.asarray(vertical, dtype=float), np.asarray(horizontal, dtype=float)
    raise ValueError(f"{system!r} is not a B or A system")


def flux_hv(system: str, horizontal, vertical, cd) -> float:
    """Total flux (lm) of a B or A grid in its own coordinates: Φ = ∫∫ I cos(lat) d(lat) d(lon).

    ``cd[i][j]`` is the intensity at horizontal angle i and vertical angle j. Each line of constant
    longitude is integrated over the latitude by the exact integral of the cubic spline through
    I·cos(lat) (natural ends; the latitude range as given, ±90° for a whole sphere), then the
    results over the longitude the same way, periodically when the longitudes span a full turn.
    A grid over part of the sphere gives that part's flux.
    """
    return _flux_by(*_by_latitude(system, horizontal, vertical, cd), "cubic")


def _by_latitude(system: str, horizontal, vertical, cd):
    """(latitudes, longitudes, intensities with rows by latitude) of a B or A grid."""
    cd = np.asarray(cd, dtype=float)
    lat, lon = latitude_longitude(system, horizontal, vertical)
    return lat, lon, cd.T if system == "A" else cd  # a B grid's rows, by H, are by latitude already


def _integral(x: np.ndarray, y: np.ndarray, spline, periodic: bool = False) -> float:
    if x.size < 3:
        return float(np.trapezoid(y, x)) if x.size == 2 else 0.0
    if periodic:
        y = y.copy()
        y[-1] = y[0]
        return float(spline(x, y, bc_type="periodic").integrate(x[0], x[-1]))
    return float(spline(x, y, bc_type="natural").integrate(x[0], x[-1]))


def resample_to_c(system: str, horizontal, vertical, cd, c_deg, gamma_deg) -> np.ndarray:
    """I (cd) on the C-γ grid ``c_deg`` × ``gamma_deg`` of a B or A grid, by cubic interpolation in
    its own angles; 0 outside the angles the grid covers (a floodlight file's front hemisphere)."""
    from scipy.interpolate import RegularGridInterpolator  # deferred: would load scipy

    h, v = np.asarray(horizontal, dtype=float), np.asarray(vertical, dtype=float)
    cd = np.asarray(cd, dtype=float)
    method = "cubic" if min(h.size, v.size) >= 4 else "linear"
    interp = RegularGridInterpolator((h, v), cd, method=method, bounds_error=False, fill_value=0.0)
    cc, gg = np.meshgrid(np.asarray(c_deg, dtype=float), np.asarray(gamma_deg, dtype=float), indexing="ij")
    hh, vv = from_c(system, cc, gg)
    out = interp(np.stack([hh.ravel(), vv.ravel()], axis=-1)).reshape(cc.shape)
    return np.maximum(out, 0.0)


def resample_from_c(intensity_at, system: str, horizontal, vertical) -> np.ndarray:
    """I (cd) on a B or A grid (``cd[i][j]`` at horizontal i, vertical j) from a C-γ intensity
    function ``intensity_at(c_deg, gamma_deg)`` (vectorised)."""
    hh, vv = np.meshgrid(np.asarray(horizontal, dtype=float), np.asarray(vertical, dtype=float), indexing="ij")
    c, g = to_c(system, hh, vv)
    return np.asarray(intensity_at(c.ravel(), g.ravel()), dtype=float).reshape(hh.shape)


def _lat_integral(lat_r: np.ndarray, cd: np.ndarray, rule: str) -> np.ndarray:
    """∫ I cos(lat) d(lat) along each line of constant longitude (columns of ``cd``, rows by latitude)
    by ``rule``: "cubic" (the natural cubic spline through I·cos), "linear" (straight lines between
    the samples of I, times cos, integrated exactly), "trapezoid" (of I·cos) or "log" (the cubic
    through log I where a line is positive, rig.interp's kink-aware "log" mode)."""
    if rule == "cubic":
        from scipy.interpolate import CubicSpline  # deferred: would load scipy

        return np.array([_integral(lat_r, cd[:, j] * np.cos(lat_r), CubicSpline) for j in range(cd.shape[1])])
    if rule == "trapezoid":
        return np.trapezoid(cd * np.cos(lat_r)[:, None], lat_r, axis=0)
    if rule == "linear":
        a, b = lat_r[:-1], lat_r[1:]
        ia, ib = cd[:-1], cd[1:]
        slope = (ib - ia) / (b - a)[:, None]
        part = ia * (np.sin(b) - np.sin(a))[:, None] + slope * ((b - a) * np.sin(b) + np.cos(b) - np.cos(a))[:, None]
        return part.sum(axis=0)
    if rule == "log":
        from goniorig.photometry.interp import Piecewise  # deferred: would load scipy

        lat_d = np.degrees(lat_r)
        return np.array(
            [Piecewise(lat_d, cd[:, j], mode="log").integral(lat_d[0], lat_d[-1], np.cos) for j in range(cd.shape[1])]
        )
    raise ValueError(f"unknown rule {rule!r}")


def _lon_integral(lon_r: np.ndarray, along: np.ndarray, rule: str) -> float:
    """∫ (the latitude integrals) d(lon): the cubic spline (periodic over a full turn) or the
    trapezoid (rules "linear" and "trapezoid": straight lines between the samples)."""
    if lon_r.size == 1:
        return float(along[0] * 2 * np.pi)
    if rule in ("linear", "trapezoid") or lon_r.size < 3:
        return float(np.trapezoid(along, lon_r))
    from scipy.interpolate import CubicSpline  # deferred: would load scipy

    full = np.isclose(lon_r[-1] - lon_r[0], 2 * np.pi)
    return _integral(lon_r, along, CubicSpline, periodic=bool(full))


def _flux_by(lat: np.ndarray, lon: np.ndarray, cd: np.ndarray, rule: str) -> float:
    """Φ (lm) of a grid (rows by latitude, degrees) by ``rule`` (:func:`_lat_integral`)."""
    lat_r, lon_r = np.radians(lat), np.radians(lon)
    return _lon_integral(lon_r, _lat_integral(lat_r, cd, rule), rule)


def _halved(x: np.ndarray) -> np.ndarray:
    """Every other index of a grid axis, the last always kept."""
    idx = np.arange(0, x.size, 2)
    if idx[-1] != x.size - 1:
        idx = np.append(idx, x.size - 1)
    return idx


#: a halved grid whose flux differs from the full grid's by more than this fraction does not resolve
#: the distribution (a beam narrower than twice the step): Richardson's estimate assumes both grids
#: are in the asymptotic range, and from such a pair it extrapolates the coarse grid's error, not the
#: fine one's (benchmarks/u_calibration.py: a cos^40 flood on a 15 deg grid, halved to 30 deg, moves
#: by 36 % where the 15 deg grid errs by 0.1 %)
HALVING_RESOLVES_REL = 0.10


def _halving_resolves(levels: list[float]) -> bool:
    """Whether the first halving of ``levels`` (Φ on the grid, then on its halvings) stays within
    :data:`HALVING_RESOLVES_REL` of the grid's flux, so Richardson's estimate applies along that
    angle; where it does not, the admissible rules' spread on the full grid is the discretisation's
    evidence, and :func:`halving_unresolved` says so."""
    return len(levels) < 2 or abs(levels[1] - levels[0]) <= HALVING_RESOLVES_REL * abs(levels[0])


def halving_unresolved(system: str, horizontal, vertical, cd) -> list[tuple[str, float, float]]:
    """The angles of a B or A grid along which halving does not resolve the distribution
    (:func:`_halving_resolves`): (name "H" or "V", the grid's largest step along it (deg), the
    relative change of Φ on halving), so :func:`flux_hv_u` leaves Richardson's estimate out there."""
    lat, lon, by_lat = _by_latitude(system, horizontal, vertical, cd)
    names = ("H", "V") if system == "B" else ("V", "H")
    out = []
    for axis, (name, x) in enumerate(zip(names, (lat, lon), strict=True)):
        levels = _levels(lat, lon, by_lat, "cubic", axis)
        if not _halving_resolves(levels):
            out.append((name, float(np.max(np.diff(x))), abs(levels[1] - levels[0]) / abs(levels[0])))
    return out


def _levels(lat, lon, cd, rule: str, axis: int) -> list[float]:
    """Φ (lm) by ``rule`` on the grid and on its successive halvings along ``axis`` (0: latitude,
    1: longitude), while a halving leaves three or more angles and drops one."""
    levels = [_flux_by(lat, lon, cd, rule)]
    la, lo, c = lat, lon, cd
    while len(levels) < 3:
        x = la if axis == 0 else lo
        idx = _halved(x)
        if idx.size < 3 or idx.size >= x.size:
            break
        if axis == 0:
            la, c = la[idx], c[idx]
        else:
            lo, c = lo[idx], c[:, idx]
        levels.append(_flux_by(la, lo, c, rule))
    return levels


#: the least relative u of a B or A file's flux: below it the halvings' estimate is not calibrated
#: (benchmarks/u_calibration.py: 2.5 deg grids of smooth floods err by 1e-7 Phi, 2-3 times their
#: Richardson estimate), and no photometric use needs it
U_FLOOR_REL = 1e-7


def printed_precision(values) -> np.ndarray:
    """The resolution the values were written with: the place of the last significant digit of
    each, for as many significant digits as the most precise of them shows (up to 12). A value
    with trailing zeros (1000 for 1000.00) cannot show its own digits, so the file's count is
    taken for all. 0 states itself exactly."""
    x = np.abs(np.asarray(values, dtype=float))
    nz = x > 0
    if not nz.any():
        return np.zeros(x.shape)
    e = np.floor(np.log10(np.where(nz, x, 1.0)))
    shown = np.full(x.shape, 12)
    todo = nz.copy()
    for digits in range(1, 13):
        ulp = 10.0 ** (e - digits + 1)
        fits = todo & np.isclose(np.round(x / ulp) * ulp, x, rtol=1e-13, atol=0.0)
        shown[fits] = digits
        todo &= ~fits
    most = int(np.max(shown[nz]))
    return np.where(nz, 10.0 ** (e - most + 1), 0.0)


def rounding_u(lat, lon, by_lat) -> float:
    """The flux's standard uncertainty (lm) from the rounding of the file's values: each value off by
    up to half its printed resolution (:func:`printed_precision`), uniform, so SD = resolution/√12,
    and independent, weighted by the solid angle of its cell (trapezoid weights cos·Δlat·Δlon)."""
    lat_r, lon_r = np.radians(np.asarray(lat, dtype=float)), np.radians(np.asarray(lon, dtype=float))

    def cell(x):
        if x.size < 2:
            return np.full(x.size, 2 * np.pi)
        d = np.diff(x)
        return 0.5 * (np.concatenate([[0.0], d]) + np.concatenate([d, [0.0]]))

    w = (np.cos(lat_r) * cell(lat_r))[:, None] * cell(lon_r)[None, :]
    sd = printed_precision(by_lat) / math.sqrt(12.0)
    return float(np.sqrt(np.sum((w * sd) ** 2)))


def flux_hv_u(system: str, horizontal, vertical, cd, c_gamma=None):
    """The flux of a B or A grid (:func:`flux_hv`: the cubic rule) and its discretisation
    uncertainty (lm): (Φ, u, {rule: Φ} of the admissible rules, the cubic among them).

    u combines (in quadrature) Richardson's estimate of the cubic's error from halving the grid along
    each angle (:func:`rig.photometry.richardson_u`, the order the grid shows) and the spread of the
    admissible rules on the same data, as a rectangular bound (largest |Φ_rule − Φ|/√3): the cubic of
    log I, straight lines between the samples (integrated exactly against cos), the trapezoid of
    I·cos, and the mapping onto C-γ (``c_gamma(horizontal, vertical, cd)``: Φ of such a grid resampled
    onto C-γ and integrated there). A rule is admissible unless the data show it inferior: its own
    change on halving the grid (both angles, in quadrature) is more than 3 × the cubic's. The
    rounding of the file's values enters as :func:`rounding_u` (a file's values carry six
    significant digits or fewer).
    """
    from goniorig.photometry.quantities import richardson_u  # deferred: would load scipy

    lat, lon, by_lat = _by_latitude(system, horizontal, vertical, cd)

    def halvings(rule):
        """(Φ by ``rule``, its change on halving both angles in quadrature, the halvings per angle)."""
        parts = [_levels(lat, lon, by_lat, rule, axis) for axis in (0, 1)]
        return parts[0][0], math.hypot(*(abs(p[0] - p[1]) if len(p) > 1 else 0.0 for p in parts)), parts

    phi, own, parts = halvings("cubic")
    u_halving = math.hypot(*((richardson_u(p) or 0.0) for p in parts if _halving_resolves(p)))
    floor = max(own, 1e-12 * abs(phi))
    rules = {"cubic": phi}
    spread = 0.0
    for rule in ("log", "linear", "trapezoid"):
        value, ch, _ = halvings(rule)
        if ch <= 3 * floor:
            rules[rule] = value
            spread = max(spread, abs(value - phi))
    if c_gamma is not None:
        h, v = np.asarray(horizontal, dtype=float), np.asarray(vertical, dtype=float)
        raw = np.asarray(cd, dtype=float)
        value = c_gamma(h, v, raw)
        hi, vi = _halved(h), _halved(v)
        halved = [value]
        if hi.size >= 3 and hi.size < h.size:
            halved.append(c_gamma(h[hi], v, raw[hi]))
        if vi.size >= 3 and vi.size < v.size:
            halved.append(c_gamma(h, v[vi], raw[:, vi]))
        ch = math.hypot(*(abs(x - value) for x in halved[1:])) if len(halved) > 1 else math.inf
        if ch <= 3 * floor:
            rules["C-gamma"] = value
            spread = max(spread, abs(value - phi))
    u_round = rounding_u(lat, lon, by_lat)
    return phi, max(math.sqrt(u_halving**2 + spread**2 / 3 + u_round**2), U_FLOOR_REL * abs(phi)), rules
