"""The stated flux uncertainty of a file is calibrated (issue 24): over distributions of exactly
known flux (tests/calibration_cases.py) on grids of 1° to 22.5°, the error/u of ``rig integrate``'s
flux. Type C: in every grid class, k = 2 coverage ≥ 95 % and the RMS of error/u within [0.5, 1.2]
(a u neither too narrow nor too wide; benchmarks/u_calibration.py prints the table). Type B files
(floodlights on H/V grids): the same in every grid class, and on coarse grids the stated u covers
the exact flux at k = 2 and the spread of the admissible rules on the same data. The rounding of a
file's printed values enters as a term of its own (rig.systems.rounding_u)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from calibration_cases import CLASSES, class_figures, evaluate, flood_exact, flood_file
from hypothesis import given, settings
from hypothesis import strategies as st

from goniorig.design.figures import stated_flux, summary
from goniorig.outputs.formats import read_distribution
from goniorig.photometry.systems import flux_hv_u


@pytest.fixture(scope="module")
def type_c_rows(tmp_path_factory):
    families = ("spot", "batwing", "asymmetric", "tilted")
    return evaluate(tmp_path_factory.mktemp("cal"), stated_flux, families)


@pytest.mark.slow  # a calibration over many distributions (the slow marker's own example)
@pytest.mark.parametrize("cls", CLASSES)
def test_type_c_uncertainty_is_calibrated_in_every_grid_class(type_c_rows, cls):
    n, _, k2, rms, _ = class_figures(type_c_rows, "C", cls)
    assert n >= 40
    assert k2 >= 0.95, (cls, k2)
    assert 0.5 <= rms <= 1.2, (cls, rms)


@pytest.mark.parametrize("step", [10.0, 15.0, 22.5])
@pytest.mark.parametrize("p,q,v0", [(2, 8, 0.0), (10, 40, 0.0), (30, 30, 20.0), (1, 3, 10.0)])
def test_a_coarse_type_b_flood_states_a_u_that_covers_the_truth_and_the_rules(tmp_path, p, q, v0, step):
    """A floodlight-like Type B file from I0 cos^p H cos^q(V − V0) on an H/V grid of 10° to 22.5°."""
    d = read_distribution(flood_file(tmp_path / "flood.ies", p, q, v0, step))
    phi, u, system = stated_flux(d)
    assert system == "B"
    exact = flood_exact(p, q, v0)
    assert abs(phi - exact) <= 2 * u, (phi, u, exact)
    n = d.extra["native"]
    _, _, rules = flux_hv_u("B", n["horizontal"], n["vertical"], n["cd"])
    assert {"cubic"} <= set(rules)
    assert max(abs(v - phi) for v in rules.values()) <= 2 * u, rules
    out = summary(d)
    assert out["flux_down_lm"] + out["flux_up_lm"] == pytest.approx(out["flux_lm"], rel=1e-12)


def test_the_real_floodlight_rules_enter_a_type_b_u(tmp_path):
    """The issue's floodlight: the cubic, linear and trapezoid rules on its data disagree by 0.8 %
    (10649.8, 10698, 10730 lm). Here a flood whose grid leaves the rules 0.5 % or more apart: its u is
    at least the spread over √3, not the 100-fold smaller agreement of two cubic readings."""
    d = read_distribution(flood_file(tmp_path / "f.ies", 4, 12, 15.0, 15.0))
    n = d.extra["native"]
    phi, u, rules = flux_hv_u("B", n["horizontal"], n["vertical"], n["cd"])
    spread = max(abs(v - phi) for v in rules.values())
    assert u >= spread / math.sqrt(3) * (1 - 1e-12)
    assert abs(phi - flood_exact(4, 12, 15.0)) <= 2 * u
    assert np.isfinite(u) and u > 0


@pytest.fixture(scope="module")
def type_b_rows(tmp_path_factory):
    # the 1° grids (181 × 181 values, 18 s) are the benchmark's: here 2.5° to 22.5°
    steps = (2.5, 5.0, 10.0, 15.0, 22.5)
    return evaluate(tmp_path_factory.mktemp("calb"), stated_flux, ("type B flood",), steps=steps)


@pytest.mark.slow  # a calibration over many distributions (the slow marker's own example)
@pytest.mark.parametrize("cls", CLASSES)
def test_type_b_uncertainty_is_calibrated_in_every_grid_class(type_b_rows, cls):
    # five floods (tests/calibration_cases.py) on H/V grids of 2.5° to 22.5°: k = 2 coverage and the
    # RMS of error/u as for Type C. On the very coarse grids (15°–22.5°) halving resolves no narrow
    # beam, and Richardson's estimate from it made u 4–5 × wider than the errors (RMS 0.23) until it
    # was left out where halving moves the flux by over 10 % (rig.systems.HALVING_RESOLVES_REL)
    n, _, k2, rms, _ = class_figures(type_b_rows, "B", cls)
    assert n >= 5
    assert k2 >= 0.95, (cls, k2)
    assert 0.5 <= rms <= 1.2, (cls, rms)


def test_a_grid_too_coarse_to_halve_says_its_u_rests_on_the_rules(tmp_path):
    """A cos^40 flood (half-maximum width 21°) on 15° steps: halved along V to 30° the beam is lost
    (the flux moves by about 36 %), so that halving's Richardson estimate, 48 lm for an error of
    0.3 lm, is left out and the file says why; on 5° steps the halvings resolve it and it says nothing."""
    coarse = summary(read_distribution(flood_file(tmp_path / "c.ies", 10, 40, 0.0, 15.0)))
    codes = [w["code"] for w in coarse["warnings"]]
    assert codes == ["grid_too_coarse_for_u"], codes
    assert "V steps of 15 deg" in coarse["warnings"][0]["message"]
    assert coarse["warnings"][0]["message"].isascii()
    exact = flood_exact(10, 40, 0.0)
    assert abs(coarse["flux_lm"] - exact) <= 2 * coarse["flux_u_lm"] < 0.02 * exact
    fine = summary(read_distribution(flood_file(tmp_path / "f.ies", 10, 40, 0.0, 5.0)))
    assert [w["code"] for w in fine["warnings"]] == []


@settings(max_examples=80, deadline=None)
@given(
    digits=st.integers(2, 8),
    values=st.lists(st.floats(1e-3, 1e6), min_size=1, max_size=40),
)
def test_the_printed_precision_is_the_last_digit_of_the_files_numbers(digits, values):
    # values as a file writes them with ``digits`` significant digits ("%.{digits}g"), one of them
    # with all its digits shown: each value's resolution is its own last digit's place at that count
    from goniorig.photometry.systems import printed_precision

    shown = [float(f"{v:.{digits}g}") for v in values] + [float("1." + "7" * (digits - 1))]
    got = printed_precision(shown)
    want = [10.0 ** (math.floor(math.log10(abs(v))) - digits + 1) for v in shown]
    np.testing.assert_allclose(got, want, rtol=1e-9)
    assert printed_precision([0.0, 0.0]).tolist() == [0.0, 0.0]


def test_the_rounding_term_is_the_scatter_of_the_flux_over_roundings(tmp_path):
    # the flux's SD when every value is moved by up to half its printed resolution (uniform,
    # independent) against rounding_u: Monte Carlo over 150 roundings of one flood file
    from goniorig.photometry.systems import _by_latitude, flux_hv, printed_precision, rounding_u

    d = read_distribution(flood_file(tmp_path / "f.ies", 2, 8, 0.0, 5.0))
    n = d.extra["native"]
    h, v, cd = (np.asarray(n[k], dtype=float) for k in ("horizontal", "vertical", "cd"))
    res = printed_precision(cd)
    rng = np.random.default_rng(11)
    fluxes = [flux_hv("B", h, v, cd + res * rng.uniform(-0.5, 0.5, cd.shape)) for _ in range(150)]
    lat, lon, by_lat = _by_latitude("B", h, v, cd)
    assert rounding_u(lat, lon, by_lat) == pytest.approx(float(np.std(fluxes)), rel=0.25)
