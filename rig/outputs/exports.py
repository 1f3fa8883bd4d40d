"""What leaves the lab: a stored run as IES/LDT (resampled onto a standard grid, absolute photometry,
with the rig's metadata), or as CSV/JSON carrying every raw point with its flags and uncertainty.

Files are written to a temporary name and renamed into place, so a failure never leaves a partial
file behind.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from goniorig.analysis.reduction import RunFlux, drift_model, intensities, run_flux
from goniorig.config import run_config
from goniorig.errors import DataError, ParameterError, UsageError
from goniorig.files import check_destination, write_atomic
from goniorig.outputs.formats import WRITERS
from goniorig.photometry.distribution import Distribution, Symmetry
from goniorig.photometry.quantities import intensity_at
from goniorig.records import RunData, RunRow

#: the photometric formats (:data:`rig.formats.WRITERS`), then the raw point tables
FORMATS = (*WRITERS, "csv", "json")
SUFFIXES = {**{name: w.suffix for name, w in WRITERS.items()}, "csv": ".csv", "json": ".json"}


def run_distribution(run: RunRow, rf: RunFlux, grid: tuple[float, float] | None = None) -> tuple[Distribution, bool]:
    """The run's intensities on a C-γ grid (ΔC, Δγ), and whether they were resampled."""
    dist = rf.distribution
    if dist is None:
        raise DataError(f"run {run.run_id}: not every grid point is good, so it cannot be put on a grid")
    if grid is None:
        return dist, False
    dc, dg = grid
    if abs(360.0 / dc - round(360.0 / dc)) > 1e-9 or abs(90.0 / dg - round(90.0 / dg)) > 1e-9:
        raise UsageError(f"grid {dc:g}x{dg:g}: ΔC must divide 360° and Δγ 90°")
    lo, hi = dist.gamma_deg[0], dist.gamma_deg[-1]
    c = np.arange(0.0, 360.0 - 1e-9, dc)
    g = np.arange(lo, hi + 1e-9, dg)
    same = np.allclose(c, dist.c_deg) if c.size == dist.c_deg.size else False
    if same and g.size == dist.gamma_deg.size and np.allclose(g, dist.gamma_deg):
        return dist, False
    cc, gg = np.meshgrid(c, g, indexing="ij")
    return Distribution(c, g, intensity_at(dist, cc, gg), Symmetry.NONE), True


def symmetrise(dist: Distribution, symmetry: str) -> tuple[Distribution, float]:
    """The distribution averaged into a symmetry (axial, bilateral, quadrant), and the RMS residual
    of the original about it, relative to the maximum intensity."""
    c, v = dist.expanded()
    if symmetry == "axial":
        mean = v.mean(axis=0, keepdims=True)
        sym = Distribution([0.0], dist.gamma_deg, mean, Symmetry.AXIAL)
    elif symmetry in ("bilateral", "quadrant"):
        keep = c <= (180.0 if symmetry == "bilateral" else 90.0) + 1e-9
        rows = []
        for ci in c[keep]:
            partners = {ci % 360, (360 - ci) % 360}
            if symmetry == "quadrant":
                partners |= {(180 - ci) % 360, (180 + ci) % 360}
            idx = [int(np.argmin(np.abs(((c - p) + 180) % 360 - 180))) for p in partners]
            rows.append(v[idx].mean(axis=0))
        sym = Distribution(
            c[keep],
            dist.gamma_deg,
            np.array(rows),
            Symmetry.BILATERAL if symmetry == "bilateral" else Symmetry.QUADRANT,
        )
    else:
        raise UsageError(f"symmetry must be axial, bilateral or quadrant, got '{symmetry}'")
    _, sv = sym.expanded()
    residual = float(np.sqrt(np.mean((v - sv) ** 2)) / max(float(np.max(v)), 1e-300))
    return sym, residual


def simulated(run: RunRow) -> bool:
    """Whether the run was measured on the simulated rig (``rig scan --sim``, the API's ``sim=True``)."""
    return bool((run.config_source or {}).get("sim"))


