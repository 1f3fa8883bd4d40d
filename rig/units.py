"""Photometric units and conversions (the seed lecture's table).

Every unit is a factor to the SI unit of its dimension:

========== ============ =====================================================
dimension  SI unit      others (factor to SI)
========== ============ =====================================================
luminance  nit = cd/m²  stilb = 1e4; apostilb = blondel = 1/π; skot = 1e-3/π;
                        lambert = 1e4/π (1/π cd/cm²); foot-lambert = 1/(π ft²);
                        glim = 1e-3 foot-lambert; cd/ft² = 1/ft²
illuminance lux = lm/m² phot = 1e4 (lm/cm²); footcandle = 1/ft² (lm/ft²)
intensity  candela      (cd = lm/sr)
flux       lumen        watt555 = 683 lm (radiant watt at 540 THz, 555 nm)
energy     talbot = lm·s lumen-hour = 3600
========== ============ =====================================================

with ft = 0.3048 m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from goniorig.errors import UsageError

#: Luminous efficacy of monochromatic radiation at 540 THz (≈555 nm), lm/W (SI definition of the candela).
LUMENS_PER_WATT_555NM = 683.0

FOOT_M = 0.3048


@dataclass(frozen=True)
class Unit:
    """A photometric unit: its canonical name, its dimension, and the factor to the SI unit."""

    name: str
    dimension: str
    to_si: float


_UNITS: tuple[tuple[Unit, tuple[str, ...]], ...] = (
    (Unit("nit", "luminance", 1.0), ("nits", "cd/m2", "cd/m^2", "cd/m²", "nt")),
    (Unit("stilb", "luminance", 1e4), ("sb", "cd/cm2", "cd/cm^2")),
    (Unit("apostilb", "luminance", 1.0 / math.pi), ("asb",)),
    (Unit("blondel", "luminance", 1.0 / math.pi), ()),
    (Unit("skot", "luminance", 1e-3 / math.pi), ()),
    (Unit("lambert", "luminance", 1e4 / math.pi), ("la",)),
    (Unit("footlambert", "luminance", 1.0 / (math.pi * FOOT_M**2)), ("foot-lambert", "fl", "ftl")),
    (Unit("glim", "luminance", 1e-3 / (math.pi * FOOT_M**2)), ()),
    (Unit("cd/ft2", "luminance", 1.0 / FOOT_M**2), ("cd/ft^2", "cd/ft²")),
    (Unit("lux", "illuminance", 1.0), ("lx", "lm/m2", "lm/m^2")),
    (Unit("phot", "illuminance", 1e4), ("ph", "lm/cm2")),
    (Unit("footcandle", "illuminance", 1.0 / FOOT_M**2), ("foot-candle", "fc", "lm/ft2", "lm/ft²")),
    (Unit("candela", "intensity", 1.0), ("cd", "lm/sr")),
    (Unit("lumen", "flux", 1.0), ("lm",)),
    (Unit("watt555", "flux", LUMENS_PER_WATT_555NM), ("w555", "watt@555nm", "w@555nm")),
    (Unit("talbot", "energy", 1.0), ("lm*s", "lm.s", "lumen-second")),
    (Unit("lumen-hour", "energy", 3600.0), ("lm*h", "lm.h")),
)

_BY_NAME: dict[str, Unit] = {}
for _unit, _aliases in _UNITS:
    for _key in (_unit.name, *_aliases):
        _BY_NAME[_key.lower()] = _unit


def units_of(dimension: str) -> list[str]:
    """Canonical names of the units of one dimension, in table order."""
    return [u.name for u, _ in _UNITS if u.dimension == dimension]


def lookup(name: str) -> Unit:
    """The unit called ``name`` (canonical name or alias, any case); UsageError names the known ones."""
    unit = _BY_NAME.get(name.strip().lower())
    if unit is None:
        known = ", ".join(u.name for u, _ in _UNITS)
        raise UsageError(f"unknown unit '{name}'; known units: {known}")
    return unit


def convert(value: float, src: str, dst: str) -> float:
    """Convert ``value`` from unit ``src`` to unit ``dst`` (same dimension), e.g. 1 footlambert → 3.426 nit."""
    a, b = lookup(src), lookup(dst)
    if a.dimension != b.dimension:
        raise UsageError(
            f"cannot convert {a.name} ({a.dimension}) to {b.name} ({b.dimension}); "
            f"{a.dimension} units: {', '.join(units_of(a.dimension))}"
        )
    out = value * a.to_si / b.to_si
    if not math.isfinite(out):
        raise UsageError(f"{value:g} {a.name} is {'too large' if out else 'too small'} to express in {b.name}")
    return out
