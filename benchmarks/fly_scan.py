"""On the fly against stop-and-go (issue 12): the same plan, luminaire and seed, both modes, on the
simulated rig at a modest speed-up.

Prints, per luminaire: rig time of each mode, fly/step (target ≤ 0.4), fly against the physical
bound max(travel at the profile velocity, readings × interval) (target ≤ 1.2), the flux of each
with its stated u, their difference against the combined u, how many ring points were taken on
the fly, and the intensity difference from the step scan where I ≥ 5 % of the maximum (RMS and
largest, target RMS ≤ 1 %) before and after the blur correction along C (rig.blur). The default
list ends with C-asymmetric beams, where the blur matters: a spot (s = 12) tilted 25°, and an
elliptical beam from a file (``elliptical``: cos^s γ with s from 6 along C0–C180 to 30 across).

Then the case where the blur matters most (``--no-narrow`` skips it): a beam 2° wide (s = 4551, full
width at half maximum 2.0°) tilted 3° towards C = 30°, at 15° C spacing: its rings vary along C
within a step or two, so a window's 15° arc averages a good part of the beam. The grid is
15 × 0.5° over γ 0–10° (the beam is resolved in γ; a 15° × 5° grid would step over it in either
mode). Printed against the simulator's truth at the nodes, where I ≥ 5 % of the maximum: the step
scan, the fly scan as read (arc averages), and the fly scan corrected (rig.blur), each with its
RMS and largest difference, its peak, and its flux.
The warm-up gate is off (its idle wait is the same for both and would only add time).

Run: python benchmarks/fly_scan.py [--grid 15x5] [--speedup 10] [--luminaires spot:flux=1000,s=8 ...] [--no-narrow]
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

from goniorig import api
from goniorig.config import from_dict
from goniorig.scanning.plan import build, fly_estimate

DEFAULT = [
    "spot:flux=1000,s=8",
    "spot:flux=1000,s=30",
    "lambert:flux=600",
    "spot:flux=1000,s=12,tilt=25",
]


def elliptical_file(folder: Path) -> str:
    """An IES file of an elliptical beam (C-asymmetric): I = 1000 cd · cos^s(C)(γ) with
    s(C) = 6 cos²C + 30 sin²C, on a 5° × 5° grid over the lower hemisphere; returns its SPEC."""
    import numpy as np

    from goniorig.outputs.formats import WRITERS
    from goniorig.photometry.distribution import Distribution, Symmetry

    c = np.arange(0.0, 360.0, 5.0)
    g = np.arange(0.0, 90.0 + 1e-9, 5.0)
    s = 6.0 * np.cos(np.radians(c)) ** 2 + 30.0 * np.sin(np.radians(c)) ** 2
    cd = 1000.0 * np.cos(np.radians(g))[None, :] ** s[:, None]
    cd[:, -1] = 0.0
    dist = Distribution(
        c, g, cd, Symmetry.NONE, keywords={"TEST": "elliptical", "TESTLAB": "goniorig", "MANUFAC": "benchmark"}
    )
    path = folder / "elliptical.ies"
    path.write_text(WRITERS["ies"].text(dist, False))
    return f"file:{path}"


def intensity_diffs(step_db: Path, fly_db: Path) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """((RMS, max) before, (RMS, max) after the blur correction) of fly − step over step, where the
    step scan's intensity is ≥ 5 % of its maximum; None where a grid could not be formed."""
    import numpy as np

    from goniorig.analysis.reduction import _readback_grid, good_points, intensities, run_flux
    from goniorig.store import Store

    runs = []
    for db in (step_db, fly_db):
        with Store(db) as st:
            run = st.runs()[0]
            runs.append((st.run(run.run_id), st.points(run.run_id)))
    (s_run, s_pts), (f_run, f_pts) = runs
    s_rf, f_rf = run_flux(s_run, s_pts), run_flux(f_run, f_pts)
    if s_rf.distribution is None or f_rf.distribution is None:
        return None
    cfg = from_dict(f_run.config)
    raw = intensities(f_run, f_pts, deblurred=False)[1]
    before = _readback_grid(good_points(f_pts), raw, *cfg.scan.steps(), cfg.scan.gamma_span()).cd
    ref = s_rf.distribution.cd
    bright = ref >= 0.05 * ref.max()
    out = []
    for cd in (before, f_rf.distribution.cd):
        d = (cd - ref)[bright] / ref[bright]
        out.append((float(np.sqrt(np.mean(d**2))), float(np.max(np.abs(d)))))
    return out[0], out[1]


