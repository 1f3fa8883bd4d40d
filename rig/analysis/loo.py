"""Pareto-smoothed importance-sampling leave-one-out cross-validation (PSIS-LOO).

Vehtari, Gelman & Gabry (2017), "Practical Bayesian model evaluation using leave-one-out
cross-validation and WAIC", Statistics and Computing 27:1413; and Vehtari, Simpson, Gelman, Yao &
Gabry (2024), "Pareto smoothed importance sampling", JMLR 25(72). For each point i the importance
ratios 1/p(yᵢ | θˢ) of the posterior draws are smoothed: the largest M = ⌈min(S/5, 3√S)⌉ are
replaced by the expected order statistics of a generalised Pareto distribution fitted to them
(Zhang & Stephens 2009, with the weakly informative prior on its shape k of Vehtari et al.), then
truncated at the largest raw ratio. elpd_loo,i = log Σₛ wᵢˢ p(yᵢ | θˢ) / Σₛ wᵢˢ.

The fitted shape k̂ᵢ is the diagnostic: k̂ < 0.7 (or the sample-size dependent min(1 − 1/log₁₀ S,
0.7)) is reliable; above it the estimate for that point is not to be trusted. The authors prefer
PSIS-LOO to WAIC, whose own diagnostic (p_waic,i > 0.4) flags the same failures less reliably.
This is the same algorithm as ArviZ's ``psislw``, written out here so that the package does not
depend on ArviZ and its data containers; tests check it against exact leave-one-out on a conjugate
model.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import logsumexp


def _gpd_fit(x: np.ndarray) -> tuple[float, float]:
    """(k, σ) of a generalised Pareto fitted to sorted positive exceedances x (Zhang & Stephens 2009)."""
    k, sigma = _gpd_fit_rows(np.asarray(x, dtype=float)[None, :])
    return float(k[0]), float(sigma[0])


def _gpd_quantiles(p: np.ndarray, k, sigma):
    """The generalised Pareto's quantiles at ``p`` for shape ``k`` and scale ``sigma`` (numbers, or
    columns against a row of ``p``)."""
    k, sigma = np.asarray(k, dtype=float), np.asarray(sigma, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.abs(k) < 1e-12, -sigma * np.log1p(-p), sigma * np.expm1(-k * np.log1p(-p)) / k)


def psis_weights(log_ratios: np.ndarray) -> tuple[np.ndarray, float]:
    """Smoothed, normalised log weights of one point's draws (S,), and the Pareto k̂."""
    x = np.asarray(log_ratios, dtype=float).copy()
    s = x.size
    x -= x.max()
    tail = int(math.ceil(min(0.2 * s, 3.0 * math.sqrt(s))))
    order = np.argsort(x)
    cutoff = max(x[order[-tail - 1]], math.log(np.finfo(float).tiny))
    idx = np.nonzero(x > cutoff)[0]
    k = math.inf
    if idx.size > 4:
        tail_order = idx[np.argsort(x[idx])]
        exceed = np.exp(x[tail_order]) - math.exp(cutoff)
        k, sigma = _gpd_fit(exceed)
        if math.isfinite(k):
            probs = (np.arange(idx.size) + 0.5) / idx.size
            x[tail_order] = np.log(_gpd_quantiles(probs, k, sigma) + math.exp(cutoff))
            x[x > 0] = 0.0
    return x - logsumexp(x), k


def k_threshold(n_draws: int) -> float:
    """The Pareto-k limit of reliable estimates: min(1 − 1/log₁₀ S, 0.7)."""
    return min(1.0 - 1.0 / math.log10(n_draws), 0.7)


