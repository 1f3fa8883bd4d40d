"""Coefficients of utilisation by the IES zonal cavity method, and the room's flux transfer behind them.

Source: the IES Recommended Procedure for Calculating Coefficients of Utilization, Wall and Ceiling
Cavity Exitance (IES LM-57), as printed in the IES Lighting Handbook (the zonal cavity method of
Jones and Neidhart). The room cavity between the luminaire plane and the work plane is a three-surface
enclosure: walls (reflectance ρ₁), effective ceiling cavity (ρ₂) and effective floor cavity (ρ₃),
with room cavity ratio RCR = 5·h·(L + W) / (L·W), so wall area / floor area = RCR / 2.5.

- Zonal multipliers: the share of a 10° zone's downward flux that lands directly on the work plane,
  K_n = exp(−A_n · RCR^B_n) for the zones 0–10° … 80–90° (:data:`ZONAL_A`, :data:`ZONAL_B`).
- Direct ratio D_G = Σ K_n Φ_n / Φ_down.
- Ceiling–floor form factor f₂₃ = 0.026 + 0.503 e^(−0.270 RCR) + 0.470 e^(−0.119 RCR)
  (a fit to the exact form factor of opposed squares; within 0.003 of it up to RCR 10).
- C₁ = (1 − ρ₁)(1 − f₂₃²)·RCR / [2.5 ρ₁ (1 − f₂₃²) + RCR·f₂₃ (1 − ρ₁)],
  C₂ = (1 − ρ₂)(1 + f₂₃) / (1 + ρ₂ f₂₃), C₃ = (1 − ρ₃)(1 + f₂₃) / (1 + ρ₃ f₂₃), C₀ = C₁ + C₂ + C₃.
- CU = 2.5 ρ₁ C₁ C₃ (1 − D_G) φ_d / [RCR (1 − ρ₁)(1 − ρ₃) C₀] + ρ₂ C₂ C₃ φ_u / [(1 − ρ₂)(1 − ρ₃) C₀]
  + [1 − ρ₃ C₃ (C₁ + C₂) / ((1 − ρ₃) C₀)] D_G φ_d / (1 − ρ₃); at RCR = 0, CU = (φ_d + ρ₂ φ_u)/(1 − ρ₂ ρ₃).
- Wall exitance coefficient (exitance of the walls per lumen per unit floor area)
  WEC = (2.5/RCR)·[ρ₁ (1 − D_G) φ_d/(1 − ρ₁)·(1 − 2.5 ρ₁ C₁ (C₂ + C₃)/(RCR (1 − ρ₁) C₀))
  + ρ₁ ρ₂ C₁ C₂ φ_u/((1 − ρ₁)(1 − ρ₂) C₀) + ρ₁ ρ₃ C₁ C₃ D_G φ_d/((1 − ρ₁)(1 − ρ₃) C₀)],
  and the walls' direct illuminance coefficient WDRC = 2.5 φ_d (1 − D_G) / RCR.

These closed forms are the exact solution of the three-surface radiosity balance with those form
factors (the tests solve that balance independently). φ_d and φ_u are the downward and upward flux
as fractions of the lamp lumens (relative photometry) or of the luminaire's flux (absolute
photometry, where the lamp lumens are the luminaire's), so a CU is per lamp lumen, as printed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Zonal multiplier constants A_n, B_n for the 10° zones 0–10° … 80–90° (IES LM-57).
ZONAL_A = (0.000, 0.041, 0.070, 0.100, 0.136, 0.190, 0.315, 0.640, 2.100)
ZONAL_B = (0.00, 0.98, 1.05, 1.12, 1.16, 1.25, 1.25, 1.25, 0.80)

#: The printed table's ceiling cavity reflectances (%) and, for each, its wall reflectances (%).
TABLE_RC = (80, 70, 50, 30, 10, 0)
TABLE_RW = (70, 50, 30, 10, 0)
_PRINTED = {80: (70, 50, 30, 10), 70: (70, 50, 30, 10), 50: (50, 30, 10), 30: (50, 30, 10), 10: (50, 30, 10), 0: (0,)}
TABLE_RCR = tuple(range(11))
#: effective floor cavity reflectance of the printed table
FLOOR_REFLECTANCE = 0.20


@dataclass(frozen=True)
class Cavity:
    """The zonal cavity solution of one room: fractions of the lamp lumens, and per-area coefficients.

    Attributes:
        cu: flux on the work plane (direct and interreflected) / lamp lumens.
        wec: wall exitance × floor area / lamp lumens.
        wdrc: direct wall illuminance × floor area / lamp lumens.
        direct_ratio: D_G, the share of the downward flux that reaches the work plane directly.
    """

    cu: float
    wec: float
    wdrc: float
    direct_ratio: float

    def wall_indirect(self, wall_reflectance: float) -> float:
        """The walls' interreflected illuminance × floor area / lamp lumens: E_W − E_W,direct with
        E_W = WEC / ρ₁ (0 for black walls, whose exitance says nothing of their illuminance)."""
        if wall_reflectance <= 0:
            return 0.0
        return self.wec / wall_reflectance - self.wdrc


def form_factor(rcr: float) -> float:
    """f₂₃, the ceiling-to-floor form factor of a room cavity of ratio ``rcr`` (IES approximation)."""
    return 0.026 + 0.503 * math.exp(-0.270 * rcr) + 0.470 * math.exp(-0.119 * rcr)


def direct_ratio(down_zones: list[float], rcr: float) -> float:
    """D_G from the nine downward 10° zone fluxes (any unit) for room cavity ratio ``rcr``."""
    total = sum(down_zones)
    if total <= 0:
        return 0.0
    return sum(math.exp(-a * rcr**b) * z for a, b, z in zip(ZONAL_A, ZONAL_B, down_zones, strict=True)) / total


def cavity(rcr: float, walls: float, ceiling: float, floor: float, phi_d: float, phi_u: float, dg: float) -> Cavity:
    """The zonal cavity solution (module docstring) for reflectances in [0, 1) and RCR ≥ 0."""
    p1, p2, p3 = walls, ceiling, floor
    if not all(0.0 <= p < 1.0 for p in (p1, p2, p3)):
        raise ValueError("reflectances must be in [0, 1)")
    if rcr < 1e-3:
        return Cavity(cu=(phi_d + p2 * phi_u) / (1.0 - p2 * p3), wec=0.0, wdrc=0.0, direct_ratio=1.0)
    f = form_factor(rcr)
    c1 = (1 - p1) * (1 - f * f) * rcr / (2.5 * p1 * (1 - f * f) + rcr * f * (1 - p1))
    c2 = (1 - p2) * (1 + f) / (1 + p2 * f)
    c3 = (1 - p3) * (1 + f) / (1 + p3 * f)
    c0 = c1 + c2 + c3
    cu = (
        2.5 * p1 * c1 * c3 * (1 - dg) * phi_d / (rcr * (1 - p1) * (1 - p3) * c0)
        + p2 * c2 * c3 * phi_u / ((1 - p2) * (1 - p3) * c0)
        + (1 - p3 * c3 * (c1 + c2) / ((1 - p3) * c0)) * dg * phi_d / (1 - p3)
    )
    wec = (2.5 / rcr) * (
        p1 * (1 - dg) * phi_d / (1 - p1) * (1 - 2.5 * p1 * c1 * (c2 + c3) / (rcr * (1 - p1) * c0))
        + p1 * p2 * c1 * c2 * phi_u / ((1 - p1) * (1 - p2) * c0)
        + p1 * p3 * c1 * c3 * dg * phi_d / ((1 - p1) * (1 - p3) * c0)
    )
    return Cavity(cu=cu, wec=wec, wdrc=2.5 * phi_d * (1 - dg) / rcr, direct_ratio=dg)


def ten_degree_fractions(zone_lm, reference_lm: float) -> tuple[list[float], float, float]:
    """(the nine downward 10° zone fluxes in lm, φ_d, φ_u) with φ as fractions of ``reference_lm``.

    ``zone_lm(lo, hi)``: the flux (lm) between the cones γ = lo and γ = hi (deg).
    """
    down = [zone_lm(a, a + 10.0) for a in range(0, 90, 10)]
    up = zone_lm(90.0, 180.0)
    return down, sum(down) / reference_lm, up / reference_lm


def cu_table(zone_lm, reference_lm: float) -> dict:
    """The printed CU table (``cu_table`` key): CU in % rounded to the integer, for ceiling cavity
    reflectances :data:`TABLE_RC` × wall reflectances :data:`TABLE_RW` × RCR 0…10, floor cavity 20 %:
    ``values[i][j][k]`` for rc[i], rw[j], rcr[k], None where the printed table has no such column.
    ``reference_lm``: the lamp lumens (relative photometry) or the luminaire's flux (absolute)."""
    down, phi_d, phi_u = ten_degree_fractions(zone_lm, reference_lm)
    values = []
    for rc in TABLE_RC:
        rows = []
        for rw in TABLE_RW:
            if rw not in _PRINTED[rc]:
                rows.append([None] * len(TABLE_RCR))
                continue
            rows.append(
                [
                    _round(
                        100.0 * cavity(k, rw / 100, rc / 100, FLOOR_REFLECTANCE, phi_d, phi_u, direct_ratio(down, k)).cu
                    )
                    for k in TABLE_RCR
                ]
            )
        values.append(rows)
    return {
        "rc": list(TABLE_RC),
        "rw": list(TABLE_RW),
        "rcr": list(TABLE_RCR),
        "floor_cavity": round(100 * FLOOR_REFLECTANCE),
        "values": values,
        "method": "IES zonal cavity method (IES LM-57), CU in % of lamp lumens",
    }


def _round(x: float) -> int:
    return int(math.floor(x + 0.5))
