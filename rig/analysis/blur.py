"""The boxcar blur of on-the-fly readings along C, and its correction (issue 12, analysis).

A reading taken while the arm sweeps C at a constant velocity is the mean of E over the arc w (deg)
swept in its window (the meter's diffuser integrates while the arm moves):

    m(c_k) = (1/w) ∫_{c_k − w/2}^{c_k + w/2} E(c) dc.

On a whole ring of N equally spaced points (ΔC = 360°/N) the discrete Fourier coefficients of the
readings are those of E at the nodes times the boxcar's transfer function

    H_n = sinc(n w / 2) = sin(n w / 2) / (n w / 2)      (n the harmonic, w in radians),

for a distribution band-limited to the sampling's own limit |n| ≤ N/2 (what a step scan at the same
ΔC resolves as well). With w ≤ ΔC, H_n ≥ 2/π there, so the division Ê_n = M_n / H_n is stable: it
amplifies the readings' noise at most π/2 (at the Nyquist harmonic), and the operator is applied to
the noise too (:func:`deconvolution_matrix`). The mean (n = 0) is untouched: a ring's integral
∫ E dC, and with it the flux by quadrature, is the same before and after; exports, plots and fits get
the values at the nominal angles.

What cannot be corrected is blur beyond the sampling limit (a beam narrower than ΔC): there the
readings alias, on the fly as with stop-and-go, and the run's budget carries the correction's own
size as its ``blur`` term.
"""

from __future__ import annotations

import numpy as np


def transfer(n_points: int, arc_deg: float) -> np.ndarray:
    """H_n for the harmonics n = 0 … N/2 of a ring of ``n_points`` read over arcs of ``arc_deg``."""
    n = np.arange(n_points // 2 + 1, dtype=float)
    return np.sinc(n * np.radians(arc_deg) / (2 * np.pi))  # numpy's sinc(x) = sin(πx)/(πx)


def deconvolve_ring(values: np.ndarray, arc_deg: float) -> np.ndarray:
    """The values at the nodes of a whole ring (in C order) from its arc-averaged readings."""
    values = np.asarray(values, dtype=float)
    h = transfer(values.size, arc_deg)
    return np.fft.irfft(np.fft.rfft(values) / h, n=values.size)


def deconvolution_matrix(n_points: int, arc_deg: float) -> np.ndarray:
    """The linear map :func:`deconvolve_ring` applies (N × N, circulant): B⁻¹ of :func:`blur_matrix`
    with every arc equal."""
    return np.linalg.inv(blur_matrix(np.full(n_points, arc_deg)))


def blur_matrix(arcs_deg, offsets_deg=None) -> np.ndarray:
    """B (N × N): the readings of a whole ring from its values at the nodes, m = B e, where node k was
    read over the arc ``arcs_deg[k]`` (0 for a point read at rest: its row is the identity's) centred
    ``offsets_deg[k]`` from the node (a window's drift against it; 0 by default). Row k is the
    band-limited interpolant's mean over that arc: Σ_n Ê_n H_n(w_k) e^{in(c_k + δ_k)}, i.e. row k of
    the circulant F⁻¹ diag(H(w_k) e^{inδ_k}) F (the Nyquist term's real part: its cosine)."""
    arcs = np.abs(np.asarray(arcs_deg, dtype=float))
    n = arcs.size
    offsets = np.zeros(n) if offsets_deg is None else np.asarray(offsets_deg, dtype=float)
    freq = np.fft.fftfreq(n, 1.0 / n)  # signed harmonics
    b = np.empty((n, n))
    j = np.arange(n)
    for k, (w, d) in enumerate(zip(arcs, offsets, strict=True)):
        h = np.sinc(np.abs(freq) * np.radians(w) / (2 * np.pi)) * np.exp(1j * freq * np.radians(d))
        column = np.real(np.fft.ifft(h))  # the kernel: S e_0
        b[k] = column[(k - j) % n]
    return b


def fly_rings(points) -> dict[float, list[int]]:
    """The γ rings that were read (mostly) on the fly and are whole, with their positions in ``points``
    in C order: every node of the full circle present, equally spaced, at least half of them flagged
    ``fly`` with their arc (the rest, e.g. C0 at the soft limit, read at rest)."""
    rings: dict[float, list[int]] = {}
    for k, p in enumerate(points):
        rings.setdefault(round(p.target_gamma, 6), []).append(k)
    out = {}
    for gamma, ks in rings.items():
        if gamma in (0.0, 180.0) or len(ks) < 4:
            continue
        flown = sum(1 for k in ks if "fly" in points[k].flags and (points[k].extra or {}).get("fly_arc_deg"))
        if 2 * flown < len(ks):
            continue
        ks = sorted(ks, key=lambda k: points[k].target_c)
        cs = np.array([points[k].target_c for k in ks])
        step = 360.0 / len(ks)
        if not np.allclose(np.diff(cs), step, atol=1e-6) or abs(cs[0] - round(cs[0] / step) * step) > 1e-6:
            continue
        out[gamma] = ks
    return out


def arc_of(p) -> float:
    """The arc (deg) a point's reading averaged over: its window's on the fly, 0 at rest."""
    return abs(float((p.extra or {}).get("fly_arc_deg", 0.0))) if "fly" in p.flags else 0.0


def offset_of(p) -> float:
    """How far (deg) a fly reading's window was centred from its node along C (0 at rest)."""
    if "fly" not in p.flags or p.c is None or not arc_of(p):
        return 0.0
    return float((p.c - p.target_c + 180.0) % 360.0 - 180.0)


def deblur(points, values: np.ndarray, errors: np.ndarray | None = None):
    """``values`` (one per point: illuminance or intensity) with every whole fly ring deconvolved
    (e = B⁻¹ m, :func:`blur_matrix` with each window's arc and its offset from the node), so the
    values are those at the nodes (:func:`at_nodes` says which points); their standard errors
    propagated through the same map (u_k = √(Σ_j (B⁻¹)_kj² u_j²)); other points as they are."""
    values = np.array(values, dtype=float)
    errors = None if errors is None else np.array(errors, dtype=float)
    for ks in fly_rings(points).values():
        idx = np.array(ks)
        inverse = np.linalg.inv(blur_matrix([arc_of(points[k]) for k in ks], [offset_of(points[k]) for k in ks]))
        values[idx] = inverse @ values[idx]
        if errors is not None:
            errors[idx] = np.sqrt((inverse**2) @ (errors[idx] ** 2))
    return values, errors


def at_nodes(points) -> set[int]:
    """Positions in ``points`` whose values :func:`deblur` returns at their nodes' C (the whole fly
    rings): their C is the target's from then on."""
    return {k for ks in fly_rings(points).values() for k in ks}
