"""Quantiles of the distributions the uncertainty statements and the tests use, from ``scipy.special``.

``scipy.stats`` defines these too, but importing it costs about 0.7 s on this project's 2-core
machine, in every ``rig`` process that computes a flux (the special functions are loaded with
scipy's interpolation anyway). Each function is the one ``scipy.stats`` evaluates for that quantile
(its ``_ppf``), so the values are the same to the bit (a test compares them):

- χ²: ``chi2.ppf(p, ν)`` = 2·P⁻¹(ν/2, p), P the regularised lower incomplete gamma function;
- F: ``f.ppf(p, ν₁, ν₂)`` = ``fdtri``;
- Student's t: ``t.ppf(p, ν)`` = ``stdtrit``;
- binomial: ``binom.ppf(q, n, p)``, the least k with P(X ≤ k) ≥ q, from its cumulative ``bdtr``.
"""

from __future__ import annotations

import numpy as np
from scipy import special


def chi2_ppf(p: float, nu: float) -> float:
    """The p quantile of χ² with ν degrees of freedom."""
    return float(2.0 * special.gammaincinv(nu / 2.0, p))


def f_ppf(p: float, nu1: float, nu2: float) -> float:
    """The p quantile of Fisher's F with (ν₁, ν₂) degrees of freedom."""
    return float(special.fdtri(nu1, nu2, p))


def t_ppf(p: float, nu: float) -> float:
    """The p quantile of Student's t with ν degrees of freedom."""
    return float(special.stdtrit(nu, p))


def binom_ppf(q: float, n: int, p: float) -> int:
    """The least k in 0…n with P(X ≤ k) ≥ q, X ~ Binomial(n, p) (0 < q < 1)."""
    cdf = special.bdtr(np.arange(n + 1), n, p)
    return int(min(np.searchsorted(cdf, q), n))
