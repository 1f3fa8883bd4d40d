"""Luminaire models the fit knows: one object per model, registered by name in :data:`MODELS`.

A model gives, for each row of its parameters, the total flux Φ (lm), its beam exponent s (when it
has an optical axis) and the axial intensity I₀ (cd), and the relative intensity I/I₀ as a function
of cos γ in its own frame (γ from its axis). The fit adds the nuisance parameters (tilt for a model
with an axis, stray-light offset, meter gain, noise); adding a model is adding one entry here.

=========== ============= ============================== ====================== ===========
model       parameters    I(γ)                           Φ                      axis
=========== ============= ============================== ====================== ===========
spot        log I₀, log s I₀ cosˢ γ (γ < 90°)             2π I₀ / (s + 1)        yes
lambert     log Φ         (Φ/π) cos γ (γ < 90°)          Φ                      yes (s = 1)
iso         log Φ         Φ / 4π                         Φ                      no
=========== ============= ============================== ====================== ===========
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

LOG_S = (math.log(0.1), math.log(2000.0))


@dataclass(frozen=True)
class LuminaireModel:
    """One model of a luminous intensity distribution.

    ``totals(cols)`` maps {parameter: column} to (Φ, s, I₀) arrays; ``relative(cos_g, s)`` gives I/I₀
    for cos γ (rows × directions; s a column); ``initial(cos_g, i_obs)`` a starting value of each
    parameter from the measured intensities; ``bounds`` the uniform priors of the parameters that
    have their own (the flux's prior is the fit's, common to every model); ``down_fraction`` the
    share of Φ below the horizontal when the axis points at nadir; ``cos_power`` whether the shape is
    cosˢ γ, so that s, and the beam and field angles 2·acos(0.5^(1/s)) and 2·acos(0.1^(1/s)), are derived.
    """

    name: str
    params: tuple[str, ...]
    totals: Callable
    relative: Callable
    initial: Callable
    axial: bool = True
    cos_power: bool = True
    bounds: dict[str, tuple[float, float]] = field(default_factory=dict)
    down_fraction: float = 1.0
    prior_text: dict[str, str] = field(default_factory=dict)


def _cos_power(cg: np.ndarray, s: np.ndarray) -> np.ndarray:
    """cosˢ γ where cos γ > 0, else 0, for s > 0 (a column): exp(s · ln cos γ), ln 0 = −∞ giving 0."""
    with np.errstate(divide="ignore"):
        return np.exp(s[:, None] * np.log(np.maximum(cg, 0.0)))


def _spot_initial(cos_g: np.ndarray, i_obs: np.ndarray) -> dict[str, float]:
    """I₀ from the brightest reading; s from the widest direction above half maximum: cosˢ γ½ = ½."""
    i_max = float(np.max(i_obs))
    half = cos_g[i_obs >= 0.5 * i_max]
    cmin = float(np.clip(np.min(half) if half.size else 0.5, 0.05, 0.9999))
    s0 = float(np.clip(math.log(0.5) / math.log(cmin), 0.2, 1500))
    return {"log_i0": math.log(i_max), "log_s": math.log(s0)}


def _spot_totals(cols):
    i0, s = np.exp(cols["log_i0"]), np.exp(cols["log_s"])
    return 2 * np.pi * i0 / (s + 1), s, i0


def _lambert_totals(cols):
    phi = np.exp(cols["log_phi"])
    return phi, np.ones_like(phi), phi / np.pi


def _iso_totals(cols):
    phi = np.exp(cols["log_phi"])
    return phi, np.zeros_like(phi), phi / (4 * np.pi)


MODELS: dict[str, LuminaireModel] = {
    m.name: m
    for m in (
        LuminaireModel(
            "spot",
            ("log_i0", "log_s"),
            _spot_totals,
            _cos_power,
            _spot_initial,
            bounds={"log_s": LOG_S},
            prior_text={"s": "log-uniform on [0.1, 2000] (spot)"},
        ),
        LuminaireModel(
            "lambert",
            ("log_phi",),
            _lambert_totals,
            lambda cg, s: np.clip(cg, 0.0, None),
            lambda cos_g, i_obs: {"log_phi": math.log(max(float(np.max(i_obs)) * math.pi, 1e-2))},
        ),
        LuminaireModel(
            "iso",
            ("log_phi",),
            _iso_totals,
            lambda cg, s: np.ones_like(cg),
            lambda cos_g, i_obs: {"log_phi": math.log(max(float(np.median(i_obs[i_obs > 0])) * 4 * math.pi, 1e-2))},
            axial=False,
            cos_power=False,
            down_fraction=0.5,
        ),
    )
}


def register(model: LuminaireModel) -> LuminaireModel:
    """Add (or replace) a model; the fit's candidates and ``rig fit --model`` then include it."""
    MODELS[model.name] = model
    return model
