"""Fit speed (issue 28): wall seconds of the fits a lab runs, on this machine, now and before.

Data: the default simulated scan (15° × 5° hemisphere, 452 points with the drift references) of a
tilted cos¹² spot, a Lambertian and an isotropic source; and a 4,000-direction photometric file
(a tilted cos²⁰ spot on a 4° × 2° grid, noise-free, as a file's values are). Printed per data set:
each family fitted alone (its plain variant, rig.fit.fit), and `rig fit --model auto`
(rig.api: the screen, every kept variant sampled, the comparison and the adequacy checks), with
whether the chosen chain converged. Targets: auto ≤ 10 s on a scan, ≤ 30 s on the file.

"Before" is the same script run on commit 2e156a4 (2026-12-17, this machine, idle), with the code
of that commit on PYTHONPATH; it is printed beside each figure.

Run: python benchmarks/fit_speed.py [--only scan|file]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

SCANS = {
    "tilted spot": "spot:flux=1000,s=12,tilt=3,tilt_azimuth=40",
    "Lambertian": "lambert:flux=800",
    "isotropic": "iso:flux=900",
}
TARGET_SCAN_S, TARGET_FILE_S = 10.0, 30.0
#: seconds measured at 2e156a4 (family alone: spot, lambert, iso; then auto), idle
BEFORE = {
    "tilted spot": ({"spot": 80.3, "lambert": 72.7, "iso": 64.9}, 299.1),
    "Lambertian": ({"spot": 71.8, "lambert": 53.5, "iso": 64.0}, 579.7),
    "isotropic": ({"spot": 76.3, "lambert": 67.9, "iso": 72.8}, 172.1),
    "4,000-direction file": ({"spot": 148.2, "lambert": 3.9, "iso": 5.5}, 228.6),
}


def _file(folder: Path) -> Path:
    from rig.distribution import Distribution, Symmetry
    from rig.formats import write_ies
    from sim.luminaires import WarnSpot

    lum = WarnSpot(1500.0, s=20.0, tilt_deg=2.0, tilt_azimuth_deg=30.0)
    c, g = np.arange(0, 360, 4.0), np.arange(0, 90.1, 2.0)
    cd = lum.intensity_cg(c[:, None], g[None, :])
    p = folder / "spot4000.ies"
    write_ies(Distribution(c, g, cd, Symmetry.NONE), p)
    return p


def _row(label: str, source) -> None:
    from rig.fit import ModelSpec, fit

    data = source.fit_data()
    alone = {}
    for family in ("spot", "lambert", "iso"):
        t = time.perf_counter()
        r = fit(data, ModelSpec(family), seed=0)
        alone[family] = (time.perf_counter() - t, r.converged)
    t = time.perf_counter()
    out = source.fit(seed=0)
    auto = time.perf_counter() - t
    before_alone, before_auto = BEFORE[label]
    target = TARGET_FILE_S if "file" in label else TARGET_SCAN_S
    fams = ", ".join(
        f"{f} {s:.1f} s{'' if ok else ' (NOT converged)'} (before {before_alone[f]:.1f})"
        for f, (s, ok) in alone.items()
    )
    conv = "converged" if out.summary["converged"] else "NOT converged"
    print(f"{label} ({data.lux.size} points): {fams}")
    print(
        f"  --model auto: {auto:.1f} s (before {before_auto:.1f} s, {before_auto / auto:.0f}× faster), chose "
        f"{out.chosen}, {conv}; target ≤ {target:.0f} s: "
        f"{auto / target:.2f}× of the limit"
    )


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", choices=("scan", "file"), default=None)
    args = ap.parse_args()
    from rig import api

    with tempfile.TemporaryDirectory() as tmp:
        if args.only != "file":
            for label, spec in SCANS.items():
                db = Path(tmp) / f"{label}.sqlite"
                run = api.scan(sim=True, luminaire=spec, db=db)
                _row(label, run)
        if args.only != "scan":
            _row("4,000-direction file", api.PhotometricFile(_file(Path(tmp))))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
