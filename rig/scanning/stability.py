"""Is the luminaire stable? The warm-up criterion of the photometry standards, judged on averaged readings.

The standards measure a luminaire only once it has stabilised. IES LM-79 (-08 §5, -19) and
CIE S 025:2015 / EN 13032-4 (which LM-79-19 harmonises with) call an SSL product stable when its
light output, and its input power where that is measured, vary by less than 0.5 % over 30 minutes,
judged from at least three readings taken 15 minutes apart. (The standards' text is not public; this
is their criterion as public summaries of LM-79 give it, e.g. the LM-79 test-condition pages of
NVLAP-accredited labs, as gathered in the project's reference notes. The exact wording is
UNVERIFIED, so every number here is configurable.)

Judged properly:

- each gate reading is the mean of n meter readings, n chosen from the meter's own scatter so that
  the reading's standard error is at most ``se_fraction`` of the limit (0.1: 0.05 % for 0.5 %), and
  its standard error is kept with it;
- over the window [t − window, t] (at least three readings, spanning the window) two tests must hold,
  for light and, when measured, power:

  * the standard's own: spread = (max − min) / mean < limit;
  * the change test with the noise taken into account: a weighted least-squares line through the
    window's readings gives the change over the window Δ = slope · window / mean and its standard
    uncertainty u(Δ); the window passes only if |Δ| + 2 u(Δ) < limit, i.e. the change is below the
    limit with about 97.5 % confidence, not merely by luck of the noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GateReading:
    """One averaged reading of the gate: rig time t (s), mean and standard error of lux and power."""

    t: float
    lux: float
    lux_se: float
    n: int
    power_w: float | None = None
    power_se: float | None = None


@dataclass(frozen=True)
class Change:
    """How one quantity changed over the window (all in % of its mean)."""

    spread_pct: float
    change_pct: float
    change_u_pct: float

    def passes(self, limit_pct: float) -> bool:
        return self.spread_pct < limit_pct and abs(self.change_pct) + 2 * self.change_u_pct < limit_pct


@dataclass(frozen=True)
class Verdict:
    """The gate's judgement after a reading: stable or not, why, and the light's (and power's) change."""

    stable: bool
    reason: str
    light: Change | None = None
    power: Change | None = None
    window_readings: int = 0


def readings_needed(rel_scatter: float, limit_pct: float, se_fraction: float, lo: int, hi: int) -> int:
    """n such that the mean of n readings with relative scatter σ has σ/√n ≤ se_fraction · limit.

    n = ⌈(σ / (se_fraction · limit))²⌉, clamped to [lo, hi]; σ and the limit are fractions (not %).
    """
    target = se_fraction * limit_pct / 100.0
    if not rel_scatter > 0 or not math.isfinite(rel_scatter):
        return lo
    return int(min(hi, max(lo, math.ceil((rel_scatter / target) ** 2))))


def _change(t: np.ndarray, v: np.ndarray, se: np.ndarray, window_s: float) -> Change:
    mean = float(np.mean(v))
    spread = 100.0 * float(np.max(v) - np.min(v)) / mean
    # weighted least squares v = a + b (t − t̄); SE of b from the readings' own standard errors
    w = 1.0 / np.maximum(se, 1e-12 * abs(mean)) ** 2
    tbar = float(np.sum(w * t) / np.sum(w))
    stt = float(np.sum(w * (t - tbar) ** 2))
    b = float(np.sum(w * (t - tbar) * v) / stt)
    u_b = math.sqrt(1.0 / stt)
    # the line cannot know noise beyond the stated SEs: inflate by the scatter about it when larger
    if t.size > 2:
        a = float(np.sum(w * v) / np.sum(w))
        chi2 = float(np.sum(w * (v - a - b * (t - tbar)) ** 2)) / (t.size - 2)
        u_b *= math.sqrt(max(1.0, chi2))
    return Change(spread, 100.0 * b * window_s / mean, 100.0 * u_b * window_s / mean)


def judge(
    readings: list[GateReading], window_s: float, limit_pct: float, spacing_s: float, min_readings: int = 3
) -> Verdict:
    """Judge the readings so far (oldest first) by the criterion in the module docstring.

    The window is the last ``window_s``; when it holds fewer than ``min_readings`` (the readings
    came further apart than planned, e.g. because each average took longer than the spacing), the
    last ``min_readings`` readings are judged instead, their change still scaled to one window.
    """
    if not readings:
        return Verdict(False, "no reading yet")
    t_last = readings[-1].t
    span = [r for r in readings if r.t >= t_last - window_s - 0.01 * spacing_s]
    if len(span) < min_readings:
        span = readings[-min_readings:]
    if t_last - span[0].t < window_s - 0.01 * spacing_s or len(span) < min_readings:
        have = t_last - readings[0].t
        return Verdict(
            False,
            f"{have / 60:.0f} of {window_s / 60:.0f} min of readings so far",
            window_readings=len(span),
        )
    t = np.array([r.t for r in span])
    light = _change(t, np.array([r.lux for r in span]), np.array([r.lux_se for r in span]), window_s)
    power = None
    if all(r.power_w is not None for r in span):
        power = _change(t, np.array([r.power_w for r in span]), np.array([r.power_se or 0.0 for r in span]), window_s)
    ok_light = light.passes(limit_pct)
    ok_power = power is None or power.passes(limit_pct)
    parts = [f"light {light.change_pct:+.3f} % ± {light.change_u_pct:.3f} % (spread {light.spread_pct:.3f} %)"]
    if power is not None:
        parts.append(f"power {power.change_pct:+.3f} % ± {power.change_u_pct:.3f} % (spread {power.spread_pct:.3f} %)")
    text = f"over {window_s / 60:.0f} min: " + ", ".join(parts) + f"; limit {limit_pct:g} %"
    return Verdict(ok_light and ok_power, text, light, power, len(span))
