"""The tables lighting designers use (issue 13): CU by the zonal cavity method, the spacing criterion,
the UGR table and the BUG rating, against values derived by hand for analytic sources and against
calculations done here another way."""

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from goniorig.cli import app
from goniorig.design.bug import bug_rating, ratings, zone_lumens
from goniorig.design.cu import ZONAL_A, ZONAL_B, cavity, cu_table, direct_ratio, form_factor
from goniorig.design.figures import summary
from goniorig.design.opening import Opening, opening_from_config, opening_of
from goniorig.design.spacing import spacing_criterion
from goniorig.design.ugr import REFLECTANCES, ROOMS_H, background_illuminance, glare_sum, layout, ugr_table
from goniorig.photometry.distribution import Distribution
from goniorig.photometry.quantities import flux

runner = CliRunner()


def axial(fn, step=1.0, top=180.0) -> Distribution:
    g = np.arange(0.0, top + 1e-9, step)
    return Distribution([0.0], g, np.clip(fn(np.radians(g)), 0.0, None)[None, :], "axial")


def lambertian(i0=1000.0) -> Distribution:
    """A bare Lambertian downlight I = I₀ cos γ below the horizontal: Φ = π I₀."""
    return axial(lambda g: np.where(g <= math.pi / 2, i0 * np.cos(g), 0.0))


# ------------------------------------------------------------------ coefficients of utilisation


def radiosity_cu(rcr, walls, ceiling, floor, phi_d, phi_u, dg, f):
    """CU and the walls' exitance of a three-surface room, solved here as a radiosity balance.

    Derivation: floor area 1, wall area RCR/2.5 (from RCR = 5h(L+W)/(LW)); form factors ceiling→floor
    = floor→ceiling = f, ceiling→walls = floor→walls = 1 − f, and by reciprocity walls→ceiling =
    walls→floor = (1 − f)·2.5/RCR, walls→walls the rest. The lamps put (1 − D)φ_d on the walls, D φ_d
    on the floor and φ_u on the ceiling. Each surface's exitance M = ρ (E₀ + Σ F M); the floor's
    total illuminance × its area is the CU.
    """
    aw = rcr / 2.5
    F = np.zeros((3, 3))  # walls, ceiling, floor
    F[1, 2] = F[2, 1] = f
    F[1, 0] = F[2, 0] = 1 - f
    F[0, 1] = F[0, 2] = (1 - f) / aw
    F[0, 0] = 1 - 2 * F[0, 1]
    e0 = np.array([(1 - dg) * phi_d / aw, phi_u, dg * phi_d])
    rho = np.array([walls, ceiling, floor])
    m = np.linalg.solve(np.eye(3) - rho[:, None] * F, rho * e0)
    return (e0 + F @ m)[2], m[0]


@pytest.mark.parametrize("rcr", [0.5, 1, 3, 6, 10])
@pytest.mark.parametrize("refl", [(0.5, 0.8, 0.2), (0.1, 0.3, 0.2), (0.7, 0.7, 0.2), (0.3, 0.0, 0.2)])
@pytest.mark.parametrize("split", [(1.0, 0.0, 0.7), (0.6, 0.4, 0.55), (0.1, 0.9, 0.8)])
def test_the_zonal_cavity_equations_are_the_three_surface_radiosity_solution(rcr, refl, split):
    phi_d, phi_u, dg = split
    cav = cavity(rcr, *refl, phi_d, phi_u, dg)
    cu, m_walls = radiosity_cu(rcr, *refl, phi_d, phi_u, dg, form_factor(rcr))
    assert cav.cu == pytest.approx(cu, rel=1e-12)
    assert cav.wec == pytest.approx(m_walls, rel=1e-12, abs=1e-15)


def parallel_squares(x):
    """Exact form factor between opposed parallel squares of side x (unit distance)."""
    a = math.sqrt(1 + x * x)
    return (2 / (math.pi * x * x)) * (
        math.log((1 + x * x) / math.sqrt(1 + 2 * x * x)) + 2 * x * a * math.atan(x / a) - 2 * x * math.atan(x)
    )


@pytest.mark.parametrize("rcr", [1, 2, 3, 5, 7, 10])
def test_the_form_factor_and_the_lambertian_direct_ratio_are_those_of_the_square_room(rcr):
    """A square room of side a, cavity height h has RCR = 10 h / a. f₂₃ is the IES fit to the exact
    ceiling–floor form factor; a Lambertian emitter spread over the ceiling sends exactly that form
    factor's share of its flux to the floor, which the zonal multipliers approximate (IES quotes no
    accuracy; we measured ≤ 0.025 here)."""
    exact = parallel_squares(10.0 / rcr)
    assert form_factor(rcr) == pytest.approx(exact, abs=0.0035)
    zones = [math.sin(math.radians(a + 10)) ** 2 - math.sin(math.radians(a)) ** 2 for a in range(0, 90, 10)]
    assert direct_ratio(zones, rcr) == pytest.approx(exact, abs=0.025)


