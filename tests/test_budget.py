"""The flux's uncertainty as a certificate states it (issue 25, part 3): the GUM budget (rig.budget)
and a default simulated run's budget, component by component."""

import json
import math

import pytest
from typer.testing import CliRunner

from goniorig.analysis.budget import Budget, Component, coverage_factor, rectangular
from goniorig.cli import app

runner = CliRunner()

#: JCGM 100:2008 (GUM) Table G.2, t_p(ν) for p = 95.45 %, to the table's two decimals
GUM_TABLE_G2 = {1: 13.97, 2: 4.53, 3: 3.31, 4: 2.87, 5: 2.65, 6: 2.52, 8: 2.37, 10: 2.28, 16: 2.17, 20: 2.13, 50: 2.05}


@pytest.mark.parametrize("dof, k", sorted(GUM_TABLE_G2.items()))
def test_the_coverage_factor_is_the_gums_table_g2(dof, k):
    assert coverage_factor(dof) == pytest.approx(k, abs=0.006)


def test_an_infinite_dof_is_k_2():
    assert coverage_factor(math.inf) == 2.0


def _c(name, u_lm, dof=math.inf, rep=False):
    return Component(name, name, u_lm, "lm", 1.0, "A" if dof < math.inf else "B", "normal", dof, rep)


def test_welch_satterthwaite_by_hand():
    """Two components of 1 lm, one with ν = 4, one exact: u_c = √2, ν_eff = u_c⁴ / (1⁴/4) = 16,
    so k = t₉₅.₄₅(16) = 2.17 (GUM Table G.2) and U = 2.17 √2."""
    b = Budget((_c("a", 1.0, 4.0, True), _c("b", 1.0)))
    assert b.u_c == pytest.approx(math.sqrt(2))
    assert b.dof_eff == 16.0
    assert b.coverage_factor == pytest.approx(2.17, abs=0.006)
    assert b.expanded_lm == pytest.approx(b.coverage_factor * math.sqrt(2))
    assert b.repeatability_lm == pytest.approx(1.0)  # the measurement's own part alone
    # ν_eff is truncated to an integer (GUM G.4.1): 3 lm with ν = 5 beside 4 lm exact gives 5⁴·5/3⁴ = 38.6
    assert Budget((_c("a", 3.0, 5.0), _c("b", 4.0))).dof_eff == 38.0


def test_a_sensitivity_scales_the_input_quantity():
    c = Component("distance", "d", 0.001, "m", 2000.0, "B", "normal")
    assert c.u_lm == pytest.approx(2.0) and rectangular(0.03) == pytest.approx(0.03 / math.sqrt(3))
    d = c.as_dict()
    assert d["u_lm"] == pytest.approx(2.0) and d["dof"] is None  # ∞ is JSON null


#: what a default simulated run's budget holds (no calibration section: the meter's class stands for
#: its calibration, spectral mismatch, cosine response, linearity and fatigue at once)
DEFAULT_COMPONENTS = [
    "noise",
    "discretisation",
    "drift",
    "stabilisation",
    "blur",
    "meter_class",
    "distance",
    "angular_position",
    "stray_light",
]


