"""What a run's numbers cannot show by themselves: the warnings that go with them.

Each warning is ``{"code": …, "message": …}``, printed on stderr, listed in ``--json`` under
``"warnings"`` and in the report. Codes:

- ``uncalibrated``: no ``[photometer.calibration]`` in the config (:func:`calibration_warnings`);
  ``calibration_expired``: the run was made after the calibration's due date;
  ``calibration_range_missing``: points read in a range its ``range_factors`` do not hold;
- ``unstabilised``: the luminaire was not shown to be stable before the scan (gate off or timed
  out); its flux is normalised to the last reference and carries a stabilisation term;
- ``uplight_not_measured`` / ``downlight_not_measured``: the intensity at the edge of the scanned γ
  range is a material fraction (≥ 1 %) of the maximum, so light beyond it was not measured and the
  flux is a lower bound;
- ``near_field``: the photometric distance is below the configured multiple (EN 13032-1: 5) of the
  largest luminous dimension; the expected biases are those of a uniform Lambertian disk of that
  diameter (:mod:`rig.nearfield`): −r² / (r² + d²) on its axis, and a beam angle wider than the far
  field's 120°;
- ``fit_inadequate``: a fitted model does not describe the data (:mod:`rig.fit`);
- ``over_range``: readings beyond the meter's range (in every range it has), naming the points: the
  run has no total flux (:func:`rig.analysis.over_range_reason`);
- ``incomplete_run``: planned points not stored yet: no total flux until ``rig resume``;
- ``stray_light_uncorrected``: the run measured no zero level (no dark or shadowed points), so
  stray and ambient light are in every reading; the message states the bound
  (:func:`rig.analysis.stray_bound`) and what it could add to the flux;
- ``fly_fell_back``: an on-the-fly scan (``scan.mode = "fly"``) read a material share (more than
  :data:`FLY_REST_SHARE`) of its points at rest, not on the fly: no blur correction and no gain in
  time for them (:func:`points_at_rest`).

A run's *notes* say what could not be checked, without saying that anything is wrong (``"notes"`` in
``--json``, the report, the exports): ``near_field_unchecked``, when the luminous dimensions are not
known (no ``[luminaire]`` dimensions for a real run), so whether the distance is in the far field
could not be judged.
"""

from __future__ import annotations

import numpy as np

#: the intensity at the edge of the scanned range, as a fraction of the maximum, that is "material"
EDGE_FRACTION = 0.01
#: the share of a fly scan's points read at rest beyond which the run says it fell back
FLY_REST_SHARE = 0.10
LOWER_BOUND_CODES = ("uplight_not_measured", "downlight_not_measured")


def warning(code: str, message: str) -> dict:
    return {"code": code, "message": message}


def run_warnings(cfg, run, model, gammas: np.ndarray, i_cd: np.ndarray) -> list[dict]:
    """The warnings of a run, from its config, its stabilisation record and its intensities."""
    out = []
    st = cfg.scan.stabilisation
    if not model.stabilised:
        timed_out = any(g.verdict == "timeout" for g in run.gate)
        why = (
            f"the luminaire did not stabilise within {st.timeout_s:g} s"
            if timed_out
            else "the warm-up gate was off (scan.stabilisation.enabled = false)"
        )
        ext = getattr(model, "extrapolation", None)
        how = (
            f"it is extrapolated to the stabilised level by a warm-up model fitted to the run's references "
            f"(level = A + B exp(-t/tau), tau about {ext.tau_s:.0f} s; {100 * ext.remaining_rel:+.2f} % still to "
            "come after the last), and the budget's stabilisation term is that extrapolation's uncertainty"
            if ext is not None
            else "it is normalised to the run's last reference, and the budget carries a stabilisation term"
        )
        out.append(
            warning(
                "unstabilised",
                f"{why}: the flux was not measured on the stabilised luminaire (IES LM-79, CIE S 025); {how}",
            )
        )
    out += calibration_warnings(cfg, run)
    out += coverage_warnings(cfg.scan.gamma_span(), gammas, i_cd)
    nf = near_field_warning(cfg, known_size_m(cfg, run) or 0.0)
    if nf:
        out.append(nf)
    return out