def _gpd_fit_rows(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_gpd_fit` of each row of ``x`` (rows, n): sorted positive exceedances, one set per row."""
    n = x.shape[1]
    prior_bs, prior_k = 3.0, 10.0
    m = 30 + int(math.sqrt(n))
    b = 1.0 - np.sqrt(m / (np.arange(1, m + 1) - 0.5))
    b = b[None, :] / (prior_bs * x[:, int(n / 4 + 0.5) - 1])[:, None] + (1.0 / x[:, -1])[:, None]
    k = np.log1p(-b[:, :, None] * x[:, None, :]).mean(axis=2)
    len_scale = n * (np.log(-(b / k)) - k - 1.0)
    w = 1.0 / np.exp(len_scale[:, None, :] - len_scale[:, :, None]).sum(axis=2)
    w = np.where(w >= 10 * np.finfo(float).eps, w, 0.0)
    w /= w.sum(axis=1, keepdims=True)
    b_post = np.sum(b * w, axis=1)
    k_post = np.log1p(-b_post[:, None] * x).mean(axis=1)
    sigma = -k_post / b_post
    return (n * k_post + prior_k * 0.5) / (n + prior_k), sigma


def _loo_rows(ll: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(elpd, k̂, done) of each point of ``ll`` (S draws, n points) at once, by sorting each
    point's draws: :func:`psis_weights` and elpd = log Σ w p(y|θ) for every point whose tail is the
    usual one (exactly M ratios above the cut-off, which is above the smallest positive double);
    ``done`` is False for the others (ties at the cut-off, a vanishing cut-off), which
    :func:`psis_loo` takes one by one."""
    s, n = ll.shape
    x = np.sort(-ll.T, axis=1)  # each point's log ratios, ascending: (n, S)
    x -= x[:, -1:]
    lls = -(x + (-ll.T).max(axis=1, keepdims=True))  # the log-likelihood of the same draws
    tail = int(math.ceil(min(0.2 * s, 3.0 * math.sqrt(s))))
    cutoff = x[:, -tail - 1]
    done = (cutoff > math.log(np.finfo(float).tiny)) & (np.sum(x > cutoff[:, None], axis=1) == tail) & (tail > 4)
    k = np.full(n, math.inf)
    rows = np.nonzero(done)[0]
    for chunk in np.array_split(rows, max(1, rows.size // 256)) if rows.size else []:
        exceed = np.exp(x[chunk, -tail:]) - np.exp(cutoff[chunk])[:, None]
        kc, sigma = _gpd_fit_rows(exceed)
        k[chunk] = kc
        ok = np.isfinite(kc)
        probs = (np.arange(tail) + 0.5) / tail
        q = _gpd_quantiles(probs, kc[ok, None], sigma[ok, None])
        rows_ok = chunk[ok]
        x[rows_ok, -tail:] = np.minimum(np.log(q + np.exp(cutoff[rows_ok])[:, None]), 0.0)
        x[rows_ok, :-tail] = np.minimum(x[rows_ok, :-tail], 0.0)
    lw = x - logsumexp(x, axis=1, keepdims=True)
    return logsumexp(lw + lls, axis=1), k, done


def psis_loo(loglik: np.ndarray) -> dict:
    """PSIS-LOO from the pointwise log-likelihood of posterior draws, shape (S draws, n points).

    Returns elpd_loo, p_loo, se, the pointwise elpd, the k̂ of each point and how many exceed the
    reliability limit. The points are smoothed all at once (:func:`_loo_rows`); a point whose
    tail is unusual is taken alone (:func:`psis_weights`), with the same result.
    """
    ll = np.asarray(loglik, dtype=float)
    s, n = ll.shape
    elpd, khat, done = _loo_rows(ll)
    for i in np.nonzero(~done)[0]:
        lw, khat[i] = psis_weights(-ll[:, i])
        elpd[i] = logsumexp(lw + ll[:, i])
    lppd = float(np.sum(logsumexp(ll, axis=0) - math.log(s)))
    limit = k_threshold(s)
    return {
        "elpd_loo": float(elpd.sum()),
        "p_loo": lppd - float(elpd.sum()),
        "se": float(math.sqrt(n * elpd.var())),
        "pointwise": elpd,
        "pareto_k": khat,
        "k_limit": limit,
        "n_bad_k": int(np.sum(khat > limit)),
    }
