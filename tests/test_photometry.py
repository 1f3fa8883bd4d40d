"""The photometry core against analytic truth."""

import math

import numpy as np
import pytest
from analytic import isotropic, spot, spot_beam, spot_field, spot_flux, spot_flux_code, zonal_constant_flux
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from goniorig.design.figures import summary
from goniorig.errors import DataError
from goniorig.photometry.distribution import Distribution, Symmetry
from goniorig.photometry.quantities import (
    beam_angles,
    cie_flux_code,
    efficacy,
    flux,
    flux_scattered,
    horizontal_illuminance,
    illuminance_on_plane,
    intensity_at,
    intensity_from_illuminance,
    zonal_lumens,
    zonal_percent,
)

S_VALUES = (1, 4, 20, 100)


@pytest.mark.parametrize("symmetry", list(Symmetry))
@pytest.mark.parametrize("s", S_VALUES)
@pytest.mark.parametrize("a", [0.0, 0.3])
def test_spot_flux_within_0p05_percent(symmetry, s, a):
    d = spot(s, symmetry, a=a)
    fr = flux(d)
    exact = spot_flux(s)
    assert fr.flux_lm == pytest.approx(exact, rel=5e-4)
    # the stated discretisation uncertainty is honest: it covers the actual error (each case held to
    # 3u: a calibrated k = 2 interval misses one case in twenty, and its coverage over many cases is
    # tests/test_u_calibration.py's)
    assert abs(fr.flux_lm - exact) <= 3 * fr.u_lm
    # and it beats the zonal-constant method by a wide margin for narrow beams
    if s >= 20:
        assert abs(fr.flux_lm - exact) * 20 < abs(zonal_constant_flux(d) - exact)


@pytest.mark.parametrize("symmetry", list(Symmetry))
def test_isotropic_flux(symmetry):
    fr = flux(isotropic(symmetry))
    assert fr.flux_lm == pytest.approx(1000.0, rel=1e-9)
    assert fr.down_lm == pytest.approx(500.0, rel=1e-9)


@pytest.mark.parametrize("symmetry", list(Symmetry))
@pytest.mark.parametrize("s", S_VALUES)
def test_beam_and_field_angle_within_0p1_degree(symmetry, s):
    b = beam_angles(spot(s, symmetry), "IES", flux(spot(s, symmetry)).mode)
    for plane in ("C0-C180", "C90-C270"):
        assert b.beam[plane] == pytest.approx(spot_beam(s), abs=0.1)
        assert b.field[plane] == pytest.approx(spot_field(s), abs=0.1)


def test_beam_angle_in_an_asymmetric_plane_matches_exact_root():
    s, a = 4, 0.3
    d = spot(s, Symmetry.BILATERAL, a=a)  # f = cos C: C0 side widened, C180 side narrowed

    def half(c_sign):
        return brentq(lambda g: np.cos(g) ** s * (1 + a * np.sin(g) ** 2 * c_sign) - 0.5, 0, np.pi / 2)

    exact = math.degrees(half(1.0) + half(-1.0))
    # IES threshold is 50 % of the plane's maximum, which here is on the axis (I0)
    assert beam_angles(d).beam["C0-C180"] == pytest.approx(exact, abs=0.1)


@pytest.mark.parametrize("s", S_VALUES)
def test_cie_flux_code_exact(s):
    r = summary(spot(s, Symmetry.QUADRANT))
    assert r["cie_flux_code"] == spot_flux_code(s)


def test_lambertian_flux_code_is_44_75_94_100_100():
    assert summary(spot(1))["cie_flux_code"] == [44, 75, 94, 100, 100]


def test_zonal_percent_of_luminaire_and_lamp():
    d = isotropic(lamp_lumens=2000.0)  # 1000 lm luminaire flux, 2000 lm lamps
    fr = flux(d)
    pct = zonal_percent(zonal_lumens(fr), fr.flux_lm, d.lamp_lumens)
    # an isotropic source: Φ(0, γ) / Φ = (1 − cos γ) / 2
    assert pct["0-60"]["luminaire"] == pytest.approx(25.0, rel=1e-4)
    assert pct["0-60"]["lamp"] == pytest.approx(12.5, rel=1e-4)
    assert pct["0-180"]["luminaire"] == pytest.approx(100.0)
    assert zonal_percent({"0-90": 10.0}, 20.0, None)["0-90"] == {"luminaire": 50.0, "lamp": None}


def test_flux_code_n4_n5_relative_photometry():
    d = isotropic(lamp_lumens=2000.0)  # 1000 lm luminaire flux, 2000 lm lamps: LOR 50 %
    assert cie_flux_code(flux(d), d.lamp_lumens) == [25, 50, 75, 50, 50]