def calibration_warnings(cfg, run) -> list[dict]:
    """``uncalibrated`` when the config holds no ``[photometer.calibration]`` (the readings are the
    meter's own; a simulated meter counts as calibrated only while the simulator gives it no error
    of its own), ``calibration_expired`` when the run was made after the calibration's ``due`` date."""
    cal = cfg.photometer.calibration
    source = getattr(run, "config_source", None) or {}
    if cal is None:
        s = cfg.sim
        exact = s.meter_calibration_error_rel == 0 and s.meter_spectral_error_rel == 0
        if source.get("sim") and exact and not any(s.meter_range_errors_rel.values()):
            return []
        return [
            warning(
                "uncalibrated",
                "no calibration of the photometer is in the config ([photometer.calibration]: factor, u_rel, "
                "certificate, due, f1_prime): the readings are the meter's own, so the flux is uncalibrated and "
                "only the meter's class bounds its error",
            )
        ]
    made = str(getattr(run, "created", "") or "")[:10]
    if cal.due is not None and made and made > cal.due.isoformat():
        cert = f" (certificate {cal.certificate})" if cal.certificate else ""
        return [
            warning(
                "calibration_expired",
                f"the photometer's calibration{cert} was due on {cal.due.isoformat()}, before this run ({made}): "
                "the factor applied may no longer hold; recalibrate, then rig integrate RUN --calibration FILE",
            )
        ]
    return []


def range_table_warning(cfg, points) -> dict | None:
    """``calibration_range_missing``: points were read in a range the calibration's ``range_factors``
    do not hold (their readings then carry the common factor alone)."""
    cal = cfg.photometer.calibration
    if cal is None:
        return None
    seen = {r.strip() for p in points for r in (p.range or "").split(",") if r.strip()}
    missing = cal.missing_ranges(seen)
    if not missing:
        return None
    n = sum(1 for p in points if set((p.range or "").split(",")) & set(missing))
    return warning(
        "calibration_range_missing",
        f"{n} points were read in range {', '.join(missing)}, which the calibration's range_factors do not hold: "
        "their readings carry the common factor alone",
    )


def points_at_rest(points) -> int:
    """The measurement points of a fly scan read at rest: stop-and-go, or in one window with the arm
    still (``fly_arc_deg`` 0), rather than in a window swept on the fly (an arc of either sign: a
    sweep runs either way)."""
    return sum(
        1
        for p in points
        if p.kind == "measure"
        and not ("fly" in p.flags and abs(float((p.extra or {}).get("fly_arc_deg") or 0.0)) > 0.0)
    )


def fly_warning(cfg, points) -> dict | None:
    """``fly_fell_back`` when a fly scan read more than :data:`FLY_REST_SHARE` of its points at rest."""
    if cfg.scan.mode != "fly":
        return None
    measured = [p for p in points if p.kind == "measure"]
    rest = points_at_rest(measured)
    if not measured or rest <= FLY_REST_SHARE * len(measured):
        return None
    return warning(
        "fly_fell_back",
        f"{rest} of {len(measured)} points ({100 * rest / len(measured):.0f} %) of this on-the-fly scan were read "
        "at rest: their window on the fly could not be used (a reply that could not be placed in the meter's "
        "windows, a hole in the arm's position stream, or a window the meter discarded for a range change; the "
        "event log names each point). They have no blur correction and saved no time; a fixed photometer range "
        "and a lighter-loaded host keep a fly scan on the fly",
    )


def stated_warnings(dist) -> list[dict]:
    """The warnings a file states of itself: an export of a run carries its run's warning codes in
    ``[_WARNING_CODES]`` (IES) or in the report-number text after "WARN" (EULUMDAT), and the
    messages in ``[_WARNINGS]``; read back, each is a warning again, said to come from the file."""
    return _stated(dist, "_WARNING_CODES", "_WARNINGS", "WARN")


def stated_notes(dist) -> list[dict]:
    """The notes a file states of itself (``[_NOTE_CODES]``, ``[_NOTES]``, or after "NOTE" in the
    EULUMDAT report number), as :func:`stated_warnings` reads its warnings."""
    return _stated(dist, "_NOTE_CODES", "_NOTES", "NOTE")


