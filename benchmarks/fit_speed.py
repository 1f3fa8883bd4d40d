"""Fit speed: a 1,441-point hemisphere scan (7.5° × 3°) of a tilted cos¹² spot with 1 % noise, fitted
with the spot model plus tilt and the noise model (6 parameters) to convergence.

Prints the wall time, the effective samples per second (steps × walkers / max τ, per second), and
the time of a plain scipy least-squares fit on the same data, for scale. Target: converged in under
10 s on 2 cores.

Run: python benchmarks/fit_speed.py [--seed N]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_fit import synthetic  # noqa: E402

from rig.fit import ModelSpec, Posterior, fit, least_squares_fit  # noqa: E402
from sim.luminaires import WarnSpot  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    data = synthetic(
        WarnSpot(1000.0, s=12.0, tilt_deg=3.0, tilt_azimuth_deg=40.0), noise=0.01, dc=7.5, dg=3.0, seed=args.seed
    )
    spec = ModelSpec("spot", tilt=True)
    t = time.perf_counter()
    least_squares_fit(Posterior(spec, data))
    t_ls = time.perf_counter() - t
    t = time.perf_counter()
    r = fit(data, spec, seed=args.seed)
    wall = time.perf_counter() - t
    c = r.chain
    walkers = c.full.shape[1]
    ess = c.n_steps * walkers / float(np.max(c.tau))
    print(
        f"{data.lux.size} points, spot + tilt + noise (6 parameters): {'converged' if c.converged else 'NOT converged'}"
        f" in {wall:.2f} s ({c.n_steps} steps × {walkers} walkers, max τ {np.max(c.tau):.1f}, N/τ "
        f"{c.n_steps / np.max(c.tau):.0f}); target < 10 s: {wall / 10:.2f}× of the limit"
    )
    print(
        f"effective samples: {ess:.0f} ({ess / wall:.0f} per second); scipy least squares on the same data: "
        f"{t_ls * 1e3:.1f} ms (the MCMC takes {wall / t_ls:.0f}× as long)"
    )
    print(
        f"flux {r.params['flux_lm']['median']:.1f} lm (95 % {r.params['flux_lm']['lo95']:.1f}–"
        f"{r.params['flux_lm']['hi95']:.1f}; truth 1000), s {r.params['s']['median']:.3f} (truth 12), tilt "
        f"{r.params['tilt_deg']['median']:.2f}° (truth 3)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
