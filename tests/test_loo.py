"""PSIS-LOO against exact leave-one-out on a conjugate model, and its Pareto-k diagnostic."""

import math

import numpy as np
import pytest

from goniorig.analysis.loo import psis_loo, psis_weights


def _normal_logpdf(y, mu, var):
    return -0.5 * (y - mu) ** 2 / var - 0.5 * np.log(2 * math.pi * var)


def _posterior(y, tau2=100.0):
    """y_i ~ N(μ, 1), μ ~ N(0, τ²): the posterior of μ is N(m, v)."""
    v = 1.0 / (1.0 / tau2 + y.size)
    return v * y.sum(), v


def test_psis_loo_equals_exact_leave_one_out_on_a_conjugate_normal_model():
    rng = np.random.default_rng(3)
    y = rng.normal(1.5, 1.0, 40)
    m, v = _posterior(y)
    mu = rng.normal(m, math.sqrt(v), 4000)
    ll = _normal_logpdf(y[None, :], mu[:, None], 1.0)
    exact = []
    for i in range(y.size):
        m_i, v_i = _posterior(np.delete(y, i))
        exact.append(_normal_logpdf(y[i], m_i, 1.0 + v_i))  # the leave-one-out predictive density
    exact = np.array(exact)
    loo = psis_loo(ll)
    assert loo["n_bad_k"] == 0
    assert np.max(np.abs(loo["pointwise"] - exact)) < 0.01
    assert loo["elpd_loo"] == pytest.approx(exact.sum(), abs=0.05)
    lppd = np.sum(np.log(np.mean(np.exp(ll), axis=0)))
    assert loo["p_loo"] == pytest.approx(lppd - exact.sum(), abs=0.05)
    assert 0.8 < loo["p_loo"] < 1.6  # about one effective parameter


def test_an_outlier_that_dominates_its_own_fit_gets_a_high_pareto_k():
    rng = np.random.default_rng(4)
    y = np.append(rng.normal(0.0, 1.0, 9), 12.0)  # a wild point in a small data set
    m, v = _posterior(y, tau2=1e4)
    mu = rng.normal(m, math.sqrt(v), 4000)
    # a likelihood far narrower than the outlier's distance: its own ratios have a heavy tail
    ll = _normal_logpdf(y[None, :], mu[:, None], 0.3)
    loo = psis_loo(ll)
    assert loo["pareto_k"][-1] > loo["k_limit"]
    assert np.all(loo["pareto_k"][:-1] < loo["pareto_k"][-1])


def test_smoothed_weights_are_normalised_and_keep_the_order_of_the_raw_ratios():
    rng = np.random.default_rng(5)
    raw = rng.standard_t(2, 2000)
    lw, k = psis_weights(raw)
    assert math.isfinite(k) and k > 0  # a t(2) tail is heavy
    assert np.exp(lw).sum() == pytest.approx(1.0)
    order = np.argsort(raw)
    assert np.all(np.diff(lw[order]) >= -1e-12)  # smoothing replaces the tail by sorted quantiles
    untouched = order[: -int(np.ceil(3 * np.sqrt(raw.size))) - 1]
    assert np.allclose(np.diff(lw[untouched]), np.diff(raw[untouched]))  # the body is only renormalised