def test_the_default_runs_budget_lists_every_component_and_u_at_k_2(tmp_path):
    db = tmp_path / "runs.sqlite"
    out = json.loads(runner.invoke(app, ["scan", "--sim", "--json", "--db", str(db)]).stdout)
    comps = out["uncertainty_budget"]
    assert [c["name"] for c in comps] == DEFAULT_COMPONENTS
    for c in comps:
        assert set(c) >= {"quantity", "u", "unit", "sensitivity", "u_lm", "type", "distribution", "dof"}
        assert c["u_lm"] >= 0 and math.isfinite(c["u_lm"]) and c["type"] in ("A", "B")
        assert c["u_lm"] == pytest.approx(abs(c["u"] * c["sensitivity"]), rel=1e-12)
    u_c = math.sqrt(sum(c["u_lm"] ** 2 for c in comps))
    assert out["flux_u_total_lm"] == pytest.approx(u_c, rel=1e-12)
    rep = math.sqrt(sum(c["u_lm"] ** 2 for c in comps if c["name"] in DEFAULT_COMPONENTS[:5]))
    assert out["flux_u_lm"] == pytest.approx(rep, rel=1e-12)  # k = 1 repeatability, as before
    # the class's bound dominates: ν_eff is large and k is the normal distribution's 2
    assert out["coverage_factor"] == pytest.approx(2.0, abs=0.01) and out["coverage_probability"] == 0.9545
    assert out["flux_U_lm"] == pytest.approx(out["coverage_factor"] * u_c, rel=1e-12)
    assert abs(out["flux_lm"] - out["sim_truth_flux_lm"]) <= out["flux_U_lm"]
    # the terms that are not the meter's own: they alone must cover the simulator's exact meter
    no_meter = math.sqrt(sum(c["u_lm"] ** 2 for c in comps if c["name"] != "meter_class"))
    assert abs(out["flux_lm"] - out["sim_truth_flux_lm"]) <= 2 * no_meter
    text = runner.invoke(app, ["show", out["run_id"], "--db", str(db)]).stdout
    assert "uncertainty budget" in text and "expanded U" in text and "U = " in text
    # the same figures go into the exports: the IES keyword and the LDT's date line
    ies = tmp_path / "x.ies"
    runner.invoke(app, ["export", out["run_id"], "--format", "ies", "--out", str(ies), "--db", str(db)])
    assert f"U = {out['flux_U_lm']:.1f} lm (k = 2" in ies.read_text()


def test_a_temperature_term_where_the_lab_entered_one(tmp_path):
    cfg = tmp_path / "t.toml"
    cfg.write_text(
        '[scan]\ngrid = "45x15"\n[run]\nambient_temperature_c = 29.0\n[photometer.calibration]\nu_rel = 0.005\n'
        "temperature_coefficient_per_k = 0.002\ntemperature_c = 23.0\n"
    )
    out = json.loads(
        runner.invoke(app, ["scan", "--sim", "--config", str(cfg), "--json", "--db", str(tmp_path / "r.sqlite")]).stdout
    )
    t = {c["name"]: c for c in out["uncertainty_budget"]}["temperature"]
    assert t["u"] == pytest.approx(0.002 * 6 / math.sqrt(3)) and t["distribution"] == "rectangular"
    assert {"calibration", "spectral_mismatch", "linearity"} <= {c["name"] for c in out["uncertainty_budget"]}


def test_the_quantiles_are_scipy_stats_own_to_the_bit():
    """goniorig.analysis.quantiles evaluates the χ², F, t and binomial quantiles from scipy.special
    (scipy.stats costs 0.7 s to import in every process that computes a flux): the values must be
    exactly scipy.stats's, over the degrees of freedom the budget, the drift test and the fit use."""
    from scipy import stats

    from goniorig.analysis.fit import OUTLIER_P, OUTLIER_TAIL
    from goniorig.analysis.quantiles import binom_ppf, chi2_ppf, f_ppf, t_ppf

    for nu in [*range(1, 200), 0.5, 2.5, 17.3, 1e4]:
        assert chi2_ppf(0.95, nu) == stats.chi2.ppf(0.95, nu), nu
        assert t_ppf(0.97725, nu) == stats.t.ppf(0.97725, nu), nu
        for dof in (1, 3, 30, 1000):
            assert f_ppf(0.95, nu, dof) == stats.f.ppf(0.95, nu, dof), (nu, dof)
    for n in [*range(0, 3000), 10_000, 100_000]:
        assert binom_ppf(1 - OUTLIER_TAIL, n, OUTLIER_P) == stats.binom.ppf(1 - OUTLIER_TAIL, n, OUTLIER_P), n
    for q, n, p in [(0.5, 10, 0.5), (0.999, 7, 0.9), (0.01, 50, 0.02), (0.3, 1, 0.3)]:
        assert binom_ppf(q, n, p) == stats.binom.ppf(q, n, p), (q, n, p)
