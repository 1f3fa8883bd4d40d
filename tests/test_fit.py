"""Bayesian fits: recovery of known truths, model choice, honesty about convergence, bad input."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from goniorig.analysis.fit import FitData, ModelSpec, Posterior, candidate_specs, compare, fit, least_squares_fit
from goniorig.cli import app
from goniorig.errors import DataError
from goniorig.sim.luminaires import Isotropic, Lambertian, WarnSpot, direction

runner = CliRunner()


def synthetic(lum, noise=0.01, dc=30.0, dg=10.0, seed=0, d=1.0, top=90.0, ambient=0.0):
    """A simulated scan: meter readings on a C-γ grid with relative and absolute noise."""
    rng = np.random.default_rng(seed)
    cs, gs = [0.0], [0.0]
    for c in np.arange(0, 360, dc):
        for g in np.arange(dg, top + 1e-9, dg):
            cs.append(c)
            gs.append(g)
    u = direction(np.array(cs), np.array(gs))
    e = lum.illuminance(u * d, -u)
    e = e * (1 + noise * rng.standard_normal(e.size)) + 0.01 * rng.standard_normal(e.size) + ambient
    return FitData(u * d, -u, np.clip(e, 0, None), c_deg=np.array(cs), gamma_deg=np.array(gs))


def fit_all(data, seed=1, max_steps=6000):
    return {m: fit(data, ModelSpec(m), seed=seed, max_steps=max_steps) for m in ("spot", "lambert", "iso")}


@pytest.mark.parametrize(("s", "noise"), [(1.0, 0.005), (5.0, 0.01), (30.0, 0.02)])
@pytest.mark.slow
def test_recovery_and_model_choice(s, noise):
    flux = 750.0
    lum = Lambertian(flux) if s == 1 else WarnSpot(flux, s=s)
    results = fit_all(synthetic(lum, noise=noise, dg=5.0 if s == 30 else 10.0, seed=int(s)))
    preferred, table = compare(results)
    assert preferred == ("lambert" if s == 1 else "spot")
    spot = results["spot"]
    assert spot.converged
    for name, truth in (("flux_lm", flux), ("s", s)):
        p = spot.params[name]
        assert p["lo95"] <= truth <= p["hi95"], (name, p)
    assert spot.params["beam_angle_deg"]["median"] == pytest.approx(2 * np.degrees(np.arccos(0.5 ** (1 / s))), rel=0.02)


@pytest.mark.slow
def test_isotropic_is_preferred_for_an_isotropic_source():
    preferred, _ = compare(fit_all(synthetic(Isotropic(1000.0), noise=0.01, seed=3)))
    assert preferred == "iso"


def test_tilt_is_recovered():
    lum = WarnSpot(1000.0, s=12.0, tilt_deg=4.0, tilt_azimuth_deg=60.0)
    r = fit(synthetic(lum, noise=0.01, dc=15, dg=5, seed=4), ModelSpec("spot", tilt=True), seed=2, max_steps=8000)
    t = r.params["tilt_deg"]
    assert t["lo95"] <= 4.0 <= t["hi95"]
    az = r.params["tilt_azimuth_deg"]  # the direction, not only the size
    assert az["lo95"] <= 60.0 <= az["hi95"] and az["hi95"] - az["lo95"] < 60.0, az
    assert r.params["flux_lm"]["lo95"] <= 1000.0 <= r.params["flux_lm"]["hi95"]
    assert r.params["flux_hemisphere_lm"]["median"] < r.params["flux_lm"]["median"] + 1e-9


def test_offset_absorbs_ambient_light():
    data = synthetic(WarnSpot(900.0, s=6.0), noise=0.01, dc=30, dg=10, seed=6, ambient=2.0)
    r = fit(data, ModelSpec("spot", offset=True), seed=3, max_steps=8000)
    assert r.params["offset_lx"]["lo95"] <= 2.0 <= r.params["offset_lx"]["hi95"]
    assert r.params["flux_lm"]["lo95"] <= 900.0 <= r.params["flux_lm"]["hi95"]


def test_seeded_runs_are_reproducible():
    data = synthetic(WarnSpot(500.0, s=4.0), seed=6)
    a = fit(data, ModelSpec("spot"), seed=11, max_steps=1000)
    b = fit(data, ModelSpec("spot"), seed=11, max_steps=1000)
    c = fit(data, ModelSpec("spot"), seed=12, max_steps=1000)
    assert np.array_equal(a.chain.samples, b.chain.samples)
    assert not np.array_equal(a.chain.samples, c.chain.samples)


def test_a_short_chain_is_never_called_converged():
    r = fit(synthetic(WarnSpot(500.0, s=4.0), seed=7), ModelSpec("spot"), seed=1, max_steps=200)
    assert not r.converged and r.chain.n_steps == 200


def test_least_squares_agrees_with_the_mode():
    data = synthetic(WarnSpot(1000.0, s=10.0), noise=0.005, seed=8)
    post = Posterior(ModelSpec("spot"), data)
    x = least_squares_fit(post)
    phi, s, _ = post.phi_s_i0(x[None, :])
    assert phi[0] == pytest.approx(1000.0, rel=0.01) and s[0] == pytest.approx(10.0, rel=0.02)


def test_residuals_flag_a_bad_point():
    data = synthetic(WarnSpot(800.0, s=5.0), noise=0.01, seed=9)
    lux = data.lux.copy()
    lux[5] *= 1.5
    r = fit(
        FitData(data.positions, data.normals, lux, c_deg=data.c_deg, gamma_deg=data.gamma_deg),
        ModelSpec("spot"),
        seed=1,
        max_steps=6000,
    )
    assert 5 in [f["index"] for f in r.residuals]


@pytest.mark.parametrize(
    ("lux", "message"),
    [
        (np.ones(5), "only 5 usable points"),
        (np.zeros(40), "every reading is zero"),
        (np.r_[np.ones(39), np.nan], "not a number"),
        (np.r_[np.ones(39), -1.0], "negative"),
    ],
)
def test_bad_data_is_refused(lux, message):
    u = direction(np.linspace(0, 300, lux.size), np.linspace(0, 80, lux.size))
    with pytest.raises(DataError, match=message):
        FitData(u, -u, lux)


@pytest.mark.slow
def test_cli_fit_on_files_and_bad_input(tmp_path):
    from analytic import spot

    from goniorig.outputs.formats import write_ies

    p = tmp_path / "spot.ies"
    write_ies(spot(8, step=5.0), p)
    r = runner.invoke(app, ["fit", str(p), "--json", "--max-steps", "6000"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert set(out) >= {"model", "params", "converged", "tau", "n_steps", "acceptance", "comparison"}
    assert out["model"] == out["preferred"] == "spot" and out["converged"]
    assert out["params"]["s"]["median"] == pytest.approx(8.0, rel=0.01)
    assert out["params"]["flux_lm"]["median"] == pytest.approx(2 * np.pi * 1000 / 9, rel=0.01)
    assert {"spot", "spot+offset", "spot+tilt", "spot+tilt+offset"} <= set(out["comparison"])
    assert set(out["comparison"]) == set(candidate_specs()) and out["model_adequate"] and out["adequate"]
    assert out["warnings"] == []
    assert not out["comparison"]["spot"].get("screened")
    offset = out["comparison"]["spot+offset"]  # sampled, or left out as gaining nothing over the spot
    assert not offset.get("screened") or (offset["nested_in"] == "spot" and offset["gain"] < 1.0)
    # an axial file has one C plane: a tilt across it changes no value to first order, so the tilted
    # variants are not sampled, and the table says why
    assert all(out["comparison"][k].get("undetermined") == "tilt" for k in ("spot+tilt", "spot+tilt+offset"))
    zero = tmp_path / "zero.ies"
    write_ies(spot(8, step=5.0, i0=0.0), zero)
    r = runner.invoke(app, ["fit", str(zero)])
    assert r.exit_code == 2 and "every reading is zero" in r.stderr
    r = runner.invoke(app, ["fit", str(p), "--model", "cone"])
    assert r.exit_code == 2 and "--model must be" in r.stderr
    r = runner.invoke(app, ["fit", str(p), "--save"])
    assert r.exit_code == 2 and "--save keeps a chain with a run" in r.stderr


@pytest.mark.slow
def test_cli_fit_on_a_run_saves_and_extends_the_chain(sim_run_copy):
    db, run_id = sim_run_copy  # the shared simulated run (conftest), in a database of this test's own
    first = json.loads(runner.invoke(app, ["fit", run_id, "--db", str(db), "--save", "--json"]).stdout)
    assert first["model"] == "spot" and first["converged"]  # (with the ambient light as an offset, or not)
    assert first["params"]["flux_lm"]["lo95"] < 1000.0 * 1.01 and first["params"]["flux_lm"]["hi95"] > 1000.0 * 0.99
    again = json.loads(runner.invoke(app, ["fit", run_id, "--db", str(db), "--save", "--json"]).stdout)
    assert again["n_steps"] > first["n_steps"]  # continued from the saved chain
    r = runner.invoke(app, ["fit", "r-none", "--db", str(db)])
    assert r.exit_code == 2 and "no run 'r-none'" in r.stderr


@pytest.mark.slow
def test_auto_weighs_a_tilt_when_the_beam_is_tilted(tmp_path):
    from goniorig.outputs.formats import write_ies
    from goniorig.photometry.distribution import Distribution, Symmetry

    lum = WarnSpot(1000.0, s=12.0, tilt_deg=6.0, tilt_azimuth_deg=30.0)
    c, g = np.arange(0, 360, 15.0), np.arange(0, 90.1, 5.0)
    cd = lum.intensity_cg(c[:, None], g[None, :])
    cd[:, -1] = 0.0
    p = tmp_path / "tilted.ies"
    write_ies(Distribution(c, g, cd, Symmetry.NONE), p)
    out = json.loads(runner.invoke(app, ["fit", str(p), "--json", "--max-steps", "8000"]).stdout)
    assert out["variant"] == out["preferred"] == "spot+tilt"  # a file has no stray light: no offset
    t = out["params"]["tilt_deg"]
    assert t["lo95"] <= 6.0 + 1e-3 and t["hi95"] >= 6.0 - 1e-3 and t["median"] == pytest.approx(6.0, abs=0.05)
    az = out["params"]["tilt_azimuth_deg"]  # towards C30, as the file was made
    assert az["lo95"] <= 30.0 + 1e-3 and az["hi95"] >= 30.0 - 1e-3 and az["median"] == pytest.approx(30.0, abs=0.5)
    assert out["params"]["flux_lm"]["median"] == pytest.approx(1000.0, rel=0.005)


def test_a_model_registered_from_a_test_is_fitted_and_searched(tmp_path):
    """Adding a model is one registry entry: a uniform cone (I = Φ/2π below the horizon, 0 above)."""
    from goniorig.analysis.models import MODELS, LuminaireModel, register
    from goniorig.outputs.formats import write_ies
    from goniorig.photometry.distribution import Distribution, Symmetry

    def totals(cols):
        phi = np.exp(cols["log_phi"])
        return phi, np.zeros_like(phi), phi / (2 * np.pi)

    register(
        LuminaireModel(
            "dome",
            ("log_phi",),
            totals,
            lambda cg, s: (cg > 1e-9).astype(float),
            lambda cos_g, i_obs: {"log_phi": float(np.log(np.median(i_obs) * 2 * np.pi))},
            cos_power=False,
        )
    )
    try:
        assert {"dome", "dome+tilt", "dome+offset"} <= set(candidate_specs())
        c, g = np.arange(0, 360, 30.0), np.arange(0, 90.1, 10.0)
        cd = np.full((c.size, g.size), 700.0 / (2 * np.pi))
        cd[:, -1] = 0.5 * cd[:, -1]  # the horizon: half (the edge of the dome)
        p = tmp_path / "dome.ies"
        write_ies(Distribution(c, g, cd, Symmetry.NONE), p)
        r = runner.invoke(app, ["fit", str(p), "--model", "dome", "--json", "--max-steps", "4000"])
        assert r.exit_code == 0, r.output
        out = json.loads(r.stdout)
        assert out["model"] == "dome" and out["params"]["flux_lm"]["median"] == pytest.approx(700.0, rel=0.02)
        r = runner.invoke(app, ["fit", str(p), "--model", "cone"])
        assert r.exit_code == 2 and "--model must be spot, lambert, iso, dome or auto" in r.stderr
    finally:
        MODELS.pop("dome", None)


# ------------------------------------------------------------------ the sampler's own parts (issue 28)


def test_a_gain_the_data_cannot_tell_from_the_flux_keeps_exactly_its_prior():
    """The readings fix only g·I₀; with I₀ flat in log, the posterior of g is its prior, a normal
    (1, σ) truncated to [0.7, 1.3]. Sampled in ln g, this holds only with the Jacobian e^u: without
    it the draws would follow N(g)/g, whose mean lies 0.04 lower at σ = 0.2."""
    from scipy.stats import truncnorm

    data = synthetic(WarnSpot(600.0, s=5.0), noise=0.01, seed=12)
    data.scale_u = 0.2
    r = fit(data, ModelSpec("spot"), seed=4, max_steps=8000)
    assert r.converged
    g = np.exp(r.chain.samples[:, r.names.index("log_gain")])
    prior = truncnorm((0.7 - 1) / 0.2, (1.3 - 1) / 0.2, loc=1.0, scale=0.2)
    ess = r.chain.n_steps * r.chain.full.shape[1] / np.max(r.chain.tau)
    se = prior.std() / np.sqrt(ess)
    assert abs(g.mean() - prior.mean()) < 4 * se, (g.mean(), prior.mean(), se)
    assert g.std() == pytest.approx(prior.std(), rel=0.08)


def test_the_autocorrelation_time_is_emcees_estimator():
    import emcee

    from goniorig.analysis.fit import integrated_time

    rng = np.random.default_rng(3)
    x = rng.standard_normal((1500, 12, 4))
    for i in range(1, x.shape[0]):
        x[i] = np.array([0.0, 0.5, 0.9, 0.97]) * x[i - 1] + x[i]
    assert np.allclose(integrated_time(x), emcee.autocorr.integrated_time(x, tol=0), rtol=1e-12)


def test_the_share_of_a_tilted_model_below_the_horizon_is_exact():
    """A Lambertian tilted by θ sends (1 + cos θ)/2 of its flux below the horizontal; a spot's share
    against a direct sum over 400,000 Fibonacci directions."""
    from goniorig.analysis.fit import lower_fraction

    data = synthetic(WarnSpot(1000.0, s=12.0), dc=30, dg=10)
    th = np.radians([0.0, 5.0, 20.0, 30.0, 60.0])
    post = Posterior(ModelSpec("lambert", tilt=True), data)
    x = np.zeros((th.size, len(post.names)))
    x[:, post.ix["tilt_x"]] = th
    assert np.allclose(lower_fraction(post, x), (1 + np.cos(th)) / 2, atol=1e-4)
    post = Posterior(ModelSpec("spot", tilt=True), data)
    x = np.zeros((th.size, len(post.names)))
    x[:, post.ix["tilt_y"]] = th
    x[:, post.ix["log_s"]] = np.log([2.0, 0.3, 1.0, 50.0, 3.0])
    n = 400_000
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    a = np.pi * (1 + 5**0.5) * k
    sph = np.column_stack([np.sqrt(1 - z * z) * np.cos(a), np.sqrt(1 - z * z) * np.sin(a), z])
    i = post.intensity_towards(x, sph)
    direct = i[:, sph[:, 2] < 0].sum(axis=1) / i.sum(axis=1)
    assert np.allclose(lower_fraction(post, x), direct, atol=2e-4)


def test_the_adequacy_of_a_run_fit_reads_the_columns_it_sampled():
    """A run's fit carries a gain (its drift normalisation's prior). The adequacy and the comparison
    read the chain again; they once built the posterior without that gain and so read the gain
    column as ln f: every σ was e times the reading, and no ring could ever show structure."""
    from goniorig.analysis.fit import adequacy

    data = synthetic(WarnSpot(800.0, s=8.0), noise=0.005, dc=30, dg=5, seed=21)
    data.scale_u = 0.01
    data.ring_deg = data.gamma_deg
    data.lux = data.lux * np.where(np.isclose(data.gamma_deg, 25.0), 1.05, 1.0)  # one ring 5 % bright
    r = fit(data, ModelSpec("spot"), seed=2, max_steps=6000)
    assert "log_gain" in r.names and Posterior(r.spec, r.data).names == r.names
    quad = {"down_lm": 800.0, "flux_u_lm": 1.0}
    ad = adequacy(r, quad)
    ring = [q for q in ad["checks"]["rings"] if q["gamma_deg"] == 25.0][0]
    assert ring["z"] > 4 and not ad["adequate"], ad
    # the dim rings' standardised means scatter as N(0, 1) would (misread, σ was far too large there)
    dim = [q["z"] for q in ad["checks"]["rings"] if q["gamma_deg"] >= 60]
    assert float(np.sqrt(np.mean(np.square(dim)))) > 0.3, dim


def test_a_fit_that_did_not_converge_is_never_adequate():
    """Issue 24: a chain cut short (200 steps) has not shown its posterior: the fit is not adequate,
    whatever its residuals, and it says so and what to do (``fit_not_converged``)."""
    r = CliRunner().invoke(app, ["fit", "examples/downlight.ies", "--model", "spot", "--max-steps", "200", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    conv = out["adequacy_checks"]["convergence"]
    assert conv["converged"] is False and conv["steps"] == 200
    assert out["adequate"] is False and any("did not converge" in why for why in out["adequacy_reasons"])
    said = {w["code"]: w["message"] for w in out["warnings"]}
    assert "fit_not_converged" in said and "--max-steps" in said["fit_not_converged"]


def test_the_residuals_beyond_3_sigma_are_judged_against_what_the_noise_allows():
    """Under the noise model P(|z| > 3) = 2·(1 − Φ(3)) = 0.0026998; the count of n residuals beyond
    it is binomial, and more than its 99.9 % point is structure. By hand for n = 37: P(X ≤ 1) =
    (1 − p)³⁷ + 37 p (1 − p)³⁶ = 0.99544 < 0.999 ≤ P(X ≤ 2) = 0.99986, so 2 are allowed and the 18
    of the downlight file in issue 24 are far beyond."""
    import math

    from goniorig.analysis.fit import OUTLIER_P, outliers_allowed

    p = OUTLIER_P
    assert p == pytest.approx(0.0026998, abs=1e-7)

    def cdf(k, n):
        return sum(math.comb(n, j) * p**j * (1 - p) ** (n - j) for j in range(k + 1))

    assert cdf(1, 37) == pytest.approx(0.99544, abs=1e-5) and cdf(2, 37) == pytest.approx(0.99986, abs=1e-5)
    assert outliers_allowed(37) == 2
    for n in (100, 842, 3601):  # the smallest k whose CDF reaches 0.999
        k = outliers_allowed(n)
        assert cdf(k, n) >= 0.999 > cdf(k - 1, n)


@pytest.mark.parametrize("centre", [0.0, 90.0, 179.0, 355.0])
def test_an_azimuths_interval_is_one_interval_across_c0(centre):
    # samples of a direction around a known C, some across C0 or C180 (atan2's cut): the interval is
    # the linear one of the same samples taken around the centre, the median within [0, 360)
    from goniorig.analysis.fit import circular_interval, interval

    rng = np.random.default_rng(1)
    spread = rng.normal(0.0, 8.0, 20_000)
    wrapped = (centre + spread + 180.0) % 360.0 - 180.0  # as atan2 gives them, in (-180, 180]
    got, want = circular_interval(wrapped), interval(centre + spread)
    assert 0.0 <= got["median"] < 360.0
    shift = got["median"] - want["median"]
    assert shift % 360.0 == pytest.approx(0.0, abs=1e-9) or shift % 360.0 == pytest.approx(360.0, abs=1e-9)
    for k in ("lo95", "lo68", "hi68", "hi95"):
        assert got[k] - got["median"] == pytest.approx(want[k] - want["median"], abs=1e-9), k


@pytest.mark.slow
def test_a_nested_variant_that_gains_nothing_is_not_sampled_and_changes_no_choice(monkeypatch):
    """The screen leaves out a variant whose best log-likelihood gains less than one per extra
    parameter over a model nested in it (rig.fit.NESTED_GAIN: the Lambertian is the spot at s = 1,
    a variant without the offset nested in the one with it). On a Lambertian scan the search then
    samples fewer chains, and the preferred model and its intervals are exactly those of the full
    search (NESTED_GAIN 0: every variant sampled)."""
    from goniorig.analysis import fit as fit_mod
    from goniorig.api import _fit

    class Source:  # the search as `rig fit --model auto` runs it, on synthetic data
        label = "synthetic"

        def __init__(self, data):
            self.data = data

        def fit_data(self):
            return self.data

        def quadrature(self):
            return {"flux_lm": 750.0, "flux_u_lm": 1.0, "down_lm": 750.0}

        def _chain_store(self, save):
            return None

        def source_name(self):
            return "synthetic"

        def grid_distribution(self):
            return None

    data = synthetic(Lambertian(750.0), noise=0.01, dg=10.0, seed=3)
    screened = _fit(Source(data), "auto", False, False, False, False, 1, 6000, False)
    monkeypatch.setattr(fit_mod, "NESTED_GAIN", 0.0)
    full = _fit(Source(data), "auto", False, False, False, False, 1, 6000, False)
    nested = {k: v for k, v in screened.summary["comparison"].items() if "nested_in" in v}
    assert nested and len(screened.results) < len(full.results)
    for name, why in nested.items():
        assert fit_mod.nests(fit_mod.candidate_specs()[name], fit_mod.candidate_specs()[why["nested_in"]])
        assert why["gain"] < len(full.results[name].names) - len(full.results[why["nested_in"]].names)
    assert screened.chosen == full.chosen == "lambert"
    assert screened.result.params == full.result.params


@pytest.mark.parametrize(
    "spec",
    [
        ModelSpec("spot", tilt=True, offset=True, gain=True),
        ModelSpec("spot"),
        ModelSpec("lambert", offset=True),
        ModelSpec("iso", gain=True),
        ModelSpec("spot", tilt=True, noise=False),
    ],
    ids=lambda s: (
        f"{s.model}{'+tilt' if s.tilt else ''}{'+offset' if s.offset else ''}{'+gain' if s.gain else ''}"
        f"{'' if s.noise else '-noise'}"
    ),
)
def test_the_samplers_one_pass_density_is_the_prior_times_the_likelihood(spec):
    """The sampler's density (Posterior.__call__, one pass over the shared terms) against the
    separate log_prior + loglike, at draws around the mode (inside the support) and far from it
    (outside, where both must say −∞): equal to rounding, and −∞ exactly where the prior is."""
    from goniorig.analysis.fit import _start, find_mode

    data = synthetic(WarnSpot(900.0, s=8.0, tilt_deg=3.0, tilt_azimuth_deg=20.0), noise=0.01, dc=30, dg=10, seed=5)
    post = Posterior(spec, data)
    rng = np.random.default_rng(7)
    mode = find_mode(post)
    near = _start(post, mode, 40, rng)
    far = mode + rng.standard_normal((200, mode.size)) * np.maximum(np.abs(mode), 1.0)
    for x in (near, far, np.vstack([near[:3], [np.full(mode.size, np.nan)]])):
        joint = post(x)
        finite = np.all(np.isfinite(x), axis=1)
        with np.errstate(all="ignore"):
            lp = np.where(finite, post.log_prior(np.where(np.isfinite(x), x, 0.0)), -np.inf)
            ll = post.loglike(np.where(np.isfinite(x), x, 0.0))
        inside = np.isfinite(lp) & np.isfinite(ll)
        assert np.array_equal(np.isfinite(joint), inside)
        np.testing.assert_allclose(joint[inside], (lp + ll)[inside], rtol=1e-12, atol=1e-9)
    assert np.isfinite(post(near)).all() and not np.isfinite(post(far)).all()