def luminaire_name(run: RunRow) -> str:
    """What a run's diagrams and report are titled with: ``[luminaire]`` manufacturer and catalogue
    number, else ``[run] luminaire``, else the simulated luminaire's spec, else the run."""
    cfg = run_config(run)
    named = " ".join(x for x in (cfg.luminaire.manufacturer, cfg.luminaire.catalogue_number) if x)
    return named or cfg.run.luminaire or run.luminaire or f"run {run.run_id}"


def keywords(run: RunRow, rf: RunFlux) -> dict[str, str]:
    """The IES keywords of a run's export (the EULUMDAT header takes its fields from them): [TEST],
    [TESTLAB] and [ISSUEDATE] from ``[run]`` (``test``, ``test_lab``, ``issue_date``; else the run id,
    "unknown" and the run's date), the luminaire, the rig's metadata in ``[_...]`` keywords; a
    simulated run says so in [TESTLAB], ``[_SIMULATED]`` and a ``simulated`` note."""
    cfg = run_config(run)
    meta, lum = cfg.run, cfg.luminaire
    sim = simulated(run)
    lab = meta.test_lab or ("none: goniorig's simulated rig" if sim else "unknown")
    out = {
        "TEST": meta.test or run.run_id,
        "TESTLAB": lab,
        "ISSUEDATE": meta.issue_date or run.created[:10],
        "MANUFAC": lum.manufacturer or "unknown",
        "LUMINAIRE": meta.luminaire or run.luminaire,
        "TESTDATE": run.created[:10],
        "_C0_REFERENCE": cfg.arm.c0_reference,
        "_DISTANCE_M": f"{cfg.arm.distance_m:g}",
        "_METER": f"{cfg.photometer.driver} (DIN 5032-7 class {cfg.photometer.meter_class})",
        "_INPUT_WATTS_SOURCE": "power meter" if rf.power_w else "none",
        "_SOFTWARE": run.software,
        "_STABILISED": "yes (IES LM-79 / CIE S 025 gate)"
        if rf.stabilised
        else "NO: the luminaire was not shown stable",
    }
    if lum.catalogue_number:
        out["LUMCAT"] = lum.catalogue_number
    if rf.budget is not None and rf.flux_lm is not None:
        b = rf.budget
        out["_FLUX"] = (
            f"{rf.flux_lm:.1f} lm, expanded uncertainty U = {b.expanded_lm:.1f} lm (k = {b.coverage_factor:.3g}, "
            f"95 %); repeatability {rf.flux_u_lm:.1f} lm (k = 1)"
        )
        out["_DATEUSER"] = f"{run.created[:10]} U={b.expanded_lm:.1f}lm k={b.coverage_factor:.3g}"
    cal = cfg.photometer.calibration
    out["_CALIBRATION"] = (
        f"certificate {cal.certificate or 'unnamed'}, factor {cal.factor:.6g}, "
        f"calibrated {cal.calibrated_on or '?'}, due {cal.due or '?'}, serial {cal.serial or '?'}"
        if cal
        else "none: uncalibrated"
    )
    if rf.warnings:
        # the codes on a line of their own, so that a reader (rig integrate) can say them again
        out["_WARNING_CODES"] = ", ".join(w["code"] for w in rf.warnings)
        out["_WARNINGS"] = " | ".join(f"{w['code']}: {w['message']}" for w in rf.warnings)
    notes = list(rf.notes)
    if sim:
        spec = cfg.sim.luminaire
        what = f"a computer simulation by goniorig's simulated rig (luminaire {spec}), not a measurement"
        out["_SIMULATED"] = f"yes: {what}"
        notes.insert(0, {"code": "simulated", "message": f"the data are {what}"})
    if notes:  # what could not be checked (rig.checks.run_notes), apart from what went wrong
        out["_NOTE_CODES"] = ", ".join(w["code"] for w in notes)
        out["_NOTES"] = " | ".join(f"{w['code']}: {w['message']}" for w in notes)
    return out


def luminous_dimensions(run: RunRow) -> dict:
    """The luminous opening for the file headers: IES width/length/height in m (a round opening as
    negative width and length = −diameter, LM-63), and the LDT header lines 16–21 in mm."""
    lum = run_config(run).luminaire
    dia, length, width, height = (
        lum.luminous_diameter_m,
        lum.luminous_length_m,
        lum.luminous_width_m,
        lum.luminous_height_m,
    )
    if dia > 0:
        ies = {"width": -dia, "length": -dia, "height": height, "units": 2}
        ldt = {16: 1000 * dia, 17: 0.0}
    else:
        ies = {"width": width, "length": length, "height": height, "units": 2}
        ldt = {16: 1000 * length, 17: 1000 * width}
    ldt.update({k: 1000 * height for k in (18, 19, 20, 21)})
    return {"ies": ies, "ldt": ldt}


