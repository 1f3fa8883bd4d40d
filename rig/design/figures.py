"""A distribution's figures, as ``rig integrate`` reports them: the stated flux with its
uncertainty (in the file's own photometric system), zones, beam and field angles, the CIE flux code,
the efficacy and the designers' tables (CU, spacing criterion, UGR, BUG).

It composes the layers below it (:mod:`goniorig.photometry.quantities` for the flux and angles,
:mod:`goniorig.photometry.systems` for Type B and A files, the design tables, :mod:`goniorig.analysis.checks` for what a
figure cannot be trusted for); none of those imports it.
"""

from __future__ import annotations

import numpy as np

from goniorig.analysis.checks import halving_warning, resolution_warning, stated_notes, stated_warnings
from goniorig.design.bug import bug_rating
from goniorig.design.cu import cu_table
from goniorig.design.opening import opening_of
from goniorig.design.spacing import spacing_criterion
from goniorig.design.ugr import ugr_table
from goniorig.photometry.distribution import Distribution
from goniorig.photometry.quantities import (
    FluxResult,
    beam_angles,
    cie_flux_code,
    coverage_gap,
    efficacy,
    flux,
    zonal_lumens,
    zonal_percent,
)
from goniorig.photometry.systems import flux_hv_u, resample_to_c


def stated_flux(dist: Distribution, fr: FluxResult | None = None) -> tuple[float, float | None, str]:
    """(Φ (lm), its standard uncertainty u (lm) or None, photometric system) as ``rig integrate``
    states them. A Type C distribution: :func:`flux`. A Type B or A file: its flux in its own angles
    (:func:`rig.systems.flux_hv`), u from :func:`rig.systems.flux_hv_u` (the spread of the admissible
    rules on its native grid, the C-γ resampling among them)."""
    fr = fr if fr is not None else flux(dist)
    native = dist.extra.get("native") if isinstance(dist.extra, dict) else None
    if not native:
        return fr.flux_lm, fr.u_lm, "C"
    system = native["system"]

    def c_gamma(h, v, cd):
        c, g = dist.c_deg, dist.gamma_deg
        return flux(Distribution(c, g, resample_to_c(system, h, v, cd, c, g), dist.symmetry)).flux_lm

    phi, u, _ = flux_hv_u(system, native["horizontal"], native["vertical"], native["cd"], c_gamma)
    return phi, u, system


def summary(dist: Distribution, opening=None) -> dict:
    """Everything ``rig integrate`` reports, as a JSON-ready dict (see the README for the keys).

    A distribution that does not cover its hemisphere (:func:`coverage_gap`) has no total flux: the
    flux keys are null, ``flux_null_reason`` says why, and ``flux_zone`` states the flux of the γ range
    it does cover, labelled as that zone's only. ``opening``: the luminous opening
    (:class:`rig.opening.Opening`) for the UGR table, else the one the file states.
    """
    gap = coverage_gap(dist)
    if gap is not None:
        return _partial_summary(dist, gap)
    fr = flux(dist)
    ies = beam_angles(dist, "IES", fr.mode)
    cie = beam_angles(dist, "CIE", fr.mode)
    phi, u_phi, system = stated_flux(dist, fr)
    # a Type B or A file's total is its own angles'; its split below and above γ = 90° comes from the
    # C-γ resampling, scaled to that total so that down + up is the flux stated
    down = fr.down_lm * (phi / fr.flux_lm) if system != "C" and fr.flux_lm > 0 else fr.down_lm
    return {
        "photometric_system": system,
        "flux_lm": phi,
        "flux_u_lm": u_phi,
        "flux_down_lm": down,
        "flux_up_lm": phi - down if system != "C" else fr.up_lm,
        "max_cd": float(np.max(dist.cd)),
        "beam_angle_deg": ies.beam,
        "field_angle_deg": ies.field,
        "beam_angle_cie_deg": cie.beam,
        "field_angle_cie_deg": cie.field,
        "angle_notes": {
            **{f"IES {k}": r for k, r in ies.reasons.items()},
            **{f"CIE {k}": r for k, r in cie.reasons.items()},
        },
        "zonal_lm": zonal_lumens(fr),
        "zonal_percent": zonal_percent(zonal_lumens(fr), fr.flux_lm, dist.lamp_lumens),
        "cie_flux_code": cie_flux_code(fr, dist.lamp_lumens),
        "efficacy_lm_per_w": efficacy(fr.flux_lm, dist.input_watts),
        **designer_tables(dist, fr, opening),
        **_described(dist, fr),
        "flux_null_reason": None,
        "flux_zone": None,
        "warnings": [w for w in (resolution_warning(dist), halving_warning(dist)) if w] + stated_warnings(dist),
        "notes": stated_notes(dist),
    }


