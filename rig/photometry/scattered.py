"""Intensities at scattered C-γ directions (an adaptive run's points): a smooth interpolant over
them, and their resampling onto a standard grid.

The C-γ plane is periodic in C, and at a pole (γ 0° or 180°) every C is the one direction; the
interpolant is the C¹ Clough-Tocher cubic on the Delaunay triangulation of the plane (scipy), with
the points repeated at C ± 360° and the poles along their γ at every C.
"""

from __future__ import annotations

import functools

import numpy as np
from threadpoolctl import ThreadpoolController

from goniorig.config import RigConfig, parse_grid
from goniorig.photometry.distribution import Distribution, Symmetry


def key(c: float, g: float) -> tuple[float, float]:
    """A direction's key: C within [0, 360) (and 0 at a pole, where every C is the one point)."""
    if g in (0.0, 180.0):
        return (0.0, g)
    return (round(c % 360.0, 9), round(g, 9))


#: the points within this much C (deg) of either side of the seam at C = 0 are repeated across it, so
#: that the interpolant is periodic in C
WRAP_DEG = 60.0


@functools.cache
def _blas() -> ThreadpoolController:
    """The process's BLAS thread pools (threadpoolctl), found once."""
    return ThreadpoolController()


def one_blas_thread():
    """A context in which BLAS and LAPACK run on one thread. The triangulation's point location
    computes a barycentric transform per triangle with LAPACK on 2 × 2 systems; on an OpenBLAS pool
    of two threads beside other load each tiny call waited for the pool (an adaptive scan's first
    rounds beside two busy loops: 180–200 s, against 6.6 s on one thread and 2.7 s idle)."""
    return _blas().limit(limits=1, user_api="blas")


class Interpolant:
    """I(C, γ) (cd) from intensities at scattered directions, ``values``: key (:func:`key`) → cd."""

    def __init__(
        self,
        values: dict[tuple[float, float], float],
        span: tuple[float, float],
        c_scale: float = 1.0,
        linear: bool = False,
    ) -> None:
        """``c_scale``: C's weight against γ on the plane that is triangulated (the first pass's
        Δγ/ΔC, so that its cells are square there: a cubic over cells long in C and short in γ
        is poorly conditioned, and a cos¹⁰⁰ beam's intensity between its points was seen 4.5 % RMS
        off at weight 1 against 0.7 % at Δγ/ΔC). ``linear``: the piecewise-linear interpolant on the
        same triangles instead (the other admissible interpolant, for the discretisation's u)."""
        from scipy.interpolate import CloughTocher2DInterpolator, LinearNDInterpolator  # deferred: would load scipy

        cs = sorted({c for c, g in values if g not in (0.0, 180.0)}) or [0.0]
        band = [x - 360.0 for x in cs if x >= 360.0 - WRAP_DEG] + cs + [x + 360.0 for x in cs if x <= WRAP_DEG]
        rows = []
        for (c, g), v in values.items():
            if g in (0.0, 180.0):
                rows += [(cc, g, v) for cc in band]
            else:
                rows.append((c, g, v))
                if c >= 360.0 - WRAP_DEG:
                    rows.append((c - 360.0, g, v))
                if c <= WRAP_DEG:
                    rows.append((c + 360.0, g, v))
        a = np.array(rows, dtype=float)
        a[:, 0] *= c_scale
        self.span = span
        self.c_scale = c_scale
        kind = LinearNDInterpolator if linear else CloughTocher2DInterpolator
        with one_blas_thread():
            self._f = kind(a[:, :2], a[:, 2], fill_value=np.nan)
        self._near = None
        self._pts = a

    def __call__(self, c, g) -> np.ndarray:
        c = np.mod(np.asarray(c, dtype=float), 360.0) * self.c_scale
        g = np.clip(np.asarray(g, dtype=float), *self.span)
        with one_blas_thread():
            v = np.asarray(self._f(c, g), dtype=float)
        if np.any(~np.isfinite(v)):  # outside the hull (a γ range's edge): the nearest point's value
            from scipy.spatial import cKDTree  # deferred: would load scipy

            if self._near is None:
                self._near = cKDTree(self._pts[:, :2])
            bad = ~np.isfinite(v)
            _, k = self._near.query(
                np.column_stack([np.broadcast_to(c, v.shape)[bad], np.broadcast_to(g, v.shape)[bad]])
            )
            v[bad] = self._pts[k, 2]
        return np.maximum(v, 0.0)


