"""Calibration of the fit's credible intervals over many simulated scans with random truths.

Each scan: a cosˢ spot with Φ log-uniform in [100, 5000] lm and s log-uniform in [1, 50], read on a
15° × 5° hemisphere grid with relative noise uniform in [0.5, 2] % and 0.01 lx absolute noise; fitted
with the spot model and the noise model. Prints the fraction of 68 % and 95 % intervals that contain
the true Φ and the true s. Targets (Φ and s alike): 68 % in [0.60, 0.76], 95 % in [0.91, 0.98].

Run: python benchmarks/fit_calibration.py [--scans 100] [--workers 2]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


def one(k: int) -> tuple[bool, bool, bool, bool, bool]:
    from test_fit import synthetic

    from goniorig.analysis.fit import ModelSpec, fit
    from goniorig.sim.luminaires import WarnSpot

    rng = np.random.default_rng(1000 + k)
    flux = float(math.exp(rng.uniform(math.log(100), math.log(5000))))
    s = float(math.exp(rng.uniform(0.0, math.log(50))))
    noise = float(rng.uniform(0.005, 0.02))
    data = synthetic(WarnSpot(flux, s=s), noise=noise, dc=15.0, dg=5.0, seed=k)
    r = fit(data, ModelSpec("spot"), seed=k)
    pf, ps = r.params["flux_lm"], r.params["s"]
    return (
        pf["lo68"] <= flux <= pf["hi68"],
        pf["lo95"] <= flux <= pf["hi95"],
        ps["lo68"] <= s <= ps["hi68"],
        ps["lo95"] <= s <= ps["hi95"],
        r.converged,
    )


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scans", type=int, default=100)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    t = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool:
        rows = np.array(list(pool.map(one, range(args.scans))))
    f68, f95, s68, s95, conv = rows.mean(axis=0)
    n = args.scans
    se68, se95 = math.sqrt(0.68 * 0.32 / n), math.sqrt(0.95 * 0.05 / n)
    print(f"{n} simulated scans ({time.perf_counter() - t:.0f} s), {int(conv * n)} converged")
    print(
        f"flux: 68 % intervals contain the truth {f68:.2f} (target 0.60–0.76, ±{se68:.2f} from chance); "
        f"95 %: {f95:.2f} (target 0.91–0.98, ±{se95:.2f}) — "
        f"{'both met' if 0.60 <= f68 <= 0.76 and 0.91 <= f95 <= 0.98 else 'NOT met'}"
    )
    print(
        f"s:    68 % intervals contain the truth {s68:.2f} (target 0.60–0.76); 95 %: {s95:.2f} (target 0.91–0.98) — "
        f"{'both met' if 0.60 <= s68 <= 0.76 and 0.91 <= s95 <= 0.98 else 'NOT met'}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