def test_a_lambertian_downlights_cu_table_matches_the_hand_derivation():
    """By hand: a Lambertian downlight's 10° zones hold Φ(sin²b − sin²a), φ_d = 1, φ_u = 0.
    At RCR 0 the work plane takes everything, re-reflected between ceiling and floor cavities:
    CU = 1 / (1 − ρc ρf) → 119, 116, 111, 106, 102, 100 % for ρc = 80, 70, 50, 30, 10, 0 with ρf = 20 %.
    With black walls and ceiling (the 0/0 column) only the direct light and the floor's own
    re-reflection count: C₁ = (1 − f²)/f, C₂ = 1 + f, C₃ = 0.8 (1 + f)/(1 + 0.2 f) and
    CU = [1 − 0.2 C₃ (C₁ + C₂)/(0.8 C₀)]·D / 0.8, with D = Σ K_n (sin² b − sin² a)."""
    d = lambertian()
    fr = flux(d)
    table = cu_table(fr.zone, fr.flux_lm)
    rc, rw, v = table["rc"], table["rw"], table["values"]
    assert [v[i][rw.index(70 if rc[i] >= 70 else 50 if rc[i] > 0 else 0)][0] for i in range(6)] == [
        119,
        116,
        111,
        106,
        102,
        100,
    ]
    for k in range(1, 11):
        f = 0.026 + 0.503 * math.exp(-0.270 * k) + 0.470 * math.exp(-0.119 * k)
        c1, c2, c3 = (1 - f * f) / f, 1 + f, 0.8 * (1 + f) / (1 + 0.2 * f)
        c0 = c1 + c2 + c3
        dg = sum(
            math.exp(-a * k**b) * (math.sin(math.radians(z + 10)) ** 2 - math.sin(math.radians(z)) ** 2)
            for a, b, z in zip(ZONAL_A, ZONAL_B, range(0, 90, 10), strict=True)
        )
        cu = (1 - 0.2 * c3 * (c1 + c2) / (0.8 * c0)) * dg / 0.8
        assert v[rc.index(0)][rw.index(0)][k] == math.floor(100 * cu + 0.5)


def test_the_cu_table_has_the_printed_columns_and_is_ordered_as_physics_says():
    from goniorig.outputs.formats import read_distribution

    d = read_distribution("examples/downlight.ies")
    fr = flux(d)
    t = cu_table(fr.zone, d.lamp_lumens or fr.flux_lm)
    four, three = (70, 50, 30, 10), (50, 30, 10)
    printed = {80: four, 70: four, 50: three, 30: three, 10: three, 0: (0,)}
    for i, rc in enumerate(t["rc"]):
        for j, rw in enumerate(t["rw"]):
            col = t["values"][i][j]
            assert len(col) == 11
            if rw in printed[rc]:
                assert all(isinstance(x, int) for x in col)
                assert col == sorted(col, reverse=True)  # a deeper room loses more light to its walls
            else:
                assert col == [None] * 11
    v = t["values"]
    for k in range(11):  # lighter walls and ceilings return more light
        assert v[0][0][k] >= v[0][1][k] >= v[0][2][k] >= v[0][3][k]
        assert v[0][0][k] >= v[1][0][k]


def test_an_uplight_is_utilised_only_through_the_ceiling():
    d = axial(lambda g: np.where(g >= math.pi / 2, -1000 * np.cos(g), 0.0))
    fr = flux(d)
    v = cu_table(fr.zone, fr.flux_lm)["values"]
    assert v[-1][-1] == [0] * 11  # black ceiling: nothing reaches the work plane
    assert v[0][0][0] == math.floor(100 * 0.8 / (1 - 0.8 * 0.2) + 0.5)  # RCR 0: ρc φ_u / (1 − ρc ρf)


# ------------------------------------------------------------------ spacing criterion


def test_a_lambertian_downlights_spacing_criterion_matches_the_hand_derivation():
    """By hand, I = I₀ cos γ gives E = I₀ cos⁴γ / h². In a plane: 2 E(S/2) = E(0) ⇔ 2/(1 + t²)² = 1
    with t = S/2h, so S/h = 2√(√2 − 1) = 1.287. Diagonal: 4/(1 + S²/2h²)² = 1, so S/h = √2."""
    sc, notes = spacing_criterion(lambertian(), "both_halves")
    assert set(notes) == {"convention"} and "both opposite half-planes" in notes["convention"]
    assert sc["0-180"] == sc["90-270"] == round(2 * math.sqrt(math.sqrt(2) - 1), 2) == 1.29
    assert sc["diagonal"] == round(math.sqrt(2), 2) == 1.41
    # the printed tables' convention (the default): the same values stepped up to the next 0.02
    sc, notes = spacing_criterion(lambertian())
    assert sc == {"0-180": 1.30, "90-270": 1.30, "diagonal": 1.42} and "Photometric Toolbox" in notes["convention"]


@pytest.mark.parametrize("s", [3.0, 8.0, 30.0])
def test_a_cosine_power_spots_spacing_criterion_matches_the_hand_derivation(s):
    """I = I₀ cosˢγ: n cos^(s+3)γ = 1 for n = 2 (in a plane) or 4 (diagonal); S/h = 2 tan γ or √2 tan γ."""
    d = axial(lambda g: np.where(g <= math.pi / 2, 500 * np.cos(g) ** s, 0.0), step=0.5)
    sc, _ = spacing_criterion(d, "both_halves")
    plane = 2 * math.tan(math.acos(2 ** (-1 / (s + 3))))
    diag = math.sqrt(2) * math.tan(math.acos(4 ** (-1 / (s + 3))))
    assert sc["0-180"] == pytest.approx(plane, abs=0.006) and sc["90-270"] == sc["0-180"]
    assert sc["diagonal"] == pytest.approx(diag, abs=0.006)