def node_values(good: list, i_cd: np.ndarray, span: tuple[float, float], c_scale: float) -> dict:
    """Each good point's intensity at its planned direction (key → cd), from the intensity measured at
    its read-back angles: servo goals are whole ticks, so a point is read up to ±0.04° off its node,
    which on a cos¹⁰⁰ beam's flank is over 1 %. Moved along the interpolant, I(node) ≈ I(read-back) +
    Î(node) − Î(read-back), in three passes (as the uniform grid's values are,
    :func:`rig.analysis.reduction._readback_grid`)."""
    nodes = [key(p.target_c, p.target_gamma) for p in good]
    rb = np.array([(p.target_c if p.c is None else p.c, p.target_gamma if p.gamma is None else p.gamma) for p in good])
    at = np.array([(p.target_c, p.target_gamma) for p in good])
    values = dict(zip(nodes, (float(v) for v in i_cd), strict=True))
    if np.allclose(rb, at, atol=1e-9):
        return values
    for _ in range(3):
        f = Interpolant(values, span, c_scale)
        shift = f(at[:, 0], at[:, 1]) - f(rb[:, 0], rb[:, 1])
        values = dict(zip(nodes, (max(float(v), 0.0) for v in i_cd + shift), strict=True))
    return values


#: the resampled distribution's γ step (deg), at most: fine enough for the beam and field angles of a
#: beam a few degrees wide, whose points the refinement put closer than the reference grid's
RESAMPLE_GAMMA_DEG = 0.5


def resample(good: list, i_cd: np.ndarray, cfg: RigConfig):
    """An adaptive run's distribution on a standard grid, for its flux, exports, figures and angles:
    ΔC of the reference grid, Δγ the reference grid's or :data:`RESAMPLE_GAMMA_DEG` if finer, each
    value the cubic interpolant of the intensities at the points' nodes (:func:`node_values`).
    Returns (the cubic's Distribution, the piecewise-linear interpolant's on the same grid, note):
    the second is the other admissible reading of the points (for the discretisation's u), the note
    says how the first was made, for the run's notes and its files."""

    span = cfg.scan.gamma_span()
    dc0, dg0 = cfg.scan.steps()
    dc, dg_ref = parse_grid(cfg.scan.adaptive.reference_grid)
    dg = min(dg_ref, RESAMPLE_GAMMA_DEG)
    values = node_values(good, i_cd, span, dg0 / dc0)
    c = np.arange(0.0, 360.0 - 1e-9, dc)
    g = np.linspace(span[0], span[1], int(round((span[1] - span[0]) / dg)) + 1)
    cc, gg = np.meshgrid(c, g, indexing="ij")
    dists = []
    for linear in (False, True):
        cd = Interpolant(values, span, dg0 / dc0, linear)(cc, gg)
        for j, gamma in enumerate(g):
            if gamma in (0.0, 180.0):
                cd[:, j] = values.get((0.0, float(gamma)), float(np.mean(cd[:, j])))  # the pole: one direction
        dists.append(Distribution(c, g, cd, Symmetry.NONE))
    note = {
        "code": "adaptive_resampled",
        "message": (
            f"measured adaptively at {len(values)} directions; the distribution is resampled onto a "
            f"{dc:g}° × {dg:g}° C-γ grid by a C¹ cubic (Clough-Tocher) of the points as measured, and the "
            "total flux is that grid's; the fits are from the points themselves"
        ),
    }
    return dists[0], dists[1], note
