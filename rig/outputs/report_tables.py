"""The report's pages a customer reads first: the summary page, the intensity table, the luminance
table, and the event log reduced to what a customer needs (every event stays in ``rig show --json``).

Each function returns the document's blocks (:mod:`goniorig.outputs.document`), from data the report
already computed: nothing here reads the store.
"""

from __future__ import annotations

import math

from goniorig.outputs.document import Block, Figure, Heading, Summary, para, table
from goniorig.photometry.distribution import Distribution
from goniorig.photometry.quantities import intensity_at

#: the C planes of the intensity table (deg): the main planes and the diagonals
INTENSITY_PLANES = (0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0)
#: the luminance table: the C planes and the γ angles designers use (EN 12464-1's glare-limiting
#: angles 65°–85° and below)
LUMINANCE_PLANES = (0.0, 45.0, 90.0)
LUMINANCE_GAMMAS = (45.0, 55.0, 65.0, 75.0, 85.0)
#: event kinds a customer's copy keeps; the rest (retries, faults recovered) are counted
CUSTOMER_EVENTS = ("stabilisation", "electrical", "light", "interrupt", "reconnect", "end")


def summary_page(name: str, run_id: str, figures: list[tuple[str, str]], polar: Figure) -> Summary:
    """The first page: the luminaire, its key figures (label, value) and the polar diagram."""
    return Summary(
        (
            Heading(1, name),
            para(f"Photometric test report, run {run_id}", small=True),
            table(figures, ["quantity", "value"]),
            polar,
        )
    )


def intensity_table(dist: Distribution) -> list[Block]:
    """Luminous intensity (cd) by C plane (:data:`INTENSITY_PLANES`) and γ (the distribution's own
    γ nodes up to 90°, or to 180° where it has light above), by its interpolant."""
    g = dist.gamma_deg
    top = 180.0 if float(g[-1]) > 90.0 else 90.0
    gammas = [float(x) for x in g if x <= top + 1e-9]
    if len(gammas) > 37:  # a fine grid: every 5°
        gammas = [x for x in gammas if abs(x / 5.0 - round(x / 5.0)) < 1e-9]
    rows = [(f"{x:g}", *(round(float(intensity_at(dist, c, x)), 1) for c in INTENSITY_PLANES)) for x in gammas]
    return [
        Heading(2, "Intensity table"),
        para("Luminous intensity (cd) on the C planes, against γ (0° nadir)."),
        table(rows, ["γ (°)", *(f"C{c:g}" for c in INTENSITY_PLANES)]),
    ]


def projected_area_m2(lum, c_deg: float, gamma_deg: float) -> float | None:
    """The luminous opening's area seen from (C, γ) (m²): its bottom A_b cos γ plus its side
    A_s(C) sin γ, A_b = πD²/4 or L·W, A_s = H·D or H·(L|sin C| + W|cos C|) (C0 along the length).
    None without dimensions."""
    g, c = math.radians(gamma_deg), math.radians(c_deg)
    if lum.luminous_diameter_m > 0:
        bottom, side = math.pi * lum.luminous_diameter_m**2 / 4, lum.luminous_height_m * lum.luminous_diameter_m
    elif lum.luminous_length_m > 0 and lum.luminous_width_m > 0:
        bottom = lum.luminous_length_m * lum.luminous_width_m
        side = lum.luminous_height_m * (
            lum.luminous_length_m * abs(math.sin(c)) + lum.luminous_width_m * abs(math.cos(c))
        )
    else:
        return None
    area = bottom * max(math.cos(g), 0.0) + side * math.sin(g)
    return area if area > 0 else None


def luminance_table(dist: Distribution, lum) -> list[Block]:
    """Average luminance L = I / A(C, γ) (cd/m²) at the angles of :data:`LUMINANCE_GAMMAS` in the
    planes of :data:`LUMINANCE_PLANES`; without luminous dimensions, a line saying why not."""
    if projected_area_m2(lum, 0.0, 65.0) is None:
        return [
            Heading(2, "Luminance table"),
            para(
                "Not given: [luminaire] has no luminous dimensions, and the luminance is the intensity "
                "over the area it is seen from."
            ),
        ]
    rows = []
    for g in LUMINANCE_GAMMAS:
        cells = []
        for c in LUMINANCE_PLANES:
            a = projected_area_m2(lum, c, g)
            cells.append(round(float(intensity_at(dist, c, g)) / a) if a else "—")
        rows.append((f"{g:g}", *cells))
    return [
        Heading(2, "Luminance table"),
        para(
            "Average luminance (cd/m²) of the luminous opening, L = I / A(C, γ), A the opening's area seen "
            "from that direction."
        ),
        table(rows, ["γ (°)", *(f"C{c:g}" for c in LUMINANCE_PLANES)]),
    ]


def customer_events(events: list[dict]) -> list[Block]:
    """The event log a customer needs: the stabilisation, electrical, light-switching, interruption
    and end events; the retries and recovered faults as counts."""
    kept = [e for e in events if e["kind"] in CUSTOMER_EVENTS]
    counted: dict[str, int] = {}
    for e in events:
        if e["kind"] not in CUSTOMER_EVENTS:
            counted[e["kind"]] = counted.get(e["kind"], 0) + 1
    rest = ", ".join(f"{n} {k}" for k, n in sorted(counted.items()))
    note = f" Also {rest} events (every event: rig show RUN --json)." if rest else ""
    rows = [(f"{e['t']:.1f}" if e["t"] is not None else "", e["kind"], e["message"]) for e in kept]
    return [
        Heading(2, "Event log"),
        para(f"The run's events a test report needs.{note}"),
        table(rows, ["rig time (s)", "kind", "message"]),
    ]


def key_figures(rf, s: dict, colour, cfg, run) -> list[tuple[str, str]]:
    """The summary page's (quantity, value) rows: flux with U and k, beam and field angles, peak
    intensity, efficacy, colour where measured, the test's conditions."""
    b = rf.budget
    beam, fld = s["beam_angle_deg"], s["field_angle_deg"]

    def ang(v):
        return "—" if v is None else f"{v:.1f}°"

    rows = [
        ("luminous flux", f"{rf.flux_lm:.1f} lm"),
        ("expanded uncertainty", f"U = {b.expanded_lm:.1f} lm (k = {b.coverage_factor:.3g}, about 95 %)"),
        ("beam angle (IES, C0–C180 / C90–C270)", f"{ang(beam['C0-C180'])} / {ang(beam['C90-C270'])}"),
        ("field angle (IES, C0–C180 / C90–C270)", f"{ang(fld['C0-C180'])} / {ang(fld['C90-C270'])}"),
        ("maximum intensity", f"{s['max_cd']:.0f} cd"),
    ]
    if s.get("efficacy_lm_per_w") is not None:
        rows.append(("efficacy", f"{s['efficacy_lm_per_w']:.1f} lm/W at {rf.power_w:.2f} W"))
    if colour is not None and getattr(colour, "average", None):
        a = colour.average
        rows.append(("correlated colour temperature", f"{a['cct_k']:.0f} K (Δuv {a['duv']:+.4f})"))
    rows += [
        ("stabilised", "yes (IES LM-79 gate)" if rf.stabilised else "NO"),
        ("photometric distance", f"{cfg.arm.distance_m:g} m"),
        ("test lab", cfg.run.test_lab or "—"),
        ("date", run.created[:10]),
    ]
    return rows