def test_the_spacing_criterion_of_an_asymmetric_beam_differs_by_plane():
    """Wider along C0–C180 (cos² there, cos⁸ along C90–C270, blended in C): SC is larger in 0–180."""
    c = np.arange(0.0, 360.0, 15.0)
    g = np.arange(0.0, 90.01, 2.5)
    w = np.cos(np.radians(c))[:, None] ** 2
    cos_g = np.cos(np.radians(g))[None, :]
    cd = 800 * (w * cos_g**2 + (1 - w) * cos_g**8)
    sc, _ = spacing_criterion(Distribution(c, g, cd, "none"))
    assert sc["0-180"] > sc["90-270"] + 0.2


def test_the_spacing_criterion_conventions_on_an_asymmetric_beam_worked_by_hand():
    """I(C, γ) = I₀ cos γ (1 + a sin γ cos C), a = 0.5: brighter towards C0, dimmer towards C180,
    the same at nadir. By hand, E = I cos³γ / h², and SC = 2 tan γ where the sum at the midpoint
    falls to I₀:
    - both halves, 0–180: I(0) + I(180) = 2 I₀ cos γ, so 2 cos⁴γ = 1, S/h = 2√(√2 − 1) = 1.287 → 1.29
      (a cancels);
    - Photometric Toolbox, 0–180: 2 I(0) = 2 I₀ cos γ (1 + a sin γ): 2 cos⁴γ (1 + ½ sin γ) = 1, whose
      root is γ = 38.18°, S/h = 1.573, stepped up to 1.58;
    - 90–270 (cos C = 0 both ways): Lambertian, 1.287 → 1.29 / 1.30; diagonal: the four cos C cancel,
      4 cos⁴γ = 1, S/h = √2 tan 45° = 1.414 → 1.41 / 1.42."""
    from scipy.optimize import brentq

    a = 0.5
    c = np.arange(0.0, 360.0, 5.0)
    g = np.arange(0.0, 90.01, 0.5)
    cr, gr = np.radians(c)[:, None], np.radians(g)[None, :]
    cd = 1000.0 * np.cos(gr) * (1 + a * np.sin(gr) * np.cos(cr))
    d = Distribution(c, g, cd, "none")
    root = brentq(lambda x: 2 * math.cos(x) ** 4 * (1 + a * math.sin(x)) - 1, 0.1, 1.2)
    assert math.degrees(root) == pytest.approx(38.18, abs=0.01) and 2 * math.tan(root) == pytest.approx(1.573, abs=1e-3)
    lam = 2 * math.sqrt(math.sqrt(2) - 1)
    halves, _ = spacing_criterion(d, "both_halves")
    assert halves == {"0-180": round(lam, 2), "90-270": round(lam, 2), "diagonal": 1.41}
    toolbox, notes = spacing_criterion(d)
    assert toolbox == {"0-180": 1.58, "90-270": 1.30, "diagonal": 1.42}
    assert math.ceil(2 * math.tan(root) / 0.02) * 0.02 == pytest.approx(1.58)


def test_a_batwing_with_no_light_at_nadir_has_no_spacing_criterion_and_says_why():
    sc, notes = spacing_criterion(axial(lambda g: np.where(g <= math.pi / 2, 1000 * np.sin(g) ** 2, 0.0)))
    assert sc == {"0-180": None, "90-270": None, "diagonal": None}
    assert "nadir" in notes["0-180"]


# ------------------------------------------------------------------ UGR


def guth(t, r, h):
    """The Guth position index as CIE 117 gives it, written out here for one source."""
    alpha = math.degrees(math.atan(abs(t) / h))
    beta = math.degrees(math.atan(math.hypot(t, h) / r))
    return math.exp(
        (35.2 - 0.31889 * alpha - 1.22 * math.exp(-2 * alpha / 9)) * 1e-3 * beta
        + (21 + 0.26667 * alpha - 0.002963 * alpha**2) * 1e-5 * beta**2
    )


def parallel_rectangles(a, b, c):
    """Exact form factor between opposed parallel rectangles a × b at distance c."""
    x, y = a / c, b / c
    return (2 / (math.pi * x * y)) * (
        math.log(math.sqrt((1 + x * x) * (1 + y * y) / (1 + x * x + y * y)))
        + x * math.sqrt(1 + y * y) * math.atan(x / math.sqrt(1 + y * y))
        + y * math.sqrt(1 + x * x) * math.atan(y / math.sqrt(1 + x * x))
        - x * math.atan(x)
        - y * math.atan(y)
    )


def point_to_rectangle(a, b):
    """Share of a downward Lambertian point source's flux that lands on an a × b rectangle whose
    corner is below it, at unit depth (the differential-area-to-rectangle form factor)."""
    return (1 / (2 * math.pi)) * (
        a / math.sqrt(1 + a * a) * math.atan(b / math.sqrt(1 + a * a))
        + b / math.sqrt(1 + b * b) * math.atan(a / math.sqrt(1 + b * b))
    )


