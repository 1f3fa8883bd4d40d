"""Adaptive refinement against the uniform grid (issue 28): the same luminaire and seed, scanned
adaptively (``[scan.adaptive]``, first pass ``--first`` = 15 × 5°, stopping at the default target:
the discretisation of the reference grid, 2.5° × 2.5°) and on the uniform 2.5° × 2.5° grid, on the
simulated rig on its own clock (the figures are the same run to run).

Printed per luminaire, for each scan: measurement points, rig time, the flux's error against the
simulator's truth with its stated u (k = 1), the IES beam angle's largest error over the planes
C0–C180 and C90–C270 (against the truth's, from the simulator's luminaire on a 0.05° γ grid), and
the intensity RMS against the truth where I ≥ 5 % of the maximum, on a 1° × 0.25° evaluation grid,
each scan's distribution (the grid's; the adaptive run's resampled one) read by the rig's own
interpolant. Then the adaptive scan's share of the points and of the rig time, and whether each
error is no larger than the uniform grid's within what one seed can tell (the verdict's rule is
printed at the end: the meter's noise alone moves a beam angle by a tenth of a degree or more).
Goal: the adaptive errors no larger than the uniform grid's, with ≤ 40 % of its points and ≤ 50 % of
its rig time.

Luminaires: a wide spot (cos²), a cos¹⁰⁰ spot, a 2° beam (s = 4551) tilted 3° towards C30, a
Lambertian, a batwing and an asymmetric roadway distribution (both from IES files written here).

Run: python benchmarks/adaptive.py [--first 15x5] [--only NAME ...]
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from goniorig import api
from goniorig.analysis.reduction import run_flux
from goniorig.config import from_dict
from goniorig.photometry.distribution import Distribution, Symmetry
from goniorig.photometry.quantities import beam_angles, intensity_at
from goniorig.scanning.simrig import parse_luminaire
from goniorig.store import Store

NARROW = f"spot:flux=100,s={math.log(0.5) / math.log(math.cos(math.radians(1.0))):.0f},tilt=3,tilt_azimuth=30"


def ies_file(folder: Path, name: str, cd_of) -> str:
    """An IES file of ``cd_of(C, γ)`` on a 5° × 2.5° grid over the lower hemisphere; its SPEC."""
    from goniorig.outputs.formats import WRITERS

    c = np.arange(0.0, 360.0, 5.0)
    g = np.arange(0.0, 90.0 + 1e-9, 2.5)
    cc, gg = np.meshgrid(c, g, indexing="ij")
    cd = cd_of(cc, gg)
    cd[:, -1] = 0.0
    kw = {"TEST": name, "TESTLAB": "goniorig", "MANUFAC": "benchmark"}
    path = folder / f"{name}.ies"
    path.write_text(WRITERS["ies"].text(Distribution(c, g, cd, Symmetry.NONE, keywords=kw), False))
    return f"file:{path}"


def batwing(c, g):
    """I = 400 cd · cos γ · (0.3 + 2 sin²γ): least at nadir, most near γ 55°."""
    r = np.radians(g)
    return 400.0 * np.cos(r) * (0.3 + 2.0 * np.sin(r) ** 2)


def roadway(c, g):
    """A lateral throw towards the street side (C90): a peak near γ 65°, narrow across the road."""
    side = ((1.0 + np.cos(np.radians(c - 90.0))) / 2.0) ** 3
    return 900.0 * np.exp(-(((g - 65.0) / 12.0) ** 2)) * (0.25 + 0.75 * side) + 120.0 * np.cos(np.radians(g))


def truth_distribution(spec: str) -> Distribution:
    lum = parse_luminaire(spec)
    c = np.arange(0.0, 360.0 - 1e-9, 1.0)
    g = np.arange(0.0, 90.0 + 1e-9, 0.05)
    cc, gg = np.meshgrid(c, g, indexing="ij")
    return Distribution(c, g, lum.intensity_cg(cc, gg), Symmetry.NONE)


#: one point's relative noise: the simulated meter's 0.5 % over the 3 readings of a point
POINT_NOISE_REL = 0.005 / math.sqrt(3)


def beam_noise_u(truth: Distribution) -> float:
    """The IES beam angle's standard uncertainty from the meter's noise alone (deg), the largest over
    the planes C0–C180 and C90–C270: each half-maximum crossing moves by σ/|dI/dγ| (σ = a point's
    noise at I_max / 2), and the peak's own noise moves the threshold, so both crossings, by as much
    again in the same direction. The same for either scan: it sets how closely one seed can tell
    two beam angles apart."""
    out = 0.0
    peak = float(truth.cd.max())
    sigma = POINT_NOISE_REL * 0.5 * peak
    for a, b in ((0.0, 180.0), (90.0, 270.0)):
        sides = []
        for c in (a, b):
            prof = truth.cd[int(np.argmin(np.abs(truth.c_deg - c)))]
            top = int(np.argmax(prof))  # the crossing beyond the plane's maximum (a batwing's is off axis)
            below = np.nonzero(prof[top:] < 0.5 * peak)[0]
            if below.size == 0 or below[0] == 0:
                return math.nan
            k = top + int(below[0])
            slope = abs(prof[k] - prof[k - 1]) / (truth.gamma_deg[k] - truth.gamma_deg[k - 1])
            sides.append(sigma / slope)
        out = max(out, math.sqrt((sides[0] + sides[1]) ** 2 + sides[0] ** 2 + sides[1] ** 2))
    return out


def scan(spec: str, grid: str, adaptive: bool, db: Path) -> dict:
    cfg = from_dict(
        {
            # the gate on, and quick: the simulated lamp is stable (warmup_flux_rel 0), so it passes at once
            # and the flux is the stabilised lamp's (with the gate off a warm-up model extrapolates, and its
            # error, which depends on the run's length, would blur the comparison)
            "scan": {
                "grid": grid,
                "stabilisation": {"enabled": True, "spacing_s": 1.0, "window_s": 2.0},
                "adaptive": {"enabled": adaptive},
            },
            "sim": {"luminaire": spec, "warmup_flux_rel": 0.0, "seed": 5},
        },
        "benchmark",
    )
    t = time.perf_counter()
    run = api.scan(cfg=cfg, sim=True, db=db)
    wall = time.perf_counter() - t
    result = run.result()
    with Store(db) as st:
        row, points = st.run(result["run_id"]), st.points(result["run_id"])
    return {"result": result, "rf": run_flux(row, points), "wall": wall, "n": sum(p.kind == "measure" for p in points)}


def errors(spec: str, out: dict, truth: Distribution) -> tuple[float, float, float, float]:
    """(flux error, its u, beam-angle error (deg), intensity RMS where I ≥ 5 % of max)."""
    r, rf = out["result"], out["rf"]
    d_flux = r["flux_lm"] - r["sim_truth_flux_lm"]
    want = beam_angles(truth, "IES").beam
    got = beam_angles(rf.distribution, "IES").beam
    pairs = [(got[k], want[k]) for k in want if want[k] is not None]
    d_beam = max((abs(a - b) if a is not None else math.inf for a, b in pairs), default=math.nan)
    c = np.arange(0.0, 360.0 - 1e-9, 1.0)
    g = np.arange(0.0, 90.0 + 1e-9, 0.25)
    cc, gg = np.meshgrid(c, g, indexing="ij")
    true_cd = parse_luminaire(spec).intensity_cg(cc, gg)
    cd = intensity_at(rf.distribution, cc.ravel(), gg.ravel()).reshape(cc.shape)
    bright = true_cd >= 0.05 * true_cd.max()
    rms = float(np.sqrt(np.mean(((cd - true_cd)[bright] / true_cd[bright]) ** 2)))
    return d_flux, r["flux_u_lm"], d_beam, rms


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--first", default="15x5", help="the adaptive scan's first pass")
    ap.add_argument("--uniform", default="2.5x2.5", help="the uniform grid it is held to")
    ap.add_argument("--only", nargs="*", help="luminaire names to run (default: all six)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        cases = {
            "wide spot cos²": "spot:flux=1000,s=2",
            "cos¹⁰⁰ spot": "spot:flux=1000,s=100",
            "2° beam tilted 3°": NARROW,
            "Lambertian": "lambert:flux=600",
            "batwing (file)": ies_file(folder, "batwing", batwing),
            "roadway (file)": ies_file(folder, "roadway", roadway),
        }
        print(f"adaptive (first pass {args.first}, target: the {args.uniform} grid's discretisation) against the")
        print(f"uniform {args.uniform} grid, same seed, on the virtual clock")
        head = f"{'luminaire':20} {'scan':9} {'points':>7} {'rig s':>8} {'ΔΦ/Φ':>8} {'u/Φ':>7} {'|ΔΦ|/u':>7}"
        print(head + f" {'Δbeam °':>8} {'I RMS':>7} {'wall s':>7}")
        for name, spec in cases.items():
            if args.only and not any(o.lower() in name.lower() for o in args.only):
                continue
            truth = truth_distribution(spec)
            rows = {}
            for label, grid, adaptive in (("uniform", args.uniform, False), ("adaptive", args.first, True)):
                out = scan(spec, grid, adaptive, folder / f"{label}-{abs(hash(name))}.sqlite")
                d_flux, u, d_beam, rms = errors(spec, out, truth)
                rows[label] = (out, d_flux, u, d_beam, rms)
                phi = out["result"]["sim_truth_flux_lm"]
                print(
                    f"{name:20} {label:9} {out['n']:7d} {out['result']['rig_time_s']:8.0f} {100 * d_flux / phi:+7.3f}% "
                    f"{100 * u / phi:6.3f}% {abs(d_flux) / u:7.2f} {d_beam:8.3f} {100 * rms:6.2f}% {out['wall']:7.1f}"
                )
            (a, *ea), (b, *eb) = rows["adaptive"], rows["uniform"]
            share_n = a["n"] / b["n"]
            share_t = a["result"]["rig_time_s"] / b["result"]["rig_time_s"]
            u_beam = beam_noise_u(truth)
            no_worse = [
                ("flux", abs(ea[0]) <= max(abs(eb[0]), 2 * eb[1])),
                ("beam", math.isnan(ea[2]) or ea[2] <= max(eb[2], 2 * u_beam)),
                ("I RMS", ea[3] <= 1.1 * eb[3]),
            ]
            verdict = ", ".join(f"{k} {'ok' if ok else 'WORSE'}" for k, ok in no_worse)
            verdict += f" (the beam angle's noise u: {u_beam:.3f}°)"
            print(
                f"{'':20} adaptive/uniform: points {share_n:.2f} (goal ≤ 0.40), rig time {share_t:.2f} (≤ 0.50); "
                + verdict
            )
        print(
            "no worse: |ΔΦ| within the uniform grid's |ΔΦ| or its U (k = 2); the beam angle within its error or "
            "twice the beam angle's noise u (one seed cannot tell them apart closer); the RMS within 1.1 × its RMS"
        )


if __name__ == "__main__":
    main()
