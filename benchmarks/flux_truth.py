"""Is the reported flux the stabilised luminaire's, and does its uncertainty cover the error?

Default `rig scan --sim` runs (warm-up gate on, 15° × 5° grid, the simulated LED starting 3 %
bright and dimming as it warms) of spots, Lambertian and isotropic luminaires with random truths,
one per seed. An isotropic source sends half its light up, so it is scanned on the sphere (a
hemisphere scan of it is a lower bound, and says so). For each run the table gives the measured
flux and its stated standard uncertainty u (k = 1), the simulator's physical truth at the run's
normalisation epoch (`sim_truth_flux_lm`), the error, and the truth against the spec's nominal flux.

Then the same luminaires and seeds with the gate disabled: each run is marked unstabilised, and its
error is taken against the stabilised luminaire's flux (the nominal), which its u must cover.

Targets (issue 10): |error| ≤ 1 % of the truth in every run; the truth within 0.3 % of the nominal
flux (the luminaire is stabilised). Issue 24, gate on and gate off alike: |error| ≤ 2u (k = 2) in at
least 90 % of runs, and the RMS of error/u within [0.6, 1.1] (a u neither too narrow nor too wide).
Issue 25: the expanded uncertainty U (k from ν_eff, rig.budget) covers the error in every run; and,
since the simulated meter is exact while U holds its DIN 5032-7 class, also the budget without the
meter's class, at its own k, in at least 95 % of runs (the terms that are the rig's own).

Run: python benchmarks/flux_truth.py [--seeds 20] [--speedup 100] [--gate on|off|both]
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from goniorig.config import from_dict
from goniorig.scanning.runner import execute
from goniorig.scanning.simrig import sim_truth_flux
from goniorig.store import Store


def luminaire(rng: np.random.Generator) -> tuple[str, float, str]:
    kind = ["spot", "spot", "lambert", "iso"][int(rng.integers(4))]
    flux = float(np.round(np.exp(rng.uniform(np.log(200), np.log(5000))), 1))
    if kind == "spot":
        s = float(np.round(np.exp(rng.uniform(np.log(2), np.log(40))), 2))
        return f"spot:flux={flux:g},s={s:g}", flux, "hemisphere"
    return f"{kind}:flux={flux:g}", flux, "sphere" if kind == "iso" else "hemisphere"


def one(db: Path, spec: str, coverage: str, seed: int, speedup: float, gate: bool = True) -> dict:
    cfg = from_dict(
        {
            "scan": {"coverage": coverage, "stabilisation": {"enabled": gate}},
            "sim": {"luminaire": spec, "seed": seed, "speedup": speedup},
        }
    )
    t = time.perf_counter()
    with Store(db) as st:
        result = execute(st, None, cfg, sim=True)
        rf = result.flux
    truth = sim_truth_flux(cfg, rf.epoch_s)
    b = rf.budget
    no_meter = math.sqrt(sum(c.u_lm**2 for c in b.components if c.name != "meter_class"))
    return {
        "flux": rf.flux_lm,
        "u": rf.flux_u_lm,
        "U": b.expanded_lm,
        "k": b.coverage_factor,
        "U_no_meter": b.coverage_factor * no_meter,
        "truth": truth,
        "stabilised": rf.stabilised,
        "codes": [w["code"] for w in rf.warnings],
        "wall": time.perf_counter() - t,
        "budget": rf.budget_lm,
    }


def _verdicts(rows: list[dict], label: str) -> None:
    """Coverage at k = 1 and k = 2 and the RMS of error/u over ``rows``, against the targets; the
    expanded uncertainty's coverage, with and without the meter's class."""
    z = np.array([r["z"] for r in rows])
    in_u = float(np.mean([r["in_U"] for r in rows]))
    in_rig = float(np.mean([r["in_U_no_meter"] for r in rows]))
    ks = [r["k"] for r in rows]
    print(
        f"{label}: |error| <= U in {in_u:.2f} of runs (target 1.00): {'met' if in_u == 1.0 else 'NOT met'}; "
        f"without the meter's class {in_rig:.2f} (target >= 0.95): {'met' if in_rig >= 0.95 else 'NOT met'}; "
        f"k from {min(ks):.3g} to {max(ks):.3g}"
    )
    cover = float(np.mean(z <= 2.0))
    rms = math.sqrt(float(np.mean(z**2)))
    print(
        f"{label}: k = 2 coverage {cover:.2f} ({int(np.sum(z <= 2))}/{z.size}; target >= 0.90): "
        f"{'met' if cover >= 0.9 else 'NOT met'}; k = 1 coverage {float(np.mean(z <= 1)):.2f}; "
        f"RMS error/u {rms:.2f} (target 0.6-1.1): {'met' if 0.6 <= rms <= 1.1 else 'NOT met'}"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--speedup", type=float, default=100.0)
    ap.add_argument("--gate", choices=["on", "off", "both"], default="both")
    args = ap.parse_args()
    gates = {"on": [True], "off": [False], "both": [True, False]}[args.gate]
    print(
        f"{'seed':>4} {'gate':<4} {'luminaire':<26} {'cov':<4} {'measured':>9} {'u':>6} {'truth':>9} {'error':>8} "
        f"{'|e|/u':>6} {'truth/nom':>9} {'largest terms (lm)':<34} {'wall':>5}"
    )
    results: dict[bool, list[dict]] = {g: [] for g in gates}
    with tempfile.TemporaryDirectory() as tmp:
        for gate in gates:
            rng = np.random.default_rng(2026)  # the same luminaires with the gate on and off
            for seed in range(args.seeds):
                spec, nominal, coverage = luminaire(rng)
                r = one(Path(tmp) / f"s{seed}-{gate}.sqlite", spec, coverage, seed, args.speedup, gate)
                # with the gate on, the truth is the flux at the run's epoch; with it off, the stabilised
                # luminaire's (the nominal flux): the run must say how far it may be from it
                truth = r["truth"] if gate else nominal
                err = (r["flux"] - truth) / truth
                row = {
                    "err": err,
                    "z": abs(r["flux"] - truth) / r["u"],
                    "in_U": abs(r["flux"] - truth) <= r["U"],
                    "in_U_no_meter": abs(r["flux"] - truth) <= r["U_no_meter"],
                    "k": r["k"],
                    "tn": r["truth"] / nominal - 1,
                    "stabilised": r["stabilised"],
                }
                results[gate].append(row)
                top = sorted(r["budget"].items(), key=lambda kv: -kv[1])[:3]
                terms = " ".join(f"{k[:5]} {v:.2f}" for k, v in top)
                print(
                    f"{seed:>4} {'on' if gate else 'off':<4} {spec:<26} {coverage[:4]:<4} {r['flux']:9.1f} "
                    f"{r['u']:6.2f} {truth:9.1f} {100 * err:+7.3f}% {row['z']:6.2f} {100 * row['tn']:+8.3f}% "
                    f"{terms:<34} {r['wall']:5.1f}"
                )
    print()
    if True in results:
        rows = results[True]
        errs = np.array([r["err"] for r in rows])
        tn = np.array([r["tn"] for r in rows])
        print(
            f"gate on: max |error| {100 * np.max(np.abs(errs)):.3f} % (target <= 1 %): "
            f"{'met' if np.max(np.abs(errs)) <= 0.01 else 'NOT met'}; "
            f"max |truth/nominal - 1| {100 * np.max(np.abs(tn)):.3f} % (target <= 0.3 %): "
            f"{'met' if np.max(np.abs(tn)) <= 0.003 else 'NOT met'}; every run stabilised: "
            f"{all(r['stabilised'] for r in rows)}"
        )
        _verdicts(rows, "gate on (truth: the flux at the run's epoch)")
    if False in results:
        rows = results[False]
        print(f"gate off: every run marked unstabilised: {not any(r['stabilised'] for r in rows)}")
        _verdicts(rows, "gate off (truth: the stabilised luminaire's flux)")


if __name__ == "__main__":
    main()