def independent_ugr(i0, side, x, y, refl, s=0.25):
    """UGR of square Lambertian panels (side m, I = I₀ cos γ) in an X × Y room (units of H = 1 m),
    computed another way: luminance L = I₀/A (the same from every direction), ω = A cos γ / d², one
    loop over the luminaires (those CIE 117's Table 4.1 holds, p from it); the background from a
    radiosity solve with exact form factors and the direct flux on the floor summed luminaire by
    luminaire."""
    area = side * side
    lum = i0 / area
    total, floor_share = 0.0, 0.0
    n = 0
    for i in range(round(x / s)):
        for j in range(round(y / s)):
            t, r = -x / 2 + s * (i + 0.5), s * (j + 0.5)
            d2 = t * t + r * r + 1.0
            omega = area / math.sqrt(d2) / d2  # A cos γ / d², cos γ = 1/d
            p = table_4_1(abs(t) / r, 1.0 / r)  # CIE 117 Table 4.1, where it holds the luminaire
            if p is not None and math.degrees(math.atan(math.hypot(t, r))) <= 85.0:
                total += lum**2 * omega / p**2
            px, py = t + x / 2, r  # the luminaire over the floor x ∈ [0, X], y ∈ [0, Y]
            floor_share += sum(
                point_to_rectangle(a, b) for a in (px, x - px) for b in (py, y - py)
            )  # four rectangles meet below it
            n += 1
    phi = math.pi * i0
    dg = floor_share / n
    a_f, a_w = x * y, 2 * (x + y)
    fcf = parallel_rectangles(x, y, 1.0)
    F = np.zeros((3, 3))  # walls, ceiling, floor
    F[1, 2] = F[2, 1] = fcf
    F[1, 0] = F[2, 0] = 1 - fcf
    F[0, 1] = F[0, 2] = (1 - fcf) * a_f / a_w
    F[0, 0] = 1 - 2 * F[0, 1]
    rc, rw, rf = refl
    e0 = n * phi * np.array([(1 - dg) / a_w, 0.0, dg / a_f])
    rho = np.array([rw, rc, rf])
    m = np.linalg.solve(np.eye(3) - rho[:, None] * F, rho * e0)
    e_ind_walls = (F @ m)[0]
    return 8 * math.log10(0.25 / (e_ind_walls / math.pi) * total)


@pytest.mark.parametrize("room", [(2, 4), (4, 8), (8, 8), (12, 4)])
@pytest.mark.parametrize("refl", [(0.7, 0.5, 0.2), (0.3, 0.3, 0.2)])
def test_the_ugr_of_lambertian_panels_matches_an_independent_calculation(room, refl):
    """The table's UGR of 0.6 m Lambertian panels against :func:`independent_ugr`, within 0.15: the
    table's background comes from the zonal cavity method (zonal multipliers, f₂₃), the independent
    one from exact form factors; measured differences are ≤ 0.1 (rounding included)."""
    d = lambertian(1000.0)
    fr = flux(d)
    table = ugr_table(d, fr.zone, fr.flux_lm, Opening(0.6, 0.6, 0.0))
    k, m = ROOMS_H.index(room), REFLECTANCES.index(refl)
    want = independent_ugr(1000.0, 0.6, *room, refl)
    assert table["crosswise"][k][m] == pytest.approx(want, abs=0.15)
    assert table["endwise"][k][m] == table["crosswise"][k][m]  # a round-symmetric beam and a square


# CIE 117:1995 Table 4.1 (the Guth position index), transcribed for the test on its own: one line
# per T/R = 0.0, 0.1, … 3.0, the H/R = 0.0, 0.1, … 1.9 columns; "-" outside the field of view
CIE117_TABLE_4_1 = [
    line.split()
    for line in (__import__("pathlib").Path(__file__).parent / "data" / "ugr" / "cie117_table_4_1.txt")
    .read_text()
    .splitlines()
    if line and not line.startswith("#")
]


def table_4_1(tr: float, hr: float) -> float | None:
    """p from CIE 117 Table 4.1 by bilinear interpolation; None outside it or next to a "-"."""
    rows = CIE117_TABLE_4_1
    x, y = tr / 0.1, hr / 0.1
    if x > 30 + 1e-9 or y > 19 + 1e-9:
        return None
    i, j = min(int(x), 29), min(int(y), 18)
    p = 0.0
    for a, wa in ((i, 1 - (x - i)), (i + 1, x - i)):
        for b, wb in ((j, 1 - (y - j)), (j + 1, y - j)):
            if wa * wb > 1e-12:
                if rows[a][b] == "-":
                    return None
                p += wa * wb * float(rows[a][b])
    return p


