"""Bayesian fits of luminous intensity models to measured illuminance, with emcee.

Models (docs/reference.md, Conventions), I(γ) in the luminaire's frame:

- ``spot``: Warn spotlight I = Φ (s+1)/(2π) cosˢ γ for γ < 90°, 0 beyond;
- ``lambert``: I = (Φ/π) cos γ (s = 1);
- ``iso``: I = Φ / 4π.

Optional nuisance parameters (flags): ``tilt`` (the optical axis tilted by a small 2-vector t, |t| the
tilt angle, its direction the azimuth), ``offset`` (stray light / ambient b, lx), ``gain`` (meter gain
g). The noise model σᵢ² = (f·Eᵢ)² + σ₀² has f and σ₀ fitted (``noise``, on by default).

Likelihood: Gaussian on the measured illuminance with the rig's geometry. The meter at pᵢ facing
the rig centre, the photometric centre at c: uᵢ = (pᵢ − c)/|pᵢ − c|, dᵢ = |pᵢ − c|,
cos θᵢ = −uᵢ·nᵢ, and Eᵢ = g · I(uᵢ) · cos θᵢ / dᵢ² + b. A photometric file is fitted as
illuminance at 1 m, head on (E = I).

Priors (proper, weakly informative; printed in the report):
- Φ log-uniform on [1e-3, 1e7] lm; s log-uniform on [0.1, 2000] (the spot is sampled in log I₀ and
  log s, which leaves this prior unchanged: the Jacobian is 1);
- tilt uniform on the disk |t| ≤ 30°; the reported tilt interval of a run also carries the angle
  frame's own uncertainty, one encoder tick / √12 (the tilt is measured against that frame);
- offset uniform on [−0.05, 0.2]·max E; gain normal(1, 0.03) truncated to [0.7, 1.3]; for a run, whose
  readings are normalised to its first drift reference, a gain is always fitted with a normal prior of
  that normalisation's relative uncertainty (combined with the 0.03 when ``gain`` is asked for);
- f log-uniform on [1e-4, 0.5]; σ₀ log-uniform on [1e-5, 0.1]·max E.

Sampled coordinates: the gain as ln g (the readings fix g·I₀, a straight ridge in ln g, a bent one
in g) and the noise as (ln σ_ref, logit w) (:meth:`Posterior.noise_terms`); the priors above are
kept, with their Jacobians.

Sampler: find the posterior mode (scipy least squares, L-BFGS-B, Nelder–Mead), start the walkers
from the Laplace approximation there (:func:`laplace_covariance`), run in chunks until the chain is
longer than 50 × the largest autocorrelation time τ and τ, estimated at steps a tenth apart, changed
by less than 5 % (:data:`TAU_SETTLED`), or the step budget runs out (then ``converged`` is false).
Burn-in 2τ, thin τ/2. Model comparison by PSIS-LOO and WAIC from the pointwise log-likelihood.

Size (over 600 lines): the data, posterior, sampler, model comparison and adequacy checks of the
emcee fits, which share the posterior object; a split (posterior, sampling, comparison) is possible
along those lines.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import emcee
import numpy as np
from scipy.optimize import least_squares, minimize

from goniorig.analysis.loo import psis_loo
from goniorig.analysis.models import MODELS
from goniorig.analysis.quantiles import binom_ppf
from goniorig.errors import DamagedChain, DataError
from goniorig.geometry import direction
from goniorig.photometry.distribution import Distribution, Symmetry
from goniorig.photometry.quantities import beam_angles

LOG_PHI = (math.log(1e-3), math.log(1e7))
TILT_MAX = math.radians(30.0)
GAIN_SIGMA = 0.03
LOG_GAIN = (math.log(0.7), math.log(1.3))
TAU_SETTLED = 0.05  # the relative change of τ between two checks (a tenth of the chain apart) that counts as settled
LOG_F = (math.log(1e-4), math.log(0.5))
PRIORS_TEXT = {
    "flux_lm": "log-uniform on [1e-3, 1e7] lm",
    **{k: v for m in MODELS.values() for k, v in m.prior_text.items()},
    "tilt": "uniform on the disk |t| ≤ 30°",
    "offset_lx": "uniform on [−0.05, 0.2] × max E",
    "gain": "normal(1, 0.03) truncated to [0.7, 1.3]",
    "noise_f": "log-uniform on [1e-4, 0.5]",
    "noise_sigma0_lx": "log-uniform on [1e-5, 0.1] × max E",
}


#: a file's grid with more directions than this is thinned before a fit (see FitData.from_distribution)
MAX_FIT_POINTS = 4000


@dataclass
class FitData:
    """What is fitted: meter positions p (n, 3) in m, normals n (n, 3), illuminance E (n,) in lx."""

    positions: np.ndarray
    normals: np.ndarray
    lux: np.ndarray
    centre: np.ndarray = field(default_factory=lambda: np.zeros(3))
    source: str = ""
    c_deg: np.ndarray | None = None
    gamma_deg: np.ndarray | None = None
    scale_u: float = 0.0  # relative uncertainty of the readings' common scale (e.g. a drift normalisation)
    ring_deg: np.ndarray | None = None  # the planned γ ring of each point (default: gamma_deg)
    angle_u_deg: float = 0.0  # standard uncertainty of the angle frame (a run: one encoder tick / √12)
    reading_rel_u: float = 0.0  # typical relative standard error of a point's reading (0 for a file)
    subsampled: dict | None = None  # how a large file's grid was thinned for the fit (from_distribution)

    def __post_init__(self) -> None:
        self.positions = np.asarray(self.positions, dtype=float)
        self.normals = np.asarray(self.normals, dtype=float)
        self.lux = np.asarray(self.lux, dtype=float)
        n = self.lux.size
        if self.positions.shape != (n, 3) or self.normals.shape != (n, 3):
            raise DataError("positions and normals must be (n, 3) with one illuminance per point")
        bad = np.nonzero(~np.isfinite(self.lux))[0]
        if bad.size:
            raise DataError(f"{self.source}: reading {bad[0]} is not a number")
        neg = np.nonzero(self.lux < 0)[0]
        if neg.size:
            raise DataError(f"{self.source}: reading {neg[0]} is negative ({self.lux[neg[0]]:g} lx)")
        if n < 10:
            raise DataError(f"{self.source}: only {n} usable points; a fit needs at least 10")
        if not np.any(self.lux > 0):
            raise DataError(f"{self.source}: every reading is zero; there is nothing to fit")
        v = self.positions - self.centre
        self.d2 = np.sum(v * v, axis=1)
        self.u = v / np.sqrt(self.d2)[:, None]
        self.cos_i = np.clip(-np.sum(self.u * self.normals, axis=1), 0.0, 1.0)
        if np.all(self.cos_i <= 0):
            raise DataError(f"{self.source}: no meter faces the luminaire")
        self.geom = self.cos_i / self.d2  # E = I · geom
        self.e_max = float(np.max(self.lux))

    @classmethod
    def from_distribution(cls, dist, source: str = "file") -> FitData:
        """A photometric file as illuminance at 1 m, head on (each direction once).

        A grid of more than :data:`MAX_FIT_POINTS` directions is thinned first, by one documented rule:
        every k-th C plane and every m-th γ angle (the first and last γ always kept), with the
        smallest k then m that bring it within the limit. The fit says so (``subsampled``); the
        quadrature it is checked against still uses every value.
        """

        c_full, cd_full = dist.expanded()
        g_all = np.asarray(dist.gamma_deg, dtype=float)
        note = None
        k = m = 1
        while (c_full[::k].size * g_all[::m].size) > MAX_FIT_POINTS:
            if c_full[::k].size >= g_all[::m].size:
                k += 1
            else:
                m += 1
        if k > 1 or m > 1:
            g_keep = sorted(set(range(0, g_all.size, m)) | {g_all.size - 1})
            note = {
                "from_points": int(c_full.size * g_all.size),
                "to_points": int(c_full[::k].size * len(g_keep)),
                "rule": f"every {k}. C plane and every {m}. γ angle (ends kept), to at most {MAX_FIT_POINTS}",
            }
            c_full, cd_full = c_full[::k], cd_full[::k][:, g_keep]
            dist = type(dist)(c_deg=dist.c_deg, gamma_deg=g_all[g_keep], cd=dist.cd[:, g_keep], symmetry=dist.symmetry)
        cs, gs, vals = [], [], []
        for j, g in enumerate(dist.gamma_deg):
            if g in (0.0, 180.0):
                cs.append(0.0)
                gs.append(g)
                vals.append(float(np.mean(cd_full[:, j])))
                continue
            for i, c in enumerate(c_full):
                cs.append(c)
                gs.append(g)
                vals.append(cd_full[i, j])
        if not cs:
            raise DataError(f"{source}: no usable angles")
        u = direction(np.array(cs), np.array(gs))
        return cls(u, -u, np.array(vals), source=source, c_deg=np.array(cs), gamma_deg=np.array(gs), subsampled=note)

    @classmethod
    def from_run(cls, run, points) -> FitData:
        """Good measurement points of a stored run, drift-corrected, with the configured geometry."""
        from goniorig.analysis.reduction import (  # deferred: would load colour, corner, …
            drift_corrected,
            drift_model,
            drift_u,
            encoder_u_deg,
            good_points,
            stabilisation_u,
        )
        from goniorig.config import run_config  # deferred: would load colour, dynamixel_sdk, …

        model = drift_model(run, points)
        rows = drift_corrected(run, points, model)
        good = good_points(points)
        rings = np.array([p.target_gamma for p in good])
        bright = [p for p in good if p.lux_mean > 0.1 * max(q.lux_mean for q in good)]
        rel_u = [(p.lux_std or 0.0) / math.sqrt(max(p.n_ok, 1)) / p.lux_mean for p in bright]
        cfg = run_config(run)
        window = cfg.scan.stabilisation.window_s
        scale_u = math.hypot(drift_u(model), stabilisation_u(model, window))
        if not rows:
            raise DataError(f"run {run.run_id} has no good measurement points")

        d = cfg.arm.distance_m
        u = direction([r[0] for r in rows], [r[1] for r in rows])
        return cls(
            d * u,
            -u,
            np.array([r[2] for r in rows]),
            centre=np.asarray(cfg.arm.centre_offset_m),
            source=f"run {run.run_id}",
            scale_u=scale_u,
            c_deg=np.array([r[0] for r in rows]),
            gamma_deg=np.array([r[1] for r in rows]),
            ring_deg=rings,
            angle_u_deg=encoder_u_deg(cfg),
            reading_rel_u=float(np.median(rel_u)) if rel_u else 0.0,
        )


@dataclass(frozen=True)
class ModelSpec:
    """A base model and the nuisance parameters switched on."""

    model: str = "spot"
    tilt: bool = False
    offset: bool = False
    gain: bool = False
    noise: bool = True
    scale_prior: float = 0.0  # σ of a common scale known only to this much (e.g. a drift normalisation)

    def names(self) -> list[str]:
        base = list(MODELS[self.model].params)
        if self.tilt and MODELS[self.model].axial:
            base += ["tilt_x", "tilt_y"]
        if self.offset:
            base.append("offset")
        if self.gain or self.scale_prior > 0:
            base.append("log_gain")  # sampled in ln g: the ridge g·I₀ = const is then a straight line
        base += ["log_noise", "noise_mix"] if self.noise else ["log_sigma"]
        return base


class Posterior:
    """Vectorised log-prior, log-likelihood and model illuminance for one model and data set."""

    def __init__(self, spec: ModelSpec, data: FitData):
        if spec.model not in MODELS:
            raise ValueError(f"model must be one of {', '.join(MODELS)}")
        self.spec = spec
        self.model = MODELS[spec.model]
        self.data = data
        self.names = spec.names()
        self.ix = {n: i for i, n in enumerate(self.names)}
        e = data.e_max
        self.gain_sigma = math.hypot(GAIN_SIGMA if spec.gain else 0.0, spec.scale_prior)
        self.offset_range = (-0.05 * e, 0.2 * e)
        self.log_sigma0 = (math.log(1e-5 * e), math.log(0.1 * e))
        pos = data.lux[data.lux > 0]
        self.e_ref = float(np.median(pos))  # the illuminance at which the noise is parametrised

    # ---------------------------------------------------------------- model
    def _col(self, x: np.ndarray, name: str, default: float) -> np.ndarray:
        i = self.ix.get(name)
        return x[:, i] if i is not None else np.full(x.shape[0], default)

    def phi_s_i0(self, x: np.ndarray):
        """(Φ, s, I₀) for each row of parameters (:mod:`rig.models`)."""
        return self.model.totals({n: x[:, self.ix[n]] for n in self.model.params})

    def cos_gamma(self, x: np.ndarray) -> np.ndarray:
        """cos γ in the luminaire frame, (rows, points)."""
        tx, ty = self._col(x, "tilt_x", 0.0), self._col(x, "tilt_y", 0.0)
        th = np.hypot(tx, ty)
        ph = np.arctan2(ty, tx)
        axis = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), -np.cos(th)], axis=1)
        return axis @ self.data.u.T

    def intensity(self, x: np.ndarray, dirs_cos: np.ndarray | None = None) -> np.ndarray:
        """I (cd), (rows, directions): I₀ times the model's relative intensity of cos γ (its own frame)."""
        _, s, i0 = self.phi_s_i0(x)
        cg = self.cos_gamma(x) if dirs_cos is None else dirs_cos
        return i0[:, None] * self.model.relative(cg, s)

    def intensity_towards(self, x: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """I (cd) of each parameter row towards unit directions ``dirs`` (m, 3), in the rig frame."""
        saved = self.data.u
        try:
            self.data.u = np.asarray(dirs, dtype=float)
            return self.intensity(x)
        finally:
            self.data.u = saved

    def model_lux(self, x: np.ndarray) -> np.ndarray:
        """The model illuminance E = g · I · cos θ / d² + b (lx), (rows, points)."""
        _, s, i0 = self.phi_s_i0(x)
        return self._lux(x, s, i0, np.exp(x[:, self.ix["log_gain"]]) if "log_gain" in self.ix else None)

    def _lux(self, x: np.ndarray, s: np.ndarray, i0: np.ndarray, g: np.ndarray | None) -> np.ndarray:
        """:meth:`model_lux` from the rows' s, I₀ and gain (None: no gain fitted), already known."""
        mu = i0[:, None] * self.model.relative(self._axial_cos(x), s)
        if g is not None:
            mu = g[:, None] * mu
        mu = mu * self.data.geom[None, :]
        if "offset" in self.ix:
            mu = mu + x[:, self.ix["offset"]][:, None]
        return mu

    def noise_terms(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(ln f, ln σ₀) of each row, from the sampled (ln σ_ref, v): σ_ref² = f²E_ref² + σ₀² is the
        noise at the reference illuminance E_ref, and v = logit w, w = f²E_ref²/σ_ref² the share of it
        that scales with E. So ln f = ln σ_ref + ½ ln w − ln E_ref and ln σ₀ = ln σ_ref + ½ ln(1 − w).

        Where the readings span little of E (an isotropic source on a sphere), f and σ₀ cannot be
        told apart: in (ln f, ln σ₀) that is a bent ridge no ensemble sampler crosses, in (ln σ_ref, v)
        a straight band. The Jacobian of (ln σ_ref, v) → (ln f, ln σ₀) is the constant −½, so the
        log-uniform priors on f and σ₀ stay uniform here (bounded where f or σ₀ reach theirs).
        """
        lr, v = x[:, self.ix["log_noise"]], x[:, self.ix["noise_mix"]]
        log_w, log_1mw = -np.logaddexp(0.0, -v), -np.logaddexp(0.0, v)
        return lr + 0.5 * log_w - math.log(self.e_ref), lr + 0.5 * log_1mw

    def noise_params(self, log_f, log_sigma0):
        """(ln σ_ref, v) for given (ln f, ln σ₀): the inverse of :meth:`noise_terms`."""
        a = 2.0 * (np.asarray(log_f) + math.log(self.e_ref))
        b = 2.0 * np.asarray(log_sigma0)
        return 0.5 * np.logaddexp(a, b), a - b

    def sigma(self, x: np.ndarray, model: np.ndarray) -> np.ndarray:
        if self.spec.noise:
            lf, ls0 = self.noise_terms(x)
            return np.sqrt((np.exp(lf)[:, None] * model) ** 2 + np.exp(2 * ls0)[:, None])
        return np.repeat(np.exp(x[:, self.ix["log_sigma"]])[:, None], model.shape[1], axis=1)

    # ---------------------------------------------------------------- densities
    def _prior(self, x: np.ndarray):
        """(inside the support, the log prior density there, (Φ, s, I₀), the gain g or None, the noise
        terms (ln f, ln σ₀) or None) of each row: what the prior and the likelihood share."""
        ix = self.ix
        phi, s, i0 = self.phi_s_i0(x)
        lphi = np.log(phi)
        ok = (lphi >= LOG_PHI[0]) & (lphi <= LOG_PHI[1])
        for name, (lo, hi) in self.model.bounds.items():
            v = x[:, ix[name]]
            ok &= (v >= lo) & (v <= hi)
        if "tilt_x" in ix:
            ok &= np.hypot(x[:, ix["tilt_x"]], x[:, ix["tilt_y"]]) <= TILT_MAX
        if "offset" in ix:
            b = x[:, ix["offset"]]
            ok &= (b >= self.offset_range[0]) & (b <= self.offset_range[1])
        lp: np.ndarray | float = 0.0
        g = None
        if "log_gain" in ix:
            u = x[:, ix["log_gain"]]
            ok &= (u >= LOG_GAIN[0]) & (u <= LOG_GAIN[1])
            g = np.exp(u)
            # the prior is normal in g = eᵘ; sampled in u it gains the Jacobian dg/du = eᵘ
            lp = -0.5 * ((g - 1.0) / self.gain_sigma) ** 2 + u
        noise = None
        if self.spec.noise:
            lf, ls0 = noise = self.noise_terms(x)
            ok &= (lf >= LOG_F[0]) & (lf <= LOG_F[1]) & (ls0 >= self.log_sigma0[0]) & (ls0 <= self.log_sigma0[1])
        else:
            lsg = x[:, ix["log_sigma"]]
            ok &= (lsg >= self.log_sigma0[0]) & (lsg <= math.log(self.data.e_max))
        return ok, lp, (phi, s, i0), g, noise

    def log_prior(self, x: np.ndarray) -> np.ndarray:
        ok, lp, *_ = self._prior(x)
        return np.where(ok, lp, -np.inf)

    def pointwise_loglike(self, x: np.ndarray) -> np.ndarray:
        model = self.model_lux(x)
        sig = self.sigma(x, model)
        r = (self.data.lux[None, :] - model) / sig
        return -0.5 * r * r - np.log(sig) - 0.5 * math.log(2 * math.pi)

    def _gauss(self, x: np.ndarray, mu: np.ndarray, noise) -> np.ndarray:
        """Σᵢ log N(Eᵢ | μᵢ, σᵢ²) of each row, from the model illuminance ``mu`` (rows, points) and the
        noise terms (ln f, ln σ₀) (None: one σ, ``log_sigma``)."""
        r2 = (self.data.lux[None, :] - mu) ** 2
        n = mu.shape[1]
        if noise is not None:
            lf, ls0 = noise
            var = (np.exp(lf)[:, None] * mu) ** 2 + np.exp(2 * ls0)[:, None]
            total = np.sum(r2 / var + np.log(var), axis=1)
        else:
            var1 = np.exp(2 * x[:, self.ix["log_sigma"]])
            total = np.sum(r2, axis=1) / var1 + n * np.log(var1)
        return -0.5 * total - 0.5 * n * math.log(2 * math.pi)

    def loglike(self, x: np.ndarray) -> np.ndarray:
        """Σᵢ log N(Eᵢ | modelᵢ, σᵢ²), summed over points, for each row of parameters."""
        return self._gauss(x, self.model_lux(x), self.noise_terms(x) if self.spec.noise else None)

    def _axial_cos(self, x: np.ndarray) -> np.ndarray:
        """cos γ in the luminaire frame, (rows, points), or (1, points) for an untilted axis (the
        same for every row: −u_z, computed once per set of directions)."""
        u = self.data.u
        if "tilt_x" in self.ix:
            return self.cos_gamma(x)
        if getattr(self, "_cos_for", None) is not u:
            self._cos_for, self._cos0 = u, -u[None, :, 2]
        return self._cos0

    def log_density(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(log prior, log likelihood) of each row of finite parameters, in one pass that shares
        (Φ, s, I₀), the noise terms and the gain between them (:meth:`_prior`): the sampler's
        density. The likelihood of a row outside the prior's support is not meaningful (its prior
        is −∞)."""
        ok, lp, (_, s, i0), g, noise = self._prior(x)
        return np.where(ok, lp, -np.inf), self._gauss(x, self._lux(x, s, i0, g), noise)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.atleast_2d(x)
        finite = np.all(np.isfinite(x), axis=1)  # an optimiser's step can be NaN: no density there
        if not finite.all():
            out = np.full(x.shape[0], -np.inf)
            if finite.any():
                out[finite] = self(x[finite])
            return out
        with np.errstate(all="ignore"):  # a row outside the support may overflow; its prior is −∞
            lp, ll = self.log_density(x)
        good = np.isfinite(lp) & np.isfinite(ll)
        return np.where(good, lp + np.where(good, ll, 0.0), -np.inf)


# -------------------------------------------------------------------------------------------- fitting


def _initial(post: Posterior) -> np.ndarray:
    d = post.data
    i_obs = d.lux / np.where(d.geom > 0, d.geom, np.inf)
    x = np.zeros(len(post.names))
    ix = post.ix
    for name, value in post.model.initial(-d.u[:, 2], i_obs).items():
        x[ix[name]] = value
    if "offset" in ix:
        x[ix["offset"]] = max(0.0, float(np.min(d.lux)))
    if "log_gain" in ix:
        x[ix["log_gain"]] = 0.0
    if post.spec.noise:
        x[ix["log_noise"]], x[ix["noise_mix"]] = post.noise_params(
            math.log(0.01), math.log(max(1e-3 * d.e_max, math.exp(post.log_sigma0[0]) * 10))
        )
    else:
        x[ix["log_sigma"]] = math.log(0.01 * d.e_max)
    return x


def least_squares_fit(post: Posterior, x0: np.ndarray | None = None) -> np.ndarray:
    """Plain weighted least squares of the shape and nuisance parameters (noise fixed at 1 % + 1e-3·max E).

    Also the first stage of finding the posterior mode, and the benchmark's scale reference.
    """

    x0 = _initial(post) if x0 is None else x0
    noise = [n for n in ("log_noise", "noise_mix", "log_sigma") if n in post.ix]
    free = [i for i, n in enumerate(post.names) if n not in noise]
    d = post.data
    sigma = 0.01 * d.lux + 1e-3 * d.e_max

    def resid(p):
        x = x0.copy()
        x[free] = p
        return (d.lux - post.model_lux(x[None, :])[0]) / sigma

    lo = np.full(len(free), -np.inf)
    hi = np.full(len(free), np.inf)
    for k, i in enumerate(free):
        n = post.names[i]
        if n.startswith("tilt"):
            lo[k], hi[k] = -TILT_MAX / math.sqrt(2), TILT_MAX / math.sqrt(2)
        elif n in post.model.bounds:
            lo[k], hi[k] = post.model.bounds[n]
        elif n == "log_gain":
            lo[k], hi[k] = LOG_GAIN
        elif n == "offset":
            lo[k], hi[k] = post.offset_range
    start = np.clip(x0[free], lo + 1e-9, hi - 1e-9)
    r = least_squares(resid, start, bounds=(lo, hi), x_scale="jac")
    x = x0.copy()
    x[free] = r.x
    return x


def find_mode(post: Posterior) -> np.ndarray:
    """The posterior mode: least squares for the shape, then the noise, then L-BFGS-B and Nelder–Mead."""
    x0 = least_squares_fit(post)
    if post.spec.noise:
        model = post.model_lux(x0[None, :])[0]
        rel = np.abs(post.data.lux - model) / np.maximum(model, 1e-12)
        bright = model > 0.1 * post.data.e_max
        f = float(np.clip(np.median(rel[bright]) * 1.48 if bright.any() else 0.01, 2e-4, 0.4))
        dim = model < 1e-3 * post.data.e_max
        s0 = float(np.median(np.abs(post.data.lux - model)[dim]) * 1.48) if dim.sum() > 3 else 1e-3 * post.data.e_max
        lo, hi = post.log_sigma0
        ls0 = float(np.clip(math.log(max(s0, 1e-300)), lo + 1e-6, hi - 1e-6))  # inside, after the round trip
        x0[post.ix["log_noise"]], x0[post.ix["noise_mix"]] = post.noise_params(math.log(f), ls0)
    elif "log_sigma" in post.ix:
        model = post.model_lux(x0[None, :])[0]
        x0[post.ix["log_sigma"]] = math.log(max(float(np.std(post.data.lux - model)), 1e-3 * post.data.e_max))
    if not np.isfinite(post(x0)[0]):
        raise DataError(
            f"{post.data.source}: no starting point has a finite posterior; the data do not fit "
            f"the {post.spec.model} model's priors"
        )

    def f(x):
        v = post(x)[0]
        return 1e300 if not np.isfinite(v) else -v

    best = x0
    # Nelder–Mead polishes what L-BFGS-B leaves (a kink at a prior's edge); on data a model does not
    # describe it would wander for tens of thousands of evaluations, so it has a budget
    for method, options in (("L-BFGS-B", {"maxiter": 4000}), ("Nelder-Mead", {"maxfev": 400 * x0.size})):
        r = minimize(f, best, method=method, options=options)
        if np.isfinite(post(r.x)[0]) and post(r.x)[0] >= post(best)[0]:
            best = r.x
    return best


def integrated_time(chain: np.ndarray, c: float = 5.0) -> np.ndarray:
    """The integrated autocorrelation time τ of each parameter of a chain (steps × walkers × params).

    emcee's estimator (``emcee.autocorr.integrated_time``: the normalised autocorrelation function
    of each walker by FFT, averaged over the walkers, summed as τ(M) = 2 Σ ρ − 1 up to Sokal's
    window, the least M ≥ c·τ(M)), with every walker and parameter in one FFT rather than one each.
    """
    n_t = chain.shape[0]
    n = 1 << max(0, (n_t - 1).bit_length())
    x = chain - chain.mean(axis=0)
    f = np.fft.rfft(x, n=2 * n, axis=0)
    acf = np.fft.irfft(f * np.conjugate(f), n=2 * n, axis=0)[:n_t]
    with np.errstate(invalid="ignore", divide="ignore"):
        acf = acf / acf[0]
    taus = 2.0 * np.cumsum(acf.mean(axis=1), axis=0) - 1.0  # (steps, params)
    out = np.empty(taus.shape[1])
    for d in range(taus.shape[1]):
        m = np.arange(n_t) < c * taus[:, d]
        out[d] = taus[np.argmin(m) if np.any(m) else n_t - 1, d]
    return out


def laplace_covariance(post: Posterior, mode: np.ndarray) -> np.ndarray:
    """The Laplace approximation's covariance at the mode: the inverse of the Fisher information
    plus the prior's curvature.

    For Eᵢ ~ N(μᵢ(θ), σᵢ(θ)²) the Fisher information is Σᵢ (∂μᵢ/∂θ ∂μᵢ/∂θᵀ + 2 ∂σᵢ/∂θ ∂σᵢ/∂θᵀ)/σᵢ²
    (first derivatives only, by central differences, so it stays positive semi-definite however
    sharp the posterior); the gain's normal prior adds (2e²ᵘ − eᵘ)/σ_g² on ln g (the other priors
    are flat inside their bounds). Directions the data and priors leave undetermined (eigenvalues
    ≤ 10⁻¹² of the largest) get 100 times the largest variance of the determined ones, so the
    walkers spread along them rather than not at all.
    """
    n = mode.size
    h = 1e-6 * np.maximum(np.abs(mode), 1.0)
    if "offset" in post.ix:
        h[post.ix["offset"]] = 1e-6 * max(post.data.e_max, abs(mode[post.ix["offset"]]))
    rows = np.vstack([mode + np.diag(h), mode - np.diag(h)])
    mu = post.model_lux(rows)
    sig = post.sigma(rows, mu)
    d_mu = (mu[:n] - mu[n:]) / (2 * h[:, None])
    d_sig = (sig[:n] - sig[n:]) / (2 * h[:, None])
    s0 = post.sigma(mode[None, :], post.model_lux(mode[None, :]))[0]
    fisher = (d_mu / s0) @ (d_mu / s0).T + 2 * (d_sig / s0) @ (d_sig / s0).T
    if "log_gain" in post.ix:
        i, u = post.ix["log_gain"], mode[post.ix["log_gain"]]
        fisher[i, i] += (2 * math.exp(2 * u) - math.exp(u)) / post.gain_sigma**2
    fallback = np.diag(np.maximum(h * 1e3, 1e-4) ** 2)  # nothing known: a small ball at the mode
    if not np.all(np.isfinite(fisher)):
        return fallback
    lam, vec = np.linalg.eigh(0.5 * (fisher + fisher.T))
    good = lam > 1e-12 * max(float(np.max(lam)), 0.0)
    if not good.any():
        return fallback
    lam = np.where(good, lam, np.min(lam[good]) / 100.0)
    return (vec / lam) @ vec.T


def _start(post: Posterior, mode: np.ndarray, nwalkers: int, rng: np.random.Generator) -> np.ndarray:
    """The walkers' first positions: draws from the Laplace approximation (:func:`laplace_covariance`)
    inside the prior's support, so that the ensemble starts with the posterior's size and shape and
    the burn-in is short. A draw outside the support is drawn again, from a covariance halved each
    round; after 30 rounds the rest start in a tiny ball at the mode."""
    cov = laplace_covariance(post, mode)
    out = np.empty((0, mode.size))
    for _ in range(30):
        need = nwalkers - out.shape[0]
        if need <= 0:
            break
        x = rng.multivariate_normal(mode, cov, size=2 * need, method="eigh")
        out = np.vstack([out, x[np.isfinite(post(x))][:need]])
        cov = 0.5 * cov
    need = nwalkers - out.shape[0]
    if need > 0:
        scale = np.maximum(np.abs(mode) * 1e-6, 1e-8)
        out = np.vstack([out, mode + scale * rng.standard_normal((need, mode.size))])
    return out


@dataclass
class Chain:
    full: np.ndarray  # steps × walkers × parameters (everything, for saving and extending)
    full_log_prob: np.ndarray
    samples: np.ndarray
    log_prob: np.ndarray
    tau: np.ndarray
    n_steps: int
    acceptance: float
    converged: bool
    last: np.ndarray
    wall_s: float
    burn: int
    thin: int


def sample(
    post: Posterior,
    seed: int = 0,
    max_steps: int = 20_000,
    chunk: int = 100,
    nwalkers: int | None = None,
    previous: tuple[np.ndarray, np.ndarray] | None = None,
    mode: np.ndarray | None = None,
    progress=None,
) -> Chain:
    """Run emcee from the mode until converged or out of steps.

    ``previous`` (chain, log_prob) from a saved fit: the walkers continue from its last step, and the
    chains are joined before τ, burn-in and thinning are worked out. ``mode``: the posterior mode,
    when it is already known (:func:`screen` finds it). ``progress(steps, max_steps, tau, eta_s)``
    is called after each chunk: τ the largest autocorrelation time so far (NaN until known), ``eta_s``
    the estimated seconds until 50 τ steps (the convergence rule), capped by ``max_steps``.
    """
    start = None if previous is None else previous[0][-1]
    t0 = time.perf_counter()
    ndim = len(post.names)
    nwalkers = nwalkers or max(24, 4 * ndim)
    rng = np.random.default_rng(seed)
    if start is None:
        mode = find_mode(post) if mode is None else mode
        p0 = _start(post, mode, nwalkers, rng)
    else:
        p0 = np.asarray(start, dtype=float)
        nwalkers = p0.shape[0]
    moves = [(emcee.moves.DEMove(), 0.9), (emcee.moves.StretchMove(), 0.1)]
    sampler = emcee.EnsembleSampler(nwalkers, ndim, post, vectorize=True, moves=moves)
    sampler.random_state = np.random.RandomState(int(rng.integers(2**31))).get_state()
    state = emcee.State(p0, random_state=sampler.random_state)
    old_tau = np.full(ndim, np.inf)
    converged = False
    steps = 0
    tau = np.full(ndim, np.nan)
    next_check = chunk
    while steps < max_steps:
        n = min(chunk, max_steps - steps)
        state = sampler.run_mcmc(state, n, progress=False)
        steps += n
        if steps < next_check and steps < max_steps:
            if progress is not None:
                _report(progress, steps, max_steps, tau, t0)
            continue
        # τ costs an FFT of the whole chain: it is estimated at steps growing by a tenth each time
        next_check = max(steps + chunk, int(1.1 * steps))
        tau = integrated_time(sampler.get_chain())
        if progress is not None:
            _report(progress, steps, max_steps, tau, t0)
        if np.all(np.isfinite(tau)) and steps > 50 * np.max(tau) and np.all(np.abs(old_tau - tau) / tau < TAU_SETTLED):
            converged = True
            break
        old_tau = tau
    full, full_lp = sampler.get_chain(), sampler.get_log_prob()
    if previous is not None:
        full = np.concatenate([previous[0], full], axis=0)
        full_lp = np.concatenate([previous[1], full_lp], axis=0)
        tau = integrated_time(full)
        converged = bool(np.all(np.isfinite(tau)) and full.shape[0] > 50 * np.max(tau) and converged)
    n_total = full.shape[0]
    tau_max = float(np.nanmax(tau)) if np.any(np.isfinite(tau)) else float(n_total)
    burn = min(int(2 * tau_max), n_total - 1)
    thin = max(1, int(tau_max / 2))
    acceptance = float(np.mean(sampler.acceptance_fraction))
    return Chain(
        full,
        full_lp,
        full[burn::thin].reshape(-1, ndim),
        full_lp[burn::thin].reshape(-1),
        tau,
        n_total,
        acceptance,
        converged,
        full[-1],
        time.perf_counter() - t0,
        burn,
        thin,
    )


#: how a saved chain's columns are defined: 1 sampled the gain g itself, 2 samples ln g
CHAIN_PARAMETRISATION = 2


def migrate_chain(chain: np.ndarray, log_prob: np.ndarray, post: Posterior, from_version: int):
    """A chain saved under an older parametrisation, as the same draws in today's (exactly).

    Version 1 → 2: the gain column g becomes u = ln g, its log-density gaining the Jacobian
    ln |dg/du| = u; the noise columns (ln f, ln σ₀) become (ln σ_ref, v) (:meth:`Posterior.noise_terms`),
    gaining ln ½. The draws, and the posterior they sample, are unchanged.
    """

    names = post.names
    if from_version == CHAIN_PARAMETRISATION:
        return chain, log_prob
    if chain.shape[2] != len(names):
        raise DamagedChain(f"the saved chain has {chain.shape[2]} parameters where the fit has {len(names)}")
    chain, log_prob = chain.copy(), log_prob.copy()
    if "log_gain" in names:
        i = names.index("log_gain")
        g = chain[:, :, i]
        if not np.all(g > 0):
            raise DamagedChain("the saved chain has a gain that is not positive")
        chain[:, :, i] = np.log(g)
        log_prob += chain[:, :, i]
    if "log_noise" in names:
        i, j = names.index("log_noise"), names.index("noise_mix")
        chain[:, :, i], chain[:, :, j] = post.noise_params(chain[:, :, i], chain[:, :, j])
        log_prob += math.log(0.5)
    return chain, log_prob


def _report(progress, steps: int, max_steps: int, tau: np.ndarray, t0: float) -> None:
    """progress(steps, max_steps, τ_max, ETA s) after a chunk (τ the latest estimate, NaN until known)."""
    t_max = float(np.max(tau)) if np.all(np.isfinite(tau)) else float("nan")
    need = min(max_steps, 50 * t_max) if math.isfinite(t_max) else max_steps
    per_step = (time.perf_counter() - t0) / steps
    progress(steps, max_steps, t_max, max(0.0, need - steps) * per_step)


def _widened(p: dict[str, float], u: float) -> dict[str, float]:
    """An interval combined in quadrature with a systematic standard uncertainty u (Gaussian: the
    68 % half-width grows by u, the 95 % one by 1.96 u, each in quadrature)."""
    m = p["median"]
    out = dict(p)
    for lo, hi, z in (("lo68", "hi68", 1.0), ("lo95", "hi95", 1.96)):
        out[lo] = m - math.hypot(m - p[lo], z * u)
        out[hi] = m + math.hypot(p[hi] - m, z * u)
    return out


def circular_interval(v_deg: np.ndarray) -> dict[str, float]:
    """:func:`interval` of an angle (deg): the samples unwrapped around their circular mean
    (atan2 of the mean sine and cosine), so an interval across C0 stays one interval. The median is
    in [0°, 360°); the bounds are continuous with it (below 0° or above 360° where they cross C0)."""
    rad = np.radians(np.asarray(v_deg, dtype=float))
    centre = math.atan2(float(np.mean(np.sin(rad))), float(np.mean(np.cos(rad))))
    unwrapped = np.degrees(centre + (rad - centre + math.pi) % (2 * math.pi) - math.pi)
    q = interval(unwrapped)
    shift = q["median"] % 360.0 - q["median"]
    return {k: v + shift for k, v in q.items()}


def interval(v: np.ndarray) -> dict[str, float]:
    q = np.percentile(v, [2.5, 16, 50, 84, 97.5])
    return {"median": float(q[2]), "lo68": float(q[1]), "hi68": float(q[3]), "lo95": float(q[0]), "hi95": float(q[4])}


def _alpha_nodes(n: int = 256) -> tuple[np.ndarray, np.ndarray]:
    """Gauss–Legendre nodes and weights in the angle α from the optical axis, n on each of [0, 90°]
    and [90°, 180°] (a model's edge at 90° is then no kink inside an interval)."""
    x, w = np.polynomial.legendre.leggauss(n)
    a = 0.25 * math.pi * (x + 1)
    return np.concatenate([a, a + 0.5 * math.pi]), np.concatenate([w, w]) * 0.25 * math.pi


_ALPHA, _ALPHA_W = _alpha_nodes()


def lower_fraction(post: Posterior, x: np.ndarray) -> np.ndarray:
    """The fraction of each sample's flux below the horizontal, for an axial model tilted by θ = |t|.

    A cone at angle α about an axis θ from nadir lies below the horizontal over the share
    1 − acos(cot θ · cot α)/π of its azimuths (clipped to 0…1), so the fraction is
    ∫ I(α) sin α · share dα / ∫ I(α) sin α dα, by Gauss–Legendre quadrature in α (:func:`_alpha_nodes`).
    """
    th = np.hypot(x[:, post.ix["tilt_x"]], x[:, post.ix["tilt_y"]])[:, None]
    _, s, _ = post.phi_s_i0(x)
    ca, sa = np.cos(_ALPHA)[None, :], np.sin(_ALPHA)[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.cos(th) * ca / (np.sin(th) * sa)
    k = np.where(np.isnan(k), 1.0, k)  # θ = 0 at α = 90°: the cone is the horizon itself
    share = 1.0 - np.arccos(np.clip(k, -1.0, 1.0)) / math.pi
    w = post.model.relative(np.broadcast_to(ca, (x.shape[0], _ALPHA.size)), s) * sa * _ALPHA_W[None, :]
    return np.sum(w * share, axis=1) / np.maximum(np.sum(w, axis=1), 1e-300)


def derived(post: Posterior, x: np.ndarray) -> dict[str, np.ndarray]:
    """Per-sample derived quantities: flux, flux in the lower hemisphere, s, I₀, beam and field
    angles, and with a tilt its size and the C plane it leans towards (``tilt_azimuth_deg``)."""
    phi, s, i0 = post.phi_s_i0(x)
    out = {"flux_lm": phi, "i0_cd": i0}
    if post.model.cos_power:
        out["s"] = s
        out["beam_angle_deg"] = 2 * np.degrees(np.arccos(0.5 ** (1 / s)))
        out["field_angle_deg"] = 2 * np.degrees(np.arccos(0.1 ** (1 / s)))
    if "tilt_x" in post.ix:
        out["tilt_deg"] = np.degrees(np.hypot(x[:, post.ix["tilt_x"]], x[:, post.ix["tilt_y"]]))
        # the C plane the axis leans towards (deg, rig frame: C0 along +x, counter-clockwise seen
        # from above); :func:`circular_interval` summarises it
        out["tilt_azimuth_deg"] = np.degrees(np.arctan2(x[:, post.ix["tilt_y"]], x[:, post.ix["tilt_x"]]))
        out["flux_hemisphere_lm"] = phi * lower_fraction(post, x)
    else:
        out["flux_hemisphere_lm"] = phi * post.model.down_fraction
    if "offset" in post.ix:
        out["offset_lx"] = x[:, post.ix["offset"]]
    if "log_gain" in post.ix:
        out["gain"] = np.exp(x[:, post.ix["log_gain"]])
    if post.spec.noise:
        lf, ls0 = post.noise_terms(x)
        out["noise_f"], out["noise_sigma0_lx"] = np.exp(lf), np.exp(ls0)
    return out


def waic(post: Posterior, samples: np.ndarray, max_samples: int = 2000) -> dict:
    """WAIC and PSIS-LOO (:mod:`rig.loo`) from the pointwise log-likelihood of ≤ max_samples draws.

    WAIC: elpd, p_waic, its standard error, the pointwise elpd, and how many points have
    p_waic,i > 0.4 (where WAIC is unreliable). ``loo``: the PSIS-LOO estimate with Pareto k̂.
    """

    x = samples[:: max(1, len(samples) // max_samples)]
    ll = post.pointwise_loglike(x)
    m = ll.max(axis=0)
    lppd = m + np.log(np.mean(np.exp(ll - m), axis=0))
    p = ll.var(axis=0, ddof=1)
    elpd_i = lppd - p
    n = elpd_i.size
    return {
        "elpd_waic": float(elpd_i.sum()),
        "p_waic": float(p.sum()),
        "se": float(math.sqrt(n * elpd_i.var())),
        "pointwise": elpd_i,
        "n_p_waic_over_0.4": int(np.sum(p > 0.4)),
        "loo": psis_loo(ll),
    }


@dataclass
class FitResult:
    spec: ModelSpec
    params: dict[str, dict[str, float]]
    chain: Chain
    waic: dict
    residuals: list[dict]
    names: list[str]
    data: FitData | None = None

    @property
    def converged(self) -> bool:
        return self.chain.converged


def _with_scale(spec: ModelSpec, data: FitData) -> ModelSpec:
    """The readings share a scale known to data.scale_u (a run's drift normalisation): a gain with that prior."""
    return replace(spec, scale_prior=data.scale_u) if data.scale_u > 0 and spec.scale_prior == 0 else spec


def fit(
    data: FitData,
    spec: ModelSpec,
    seed: int = 0,
    max_steps: int = 20_000,
    chunk: int = 100,
    previous: tuple[np.ndarray, np.ndarray] | None = None,
    mode: np.ndarray | None = None,
    progress=None,
) -> FitResult:
    post = Posterior(_with_scale(spec, data), data)
    chain = sample(post, seed=seed, max_steps=max_steps, chunk=chunk, previous=previous, mode=mode, progress=progress)
    params = {
        k: (circular_interval if k == "tilt_azimuth_deg" else interval)(v)
        for k, v in derived(post, chain.samples).items()
    }
    if "tilt_deg" in params and data.angle_u_deg > 0:
        params["tilt_deg"] = _widened(params["tilt_deg"], data.angle_u_deg)
        # a positioning error u across the tilt T turns its direction by u/T rad
        t_med = max(params["tilt_deg"]["median"], 1e-9)
        params["tilt_azimuth_deg"] = _widened(
            params["tilt_azimuth_deg"], min(180.0, math.degrees(data.angle_u_deg / t_med))
        )
    med = np.median(chain.samples, axis=0)[None, :]
    model = post.model_lux(med)[0]
    sig = post.sigma(med, model[None, :])[0]
    r = (data.lux - model) / sig
    flagged = [
        {
            "index": int(i),
            "c_deg": float(data.c_deg[i]) if data.c_deg is not None else None,
            "gamma_deg": float(data.gamma_deg[i]) if data.gamma_deg is not None else None,
            "lux": float(data.lux[i]),
            "model_lux": float(model[i]),
            "z": float(r[i]),
        }
        for i in np.nonzero(np.abs(r) > 3)[0]
    ]
    # the spec as sampled (with a run's scale prior, hence its gain column): every later reading of
    # the chain (adequacy, the ring check of the comparison) must index the same columns
    return FitResult(post.spec, params, chain, waic(post, chain.samples), flagged, post.names, data)


def compare(results: dict[str, FitResult]) -> tuple[str, dict]:
    """The preferred model, and each model's PSIS-LOO and WAIC with the differences from the best.

    The criterion is PSIS-LOO (its authors prefer it to WAIC); WAIC is listed beside it, and each
    model's count of Pareto k̂ above the limit says where LOO itself is unreliable. The best elpd
    wins, unless models with fewer parameters are within 2 standard errors of the difference: then
    the simplest of those (the best of them, if several) is preferred, since the data do not
    support the extra freedom. A simpler model that leaves structure against γ (a ring whose mean
    standardised residual times √n exceeds 4, :func:`adequacy`'s second check) is not "close"
    while a close model without such structure exists: the elpd difference of a model that misses
    one ring (an ambient offset at γ = 90°, say) sits in that ring's few points, so its standard
    error is large and "within 2 SE" would otherwise prefer the model the residuals refute.
    """
    loo = {m: r.waic["loo"] for m, r in results.items()}
    best = max(results, key=lambda m: loo[m]["elpd_loo"])
    table = {}
    for m, r in results.items():
        d = r.waic["pointwise"] - results[best].waic["pointwise"]
        dl = loo[m]["pointwise"] - loo[best]["pointwise"]
        table[m] = {
            "elpd_loo": loo[m]["elpd_loo"],
            "p_loo": loo[m]["p_loo"],
            "loo_se": loo[m]["se"],
            "loo_delta": float(dl.sum()),
            "loo_delta_se": float(math.sqrt(dl.size * dl.var())),
            "pareto_k_bad": loo[m]["n_bad_k"],
            "elpd_waic": r.waic["elpd_waic"],
            "p_waic": r.waic["p_waic"],
            "se": r.waic["se"],
            "delta": float(d.sum()),
            "delta_se": float(math.sqrt(d.size * d.var())),
            "n_params": len(r.names),
            "converged": r.converged,
            "ring_z_max": _worst_ring_z(r),
        }
    close = [m for m, t in table.items() if -t["loo_delta"] <= 2 * max(t["loo_delta_se"], 1.0)]
    plain = [m for m in close if table[m]["ring_z_max"] <= RING_Z_LIMIT]
    close = plain or close
    fewest = min(table[m]["n_params"] for m in close)
    preferred = max((m for m in close if table[m]["n_params"] == fewest), key=lambda m: table[m]["elpd_loo"])
    return preferred, table


def _named_tau(r: FitResult) -> dict[str, float]:
    """τ of each sampled parameter, and (as before the gain and noise were reparametrised, so that
    ``tau`` keeps its keys) of the gain g, ln f and ln σ₀ themselves."""
    c = r.chain
    out = dict(zip(r.names, (float(t) for t in c.tau), strict=True))
    if r.data is None or not {"log_gain", "log_noise"} & set(r.names):
        return out
    post = Posterior(r.spec, r.data)
    x = c.full.reshape(-1, c.full.shape[2])
    cols = {}
    if "log_gain" in post.ix:
        cols["gain"] = np.exp(x[:, post.ix["log_gain"]])
    if "log_noise" in post.ix:
        cols["log_f"], cols["log_sigma0"] = post.noise_terms(x)
    tau = integrated_time(np.stack(list(cols.values()), axis=-1).reshape(*c.full.shape[:2], len(cols)))
    return out | {k: float(t) for k, t in zip(cols, tau, strict=True)}


def result_dict(r: FitResult) -> dict:
    """The JSON-ready summary of one fit."""
    c = r.chain
    return {
        "model": r.spec.model,
        "nuisance": {k: getattr(r.spec, k) for k in ("tilt", "offset", "gain", "noise")},
        "params": r.params,
        "converged": c.converged,
        "tau": _named_tau(r),
        "n_steps": c.n_steps,
        "n_over_tau": float(c.n_steps / np.nanmax(c.tau)) if np.any(np.isfinite(c.tau)) else None,
        "acceptance": c.acceptance,
        "n_samples": int(c.samples.shape[0]),
        "burn_in": c.burn,
        "thin": c.thin,
        "wall_s": c.wall_s,
        "waic": {k: v for k, v in r.waic.items() if k not in ("pointwise", "loo")},
        "loo": {k: v for k, v in r.waic["loo"].items() if k not in ("pointwise", "pareto_k")}
        | {"pareto_k_max": float(np.max(r.waic["loo"]["pareto_k"]))},
        "residuals": {
            "n_points": int(r.waic["pointwise"].size),
            "n_beyond_3sigma": len(r.residuals),
            "flagged": r.residuals[:50],
        },
    }


#: nuisance variants weighed by the model search: none, a stray-light offset, a tilt, both
VARIANTS = {
    "": {},
    "+offset": {"offset": True},
    "+tilt": {"tilt": True},
    "+tilt+offset": {"tilt": True, "offset": True},
}


def candidate_specs(
    search: bool = True, tilt: bool = False, offset: bool = False, gain: bool = False, noise: bool = True
) -> dict[str, ModelSpec]:
    """The models to fit. ``search``: every family with every nuisance variant (the isotropic
    source has no axis to tilt); otherwise the three families with the given nuisance flags."""
    if not search:
        return {m: ModelSpec(m, tilt=tilt and MODELS[m].axial, offset=offset, gain=gain, noise=noise) for m in MODELS}
    out = {}
    for m in MODELS:
        for suffix, flags in VARIANTS.items():
            if not MODELS[m].axial and flags.get("tilt"):
                continue
            out[m + suffix] = ModelSpec(m, gain=gain, noise=noise, **flags)
    return out


#: a model whose best log-likelihood is this far below the best model's cannot be preferred
SCREEN_MARGIN = 50.0

#: a variant whose best log-likelihood exceeds that of a kept model nested in it by less than this
#: per extra parameter is not sampled (:func:`screen`): Akaike's break-even, where PSIS-LOO (whose
#: penalty is about one per effective parameter) expects it to trail the nested model
NESTED_GAIN = 1.0
#: families nested in another: (the larger, the nested) — the Lambertian is the spot at s = 1
NESTED_FAMILIES = {("spot", "lambert")}


def nests(big: ModelSpec, small: ModelSpec) -> bool:
    """Whether ``small`` is ``big`` with parameters held fixed: the same family (or one nested in it,
    :data:`NESTED_FAMILIES`) and a subset of its nuisance parameters."""
    family = big.model == small.model or (big.model, small.model) in NESTED_FAMILIES
    flags = all(getattr(small, f) <= getattr(big, f) for f in ("tilt", "offset", "gain", "noise"))
    return family and flags and small.scale_prior == big.scale_prior and small != big


#: a nuisance parameter whose Laplace standard deviation is above this share of its prior's is not
#: determined by the data (:func:`screen`): the readings narrow it less than tenfold
UNDETERMINED_SHARE = 0.1


def _undetermined(post: Posterior, mode: np.ndarray) -> str | None:
    """The nuisance parameter (offset or tilt) the data do not determine, or None.

    Judged by the Laplace approximation at the mode (:func:`laplace_covariance`), two ways:

    - its posterior standard deviation is above :data:`UNDETERMINED_SHARE` of its prior's (offset:
      uniform on [−0.05, 0.2]·max E, σ = 0.25·max E/√12; each tilt component on the 30° disk,
      σ = 15°): the readings cannot tell it from the others, as a tilt across the plane of a file
      that has one C plane changes no value to first order;
    - or its mode lies within two of those standard deviations of its prior's edge: the edge, not
      the data, holds it (an offset on a sphere at one distance, told from the flux only by the
      few per cent the geometry varies, runs to its bound along a bent ridge with the flux).
    """
    sd = np.sqrt(np.diag(laplace_covariance(post, mode)))
    if "offset" in post.ix:
        i = post.ix["offset"]
        lo, hi = post.offset_range
        vague = not sd[i] <= UNDETERMINED_SHARE * 0.25 * post.data.e_max / math.sqrt(12)
        if vague or min(mode[i] - lo, hi - mode[i]) < 2 * sd[i]:
            return "offset"
    if "tilt_x" in post.ix:
        i, j = post.ix["tilt_x"], post.ix["tilt_y"]
        s_t = max(sd[i], sd[j])
        if not s_t <= UNDETERMINED_SHARE * TILT_MAX / 2 or TILT_MAX - math.hypot(mode[i], mode[j]) < 2 * s_t:
            return "tilt"
    return None


def screen(data: FitData, specs: dict[str, ModelSpec], margin: float = SCREEN_MARGIN, keep: str | None = None):
    """(kept specs, screened-out {name: reason}, the posterior mode of each kept model).

    Not sampled: models whose maximum log-likelihood (at the posterior mode) lies more than
    ``margin`` below the best: their elpd is below their maximum log-likelihood, so they trail the
    best by far more than any comparison's standard error. Nor a variant whose offset or tilt the
    data do not determine (:func:`_undetermined`; ``undetermined`` names it): its chain would only
    wander along the ridge between that parameter and the others, and the model without it says
    the same. Nor a variant that gains less than :data:`NESTED_GAIN` of maximum log-likelihood per
    extra parameter over a kept model nested in it (``nested_in`` names that model, ``gain`` the
    gain): its elpd is expected below the nested model's, and of two close models the comparison
    prefers the one with fewer parameters, so it could not be preferred. ``keep``: a model the user
    asked for by name, never screened as undetermined or nested. The modes found here start the
    kept models' samplers.
    """
    best_ll, modes, vague = {}, {}, {}
    for name, spec in specs.items():
        post = Posterior(_with_scale(spec, data), data)
        try:
            modes[name] = find_mode(post)
            best_ll[name] = float(post.loglike(modes[name][None, :])[0])
        except DataError:
            best_ll[name] = -math.inf
            continue
        if name != keep and (spec.offset or spec.tilt):
            vague[name] = _undetermined(post, modes[name])
    top = max(best_ll.values())
    kept = {n: s for n, s in specs.items() if best_ll[n] >= top - margin and not vague.get(n)}
    n_params = {n: len(_with_scale(s, data).names()) for n, s in kept.items()}
    nested = {}
    for n, big in kept.items():
        if n == keep:
            continue
        for m, small in kept.items():
            gain = best_ll[n] - best_ll[m]
            if nests(big, small) and gain < NESTED_GAIN * (n_params[n] - n_params[m]):
                nested[n] = {"nested_in": m, "gain": gain}
                break
    kept = {n: s for n, s in kept.items() if n not in nested}
    out = {}
    for n in specs:
        if n not in kept:
            out[n] = {"loglike_at_mode": best_ll[n], "below_best": top - best_ll[n]}
            if vague.get(n) and best_ll[n] >= top - margin:
                out[n]["undetermined"] = vague[n]
            out[n] |= nested.get(n, {})
    return kept, out, {n: modes.get(n) for n in kept}


def fit_preferred(
    data: FitData, seed: int = 0, max_steps: int = 20_000, search: bool = True
) -> tuple[str, dict[str, FitResult], dict]:
    """Fit the candidate models (:func:`candidate_specs`, screened by :func:`screen`) and compare
    them: (preferred, results, table); screened-out models appear in the table with ``screened``."""
    kept, dropped, modes = screen(data, candidate_specs(search))
    results = {
        name: fit(data, spec, seed=seed, max_steps=max_steps, mode=modes.get(name)) for name, spec in kept.items()
    }
    preferred, table = compare(results)
    table.update({n: {"screened": True, **v} for n, v in dropped.items()})
    return preferred, results, table


# ---------------------------------------------------------------------------------------- adequacy

RING_Z_LIMIT = 4.0  # |mean standardised residual| · √n of a γ ring beyond this is structure
BEAM_TOLERANCE_DEG = 0.3  # the least beam-angle disagreement that counts (the grid's own resolution)
#: the chance of |z| > 3 under the noise model (a standard normal), and the tail probability beyond
#: which a count of such residuals is more than the noise allows (binomial, n residuals)
OUTLIER_P, OUTLIER_TAIL = 2 * 0.0013498980316301, 1e-3


def outliers_allowed(n: int) -> int:
    """The most residuals beyond 3σ that noise alone gives n of them, but for a chance of
    :data:`OUTLIER_TAIL`: the 1 − tail quantile of Binomial(n, P(|z| > 3))."""

    return binom_ppf(1.0 - OUTLIER_TAIL, n, OUTLIER_P)


def adequacy(r: FitResult, quad: dict, dist=None) -> dict:
    """Does the fitted model describe the data? Five checks; any failure makes it inadequate.

    0. convergence: a chain that did not converge (the integrated autocorrelation time settled, and
       the chain at least 50 τ long, :func:`sample`) has not shown what the posterior is, so its fit
       is never adequate;
    4. outliers: the residuals beyond 3σ (at the posterior median) against what the noise allows,
       :func:`outliers_allowed` (of 37 residuals 2 are allowed, and 18 is structure);

    1. flux: the fitted flux in the measured (lower) hemisphere against the quadrature's, within
       twice their combined standard uncertainty;
    2. shape against γ: the posterior-predictive standardised residuals zᵢ = (Eᵢ − Ê_i)/σᵢ
       (Ê the posterior-mean model over up to 200 draws) averaged over each planned γ ring; a ring
       whose mean times √n exceeds 4 shows structure the model misses;
    3. beam: the IES beam angle of the fitted model on the data's own grid against the beam angle
       of the measured distribution, per plane pair, within max(0.3°, 3 × the posterior σ, Δγ/20,
       3 × the beam angle's own noise from the readings' noise).

    Returns {"adequate", "reasons" (list of str), "checks" (the numbers)}.
    """
    reasons, checks = [], {}
    tau = float(np.max(r.chain.tau)) if np.size(r.chain.tau) else float("nan")
    checks["convergence"] = {"converged": r.converged, "steps": int(r.chain.n_steps), "tau_max": tau}
    if not r.converged:
        reasons.append(
            f"the chain did not converge ({r.chain.n_steps} steps, the longest autocorrelation time "
            f"{tau:.0f} steps): its intervals and this verdict are not to be trusted"
        )
    n = int(np.size(r.data.lux)) if r.data is not None else 0
    allowed = outliers_allowed(n) if n else 0
    checks["outliers"] = {"beyond_3_sigma": len(r.residuals), "n": n, "allowed": allowed}
    if len(r.residuals) > allowed:
        reasons.append(
            f"{len(r.residuals)} of {n} residuals lie beyond 3σ, where the noise allows {allowed}: "
            "the model misses structure in the data"
        )
    fitted = r.params["flux_hemisphere_lm"]
    half = 0.5 * (fitted["hi68"] - fitted["lo68"])
    # judged on the same data: the quadrature integrates the readings as they are, so a fitted offset
    # (stray light the readings still hold) is counted as the quadrature counts it
    offset_lm = offset_flux(r)
    diff = fitted["median"] + offset_lm - quad["down_lm"]
    comb = math.hypot(half, quad.get("flux_u_lm") or 0.0)
    checks["flux"] = {
        "fitted_lm": fitted["median"],
        "offset_lm": offset_lm,
        "quadrature_lm": quad["down_lm"],
        "difference_lm": diff,
        "combined_u_lm": comb,
    }
    if abs(diff) > 2 * comb:
        with_offset = f" (with the fitted offset's {offset_lm:.1f} lm)" if offset_lm else ""
        reasons.append(
            f"fitted flux in the measured range {fitted['median']:.1f} lm{with_offset} against the quadrature's "
            f"{quad['down_lm']:.1f} lm: {diff:+.1f} lm, beyond 2 × {comb:.1f} lm"
        )
    post = Posterior(r.spec, r.data)
    rings = _ring_structure(post, r.chain.samples)
    checks["rings"] = rings
    worst = max(rings, key=lambda q: abs(q["z"]), default=None)
    if worst is not None and abs(worst["z"]) > RING_Z_LIMIT:
        reasons.append(
            f"residuals show structure against γ: the ring at γ ≈ {worst['gamma_deg']:.0f}° lies "
            f"{worst['z']:+.1f} σ (of its mean) from the model"
        )
    if dist is not None and MODELS[r.spec.model].axial and "beam_angle_deg" in r.params:
        checks["beam"] = _beam_check(post, r, dist)
        for plane, b in checks["beam"].items():
            if b["difference_deg"] is not None and abs(b["difference_deg"]) > b["tolerance_deg"]:
                reasons.append(
                    f"beam angle in {plane}: the model's {b['model_deg']:.2f}° against the measured "
                    f"{b['measured_deg']:.2f}° (tolerance {b['tolerance_deg']:.2f}°)"
                )
    return {"adequate": not reasons, "reasons": reasons, "checks": checks}


def offset_flux(r: FitResult) -> float:
    """What a fitted offset b (lx in every reading) adds to the quadrature of the readings in the
    lower hemisphere's measured part (lm): b · mean(d²/cos θᵢ) · Ω, Ω = 2π (cos γ_lo − cos min(γ_hi,
    90°)) the measured γ band's solid angle there; 0 without an offset."""
    b = r.params.get("offset_lx")
    if b is None or r.data is None or r.data.gamma_deg is None:
        return 0.0
    d = r.data
    lo, hi = float(np.min(d.gamma_deg)), min(float(np.max(d.gamma_deg)), 90.0)
    if hi <= lo:
        return 0.0
    omega = 2 * math.pi * (math.cos(math.radians(lo)) - math.cos(math.radians(hi)))
    facing = d.cos_i > 0
    per_lx = float(np.mean(d.d2[facing] / d.cos_i[facing]))
    return float(b["median"]) * per_lx * omega


def _worst_ring_z(r: FitResult) -> float:
    """The largest |mean standardised residual| · √n of any γ ring (0 without angles)."""
    rings = _ring_structure(Posterior(r.spec, r.data), r.chain.samples)
    return max((abs(q["z"]) for q in rings), default=0.0)


def _ring_structure(post: Posterior, samples: np.ndarray) -> list[dict]:
    d = post.data
    if d.gamma_deg is None:
        return []
    x = samples[:: max(1, len(samples) // 200)]
    model = post.model_lux(x)
    mean = model.mean(axis=0)
    med = np.median(samples, axis=0)[None, :]
    sig = post.sigma(med, mean[None, :])[0]
    z = (d.lux - mean) / sig
    g = np.asarray(d.ring_deg if d.ring_deg is not None else d.gamma_deg, dtype=float)
    keys = np.round(g, 1) if np.unique(np.round(g, 1)).size <= 60 else np.floor(g / 10.0) * 10.0 + 5.0
    out = []
    for k in np.unique(keys):
        sel = keys == k
        n = int(sel.sum())
        if n >= 3:
            out.append({"gamma_deg": float(k), "n": n, "z": float(np.mean(z[sel]) * math.sqrt(n))})
    return out


def _beam_check(post: Posterior, r: FitResult, dist) -> dict:

    c_full, _ = dist.expanded()
    cc, gg = np.meshgrid(c_full, dist.gamma_deg, indexing="ij")
    med = np.median(r.chain.samples, axis=0)[None, :]
    i = post.intensity_towards(med, direction(cc.ravel(), gg.ravel()))[0].reshape(cc.shape)
    model_dist = Distribution(c_full, dist.gamma_deg, i, Symmetry.NONE)
    got, want = beam_angles(model_dist, "IES").beam, beam_angles(dist, "IES").beam
    p = r.params["beam_angle_deg"]
    # the measured beam angle is read off a cubic through samples Δγ apart: it is resolved to about Δγ/20
    dg = float(np.min(np.diff(dist.gamma_deg))) if dist.gamma_deg.size > 1 else 0.0
    # … and moved by the readings' own noise f (their standard errors; a file's values are taken as
    # exact): each edge by (ε_ref − ε_edge)/k, k = |d ln I/dγ| at the half-maximum angle θ½ of the
    # model (s·tan θ½ per radian), so the full angle by √6 · f / k
    f = r.data.reading_rel_u if r.data is not None else 0.0
    s_med = r.params.get("s", {}).get("median", 1.0)
    half = math.radians(0.5 * p["median"])
    k = s_med * math.tan(half) * math.pi / 180.0 if 0 < half < math.pi / 2 else math.inf
    tol = max(BEAM_TOLERANCE_DEG, 3 * 0.5 * (p["hi68"] - p["lo68"]), dg / 20.0, 3 * math.sqrt(6) * f / k)
    return {
        plane: {
            "model_deg": got[plane],
            "measured_deg": want[plane],
            "difference_deg": None if got[plane] is None or want[plane] is None else got[plane] - want[plane],
            "tolerance_deg": tol,
        }
        for plane in got
    }
