"""Is a file's stated flux uncertainty calibrated? Coverage and RMS of error/u over known distributions.

The distributions (tests/calibration_cases.py: cosⁿ spots, asymmetric spots, batwings, tilted spots
and Type B floods, 57 of them, each of exactly known flux) are sampled on grids from 1° to 22.5° in γ
(H and V for Type B) and 5° to 90° in C, then integrated as ``rig integrate`` does
(:func:`rig.photometry.stated_flux`: Type C by :func:`rig.photometry.flux`, Type B files read back
from an IES LM-63 file of photometric type 2 and integrated in their own angles,
:func:`rig.systems.flux_hv_u`). The stated u (k = 1) is set against the error: a calibrated u covers
the error at k = 2 in about 95 % of cases and has an RMS of error/u near 1 (a u much wider than the
errors hides real differences).

A case where no sample reaches half the beam's peak (a narrow beam that falls between the nodes)
is counted apart: what is not sampled cannot be seen, and no uncertainty computed from the samples
can cover it.

Grid classes: by the γ step (H and V step for Type B): fine ≤ 2.5°, medium 5°, coarse 10°, very
coarse 15°–22.5°. Targets (issue 24): in every class, k = 2 coverage ≥ 95 % and the RMS of error/u
within [0.5, 1.2].

Run: python benchmarks/u_calibration.py [--verbose]
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from calibration_cases import CLASSES, class_figures, evaluate  # noqa: E402

from goniorig.design.figures import stated_flux  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--verbose", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rows = evaluate(Path(tmp), stated_flux)
    if args.verbose:
        for system, _, family, name, step, phi, u, exact, z, seen in rows:
            print(
                f"{system} {family:<12} {name:<34} {step:>5g}°  {phi:11.4f} ± {u or math.nan:9.4f}  "
                f"exact {exact:11.4f}  |e|/u {z:7.2f}{'' if seen else '  (beam missed)'}"
            )
    missed = [r for r in rows if not r[9]]
    print(
        f"{len(rows)} cases of {len({(r[2], r[3]) for r in rows})} distributions; {len(missed)} where no "
        "sample reaches half the beam's peak (the grid misses the beam), counted apart"
    )
    print(f"{'system':<6} {'grid class':<24} {'n':>4} {'k=1':>6} {'k=2':>6} {'RMS e/u':>8} {'max e/u':>8}  target")
    ok = True
    for system in ("C", "B"):
        for cls in CLASSES:
            fig = class_figures(rows, system, cls)
            if fig is None:
                continue
            n, k1, k2, rms, worst = fig
            met = k2 >= 0.95 and 0.5 <= rms <= 1.2
            ok &= met
            verdict = "met" if met else "NOT met"
            print(f"{system:<6} {cls:<24} {n:>4} {k1:>6.2f} {k2:>6.2f} {rms:>8.2f} {worst:>8.2f}  {verdict}")
    if missed:
        zm = np.array([r[8] for r in missed])
        print(f"missed beams: k = 2 coverage {float(np.mean(zm <= 2)):.2f} of {zm.size}")
    print(f"targets (k = 2 coverage ≥ 0.95, RMS error/u in [0.5, 1.2], every class): {'met' if ok else 'NOT met'}")
    return 0


if __name__ == "__main__":
    np.seterr(all="ignore")
    raise SystemExit(main())