def cie117_ugr(intensity, diameter, x, y, refl, s=0.25, zone_lm=None, flux_lm=None):
    """UGR of an axially symmetric luminaire (``intensity(γ rad)`` in cd, a flat round opening of
    ``diameter`` m) in an X × Y room (units of H = 1 m), summed luminaire by luminaire as CIE 117
    defines it: L = I / A_p, ω = A_p / d² with A_p = A cos γ, p from Table 4.1, and only the
    luminaires the table holds (H/R ≤ 1.9, T/R ≤ 3, no "-" cell, γ ≤ 85°). The background is
    rig.ugr's (checked on its own by the exact form-factor test above)."""
    area = math.pi * diameter**2 / 4
    total = 0.0
    for i in range(round(x / s)):
        for j in range(round(y / s)):
            t, r = -x / 2 + s * (i + 0.5), s * (j + 0.5)
            p = table_4_1(abs(t) / r, 1.0 / r)
            gamma = math.atan(math.hypot(t, r))
            if p is None or math.degrees(gamma) > 85.0:
                continue
            d2 = t * t + r * r + 1.0
            a_p = area * math.cos(gamma)
            lum, omega = intensity(gamma) / a_p, a_p / d2
            total += lum**2 * omega / p**2
    e_ind = background_illuminance(zone_lm, flux_lm, x, y, refl)
    return 8 * math.log10(0.25 / (e_ind / math.pi) * total)


def old_guth_sum_ugr(intensity, diameter, x, y, refl, zone_lm, flux_lm, s=0.25):
    """The old rule: every luminaire in front of the eye, through Guth's closed-form fit."""
    area = math.pi * diameter**2 / 4
    total = 0.0
    for i in range(round(x / s)):
        for j in range(round(y / s)):
            t, r = -x / 2 + s * (i + 0.5), s * (j + 0.5)
            d2 = t * t + r * r + 1.0
            gamma = math.atan(math.hypot(t, r))
            total += intensity(gamma) ** 2 / (area * math.cos(gamma) * d2 * guth(t, r, 1.0) ** 2)
    return 8 * math.log10(0.25 * math.pi * total / background_illuminance(zone_lm, flux_lm, x, y, refl))


UGR_ROOMS = [(2, 4), (4, 8), (8, 4), (8, 8), (12, 4)]
UGR_REFL = [(0.7, 0.5, 0.2), (0.3, 0.3, 0.2)]


@pytest.mark.parametrize(("n", "name"), [(40, "narrow"), (1, "wide")])
def test_the_ugr_table_agrees_with_an_independent_cie_117_sum(n, name):
    """CIE 117's table domain, against an independent sum (:func:`cie117_ugr`) within 0.1 in every
    cell of 5 rooms × 2 reflectance sets, for a narrow cos⁴⁰ downlight (beam 21°) and a wide
    Lambertian one, 1000 lm through a 0.1 m round opening. For the narrow one the old rule (every
    luminaire, Guth's formula) was more than 3 off in some cells."""
    i0 = (n + 1) * 1000.0 / (2 * math.pi)

    def intensity(g):
        return i0 * max(math.cos(g), 0.0) ** n

    d = axial(lambda g: i0 * np.clip(np.cos(g), 0.0, None) ** n, step=0.5)
    fr = flux(d)
    table = ugr_table(d, fr.zone, fr.flux_lm, Opening(0.1, 0.1, 0.0, round=True))
    worst_old = 0.0
    for room in UGR_ROOMS:
        for refl in UGR_REFL:
            k, m = ROOMS_H.index(room), REFLECTANCES.index(refl)
            want = cie117_ugr(intensity, 0.1, *room, refl, zone_lm=fr.zone, flux_lm=fr.flux_lm)
            assert table["crosswise"][k][m] == pytest.approx(want, abs=0.1), (room, refl)
            assert table["endwise"][k][m] == table["crosswise"][k][m]
            old = old_guth_sum_ugr(intensity, 0.1, *room, refl, fr.zone, fr.flux_lm)
            worst_old = max(worst_old, abs(old - want))
    if name == "narrow":
        assert worst_old > 3.0, worst_old


UGR_DATA = __import__("pathlib").Path(__file__).parent / "data" / "ugr"


def printed_table(name: str) -> np.ndarray:
    """A catalogue UGR table (19 rooms × crosswise and endwise 5 reflectances); NaN for "<10.0"."""
    text = (UGR_DATA / name).read_text().split()
    return np.array([[np.nan if v.startswith("<") else float(v) for v in row.split(",")] for row in text])


@pytest.mark.parametrize(
    ("ldt", "table", "within"),
    [
        ("cie190_example.ldt", "relux.csv", 0.15),  # measured: 0.10 (was 0.30 with every luminaire summed)
        ("cie190_example.ldt", "dialux.csv", 0.5),  # measured: 0.40
        ("linear_12334lm.ldt", "relux_linear.csv", 0.35),  # measured: 0.30 (was 2.20)
    ],
)
def test_the_ugr_table_matches_the_catalogue_tables_of_relux_and_dialux(ldt, table, within):
    """Outside references: the tables Relux and DIALux print for two real luminaire files (the CIE
    190 example luminaire and a linear LED luminaire; tests/data/ugr/README.md), every printed
    cell of the 19 rooms × 5 reflectances × 2 views."""
    from goniorig.outputs.formats import read_distribution

    d = read_distribution(UGR_DATA / ldt)
    fr = flux(d)
    got = ugr_table(d, fr.zone, fr.flux_lm, opening_of(d))
    ours = np.hstack([np.array(got["crosswise"], float), np.array(got["endwise"], float)])
    ref = printed_table(table)
    assert np.nanmax(np.abs(ours - ref)) <= within + 1e-9, np.nanmax(np.abs(ours - ref))