#: the most intensities an export's grid may hold (1° × 1° over the sphere: 65,341)
MAX_EXPORT_VALUES = 200_000


def check_system_step(step_deg: float) -> None:
    """A Type B/A grid step (deg) that divides 90° and keeps the H × V grid within
    :data:`MAX_EXPORT_VALUES` (its (180/step + 1)² values; at least 0.45°), checked before any work."""
    if not (math.isfinite(step_deg) and 0 < step_deg <= 45):
        raise ParameterError("system_step_deg", f": {step_deg:g}° must be a step in (0, 45]° that divides 90°")
    side = 180.0 / step_deg + 1  # angles on each of H and V (finite: the step is at most 45°)
    if side * side > MAX_EXPORT_VALUES:
        shown = f"{side * side:,.0f}" if side < 1e9 else "more than 10¹⁸"
        raise UsageError(
            f"--system-step {step_deg:g}° gives {shown} intensities; an export holds at most "
            f"{MAX_EXPORT_VALUES:,} (steps of 0.5° or more)"
        )
    if abs(90 / step_deg - round(90 / step_deg)) > 1e-9:
        raise ParameterError("system_step_deg", f": {step_deg:g}° must divide 90°")


def export_run(  # noqa: C901 (the checks of an export request, each a one-line refusal, before any file is written)
    data: RunData,
    fmt: str,
    out: str | Path,
    grid: tuple[float, float] | None = (15.0, 5.0),
    symmetry: str | None = None,
    system: str = "C",
    system_step_deg: float = 2.5,
    flux: Callable[[], RunFlux] | None = None,
) -> dict:
    """Write one export of a run read once (``data``, already calibrated where asked); returns what
    was written (and the symmetrisation residual). ``flux``: the run's flux where the caller has it
    (:meth:`goniorig.api.RunSnapshot.flux`), asked for only once the request has been checked; else
    it is computed here (:func:`goniorig.analysis.reduction.run_flux`).

    ``system`` "B" or "A" writes an IES file of photometric type 2 or 3 (floodlights: rig.systems),
    resampled from the run's C-γ distribution onto H and V (or A and α) from −90° to 90° in steps of
    ``system_step_deg``."""
    if fmt not in FORMATS:
        raise UsageError(f"unsupported format '{fmt}'; use one of {', '.join(FORMATS)}")
    if system not in ("C", "B", "A"):
        raise ParameterError("system", f": '{system}' is not a photometric system; use C, B or A")
    if system != "C" and fmt not in ("ies", "ies2002"):
        raise ParameterError("system", f" {system}: only an IES file (ies or ies2002) carries Type {system} photometry")
    if system != "C":
        check_system_step(system_step_deg)
    out = Path(out)
    if out.suffix.lower() != SUFFIXES[fmt]:
        raise UsageError(f"{out}: a {fmt} export needs the extension {SUFFIXES[fmt]}")
    check_destination(out)
    run, points = data.run, data.points
    if not points:
        raise DataError(f"run {data.run_id} has no measured points")
    rf = flux() if flux is not None else run_flux(run, points)
    info: dict = {"file": str(out), "format": fmt, "flux_lm": rf.flux_lm}
    if not rf.complete:
        if fmt not in ("csv", "json"):
            raise DataError(
                f"{rf.null_reason}; a {fmt} file needs the whole distribution (csv and json export the raw points)"
            )
        info["flux_null_reason"] = rf.null_reason
    if fmt in ("csv", "json"):
        write_atomic(out, _raw(run, points, rf, fmt).encode("utf-8"))
        return info
    dist, resampled = run_distribution(run, rf, grid)
    if symmetry:
        dist, residual = symmetrise(dist, symmetry)
        info["symmetry"] = symmetry
        info["symmetry_residual"] = residual
    dims = luminous_dimensions(run)
    extra = {**dist.extra, **dims["ies"]}
    header = dict(extra.get("header") or {}) if isinstance(extra.get("header"), dict) else {}
    extra["header"] = {**header, **dims["ldt"]}
    kw = keywords(run, rf)
    if simulated(run) and (resampled or symmetry):  # its file generation type says simulation only
        kw["_RESAMPLED"] = "yes: the simulated run's values were " + (
            f"symmetrised ({symmetry})" if symmetry and not resampled else "interpolated onto the grid written"
        )
    dist = replace(dist, input_watts=rf.power_w, keywords=kw, extra=extra)
    info["resampled"] = resampled
    if system != "C":
        from goniorig.outputs.formats.ies import (  # deferred: would load scipy
            FILEGEN_SIMULATION,
            ies_text_ab,
            resampled_ab,
        )
        from goniorig.photometry.systems import flux_hv  # deferred: would load scipy

        h, v, cd = resampled_ab(dist, system, system_step_deg)  # once: for the file and its flux
        version = "2019" if fmt == "ies" else "2002"
        gen = FILEGEN_SIMULATION if simulated(run) else None  # else interpolated (resampled onto B/A)
        text = ies_text_ab(dist, system, version=version, grid=(h, v, cd), filegen=gen)
        write_atomic(out, text.encode("ascii"))
        info.update(system=system, resampled=True, system_flux_lm=flux_hv(system, h, v, cd))
        return info
    writer = WRITERS[fmt]
    text = writer.text(dist, bool(resampled or symmetry), simulated(run))
    write_atomic(out, text.encode(writer.encoding))
    return info


