"""Colour over angle, from a run measured with a chroma meter (e.g. the CL-200A).

Each good point carries the meter's chromaticity of its readings (``PointRecord.extra``: CIE 1931
x, y; CIE 1976 u′, v′; T_cp and Δuv). From them:

- the **flux-weighted average chromaticity** (IES LM-79-08 §12, as used for ENERGY STAR): the
  tristimulus values of every direction (its x, y from the meter's u′, v′), Y = I·ω (intensity
  times the direction's solid angle),
  X = (x/y)·Y, Z = ((1 − x − y)/y)·Y, are summed; the average is the chromaticity of the sums,
  x̄ = ΣX / Σ(X + Y + Z), ȳ = ΣY / Σ(X + Y + Z), and u′ = 4x/(−2x + 12y + 3), v′ = 9y/(−2x + 12y + 3);
- the **angular colour uniformity**: the largest distance Δu′v′ = √((u′ − ū′)² + (v′ − v̄′)²) of any
  direction's chromaticity from that average, over the domain the programme uses:
  - a **directional** luminaire (ENERGY STAR Luminaires V2.0, as its FAQ states it): only within the
    beam angle, the directions whose intensity is at least 50 % of the centre-beam intensity, at
    the points of the 0° and 90° planes (C0–C180 and C90–C270). A luminaire counts as directional
    when at least 80 % of its flux lies within 60° of its axis (a 120° cone, π sr): ENERGY STAR's
    definition of a directional lamp, applied to luminaires (UNVERIFIED for Luminaires V2.0);
  - an **omnidirectional or non-directional** one keeps the older domain: every direction whose
    intensity is at least 10 % of the peak (the public compliance tools, after LM-79-08 §12), which is
    also given for every run (``uniformity_duv_10pct``).
  ENERGY STAR's limit is Δu′v′ ≤ 0.006 (Luminaires V2 and Lamps V2; the specification text was not
  available here, so the value is as commonly quoted: UNVERIFIED);
- T_cp and Δuv over γ (mean, least and greatest over the C planes of each γ ring).

The meter gives no chromaticity below its low-luminance limit; those directions carry little
flux, and ``flux_fraction`` says how much of the measured flux has a colour.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from goniorig.analysis.reduction import drift_model, intensities, solid_angles
from goniorig.config import run_config
from goniorig.records import PointRecord, RunRow

UNIFORMITY_LIMIT = 0.006  # Δu′v′, ENERGY STAR (UNVERIFIED text)
UNIFORMITY_MIN_REL = 0.10  # non-directional: directions with I ≥ 10 % of I_max
BEAM_REL = 0.5  # directional: within the beam, I ≥ 50 % of the centre-beam intensity …
BEAM_PLANES = (0.0, 90.0, 180.0, 270.0)  # … at the points of the 0° and 90° planes
#: directional: at least this share of the flux within DIRECTIONAL_HALF_ANGLE of the axis (UNVERIFIED)
DIRECTIONAL_SHARE, DIRECTIONAL_HALF_ANGLE = 0.8, 60.0
DOMAINS = {
    "directional": "ENERGY STAR Luminaires V2.0, directional: within the beam (I >= 50 % of the centre-beam "
    "intensity), at the points of the 0 and 90 deg planes",
    "non-directional": "omnidirectional or non-directional: directions with I >= 10 % of I_max (LM-79-08 s. 12 tools)",
}


def xy_to_uv_prime(x, y):
    """CIE 1976 (u′, v′) of CIE 1931 (x, y)."""
    d = -2 * np.asarray(x) + 12 * np.asarray(y) + 3
    return 4 * np.asarray(x) / d, 9 * np.asarray(y) / d


def uv_prime_to_xy(u, v):
    """CIE 1931 (x, y) of CIE 1976 (u′, v′): x = 9u′/(6u′ − 16v′ + 12), y = 4v′/(6u′ − 16v′ + 12)."""
    d = 6 * np.asarray(u) - 16 * np.asarray(v) + 12
    return 9 * np.asarray(u) / d, 4 * np.asarray(v) / d


def cct_duv(u_prime: float, v_prime: float) -> tuple[float, float]:
    """(T_cp in K, Δuv) of a CIE 1976 chromaticity (Ohno 2013, colour-science; CIE 1960 v = 2v′/3)."""
    import colour  # deferred: would load colour

    t, d = colour.uv_to_CCT(np.array([u_prime, v_prime / 1.5]), method="Ohno 2013")
    return float(t), float(d)


@dataclass
class RunColour:
    """Colour over angle of one run (see the module's text for the definitions)."""

    points: list[dict]  # per good point with colour: index, c_deg, gamma_deg, u_prime, v_prime, cct_k, duv, …
    average: dict  # flux-weighted x, y, u_prime, v_prime, cct_k, duv
    uniformity: float  # the largest Δu′v′ from the average over the programme's domain (``category``)
    worst: dict  # that direction: index, c_deg, gamma_deg, delta_uv
    flux_fraction: float  # of the measured flux, the part in directions with a colour
    by_gamma: list[dict]  # gamma_deg, cct_k_mean, cct_k_min, cct_k_max, duv_mean, n
    limit: float = UNIFORMITY_LIMIT
    warnings: list[dict] = field(default_factory=list)
    category: str = "non-directional"  # which domain applies: "directional" or "non-directional"
    uniformity_10pct: float = float("nan")  # the largest Δu′v′ over the directions ≥ 10 % of I_max
    directional_share: float = float("nan")  # the flux share within DIRECTIONAL_HALF_ANGLE of the axis

    def as_dict(self) -> dict:
        return {
            "average": self.average,
            "uniformity_duv": self.uniformity,
            "uniformity_limit": self.limit,
            "uniformity_passes": self.uniformity <= self.limit,
            "uniformity_domain": DOMAINS[self.category],
            "uniformity_category": self.category,
            "uniformity_duv_10pct": self.uniformity_10pct,
            "flux_share_within_60_deg": self.directional_share,
            "worst_direction": self.worst,
            "flux_fraction_with_colour": self.flux_fraction,
            "by_gamma": self.by_gamma,
            "points": self.points,
            "warnings": self.warnings,
        }


def run_colour(run: RunRow, points: list[PointRecord]) -> RunColour | None:
    """Colour over angle of a run; None when no point carries a chromaticity."""
    from goniorig.analysis.checks import warning  # deferred: would load colour, scipy

    if not any(p.extra and "u_prime" in p.extra for p in points):
        return None
    cfg = run_config(run)
    dirs, i_cd, _, good, *_ = intensities(run, points, drift_model(run, points))
    lo, hi = cfg.scan.gamma_span()
    coverage = "hemisphere" if hi <= 90.0 else ("upper" if lo >= 90.0 else "sphere")
    omega = solid_angles(dirs, coverage)
    flux_w = i_cd * omega
    has = np.array([bool(p.extra and {"x", "y", "u_prime", "v_prime"} <= set(p.extra)) for p in good])
    if not has.any():
        return None
    # the tristimulus weights from the meter's u′v′ (the criterion's own coordinates; the meter shows
    # x, y and u′, v′ each to 4 digits, and directions near the axis share one rounding)
    u = np.array([p.extra["u_prime"] if h else np.nan for p, h in zip(good, has, strict=True)])
    v = np.array([p.extra["v_prime"] if h else np.nan for p, h in zip(good, has, strict=True)])
    x, y = uv_prime_to_xy(u, v)
    big_y = flux_w[has]
    big_x = x[has] / y[has] * big_y
    big_z = (1 - x[has] - y[has]) / y[has] * big_y
    total = big_x.sum() + big_y.sum() + big_z.sum()
    xa, ya = big_x.sum() / total, big_y.sum() / total
    ua, va = (float(v) for v in xy_to_uv_prime(xa, ya))
    ta, da = cct_duv(ua, va)
    rows, deltas, wide = [], [], []
    peak = float(i_cd.max()) if i_cd.size else 0.0
    planned_g = np.array([p.target_gamma for p in good])
    share = float(flux_w[planned_g <= DIRECTIONAL_HALF_ANGLE].sum() / flux_w.sum()) if flux_w.sum() > 0 else 0.0
    category = "directional" if share >= DIRECTIONAL_SHARE else "non-directional"
    on_axis = i_cd[planned_g == 0.0]
    centre = float(on_axis.mean()) if on_axis.size else peak  # the centre-beam intensity
    for k, p in enumerate(good):
        if not has[k]:
            continue
        e = p.extra
        delta = math.hypot(e["u_prime"] - ua, e["v_prime"] - va)
        rows.append(
            {
                "index": p.index,
                "c_deg": p.c if p.c is not None else p.target_c,
                "gamma_deg": p.gamma if p.gamma is not None else p.target_gamma,
                "target_gamma_deg": p.target_gamma,
                "intensity_cd": float(i_cd[k]),
                "solid_angle_sr": float(omega[k]),  # the direction's weight (its Voronoi cell)
                "x": e["x"],
                "y": e["y"],
                "u_prime": e["u_prime"],
                "v_prime": e["v_prime"],
                "cct_k": e.get("cct_k"),
                "duv": e.get("duv"),
                "delta_uv": delta,
            }
        )
        if i_cd[k] >= UNIFORMITY_MIN_REL * peak:
            wide.append((delta, rows[-1]))
        on_plane = any(abs((p.target_c - c + 180.0) % 360.0 - 180.0) < 1e-6 for c in BEAM_PLANES) or p.target_gamma == 0
        if i_cd[k] >= BEAM_REL * centre and on_plane:
            deltas.append((delta, rows[-1]))
    if category == "non-directional":
        deltas = wide
    worst_delta, worst = max(deltas, key=lambda d: d[0]) if deltas else (float("nan"), {})
    fraction = float(flux_w[has].sum() / flux_w.sum()) if flux_w.sum() > 0 else 0.0
    warnings = []
    if fraction < 0.99:
        warnings.append(
            warning(
                "colour_incomplete",
                f"only {100 * fraction:.1f} % of the measured flux has a chromaticity (the meter's low-luminance "
                "limit, or flagged readings); the average colour is that of the rest",
            )
        )
    return RunColour(
        points=rows,
        average={"x": float(xa), "y": float(ya), "u_prime": ua, "v_prime": va, "cct_k": ta, "duv": da},
        uniformity=float(worst_delta),
        worst={k: worst[k] for k in ("index", "c_deg", "gamma_deg", "delta_uv")} if worst else {},
        flux_fraction=fraction,
        by_gamma=_by_gamma(rows),
        warnings=warnings,
        category=category,
        uniformity_10pct=float(max(d for d, _ in wide)) if wide else float("nan"),
        directional_share=share,
    )


def _by_gamma(rows: list[dict]) -> list[dict]:
    """T_cp and Δuv per planned γ ring: mean, least and greatest over the ring's C planes."""
    out = []
    for g in sorted({r["target_gamma_deg"] for r in rows}):
        ring = [r for r in rows if r["target_gamma_deg"] == g and r["cct_k"] is not None]
        if not ring:
            continue
        cct = [r["cct_k"] for r in ring]
        out.append(
            {
                "gamma_deg": g,
                "cct_k_mean": float(np.mean(cct)),
                "cct_k_min": float(min(cct)),
                "cct_k_max": float(max(cct)),
                "duv_mean": float(np.mean([r["duv"] for r in ring])),
                "n": len(ring),
            }
        )
    return out