def test_the_ugr_rises_as_8_log_of_the_flux_and_falls_as_8_log_of_the_luminous_area():
    """UGR = 8 log₁₀(0.25 Σ L²ω/p² / L_b) with L²ω = I²/(A d²) and L_b ∝ Φ: doubling every
    intensity adds 8 log₁₀ 2 = 2.408, halving the area adds the same."""
    d = lambertian(1000.0)
    fr = flux(d)
    op, half = Opening(0.6, 0.6, 0.0), Opening(0.6, 0.3, 0.0)
    t, r = layout(4, 8)
    base = glare_sum(d, op, t, r, False)
    e = background_illuminance(fr.zone, fr.flux_lm, 4, 8, (0.7, 0.5, 0.2))
    d2 = lambertian(2000.0)
    fr2 = flux(d2)
    up = glare_sum(d2, op, t, r, False) / background_illuminance(fr2.zone, fr2.flux_lm, 4, 8, (0.7, 0.5, 0.2))
    assert 8 * math.log10(up / (base / e)) == pytest.approx(8 * math.log10(2), abs=1e-6)
    assert 8 * math.log10(glare_sum(d, half, t, r, False) / base) == pytest.approx(8 * math.log10(2), abs=1e-9)


def test_crosswise_and_endwise_differ_for_a_linear_luminaire():
    """A long luminaire (1.2 × 0.1 m, axis along C90–C270, 5 cm deep) with the same beam in every
    plane: crosswise the eye sees its long side face, a larger projected area, so a lower UGR."""
    d = axial(lambda g: np.where(g <= math.pi / 2, 1000 * np.cos(g), 0.0))
    fr = flux(d)
    tall = Opening(0.1, 1.2, 0.05)  # length along C0–C180 0.1 m, width along C90–C270 1.2 m, 5 cm sides
    table = ugr_table(d, fr.zone, fr.flux_lm, tall)
    k = ROOMS_H.index((4, 8))
    # crosswise the eye looks along C0–C180 and sees the 1.2 m × 5 cm side face; endwise the 0.1 m one
    assert table["crosswise"][k][0] < table["endwise"][k][0]


def test_no_luminous_opening_means_no_ugr_table_and_a_reason():
    s = summary(lambertian())
    assert s["ugr_table"] is None and "luminous opening" in s["ugr_null_reason"]
    assert s["cu_table"]["values"][0][0][0] == 119 and s["spacing_criterion"]["diagonal"] == 1.42
    assert s["spacing_criterion_both_halves"]["diagonal"] == 1.41


def test_the_opening_is_read_from_ies_ldt_and_the_config(tmp_path):
    from goniorig.outputs.formats import read_distribution
    from goniorig.outputs.formats.ies import ies_text

    d = lambertian()
    assert opening_of(d) is None
    assert opening_from_config({"luminous_diameter_m": 0.2}).bottom_area_m2 == pytest.approx(math.pi * 0.01)
    assert opening_from_config({"luminous_length_m": 0.6, "luminous_width_m": 0.3}).bottom_area_m2 == pytest.approx(
        0.18
    )
    assert opening_from_config({}) is None
    from dataclasses import replace

    p = tmp_path / "x.ies"
    p.write_text(ies_text(replace(d, extra={"width": 0.3, "length": 0.6, "height": 0.0, "units": 2})))
    op = opening_of(read_distribution(p))
    assert (op.length_m, op.width_m, op.round) == (0.6, 0.3, False)


# ------------------------------------------------------------------ BUG rating


def bug_of(d):
    fr = flux(d)
    return bug_rating(d, fr.zone, fr.flux_lm)


@pytest.mark.parametrize(
    ("flux_lm", "rating"),
    [(1000.0, "B1 U0 G1"), (10000.0, "B3 U0 G3"), (700.0, "B0 U0 G1"), (300.0, "B0 U0 G0")],
)
def test_a_lambertian_downlights_bug_zones_and_rating_match_the_hand_derivation(flux_lm, rating):
    """By hand: I = (Φ/π) cos γ puts Φ (sin²b − sin²a) in the band a–b, half in front and half
    behind: BL = FL = Φ/8, BM = FM = Φ/4, BH = FH = Φ (sin²80° − ¾)/2 = 0.10992 Φ, BVH = FVH =
    Φ cos²80°/2 = 0.015077 Φ, nothing up. 1000 lm: BL 125 > 110 → B1, FVH 15.1 > 10 → G1.
    10 000 lm: BL 1250, BM 2500, BH 1099 > 1000 → B3; FVH 151 ≤ 225 but BH 1099 > 1000 → G3.
    700 lm: BL 87.5, BM 175, BH 77 → B0; FVH 10.6 > 10 → G1. 300 lm: every zone within B0 and G0."""
    z = bug_of(lambertian(flux_lm / math.pi))["zones_lm"]
    by_hand = {
        "L": flux_lm / 8,
        "M": flux_lm / 4,
        "H": flux_lm * (math.sin(math.radians(80)) ** 2 - 0.75) / 2,
        "VH": flux_lm * math.cos(math.radians(80)) ** 2 / 2,
    }
    for band, lm in by_hand.items():
        assert z[f"F{band}"] == pytest.approx(lm, rel=0.002) and z[f"B{band}"] == pytest.approx(lm, rel=0.002)
    assert z["UL"] == z["UH"] == 0.0
    assert bug_of(lambertian(flux_lm / math.pi))["rating"] == rating