def _raw(run: RunRow, points, rf: RunFlux, fmt: str) -> str:
    model = drift_model(run, points)  # the one the intensities beside it are corrected by
    dirs, i_cd, u_cd, good, _, _, _ = intensities(run, points, model)
    cd = {p.index: (float(i), float(u)) for p, i, u in zip(good, i_cd, u_cd, strict=True)}
    rows = []
    for p in points:
        i, u = cd.get(p.index, (None, None))
        rows.append(
            {
                "index": p.index,
                "kind": p.kind,
                "target_c_deg": p.target_c,
                "target_gamma_deg": p.target_gamma,
                "c_deg": p.c,
                "gamma_deg": p.gamma,
                "t_start_s": p.t_start,
                "t_end_s": p.t_end,
                "lux_mean": p.lux_mean,
                "lux_std": p.lux_std,
                "lux_u": (p.lux_std / math.sqrt(p.n_ok)) if p.lux_std is not None and p.n_ok else None,
                "n_ok": p.n_ok,
                "n_samples": len(p.samples),
                "range": p.range,
                "flags": list(p.flags),
                "power_w": p.power_w,
                # the drift correction applied: the reading (less the dark level) was divided by this
                "drift": float(model.at(0.5 * (p.t_start + p.t_end), p.session)),
                "reference_ratio": p.drift,  # the executor's ratio of the last reference to the first
                "intensity_cd": i,
                "intensity_u_cd": u,
                "samples": [{"lux": s.lux, "ok": s.ok, "flags": list(s.flags), "t_s": s.t} for s in p.samples],
            }
        )
    if fmt == "json":
        return json.dumps(
            {
                "run": {
                    **run.summary(),
                    "config_hash": run.config_hash,
                    "software": run.software,
                    "flux_lm": rf.flux_lm,
                    "flux_u_lm": rf.flux_u_lm,
                    "flux_U_lm": rf.budget.expanded_lm if rf.budget else None,
                    "coverage_factor": rf.budget.coverage_factor if rf.budget else None,
                    "flux_null_reason": rf.null_reason,
                    "flux_zone": rf.zone,
                },
                "config": run.config,
                "points": rows,
            },
            indent=1,
        )
    buf = io.StringIO()
    fields = [k for k in rows[0] if k != "samples"] + ["sample_lux"]
    w = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n")
    w.writeheader()
    for r in rows:
        flat = {k: v for k, v in r.items() if k != "samples"}
        flat["flags"] = ";".join(flat["flags"])
        flat["sample_lux"] = ";".join("" if s["lux"] is None else f"{s['lux']:.6g}" for s in r["samples"])
        w.writerow(flat)
    return buf.getvalue()