#: how the drivers reach the emulators: "virtual" (the rig on its own clock; ratios exact and the same
#: run to run) unless --pty (ptys at --speedup: what the host adds); set by main()
TRANSPORT = {"transport": "virtual"}


def scan(mode: str, lum: str, grid: str, speedup: float, db: Path, **scan_keys):
    cfg = from_dict(
        {
            "scan": {"grid": grid, "mode": mode, "stabilisation": {"enabled": False}, **scan_keys},
            "sim": {"speedup": speedup, "luminaire": lum, "warmup_flux_rel": 0.0, "seed": 3, **TRANSPORT},
        },
        "benchmark",
    )
    t = time.perf_counter()
    run = api.scan(cfg=cfg, sim=True, db=db)
    WALL.append(time.perf_counter() - t)
    return cfg, run.result(), run.points()


WALL: list[float] = []  # wall seconds of each scan


#: the narrow beam: s with cos^s(1°) = 1/2 (2° full width at half maximum), 100 lm (its peak, 72 klx at
#: 1 m, within the meter's range), tilted 3° towards C = 30°
NARROW = f"spot:flux=100,s={math.log(0.5) / math.log(math.cos(math.radians(1.0))):.0f},tilt=3,tilt_azimuth=30"


def narrow_case(folder: Path, speedup: float) -> None:
    """Step and fly scans of :data:`NARROW` on 15 × 0.5° over γ 0–10°, against the simulator's truth."""
    import numpy as np

    from goniorig.analysis.reduction import _readback_grid, good_points, intensities, run_flux
    from goniorig.scanning.simrig import parse_luminaire
    from goniorig.store import Store

    lum = parse_luminaire(NARROW)
    rows = []
    for mode in ("step", "fly"):
        db = folder / f"narrow-{mode}.sqlite"
        cfg, result, _ = scan(mode, NARROW, "15x0.5", speedup, db, gamma_range_deg=[0.0, 10.0])
        with Store(db) as st:
            run = st.runs()[0]
            run, points = st.run(run.run_id), st.points(run.run_id)
        rf = run_flux(run, points)
        dist = rf.distribution
        cc, gg = np.meshgrid(dist.c_deg, dist.gamma_deg, indexing="ij")
        truth = lum.intensity_cg(cc, gg)
        grids = [(mode, dist.cd)]
        if mode == "fly":
            raw = intensities(run, points, deblurred=False)[1]
            before = _readback_grid(good_points(points), raw, *cfg.scan.steps(), cfg.scan.gamma_span()).cd
            grids = [("fly, as read", before), ("fly, corrected", dist.cd)]
        for name, cd in grids:
            bright = truth >= 0.05 * truth.max()
            d = (cd - truth)[bright] / truth[bright]
            rows.append((name, result, rf, float(np.sqrt(np.mean(d**2))), float(np.max(np.abs(d))), float(cd.max())))
    print()
    true_flux = rows[0][1]["sim_truth_flux_lm"]
    print(f"the blur case: {NARROW} (2.0° wide), grid 15x0.5 over γ 0–10°")
    print(f"truth: {true_flux:.2f} lm, peak {truth.max():.0f} cd")
    print(f"{'':16} {'rig s':>7} {'flux lm':>14} {'blur lm':>8}  I against the truth (I ≥ 5 % of max): RMS/max, peak")
    for name, result, rf, rms, worst, peak in rows:
        print(
            f"{name:16} {result['rig_time_s']:7.1f} {rf.flux_lm:7.2f}±{rf.flux_u_lm:<6.2f} "
            f"{rf.budget_lm.get('blur', 0.0):8.3f}  "
            f"{100 * rms:5.2f} % / {100 * worst:5.1f} %, {peak:7.0f} cd ({100 * (peak / truth.max() - 1):+.1f} %)"
        )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", default="15x5")
    ap.add_argument("--speedup", type=float, default=10.0)
    ap.add_argument("--luminaires", nargs="*", default=[*DEFAULT, "elliptical"])
    ap.add_argument("--no-narrow", action="store_true", help="skip the narrow beam where the blur matters")
    ap.add_argument("--pty", action="store_true", help="on ptys at --speedup instead of the virtual clock")
    ap.add_argument("--latency", type=float, default=0.001, help="virtual: modelled host latency per exchange (s)")
    args = ap.parse_args()
    TRANSPORT.update({"transport": "pty"} if args.pty else {"transport": "virtual", "latency_s": args.latency})
    with tempfile.TemporaryDirectory() as tmp:
        args.luminaires = [elliptical_file(Path(tmp)) if x == "elliptical" else x for x in args.luminaires]
        where = (
            f"ptys at {args.speedup:g}×"
            if args.pty
            else f"the virtual clock ({1e3 * args.latency:g} ms a exchange)".replace("a exchange", "an exchange")
        )
        print(f"grid {args.grid}, on {where}, gate off")
        print(
            f"{'luminaire':24} {'step s':>8} {'fly s':>8} {'fly/step':>9} {'bound s':>8} {'fly/bound':>10} "
            f"{'step lm':>14} {'fly lm':>14} {'Δ/u':>6} {'on fly':>7}  I RMS/max before → after blur correction"
        )
        for lum in args.luminaires:
            step_db, fly_db = Path(tmp) / f"s{hash(lum)}.sqlite", Path(tmp) / f"f{hash(lum)}.sqlite"
            cfg, step, _ = scan("step", lum, args.grid, args.speedup, step_db)
            _, fly, points = scan("fly", lum, args.grid, args.speedup, fly_db)
            diffs = intensity_diffs(step_db, fly_db)
            shown = (
                f"{100 * diffs[0][0]:.2f}/{100 * diffs[0][1]:.1f} % → {100 * diffs[1][0]:.2f}/{100 * diffs[1][1]:.1f} %"
                if diffs
                else "—"
            )
            bound = fly_estimate(build(cfg), cfg).bound_s
            rings = [p for p in points if p.kind == "measure" and p.target_gamma not in (0.0, 180.0)]
            on_fly = sum("fly" in p.flags for p in rings)
            d = fly["flux_lm"] - step["flux_lm"]
            u = math.hypot(fly["flux_u_lm"], step["flux_u_lm"])
            name = "file:elliptical.ies" if lum.startswith("file:") else lum
            print(
                f"{name:24} {step['rig_time_s']:8.1f} {fly['rig_time_s']:8.1f} "
                f"{fly['rig_time_s'] / step['rig_time_s']:9.2f} {bound:8.1f} {fly['rig_time_s'] / bound:10.2f} "
                f"{step['flux_lm']:8.1f}±{step['flux_u_lm']:<5.1f} {fly['flux_lm']:8.1f}±{fly['flux_u_lm']:<5.1f} "
                f"{abs(d) / u:6.2f} {on_fly:3d}/{len(rings)}  {shown}"
            )
        print(
            "targets: fly/step ≤ 0.4, fly/bound ≤ 1.2, flux within 0.3 % and within the stated u, "
            "intensity RMS ≤ 1 % where I ≥ 5 % of the maximum"
        )
        print(f"wall time: {sum(WALL):.1f} s for {len(WALL)} scans ({sum(WALL) / max(len(WALL), 1):.1f} s each)")
        if not args.no_narrow:
            narrow_case(Path(tmp), args.speedup)


if __name__ == "__main__":
    main()