def test_a_forward_throw_has_no_backlight_and_uplight_rates_by_its_zones():
    """Light only on the street side (C 0–180°) leaves the back zones empty: B0 at any flux. An
    isotropic 20 cd above the horizontal adds UL = 2π·20·(cos 90° − cos 100°) = 21.8 lm
    and UH = 2π·20·(cos 100° + 1) = 103.8 lm: beyond U2 (50), within U3 (500)."""
    c = np.arange(0.0, 360.0, 5.0)
    g = np.arange(0.0, 180.01, 1.0)
    front = np.clip(np.sin(np.radians(c)), 0.0, None)[:, None] ** 2
    cd = 3000 * front * np.clip(np.cos(np.radians(g)), 0.0, None)[None, :]
    r = bug_of(Distribution(c, g, cd, "none"))
    assert r["b"] == 0 and r["zones_lm"]["BL"] < 1e-4 * r["zones_lm"]["FL"]
    up = axial(lambda x: np.where(x <= math.pi / 2, 300 * np.cos(x), 20.0), step=0.5)
    z = bug_of(up)
    assert z["zones_lm"]["UL"] == pytest.approx(2 * math.pi * 20 * math.cos(math.radians(80)), rel=0.03)
    assert z["zones_lm"]["UH"] == pytest.approx(2 * math.pi * 20 * (1 - math.cos(math.radians(80))), rel=0.01)
    assert z["u"] == 3


# ------------------------------------------------------------------ in rig integrate, the API and a run