def test_zonal_lumens_lambertian():
    fr = flux(spot(1))
    z = zonal_lumens(fr)
    phi = math.pi * 1000
    for hi in (30, 40, 60, 90):
        assert z[f"0-{hi}"] == pytest.approx(phi * math.sin(math.radians(hi)) ** 2, rel=1e-5)
    for lo in range(0, 90, 10):
        exact = phi * (math.sin(math.radians(lo + 10)) ** 2 - math.sin(math.radians(lo)) ** 2)
        assert z[f"{lo}-{lo + 10}"] == pytest.approx(exact, rel=1e-4)
    assert z["90-180"] == 0.0
    assert z["0-180"] == pytest.approx(fr.flux_lm)
    # the zones around the horizontal that reports print: Φ(a, b) = πI₀(sin²b − sin²a), 0 above 90°
    assert z["60-90"] == pytest.approx(phi * (1 - math.sin(math.radians(60)) ** 2), rel=1e-4)
    assert z["70-100"] == pytest.approx(phi * (1 - math.sin(math.radians(70)) ** 2), rel=1e-4)
    assert z["90-120"] == 0.0
    assert sum(z[f"{a}-{a + 10}"] for a in range(0, 180, 10)) == pytest.approx(fr.flux_lm, rel=1e-12)


def test_hemisphere_only_and_uplight_only_data():
    down = spot(8, gamma_max=90.0)
    assert flux(down).flux_lm == pytest.approx(spot_flux(8), rel=5e-4)
    g = np.arange(90.0, 180.01, 5.0)
    up = Distribution([0.0], g, (1000 * np.cos(np.radians(180 - g)) ** 8)[None, :], Symmetry.AXIAL)
    fr = flux(up)
    assert fr.flux_lm == pytest.approx(spot_flux(8), rel=5e-4)
    assert fr.up_lm == pytest.approx(fr.flux_lm)
    assert beam_angles(up).beam["C0-C180"] == pytest.approx(spot_beam(8), abs=0.1)


def test_non_uniform_gamma_and_c_grids():
    g = np.concatenate([np.arange(0, 20, 1.0), np.arange(20, 90, 5.0), np.arange(90, 181, 15.0)])
    c = np.array([0, 10, 30, 45, 90, 120, 180, 200, 270, 300, 330.0])
    gr, cr = np.radians(g)[None, :], np.radians(c)[:, None]
    i = np.where(
        g[None, :] < 90, 1000 * np.cos(np.minimum(gr, np.pi / 2)) ** 30 * (1 + 0.2 * np.sin(gr) ** 2 * np.cos(cr)), 0.0
    )
    # the periodic spline integrates cos C exactly only on uniform grids; allow for that here
    assert flux(Distribution(c, g, i, Symmetry.NONE)).flux_lm == pytest.approx(spot_flux(30), rel=1e-3)


def test_discretisation_uncertainty_grows_on_coarse_grids():
    fine, coarse = flux(spot(20, step=2.5)), flux(spot(20, step=10.0))
    assert coarse.u_lm > 10 * fine.u_lm
    assert abs(coarse.flux_lm - spot_flux(20)) <= 2 * coarse.u_lm


def test_all_zero_distribution_is_refused():
    g = np.arange(0, 181, 5.0)
    with pytest.raises(DataError, match="no light"):
        flux(Distribution([0.0], g, np.zeros((1, g.size)), Symmetry.AXIAL))


def _fibonacci_sphere(n):
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    r = np.sqrt(1 - z**2)
    phi = math.pi * (1 + 5**0.5) * k
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def test_flux_from_scattered_directions():
    p = _fibonacci_sphere(4000)
    cos_gamma = -p[:, 2]  # nadir is -z
    i = np.where(cos_gamma > 0, 1000 * np.clip(cos_gamma, 0, None) ** 4, 0.0)
    assert flux_scattered(p, i) == pytest.approx(spot_flux(4), rel=2e-3)
    iso = flux_scattered(p, np.full(len(p), 1.0))
    assert iso == pytest.approx(4 * math.pi, rel=1e-9)  # Voronoi cells tile the sphere exactly


def test_flux_from_scattered_hemisphere():
    p = _fibonacci_sphere(4000)
    p = p[p[:, 2] < 0]
    i = 1000 * (-p[:, 2])  # Lambertian
    assert flux_scattered(p, i, hemisphere=True) == pytest.approx(math.pi * 1000, rel=3e-3)
    assert flux_scattered(p, np.ones(len(p)), hemisphere=True) == pytest.approx(2 * math.pi, rel=1e-9)


def test_scattered_bad_input():
    with pytest.raises(DataError):
        flux_scattered(np.zeros((3, 3)) + 1, np.ones(3))
    p = _fibonacci_sphere(10)
    with pytest.raises(DataError, match="distinct"):
        flux_scattered(np.vstack([p, p[:1]]), np.ones(11))


