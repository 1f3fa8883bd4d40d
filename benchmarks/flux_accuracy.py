"""Flux accuracy of rig.photometry against the zonal-constant method, on analytic cosˢ spots.

For s ∈ {1, 4, 20, 100} and γ grids of 10°, 5° and 2.5° (rotationally symmetric files, exact flux
2π·I0/(s+1)), prints our relative error, the zonal-constant method's (IES practice, as AGi32 documents it), the ratio
zonal/ours, and our stated discretisation uncertainty. Target: ratio ≥ 20 on the 5° grid at s = 20
and s = 100.

Run: python benchmarks/flux_accuracy.py
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from analytic import spot, spot_flux, zonal_constant_flux  # noqa: E402

from goniorig.photometry.quantities import flux  # noqa: E402


def main() -> int:
    print(f"{'s':>4} {'grid':>6} {'ours':>12} {'zonal':>12} {'zonal/ours':>11} {'stated u':>10}  interp")
    ok = True
    for s in (1, 4, 20, 100):
        for step in (10.0, 5.0, 2.5):
            d = spot(s, step=step)
            exact = spot_flux(s)
            fr = flux(d)
            ours = fr.flux_lm / exact - 1
            zonal = zonal_constant_flux(d) / exact - 1
            ratio = abs(zonal) / abs(ours) if ours else math.inf
            print(
                f"{s:>4} {step:>5}° {100 * ours:>+11.5f}% {100 * zonal:>+11.4f}% {ratio:>11.1f} "
                f"{100 * fr.u_lm / exact:>9.5f}%  {fr.mode}"
            )
            if step == 5.0 and s in (20, 100):
                ok &= ratio >= 20
    print(f"target (5° grid, s = 20 and 100: zonal/ours ≥ 20): {'met' if ok else 'NOT met'}")
    return 0


if __name__ == "__main__":
    np.seterr(all="ignore")
    raise SystemExit(main())
