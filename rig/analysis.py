"""From a stored run to luminous intensities and flux, with the corrections and uncertainty budget.

For each good measurement point (no ``off_position``/``no_valid_sample`` flag):

1. dark correction: the mean of the dark points (luminaire off) is subtracted, when there are any;
2. drift correction: E / r(t), where r(t) is the reference reading at time t relative to the first
   reference, interpolated linearly between references (DESIGN §4). The raw values stay untouched in
   the store; the correction is applied here, and the epoch it normalises to (the first reference)
   is reported;
3. geometry: the meter sits at distance_m · û(C, γ) from the rig centre, facing it; with the
   photometric centre at ``centre_offset_m`` the emission direction, the true distance d and the
   angle of incidence θᵢ follow, and I = E d² / cos θᵢ (PHOTOMETRY §1.3);
4. flux: on the measured C-γ grid (when the centre is not offset and every grid point is good) with
   the kink-aware quadrature of :mod:`rig.photometry`; otherwise from the scattered directions with
   spherical Voronoi weights.

Uncertainty (standard, k = 1): reading noise (each point's standard error, propagated with its
solid-angle weight), discretisation (grid halving), and the drift correction (the first reference's
standard error, and the curvature the linear interpolation misses) make ``flux_u_lm``; the
distance (δI/I = 2 δd/d) and the meter's DIN 5032-7 class (its total error as a rectangular bound,
/√3) are listed in the budget and included in ``flux_u_total_lm``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rig.config import RigConfig, from_dict
from rig.distribution import Distribution, Symmetry
from rig.errors import DataError
from rig.photometry import FluxResult, flux, flux_scattered, voronoi_areas
from rig.plan import DARK, MEASURE, REFERENCE
from rig.store import PointRecord, RunRow

METER_CLASS_TOTAL = {"L": 0.03, "A": 0.05, "B": 0.10, "C": 0.20}
DISTANCE_U_M = 0.001


@dataclass
class RunFlux:
    flux_lm: float
    flux_u_lm: float
    flux_u_total_lm: float
    budget_lm: dict[str, float]
    points_used: int
    points_flagged: int
    method: str
    dark_lx: float
    drift_u_rel: float
    epoch_s: float | None
    distribution: Distribution | None
    grid_result: FluxResult | None
    power_w: float | None


def run_config(run: RunRow) -> RigConfig:
    return from_dict(run.config, f"run {run.run_id}")


def good_points(points: list[PointRecord]) -> list[PointRecord]:
    """Measurement points with at least one good sample, not read off position."""
    return [
        p
        for p in points
        if p.kind == MEASURE and p.n_ok > 0 and p.lux_mean is not None and "off_position" not in p.flags
    ]


def corrections(points: list[PointRecord]):
    """(dark lx, drift r(t)): the mean dark reading, and the reference reading relative to the first."""
    darks = [p.lux_mean for p in points if p.kind == DARK and p.lux_mean is not None]
    dark = float(np.mean(darks)) if darks else 0.0
    refs = sorted((0.5 * (p.t_start + p.t_end), p.lux_mean) for p in points if p.kind == REFERENCE and p.lux_mean)
    ts = np.array([r[0] for r in refs])
    vs = np.array([r[1] for r in refs]) - dark

    def drift_at(t: float) -> float:
        return float(np.interp(t, ts, vs) / vs[0]) if len(refs) else 1.0

    return dark, drift_at, (refs[0][0] if refs else None)


def drift_corrected(run: RunRow, points: list[PointRecord]) -> list[tuple[float, float, float]]:
    """(C, γ, E) of the good points: dark subtracted and drift corrected, in lx (not below 0)."""
    dark, drift_at, _ = corrections(points)
    return [
        (p.target_c, p.target_gamma, max((p.lux_mean - dark) / drift_at(0.5 * (p.t_start + p.t_end)), 0.0))
        for p in good_points(points)
    ]


def intensities(run: RunRow, points: list[PointRecord]):
    """(directions (n, 3), I (n,), u_I (n,), records) of the good measurement points, corrected."""
    cfg = run_config(run)
    good = good_points(points)
    dark, drift_at, epoch = corrections(points)
    d = cfg.arm.distance_m
    centre = np.asarray(cfg.arm.centre_offset_m, dtype=float)
    dirs, values, unc = [], [], []
    for p in good:
        c, g = np.radians(p.target_c), np.radians(p.target_gamma)
        u = np.array([math.sin(g) * math.cos(c), math.sin(g) * math.sin(c), -math.cos(g)])
        meter = d * u
        v = meter - centre
        dist = float(np.linalg.norm(v))
        e_dir = v / dist
        cos_i = float(np.dot(e_dir, u))  # the meter faces the rig centre: its normal is −u
        r = drift_at(0.5 * (p.t_start + p.t_end))
        e = (p.lux_mean - dark) / r
        se = (p.lux_std or 0.0) / math.sqrt(max(p.n_ok, 1)) / r
        dirs.append(e_dir)
        values.append(max(e, 0.0) * dist * dist / cos_i)
        unc.append(se * dist * dist / cos_i)
    return (
        np.array(dirs),
        np.array(values),
        np.array(unc),
        good,
        dark,
        _drift_u(points, dark),
        epoch,
    )


def _drift_u(points: list[PointRecord], dark: float) -> float:
    """Relative uncertainty left after the drift correction.

    The normalisation to the first reference carries that reading's standard error; the linear
    interpolation between references errs where the drift curves, estimated by how far each inner
    reference lies from the straight line through its neighbours (halved).
    """
    refs = sorted(
        (0.5 * (p.t_start + p.t_end), p.lux_mean - dark, (p.lux_std or 0.0) / math.sqrt(max(p.n_ok, 1)))
        for p in points
        if p.kind == REFERENCE and p.lux_mean
    )
    if not refs:
        return 0.0
    first = refs[0][1]
    se_first = refs[0][2] / first
    curve = 0.0
    for (t0, v0, _), (t1, v1, _), (t2, v2, _) in zip(refs, refs[1:], refs[2:], strict=False):
        line = v0 + (v2 - v0) * (t1 - t0) / (t2 - t0) if t2 > t0 else v1
        curve = max(curve, 0.5 * abs(v1 - line) / first)
    return math.hypot(se_first, curve)


def run_flux(run: RunRow, points: list[PointRecord]) -> RunFlux:
    """Total flux of a run (lm) with its uncertainty budget."""
    cfg = run_config(run)
    if not points:
        raise DataError(f"run {run.run_id} has no measured points yet")
    dirs, i_cd, u_cd, good, dark, drift_rel, epoch = intensities(run, points)
    measured = [p for p in points if p.kind == MEASURE]
    flagged = len(measured) - len(good)
    if len(good) < 4:
        raise DataError(f"run {run.run_id}: only {len(good)} good measurement points; need at least 4")
    lo, hi = cfg.scan.gamma_span()
    coverage = "hemisphere" if hi <= 90.0 else ("upper" if lo >= 90.0 else "sphere")
    dc, dg = cfg.scan.steps()
    planned = [p for p in run.plan if p["kind"] == MEASURE]
    dist = grid = None
    offset = any(abs(x) > 0 for x in cfg.arm.centre_offset_m)
    if not offset and len(good) == len(planned):
        dist = _grid_distribution(good, i_cd, dc, dg, (lo, hi))
        grid = flux(dist)
        phi, u_disc, method = grid.flux_lm, grid.u_lm or 0.0, "grid"
    else:
        phi = flux_scattered(dirs, i_cd, hemisphere=coverage != "sphere")
        u_disc, method = _half_set_uncertainty(dirs, i_cd, coverage), "voronoi"
    weights = _solid_angles(dirs, coverage)
    u_noise = float(np.sqrt(np.sum((weights * u_cd) ** 2)))
    u_drift = drift_rel * phi
    u_meas = math.sqrt(u_noise**2 + u_disc**2 + u_drift**2)
    u_dist = phi * 2 * DISTANCE_U_M / cfg.arm.distance_m
    u_class = phi * METER_CLASS_TOTAL[cfg.photometer.meter_class] / math.sqrt(3)
    budget = {"noise": u_noise, "discretisation": u_disc, "drift": u_drift, "distance": u_dist, "meter_class": u_class}
    total = math.sqrt(u_meas**2 + u_dist**2 + u_class**2)
    powers = [p.power_w for p in points if p.power_w is not None]
    return RunFlux(
        phi,
        u_meas,
        total,
        budget,
        len(good),
        flagged,
        method,
        dark,
        drift_rel,
        epoch,
        dist,
        grid,
        float(np.mean(powers)) if powers else None,
    )


def _grid_distribution(
    good: list[PointRecord], i_cd: np.ndarray, dc: float, dg: float, span: tuple[float, float]
) -> Distribution:
    lo, hi = span
    c_vals = np.arange(0.0, 360.0 - 1e-9, dc)
    g_vals = np.arange(lo, hi + 1e-9, dg)
    grid = np.full((c_vals.size, g_vals.size), np.nan)
    for p, v in zip(good, i_cd, strict=True):
        j = int(round((p.target_gamma - lo) / dg))
        if p.target_gamma in (0.0, 180.0):
            grid[:, j] = v  # the pole is one direction
        else:
            grid[int(round(p.target_c / dc)) % c_vals.size, j] = v
    if np.isnan(grid).any():
        raise DataError("grid has holes")
    return Distribution(c_vals, g_vals, grid, Symmetry.NONE)


def _solid_angles(dirs: np.ndarray, coverage: str) -> np.ndarray:
    pts = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    if coverage in ("hemisphere", "upper"):
        on_eq = np.abs(pts[:, 2]) <= 1e-9
        mirror = pts[~on_eq] * np.array([1.0, 1.0, -1.0])
        areas = voronoi_areas(np.vstack([pts, mirror]))[: len(pts)]
        return np.where(on_eq, 0.5, 1.0) * areas
    return voronoi_areas(pts)


def _half_set_uncertainty(dirs, i_cd, coverage) -> float:
    """For scattered points: |Φ(all) − Φ(every other point)|, a rough discretisation estimate."""
    if len(dirs) < 12:
        return 0.0
    full = flux_scattered(dirs, i_cd, hemisphere=coverage != "sphere")
    half = flux_scattered(dirs[::2], i_cd[::2], hemisphere=coverage != "sphere")
    return abs(full - half)
