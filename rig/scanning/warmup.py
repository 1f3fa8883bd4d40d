"""The stabilised level of a luminaire the run did not show stable, from a warm-up model fitted to
its reference readings.

A luminaire warming up approaches its stabilised output about exponentially, with the thermal time
constant τ of its heat path (IES LM-79 and CIE S 025 ask for stabilisation before a measurement for
that reason). With the warm-up gate off or timed out, the run's reference levels v(t) are modelled as

    v(t) = A + B · exp(−(t − t_e) / τ)

with A the stabilised level (t → ∞), B what the luminaire still had to lose (or gain) after the
epoch t_e (the last reference). τ is not known, so it is averaged over: a log-spaced grid from a
twentieth of the references' span to five spans or :data:`TAU_MAX_S`, whichever is longer (a
log-uniform prior). For a given τ the model is linear in (A, B): with A flat and
B ~ N(0, (B_SCALE · level)²), A's posterior is normal, in closed form. Each τ is weighted by its
profile likelihood exp(−χ²_min/2). (Its marginal likelihood would also carry the Occam factor
√det Σ_post, which with A's flat prior grows with the spread of A itself. That would favour the
slow warm-ups that a run cannot tell from a straight line, and so extrapolate far: in trials like
those of tests/test_warmup.py it gave biases of −2 %, where the profile weights' intervals held,
for runs of 6 to 38 references and warm-ups of 0.1 to 5 spans.) A's estimate is the mixture's
mean, and its standard uncertainty the mixture's SD, which holds both the noise of the references
and how far A moves with τ. Where the residuals scatter more than the references' standard
errors, those are scaled by the Birge ratio √(χ²/ν) of the best τ.

Fewer than :data:`MIN_NODES` references, or no span of time between them, give no extrapolation:
the run then keeps the bound of :func:`rig.analysis.stabilisation_u`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: the fewest reference levels a warm-up model is fitted to (two parameters and τ, and a check)
MIN_NODES = 5
#: the prior scale of B, the drift still to come after the epoch, as a share of the level
B_SCALE = 0.05
#: the τ grid: from SPAN_LO to SPAN_HI times the references' span, N_TAU values, log-spaced
SPAN_LO, SPAN_HI, N_TAU = 1.0 / 20.0, 5.0, 80
#: the slowest warm-up considered however short the run (s): two hours, the longest a luminaire's
#: thermal path is taken to need (a short run cannot rule out a slow warm-up, so its u must not)
TAU_MAX_S = 7200.0


@dataclass(frozen=True)
class Extrapolation:
    """The stabilised level (lx, dark subtracted, as the references' levels) and its standard
    uncertainty; ``tau_s`` the posterior mean of τ, ``remaining_rel`` B/A at the epoch (the drift
    the run would have carried uncorrected); ``birge`` the factor the references' errors were
    scaled by."""

    level: float
    u: float
    tau_s: float
    remaining_rel: float
    birge: float

    @property
    def u_rel(self) -> float:
        return self.u / self.level


def extrapolate(t: np.ndarray, v: np.ndarray, se: np.ndarray, t_epoch: float) -> Extrapolation | None:
    """The stabilised level A of the references (rig times ``t`` s, levels ``v`` lx, standard errors
    ``se`` lx), the model and the average over τ as the module describes; None if it cannot be made."""
    t, v, se = (np.asarray(a, dtype=float) for a in (t, v, se))
    span = float(np.ptp(t)) if t.size else 0.0
    if t.size < MIN_NODES or span <= 0 or not np.all(se > 0) or not np.all(np.isfinite(v)):
        return None
    level = float(np.median(v))
    if level <= 0:
        return None
    taus = np.geomspace(SPAN_LO * span, max(SPAN_HI * span, TAU_MAX_S), N_TAU)
    prior_b = 1.0 / (B_SCALE * level) ** 2

    def solve(w: np.ndarray):
        out = []
        for tau in taus:
            g = np.exp(-(t - t_epoch) / tau)
            x = np.column_stack([np.ones_like(g), g])
            prec = x.T @ (w[:, None] * x) + np.diag([0.0, prior_b])
            cov = np.linalg.inv(prec)
            a, b = cov @ (x.T @ (w * v))
            chi2 = float(np.sum(w * (v - a - b * g) ** 2) + prior_b * b * b)
            out.append((-0.5 * chi2, a, cov[0, 0], b, chi2))
        return out

    w = 1.0 / se**2
    first = solve(w)
    best = max(first, key=lambda r: r[0])
    birge = max(1.0, math.sqrt(best[4] / max(t.size - 2, 1)))
    rows = solve(w / birge**2) if birge > 1.0 else first
    log_ev = np.array([r[0] for r in rows])
    a = np.array([r[1] for r in rows])
    var = np.array([r[2] for r in rows])
    b = np.array([r[3] for r in rows])

    wt = np.exp(log_ev - log_ev.max())
    wt /= wt.sum()
    mean = float(np.sum(wt * a))
    sd = math.sqrt(max(float(np.sum(wt * (var + a * a))) - mean * mean, 0.0))
    if not (math.isfinite(mean) and mean > 0 and math.isfinite(sd) and sd > 0):
        return None
    return Extrapolation(mean, sd, float(np.sum(wt * taus)), float(np.sum(wt * b)) / mean, birge)
