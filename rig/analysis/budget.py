"""The flux's uncertainty budget as a calibration certificate states it (JCGM 100:2008, the GUM).

Each component is an input quantity's standard uncertainty u(xᵢ) in its own unit, its sensitivity
coefficient cᵢ = ∂Φ/∂xᵢ (lm per unit), the contribution uᵢ(Φ) = |cᵢ| u(xᵢ), its evaluation type
(A: from the run's own scatter; B: from other knowledge, a certificate or a bound), the
distribution assumed and its degrees of freedom νᵢ (∞ for a Type B component taken as exact,
GUM G.4.2). The components are uncorrelated, so

- the combined standard uncertainty is u_c = √Σ uᵢ(Φ)² (GUM 5.1.2);
- the effective degrees of freedom ν_eff = u_c⁴ / Σ (uᵢ⁴ / νᵢ) (Welch–Satterthwaite, GUM G.4.1),
  truncated to an integer;
- the coverage factor k = t₉₅.₄₅(ν_eff), Student's t for a coverage probability of 95.45 %
  (GUM G.3.4; k = 2.00 as ν_eff → ∞), and the expanded uncertainty U = k · u_c (GUM 6.2).

The components a goniophotometer's flux budget holds follow CIE 198:2011 and EN 13032-1 practice
(:func:`rig.analysis.run_flux` fills them): the photometer's calibration, spectral mismatch,
linearity and range changes, the photometric distance, angular positioning, stray light, the
readings' noise, drift and stabilisation, discretisation (and, on the fly, the blur correction),
and the meter's temperature where the lab entered it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

#: the coverage probability the coverage factor is for (GUM G.3.4: k = 2 for a normal distribution)
COVERAGE_PROBABILITY = 0.9545


@dataclass(frozen=True)
class Component:
    """One input quantity of the budget (see the module)."""

    name: str
    quantity: str  # what it is the uncertainty of, in words
    u: float  # the standard uncertainty of the input quantity, in ``unit``
    unit: str
    sensitivity: float  # ∂Φ/∂x (lm per unit)
    type: str  # "A" or "B"
    distribution: str  # "normal", "rectangular", …
    dof: float = math.inf
    #: whether it belongs to the measurement's repeatability (``flux_u_lm``, k = 1)
    repeatability: bool = False

    @property
    def u_lm(self) -> float:
        """The contribution to the flux's standard uncertainty, |c| · u (lm)."""
        return abs(self.sensitivity * self.u)

    def as_dict(self) -> dict:
        d = asdict(self)
        d["u_lm"] = self.u_lm
        d["dof"] = None if math.isinf(self.dof) else self.dof
        return d


@dataclass(frozen=True)
class Budget:
    components: tuple[Component, ...]

    @property
    def u_c(self) -> float:
        """The combined standard uncertainty (lm)."""
        return math.sqrt(sum(c.u_lm**2 for c in self.components))

    @property
    def repeatability_lm(self) -> float:
        """The measurement's own part, k = 1: noise, discretisation, drift, stabilisation, blur (lm)."""
        return math.sqrt(sum(c.u_lm**2 for c in self.components if c.repeatability))

    @property
    def dof_eff(self) -> float:
        """ν_eff by Welch–Satterthwaite, truncated to an integer (∞ when every component's ν is)."""
        u4 = self.u_c**4
        den = sum(c.u_lm**4 / c.dof for c in self.components if not math.isinf(c.dof) and c.u_lm > 0)
        if den <= 0 or u4 <= 0:
            return math.inf
        return float(max(1, math.floor(u4 / den)))

    @property
    def coverage_factor(self) -> float:
        return coverage_factor(self.dof_eff)

    @property
    def expanded_lm(self) -> float:
        """U = k · u_c (lm)."""
        return self.coverage_factor * self.u_c

    def lm(self) -> dict[str, float]:
        """{name: uᵢ(Φ)} (lm), in the budget's order."""
        return {c.name: c.u_lm for c in self.components}


def coverage_factor(dof: float) -> float:
    """k = t_p(ν) for p = 95.45 % (GUM G.3.4); 2 for ν = ∞."""
    if math.isinf(dof):
        return 2.0
    from goniorig.analysis.quantiles import t_ppf  # deferred: would load scipy

    return t_ppf(0.5 + COVERAGE_PROBABILITY / 2, dof)


def rectangular(half_width: float) -> float:
    """The standard uncertainty of a rectangular distribution of half-width a: a / √3 (GUM 4.3.7)."""
    return half_width / math.sqrt(3.0)
