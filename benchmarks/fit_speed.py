"""Fit speed (issue 28): wall seconds of the fits a lab runs, on this machine, now and before.

Data: the default simulated scan (15° × 5° hemisphere, 452 points with the drift references) of a
tilted cos¹² spot, a Lambertian and an isotropic source; and a photometric file of about 4,000
directions (a tilted cos²⁰ spot, 80 C planes 4.5° apart × γ 0–90° by 2°: 3,601 directions, noise-free, as a
file's values are). Printed per data set:
each family fitted alone (its plain variant, rig.fit.fit), and `rig fit --model auto`
(rig.api: the screen, every kept variant sampled, the comparison and the adequacy checks), with
whether the chosen chain converged. Targets: auto ≤ 10 s on a scan, ≤ 30 s on the file.

"Before" is the same script run with the code of commit 2e156a4 on PYTHONPATH (2026-12-17, this
machine; see BEFORE); it is printed beside each figure.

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
#: seconds measured with this script on the code of 2e156a4 (family alone: spot, lambert, iso; then
#: auto), on this machine on 2026-12-17: the scans while this version's run used the other core (as
#: its own figures were then taken), the file alone
BEFORE = {
    "tilted spot": ({"spot": 5.9, "lambert": 5.5, "iso": 8.1}, 19.2),
    "Lambertian": ({"spot": 6.7, "lambert": 4.5, "iso": 5.8}, 47.0),
    "isotropic": ({"spot": 66.1, "lambert": 8.7, "iso": 54.0}, 123.8),
    "4,000-direction file": ({"spot": 19.1, "lambert": 7.8, "iso": 11.3}, 45.9),
}


def _file(folder: Path) -> Path:
    from goniorig.outputs.formats import write_ies
    from goniorig.photometry.distribution import Distribution, Symmetry
    from goniorig.sim.luminaires import WarnSpot

    lum = WarnSpot(1500.0, s=20.0, tilt_deg=2.0, tilt_azimuth_deg=30.0)
    c, g = np.arange(0, 360, 4.5), np.arange(0, 90.1, 2.0)  # 80 planes × 46 angles
    cd = lum.intensity_cg(c[:, None], g[None, :])
    p = folder / "spot4000.ies"
    write_ies(Distribution(c, g, cd, Symmetry.NONE), p)
    return p


def _row(label: str, source) -> None:
    from goniorig.analysis.fit import ModelSpec, fit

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
    from goniorig import api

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