def _stated(dist, codes_key: str, text_key: str, word: str) -> list[dict]:
    kw = getattr(dist, "keywords", {}) or {}
    codes = [c.strip() for c in kw.get(codes_key, "").split(",") if c.strip()]
    test = kw.get("TEST", "")
    if not codes and f" {word} " in f" {test} ":
        after = test.split(f" {word} ", 1)[1]
        for other in (" WARN ", " NOTE "):  # the other list, when it follows
            after = after.split(other, 1)[0]
        codes = [c.strip() for c in after.split(",") if c.strip()]
    messages = {}
    for part in kw.get(text_key, "").split(" | "):
        code, _, text = part.partition(": ")
        if text:
            messages[code.strip()] = text.strip()
    return [
        warning(code, f"stated in the file (the run it was exported from): {messages.get(code, code)}")
        for code in codes
        if code.replace("_", "").isalnum()
    ]


def run_notes(cfg, run) -> list[dict]:
    """The notes of a run (what could not be checked): ``near_field_unchecked`` when its luminous
    size is not known (:func:`known_size_m`)."""
    if known_size_m(cfg, run) is not None:
        return []
    d, ratio = cfg.arm.distance_m, cfg.arm.min_distance_ratio
    return [
        warning(
            "near_field_unchecked",
            f"the luminous dimensions are not in the config ([luminaire] luminous_diameter_m, or "
            f"luminous_length_m and luminous_width_m): whether {d:g} m is in the far field (EN 13032-1: at least "
            f"{ratio:g} x the largest luminous dimension) could not be checked",
        )
    ]


def known_size_m(cfg, run) -> float | None:
    """The largest luminous dimension (m) of a run's luminaire, None if it is not known: the config's
    ``[luminaire]`` dimensions; for a simulated run without them, the simulator's own luminaire (it
    knows its disk's diameter, so a 1 m disk at 1 m is warned about as a real one entered in the
    config would be; 0 for a point-like model); None for a real run without them, or a simulated
    file luminaire gone since."""
    entered = cfg.luminaire.largest_dimension_m()
    if entered > 0:
        return entered
    source = getattr(run, "config_source", None) or {}
    if not source.get("sim"):
        return None
    from goniorig.scanning.luminaire_spec import parse_luminaire  # deferred: would load colour, scipy

    try:
        lum = parse_luminaire(cfg.sim.luminaire)
    except Exception:  # noqa: BLE001 - a file luminaire gone since: its size is not known
        return None
    return 2.0 * float(getattr(lum, "radius_m", 0.0))


def coverage_warnings(span: tuple[float, float], gammas: np.ndarray, i_cd: np.ndarray) -> list[dict]:
    """Light beyond the scanned γ range: the edge ring's largest intensity against the maximum."""
    lo, hi = span
    i_max = float(np.max(i_cd)) if i_cd.size else 0.0
    if i_max <= 0:
        return []
    out = []
    for edge, code, beyond, fix in (
        (hi, "uplight_not_measured", f"above γ = {hi:g}°", 'coverage = "sphere"'),
        (lo, "downlight_not_measured", f"below γ = {lo:g}°", "a γ range down to 0°"),
    ):
        if edge in (0.0, 180.0):
            continue
        ring = i_cd[np.abs(gammas - edge) < 1e-6]
        if not ring.size:
            continue
        frac = float(np.max(ring)) / i_max
        if frac >= EDGE_FRACTION:
            out.append(
                warning(
                    code,
                    f"the intensity at γ = {edge:g}° reaches {100 * frac:.0f} % of the maximum: light {beyond} was "
                    f"not measured, so the flux is a lower bound; scan with {fix}",
                )
            )
    return out


def near_field_warning(cfg, size_m: float = 0.0) -> dict | None:
    """A warning when d < ratio · D (D the largest luminous dimension, or ``size_m`` when the config
    gives none), with the expected bias."""
    big = cfg.luminaire.largest_dimension_m() or size_m
    d = cfg.arm.distance_m
    ratio = cfg.arm.min_distance_ratio
    if big <= 0 or d >= ratio * big:
        return None
    from goniorig.photometry.nearfield import (  # deferred: would load scipy
        FAR_FIELD_BEAM_DEG,
        axis_bias,
        beam_angle_deg,
    )

    d_over_r = d / (0.5 * big)
    beam = beam_angle_deg(d_over_r)
    return warning(
        "near_field",
        f"the photometric distance {d:g} m is {d / big:.2g} × the largest luminous dimension {big:g} m, below "
        f"the far-field minimum of {ratio:g} × (EN 13032-1): expect about {100 * axis_bias(d_over_r):+.1f} % on "
        f"the axis and a beam angle {beam - FAR_FIELD_BEAM_DEG:.1f}° wider (a uniform Lambertian disk of that "
        f"diameter reads {beam:.1f}° for its far field's {FAR_FIELD_BEAM_DEG:g}°); "
        f"measure at {ratio * big:g} m or more",
    )