def test_rig_integrate_json_carries_the_design_tables():
    r = runner.invoke(app, ["integrate", "examples/downlight.ies", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["cu_table"]["rcr"] == list(range(11)) and out["cu_table"]["rc"] == [80, 70, 50, 30, 10, 0]
    assert out["cu_table"]["rw"] == [70, 50, 30, 10, 0]
    assert set(out["spacing_criterion"]) == {"0-180", "90-270", "diagonal"}
    assert out["bug_rating"]["rating"].startswith("B")
    text = runner.invoke(app, ["integrate", "examples/downlight.ies"])
    assert "coefficients of utilisation" in text.stdout and "spacing criterion" in text.stdout


def test_a_scanned_runs_tables_match_those_of_the_simulated_luminaire(sim_run):
    """End to end: the run (a 1000 lm cos⁶ spot, 80 mm round opening, 15° × 5° grid) against the
    simulator's own luminaire tabulated on a 1° grid: CU within 1 point, SC within 0.03, UGR within
    0.3 and the same BUG rating."""
    from goniorig.api import open_run
    from goniorig.scanning.simrig import parse_luminaire

    _, db, run_id, _ = sim_run
    got = open_run(run_id, db).summary()
    lum = parse_luminaire("spot:flux=1000,s=6")
    g = np.arange(0.0, 180.01, 1.0)
    truth = Distribution([0.0], g, lum.intensity_cg(np.zeros_like(g), g)[None, :], "axial")
    want = summary(truth, Opening(0.08, 0.08, 0.0, round=True))
    for i, rows in enumerate(want["cu_table"]["values"]):
        for j, col in enumerate(rows):
            for k, v in enumerate(col):
                assert (v is None) == (got["cu_table"]["values"][i][j][k] is None)
                if v is not None:
                    assert abs(got["cu_table"]["values"][i][j][k] - v) <= 1
    for plane, v in want["spacing_criterion"].items():
        assert got["spacing_criterion"][plane] == pytest.approx(v, abs=0.03)
    assert got["ugr_table"] is not None
    for view in ("crosswise", "endwise"):
        assert np.allclose(got["ugr_table"][view], want["ugr_table"][view], atol=0.3)
    assert got["bug_rating"]["rating"] == want["bug_rating"]["rating"]


def _roadway(street_c: float, flux_scale: float = 1.0):
    """A forward-throw roadway distribution: light only in the half centred on ``street_c``, peaked
    at γ 65° (where FH collects it), I = 8000·cos⁴ of the angle from the street direction."""
    c = np.arange(0.0, 360.0, 5.0)
    g = np.arange(0.0, 180.01, 2.5)
    off = np.radians((c - street_c + 180.0) % 360.0 - 180.0)
    lateral = np.clip(np.cos(off), 0.0, None) ** 4
    vertical = np.exp(-(((g - 65.0) / 12.0) ** 2)) * (g < 90.0)
    return c, g, flux_scale * 8000.0 * lateral[:, None] * vertical[None, :]


def test_the_street_side_follows_the_files_convention(tmp_path):
    """TM-15-11: forward is "270 to 90 degrees horizontal" in an IES file (centred on H 0); in
    EULUMDAT the street side is centred on C 90. The same physical luminaire written in each
    file's convention: FH ≫ BH, and the same zones and rating from both."""
    from goniorig.outputs.formats import read_distribution
    from goniorig.outputs.formats.ies import write_ies
    from goniorig.outputs.formats.ldt import ldt_text

    c, g, cd = _roadway(0.0)
    ies = tmp_path / "road.ies"
    write_ies(Distribution(c, g, cd, "none"), ies)
    c2, g2, cd2 = _roadway(90.0)
    ldt = tmp_path / "road.ldt"
    ldt.write_text(ldt_text(Distribution(c2, g2, cd2, "none")), encoding="latin-1")
    got = {}
    for path in (ies, ldt):
        d = read_distribution(path)
        got[path.suffix] = bug_of(d)
    a, b = got[".ies"], got[".ldt"]
    assert a["street_side"] == "ies" and "centred on H 0" in a["method"]
    assert b["street_side"] == "ldt" and "centred on C 90" in b["method"]
    assert a["zones_lm"]["FH"] > 100 * max(a["zones_lm"]["BH"], 1e-9)
    for z, lm in a["zones_lm"].items():
        assert b["zones_lm"][z] == pytest.approx(lm, rel=0.01, abs=1e-6)
    assert a["rating"] == b["rating"]
    # the old rule (front = C 0–180 for every file) read the IES file's street side as half back
    old = zone_lumens(read_distribution(ies), flux(read_distribution(ies)).zone, street_c=90.0)
    assert old["BH"] == pytest.approx(old["FH"], rel=0.01)


@pytest.mark.parametrize(
    ("fvh", "g"),
    [(224.0, 2), (226.0, 3), (499.0, 3), (501.0, 4), (749.0, 4), (751.0, 5)],
)
def test_the_glare_boundaries_are_the_addendum_a_limits(fvh, g):
    """TM-15-11 Addendum A (Title 24 Tables 130.2-A/B): FVH and BVH ≤ 10, 100, 225, 500, 750 lm."""
    zones = dict.fromkeys(("FL", "FM", "FH", "FVH", "BL", "BM", "BH", "BVH", "UL", "UH"), 0.0)
    assert ratings({**zones, "FVH": fvh})[2] == g
    assert ratings({**zones, "BVH": fvh})[2] == g


def test_type_v_glare_limits_judge_bh_as_fh_and_are_marked_unverified():
    zones = dict.fromkeys(("FL", "FM", "FH", "FVH", "BL", "BM", "BH", "BVH", "UL", "UH"), 0.0)
    zones["BH"] = 1500.0  # G3 by the BH row (≤ 2500), G1 by the FH row (≤ 1800)
    assert ratings(zones)[2] == 3 and ratings(zones, type_v=True)[2] == 1
    d = lambertian(1000.0 / math.pi)
    fr = flux(d)
    assert "UNVERIFIED" in bug_rating(d, fr.zone, fr.flux_lm, type_v=True)["method"]


def test_the_observer_position_variation_is_stated_for_three_spacings_and_marked_unverified():
    """CIE 190's observer-position variation for S = 1.0, 1.5, 2.0 H: a [max, min] pair per spacing
    and view. Checked against an independent sum (:func:`cie117_ugr`'s rules, the eye moved by
    shifting the array) at the positions that set the extremes; the method is marked UNVERIFIED."""
    from goniorig.design.ugr import observer_variation

    d = lambertian(1000.0)
    fr = flux(d)
    op = Opening(0.6, 0.6, 0.0)
    var = observer_variation(d, op, fr.zone, fr.flux_lm)
    assert var["spacings_h"] == [1.0, 1.5, 2.0] and "UNVERIFIED" in var["method"]
    table = ugr_table(d, fr.zone, fr.flux_lm, op)["reference"]["crosswise"]
    for k, s in enumerate(var["spacings_h"]):
        hi, lo = var["crosswise"][k]
        assert lo <= hi and var["endwise"][k] == var["crosswise"][k]  # a square Lambertian panel
        # the independent sum over the same positions gives the same extremes (±0.1 for rounding)
        got = []
        for dt in np.linspace(0.0, s / 2, 5):
            for dr in np.linspace(0.0, s, 8, endpoint=False):
                total = 0.0
                for i in range(round(4 / s)):
                    for j in range(round(8 / s)):
                        t, r = -2 + s * (i + 0.5) - dt, s * (j + 0.5) - dr
                        if r <= 0:
                            continue
                        p = table_4_1(abs(t) / r, 1.0 / r)
                        if p is None or math.degrees(math.atan(math.hypot(t, r))) > 85.0:
                            continue
                        d2 = t * t + r * r + 1.0
                        total += 1000.0**2 / (0.36 * d2**1.5 * p**2)  # L = I0/A, ω = A cos γ / d², cos γ = 1/d
                e = background_illuminance(fr.zone, fr.flux_lm, 4, 8, (0.7, 0.5, 0.2), spacing_h=s)
                got.append(8 * math.log10(0.25 * math.pi * total / e) - table)
        assert max(got) == pytest.approx(hi, abs=0.1) and min(got) == pytest.approx(lo, abs=0.1)
