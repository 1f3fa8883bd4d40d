"""Distributions of exactly known flux on the grids files use, for the calibration of the stated flux
uncertainty (benchmarks/u_calibration.py prints it; tests/test_u_calibration.py holds it).

- cosⁿ spots, n = 1 … 500, axially symmetric [2π I0/(n + 1)];
- asymmetric spots I0 cosⁿγ (1 + a sin²γ f(C)) with f of zero mean (quadrant, bilateral and
  asymmetric files) [2π I0/(n + 1)];
- batwings I0 cosˢγ (1 + b sin²γ) [2π I0 (1/(s + 1) + b (1/(s + 1) − 1/(s + 3)))];
- tilted spots I0 cosⁿ δ, δ from an axis tilted toward a C plane, on the whole sphere [2π I0/(n + 1)];
- Type B floods I0 cos^p H cos^q (V − V0), H and V from −90° to 90°, written as IES LM-63 files of
  photometric type 2 and read back [I0 ∫cos^(p+1) H dH ∫cos^q(V − V0) dV, by quadrature of the
  one-dimensional factors].

Each on γ grids (H and V for Type B) of 1° to 22.5° and C planes 5° to 90° apart.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from analytic import SYMMETRIES
from scipy.integrate import quad

from goniorig.outputs.formats import read_distribution
from goniorig.photometry.distribution import Distribution, Symmetry

I0 = 1000.0
GAMMA_STEPS = (1.0, 2.5, 5.0, 10.0, 15.0, 22.5)
C_STEPS = (5.0, 15.0, 30.0, 45.0, 90.0)


def grid_class(step: float) -> str:
    if step <= 2.5:
        return "fine (≤ 2.5°)"
    if step <= 5.0:
        return "medium (5°)"
    if step <= 10.0:
        return "coarse (10°)"
    return "very coarse (15–22.5°)"


def _c_planes(symmetry: Symmetry, c_step: float) -> np.ndarray:
    hi = {Symmetry.QUADRANT: 90.0, Symmetry.BILATERAL: 180.0, Symmetry.NONE: 360.0 - 1e-9}[symmetry]
    return np.arange(0.0, hi + 1e-9, c_step)


def axial(fn, g_step: float) -> Distribution:
    g = np.arange(0.0, 180.0 + 1e-9, g_step)
    return Distribution(np.array([0.0]), g, fn(np.radians(g))[None, :], Symmetry.AXIAL)


def cos_spot(n: float):
    return lambda g: I0 * np.where(g < np.pi / 2, np.cos(np.minimum(g, np.pi / 2)), 0.0) ** n


def batwing(s: float, b: float):
    return lambda g: cos_spot(s)(g) * (1 + b * np.sin(g) ** 2)


def asymmetric(n: float, a: float, symmetry: Symmetry, g_step: float, c_step: float) -> Distribution:
    _, f = SYMMETRIES[symmetry]
    c = _c_planes(symmetry, c_step)
    g = np.arange(0.0, 180.0 + 1e-9, g_step)
    gr, cr = np.radians(g)[None, :], np.radians(c)[:, None]
    i = cos_spot(n)(gr) * (1 + a * np.sin(gr) ** 2 * f(cr))
    return Distribution(c, g, i, symmetry)


def tilted(n: float, tilt_deg: float, toward_c: float, g_step: float, c_step: float) -> Distribution:
    c = _c_planes(Symmetry.NONE, c_step)
    g = np.arange(0.0, 180.0 + 1e-9, g_step)
    cc, gg = np.meshgrid(np.radians(c), np.radians(g), indexing="ij")
    d = np.stack([np.sin(gg) * np.cos(cc), np.sin(gg) * np.sin(cc), -np.cos(gg)], axis=-1)
    t, a = math.radians(tilt_deg), math.radians(toward_c)
    axis = np.array([math.sin(t) * math.cos(a), math.sin(t) * math.sin(a), -math.cos(t)])
    return Distribution(c, g, I0 * np.clip(d @ axis, 0.0, None) ** n, Symmetry.NONE)


def flood_exact(p: float, q: float, v0: float) -> float:
    fh = quad(lambda h: math.cos(h) ** (p + 1), -math.pi / 2, math.pi / 2, epsabs=0, epsrel=1e-12)[0]
    lo, hi = -math.pi / 2, math.pi / 2
    fv = quad(
        lambda v: max(math.cos(v - math.radians(v0)), 0.0) ** q,
        lo,
        hi,
        points=[math.radians(v0)],
        epsabs=0,
        epsrel=1e-12,
        limit=200,
    )[0]
    return I0 * fh * fv


def flood_file(path: Path, p: float, q: float, v0: float, step: float) -> Path:
    """An IES LM-63-2002 file of photometric type 2 (Type B): H and V from −90° to 90°."""
    ang = np.arange(-90.0, 90.0 + 1e-9, step)
    hh, vv = np.meshgrid(np.radians(ang), np.radians(ang), indexing="ij")
    cd = I0 * np.cos(hh) ** p * np.clip(np.cos(vv - math.radians(v0)), 0.0, None) ** q
    lines = ["IESNA:LM-63-2002", "[TEST] u calibration", "[MANUFAC] goniorig", "TILT=NONE"]
    lines += [f"1 -1 1 {ang.size} {ang.size} 2 2 0 0 0", "1 1 0"]
    lines += [" ".join(f"{a:g}" for a in ang)] * 2
    lines += [" ".join(f"{x:.6g}" for x in row) for row in cd]
    path.write_text("\n".join(lines) + "\n")
    return path


def cases(tmp: Path):  # noqa: C901 (the benchmark's list of distributions, one family after another)
    """(family, name, grid step, a zero-argument maker of the distribution, exact flux (lm), peak (cd));
    Type B files are written into ``tmp`` when made."""
    for n in (1, 2, 5, 10, 20, 50, 100, 200, 500):
        for st in GAMMA_STEPS:
            yield "spot", f"cos^{n}", st, (lambda n=n, st=st: axial(cos_spot(n), st)), 2 * math.pi * I0 / (n + 1), I0
    for s, b in ((1, 3), (2, 4), (4, 10), (8, 20)):
        exact = 2 * math.pi * I0 * (1 / (s + 1) + b * (1 / (s + 1) - 1 / (s + 3)))
        peak = float(np.max(batwing(s, b)(np.radians(np.arange(0.0, 90.0, 0.01)))))
        for st in GAMMA_STEPS:
            yield "batwing", f"cos^{s}(1+{b}sin²)", st, (lambda s=s, b=b, st=st: axial(batwing(s, b), st)), exact, peak
    for n, sym in ((2, Symmetry.QUADRANT), (8, Symmetry.BILATERAL), (30, Symmetry.NONE), (4, Symmetry.NONE)):
        peak = float(np.max(asymmetric(n, 0.5, sym, 0.25, 1.0).cd))
        for st in GAMMA_STEPS:
            for cs in C_STEPS:
                if sym is Symmetry.QUADRANT and cs > 45:
                    continue
                yield (
                    "asymmetric",
                    f"cos^{n} a=0.5 {sym.value} C{cs:g}",
                    st,
                    (lambda n=n, sym=sym, st=st, cs=cs: asymmetric(n, 0.5, sym, st, cs)),
                    2 * math.pi * I0 / (n + 1),
                    peak,
                )
    for n, tilt, toward in ((5, 25.0, 0.0), (20, 10.0, 30.0), (80, 40.0, 60.0), (20, 60.0, 90.0)):
        for st in GAMMA_STEPS:
            for cs in C_STEPS:
                yield (
                    "tilted",
                    f"cos^{n} tilt {tilt:g}° to C{toward:g} C{cs:g}",
                    st,
                    (lambda n=n, tilt=tilt, toward=toward, st=st, cs=cs: tilted(n, tilt, toward, st, cs)),
                    2 * math.pi * I0 / (n + 1),
                    I0,
                )
    for p, q, v0 in ((2, 8, 0.0), (10, 40, 0.0), (30, 30, 20.0), (4, 100, 35.0), (1, 3, 10.0)):
        exact = flood_exact(p, q, v0)
        for st in (1.0, 2.5, 5.0, 10.0, 15.0, 22.5):
            path = tmp / f"flood_{p}_{q}_{v0:g}_{st:g}.ies"
            yield (
                "type B flood",
                f"cos^{p}H cos^{q}(V-{v0:g})",
                st,
                (lambda p=p, q=q, v0=v0, st=st, path=path: read_distribution(flood_file(path, p, q, v0, st))),
                exact,
                I0,
            )


def evaluate(tmp: Path, stated_flux, families=None, steps=None):
    """[(system, grid class, family, name, step, Φ, u, exact, |error|/u, beam seen)] of every case
    (of ``families`` and grid ``steps`` where given): a beam is seen when a sample reaches half its peak."""
    rows = []
    for family, name, step, make, exact, peak in cases(tmp):
        if (families is not None and family not in families) or (steps is not None and step not in steps):
            continue
        dist = make()
        phi, u, system = stated_flux(dist)
        z = abs(phi - exact) / u if u else math.inf
        sampled = float(np.max(dist.extra["native"]["cd"])) if "native" in dist.extra else float(np.max(dist.cd))
        rows.append((system, grid_class(step), family, name, step, phi, u, exact, z, sampled >= 0.5 * peak))
    return rows


CLASSES = ("fine (≤ 2.5°)", "medium (5°)", "coarse (10°)", "very coarse (15–22.5°)")


def class_figures(rows, system: str, cls: str) -> tuple[int, float, float, float, float] | None:
    """(n, k = 1 coverage, k = 2 coverage, RMS of error/u, largest error/u) of one class's seen beams."""
    z = np.array([r[8] for r in rows if r[0] == system and r[1] == cls and r[9]])
    if z.size == 0:
        return None
    rms = math.sqrt(float(np.mean(np.minimum(z, 1e6) ** 2)))
    return z.size, float(np.mean(z <= 1)), float(np.mean(z <= 2)), rms, float(np.max(z))