def resolution_warning(dist) -> dict | None:
    """``beam_unresolved`` when the brightest grid direction's neighbours (the next γ on the same C
    plane, and, off the poles, the next C planes on the same γ) are all below half of it: the beam's
    half-maximum lies between the nodes, so the grid cannot resolve it; its flux and beam angle
    depend on where the nodes happen to fall (a finer grid is needed). A beam that falls wholly
    between the nodes shows nothing to warn about: what is not sampled cannot be seen."""
    c_full, cd = dist.expanded()
    i, j = np.unravel_index(int(np.argmax(cd)), cd.shape)
    peak = float(cd[i, j])
    if peak <= 0:
        return None
    g = dist.gamma_deg
    near = [cd[i, k] for k in (j - 1, j + 1) if 0 <= k < g.size]
    if g[j] not in (0.0, 180.0) and c_full.size > 2:
        near += [cd[(i - 1) % c_full.size, j], cd[(i + 1) % c_full.size, j]]
    if near and max(near) < 0.5 * peak:
        dg = float(np.min(np.diff(g))) if g.size > 1 else 180.0
        dc = float(np.min(np.diff(c_full))) if c_full.size > 2 else None
        grid = f"{dc:g}° × {dg:g}°" if dc is not None else f"γ steps of {dg:g}°"
        return warning(
            "beam_unresolved",
            f"the brightest direction (C {c_full[i]:g}°, γ {g[j]:g}°) has no neighbour on the grid above half "
            f"of it: the beam is narrower than the grid ({grid}), so its flux and beam angle are not resolved; "
            "measure with a finer grid",
        )
    return None


def halving_warning(dist) -> dict | None:
    """``grid_too_coarse_for_u`` for a Type B or A file whose grid, halved along an angle, no longer
    resolves the distribution (:func:`rig.systems.halving_unresolved`): the grid cannot show its own
    error by halving, so the flux's discretisation u rests on the spread of the admissible rules on
    the full grid alone. None for a Type C distribution or a grid that halves cleanly."""
    native = dist.extra.get("native") if isinstance(dist.extra, dict) else None
    if not native:
        return None
    from goniorig.photometry.systems import HALVING_RESOLVES_REL, halving_unresolved  # deferred: would load scipy

    bad = halving_unresolved(native["system"], native["horizontal"], native["vertical"], native["cd"])
    if not bad:
        return None
    what = "; ".join(f"{name} steps of {step:g} deg, halved, move the flux by {100 * r:.0f} %" for name, step, r in bad)
    return warning(
        "grid_too_coarse_for_u",
        f"the grid is too coarse to judge its own error by halving ({what}; more than "
        f"{100 * HALVING_RESOLVES_REL:g} % means the halved grid misses the beam): the flux's uncertainty rests on "
        "the spread of the admissible interpolants on the full grid alone; measure with a finer grid",
    )


def stray_light_warning(bound: dict, c_offset: float, phi: float) -> dict:
    """``stray_light_uncorrected``, with how much the flux could be high by: the bound times the
    flux per lux of offset (see :func:`rig.analysis.stray_bound`)."""
    b = bound["offset_lx"]
    at = (
        f"the meter's resolution, {b:.3g} lx (the dimmest ring, γ {bound['gamma_deg']:g}°, reads "
        f"{bound['ring_lx']:.3g} lx)"
        if b > bound["ring_lx"]
        else f"the dimmest ring's reading, {b:.3g} lx (γ {bound['gamma_deg']:g}°)"
    )
    lm = c_offset * b
    return warning(
        "stray_light_uncorrected",
        f"stray and ambient light are not subtracted (no dark reading): an offset in every reading of up "
        f"to {at} could raise the flux by up to {lm:.3g} lm ({100 * lm / phi:.2g} %), carried in the "
        "budget as a bound; measure the zero level with scan.dark_points (and scan.shadow_points for "
        "the room's reflections)",
    )
