"""The blur correction of on-the-fly readings (rig.blur) against analytic arc averages.

For E(c) = Σ aₙ cos(n c) + bₙ sin(n c) the mean over [c − w/2, c + w/2] is exactly
Σ (aₙ cos nc + bₙ sin nc) · sinc(n w/2): readings made that way must deconvolve back to E at the nodes.
"""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from goniorig.analysis.blur import blur_matrix, deconvolution_matrix, deconvolve_ring


def _ring(coeffs, n_points, arcs_deg):
    c = np.radians(np.arange(n_points) * 360.0 / n_points)
    e = np.zeros(n_points)
    m = np.zeros(n_points)
    w = np.radians(np.asarray(arcs_deg, dtype=float))
    for n, (a, b) in enumerate(coeffs):
        h = np.sinc(n * w / (2 * np.pi))
        e += a * np.cos(n * c) + b * np.sin(n * c)
        m += (a * np.cos(n * c) + b * np.sin(n * c)) * h
    return e, m


@settings(max_examples=60, deadline=None)
@given(
    n_points=st.sampled_from([8, 12, 24, 36, 72]),
    coeffs=st.lists(st.tuples(st.floats(-100, 100), st.floats(-100, 100)), min_size=1, max_size=4),
    arc_frac=st.floats(0.2, 1.0),
)
def test_a_band_limited_ring_is_restored_exactly(n_points, coeffs, arc_frac):
    coeffs = [(1000.0, 0.0), *coeffs][: n_points // 2]  # within the sampling's limit N/2
    arc = arc_frac * 360.0 / n_points
    e, m = _ring(coeffs, n_points, [arc] * n_points)
    if n_points % 2 == 0 and len(coeffs) > n_points // 2:
        return
    restored = deconvolve_ring(m, arc)
    assert np.allclose(restored, e, atol=1e-8 * max(1.0, np.max(np.abs(e))))
    assert math.isclose(np.mean(restored), np.mean(m), rel_tol=1e-12, abs_tol=1e-9)  # the ring's mean is kept


def test_mixed_rings_with_points_read_at_rest_are_restored():
    """C0 read at rest (arc 0), the others on the fly with slightly different arcs."""
    n = 24
    arcs = np.full(n, 15.0) + np.linspace(-0.3, 0.3, n)
    arcs[0] = 0.0
    coeffs = [(500.0, 0.0), (120.0, -40.0), (0.0, 30.0), (15.0, 5.0), *[(0.0, 0.0)] * 6, (100.0, 50.0)]
    e, m = _ring(coeffs, n, arcs)
    restored = np.linalg.solve(blur_matrix(arcs), m)
    assert np.allclose(restored, e, atol=1e-8)
    assert np.max(np.abs(m - e)) > 20.0  # the blur was there to remove


def test_the_correction_amplifies_noise_at_most_pi_over_two():
    a = deconvolution_matrix(36, 10.0)
    gain = np.sqrt(np.sum(a**2, axis=1))
    assert np.all(gain >= 1.0) and np.all(gain <= math.pi / 2)