def test_intensity_from_illuminance():
    assert intensity_from_illuminance(250.0, 2.0) == pytest.approx(1000.0)
    assert intensity_from_illuminance(125.0, 2.0, 0.5) == pytest.approx(1000.0)
    with pytest.raises(DataError):
        intensity_from_illuminance(1.0, 0.0)


def test_horizontal_illuminance_check_values():
    # E = I cos³γ / h² (CIE ILV 17-25-104): 1000 cd Lambertian at h = 2 m → 250 lx at nadir, 62.5 lx at x = 2 m
    lam = spot(1, Symmetry.AXIAL)
    assert float(illuminance_on_plane(lam, 0.0, 0.0, 2.0)) == pytest.approx(250.0, rel=1e-9)
    assert float(illuminance_on_plane(lam, 2.0, 0.0, 2.0)) == pytest.approx(62.5, rel=1e-4)
    assert horizontal_illuminance(1000.0, 60.0, 1.0) == pytest.approx(125.0)


def test_intensity_at_interpolates_between_planes():
    d = spot(4, Symmetry.BILATERAL, a=0.3)
    c, g = np.array([7.5, 200.0, 300.0]), np.array([32.5, 41.0, 12.0])
    gr, cr = np.radians(g), np.radians(c)
    exact = 1000 * np.cos(gr) ** 4 * (1 + 0.3 * np.sin(gr) ** 2 * np.cos(cr))
    np.testing.assert_allclose(intensity_at(d, c, g), exact, rtol=2e-3)


def test_efficacy():
    assert efficacy(1000.0, 10.0) == 100.0
    assert efficacy(1000.0, None) is None
    assert efficacy(1000.0, 0.0) is None


def test_a_beam_narrower_than_the_grid_is_warned_about():
    """cos⁴⁰⁰⁰ (about 2° wide) on 5° steps: the quadrature gives 0.21 lm of the exact 2π·1000/4001 =
    1.57 lm; the summary says the grid does not resolve the beam. A cos⁸ beam on the same grid is fine."""
    from goniorig.design.figures import summary

    narrow = summary(spot(4000.0, step=5.0))
    assert abs(narrow["flux_lm"] - spot_flux(4000.0)) > 0.5 * spot_flux(4000.0)
    assert [w["code"] for w in narrow["warnings"]] == ["beam_unresolved"]
    assert "γ steps of 5°" in narrow["warnings"][0]["message"]
    assert summary(spot(8.0, step=5.0))["warnings"] == []


def test_a_coarse_grid_never_gives_a_negative_flux():
    """cos⁸ on 45° steps: a cubic through J(0°, 45°, 90°) rings below zero and once integrated to
    −110 lm; the interpolant that stays non-negative is chosen (here the log one: 504 lm of the exact
    698), and the grid's coarseness is warned about."""
    from goniorig.design.figures import summary

    d = spot(8.0, step=45.0, gamma_max=90.0)
    fr = flux(d)
    assert 0 < fr.flux_lm < spot_flux(8.0) and fr.mode == "log"
    assert [w["code"] for w in summary(d)["warnings"]] == ["beam_unresolved"]


@settings(max_examples=150, deadline=None)
@given(
    n=st.integers(2, 30),
    planes=st.integers(1, 12),
    mode=st.sampled_from(["linear", "log", "lines"]),
    seed=st.integers(0, 2**32 - 1),
    dark=st.floats(0.0, 0.6),
    same=st.booleans(),
)
def test_the_planes_evaluated_together_are_each_planes_own_interpolant_bit_for_bit(n, planes, mode, seed, dark, same):
    """ProfileSet shares one spline among planes whose kinks coincide (rig.interp): every plane's
    values must be exactly those of its own Piecewise (a set of one plane), zero runs, kinks, log
    ends and poles included. (Against the per-plane splines Piecewise built before, on 1,500 random
    profiles: 1,499 identical, one 3-sample segment at a pole within 2e-14 relative.)"""
    from goniorig.photometry.interp import Piecewise, ProfileSet

    rng = np.random.default_rng(seed)
    g = np.sort(rng.choice(np.arange(0.0, 180.1, 2.5), size=n, replace=False))
    y = rng.uniform(0, 1000, size=(planes, n)) * (rng.uniform(size=(planes, n)) >= dark)
    if same:
        y[:] = y[0]
    even = (g[0] == 0.0, g[-1] == 180.0)
    t = np.concatenate([rng.uniform(g[0] - 5, g[-1] + 5, 200), g])
    want = np.array([Piecewise(g, row, mode=mode, even_ends=even)(t) for row in y])
    assert np.array_equal(ProfileSet(g, y, mode=mode, even_ends=even)(t), want)