def designer_tables(dist: Distribution, fr: FluxResult, opening=None) -> dict:
    """The tables lighting designers use: ``cu_table`` (:mod:`rig.cu`), ``spacing_criterion`` (the
    printed tables' convention; ``spacing_criterion_both_halves`` the other, :mod:`rig.spacing`),
    ``ugr_table`` (:mod:`rig.ugr`; null, with ``ugr_null_reason``, without a luminous area) and
    ``bug_rating`` (:mod:`rig.bug`)."""
    reference = dist.lamp_lumens if dist.lamp_lumens and dist.lamp_lumens > 0 else fr.flux_lm
    sc, sc_notes = spacing_criterion(dist)
    sc_halves, _ = spacing_criterion(dist, "both_halves")
    opening = opening if opening is not None else opening_of(dist)
    why = None
    if opening is None:
        why = "no luminous opening is known (enter [luminaire] luminous_length_m/width_m or diameter_m)"
    elif fr.down_lm <= 0:
        why = "the luminaire sends no light down, so no glare in the standard rooms"
    return {
        "cu_table": cu_table(fr.zone, reference),
        "spacing_criterion": sc,
        "spacing_criterion_notes": sc_notes,
        "spacing_criterion_both_halves": sc_halves,
        "ugr_table": ugr_table(dist, fr.zone, fr.flux_lm, opening) if why is None else None,
        "ugr_null_reason": why,
        "bug_rating": bug_rating(dist, fr.zone, fr.flux_lm),
    }


def _described(dist: Distribution, fr: FluxResult) -> dict:
    """What a summary says of the file itself: its lamp and power data, symmetry, grid, interpolant."""
    return {
        "input_watts": dist.input_watts,
        "lamp_lumens": dist.lamp_lumens,
        "symmetry": str(dist.symmetry),
        "interpolation": fr.mode,
        "n_c": int(dist.c_deg.size),
        "n_gamma": int(dist.gamma_deg.size),
    }


def _partial_summary(dist: Distribution, gap: str) -> dict:
    fr = flux(dist)
    lo, hi = float(dist.gamma_deg[0]), float(dist.gamma_deg[-1])
    nulls = (
        "flux_lm",
        "flux_u_lm",
        "flux_down_lm",
        "flux_up_lm",
        "zonal_lm",
        "zonal_percent",
        "cie_flux_code",
        "efficacy_lm_per_w",
        "cu_table",
        "spacing_criterion",
        "spacing_criterion_both_halves",
        "ugr_table",
        "bug_rating",
    )
    return {
        **dict.fromkeys(nulls),
        "flux_null_reason": gap,
        "spacing_criterion_notes": {},
        "ugr_null_reason": gap,
        "flux_zone": {
            "gamma_deg": [lo, hi],
            "flux_lm": fr.flux_lm,
            "flux_u_lm": fr.u_lm,
            "label": f"flux of the measured zone γ {lo:g}–{hi:g}° only, not the luminaire's total",
        },
        "max_cd": float(np.max(dist.cd)),
        **_described(dist, fr),
        "warnings": [{"code": "partial_coverage", "message": gap}],
    }
