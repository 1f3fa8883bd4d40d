"""A self-contained HTML report of a run: metadata, flux and its uncertainty budget, zonal lumens,
flux code, beam/field angles and efficacy, the fit and its model comparison, every diagram (inlined
as base64 PNG), and the event log. Nothing is fetched from the network when it is opened.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from goniorig.analysis.fit import PRIORS_TEXT
from goniorig.config import RigConfig, run_config
from goniorig.design.figures import summary
from goniorig.design.opening import opening_from_config
from goniorig.files import file_stem, write_atomic
from goniorig.outputs import diagrams
from goniorig.outputs import report_tables as tables
from goniorig.outputs.document import (
    Block,
    Document,
    Figure,
    Heading,
    Notice,
    Notices,
    Text,
    figure,
    para,
    table,
    to_html,
)
from goniorig.outputs.exports import luminaire_name
from goniorig.outputs.report_design import design_sections
from goniorig.photometry.quantities import beam_angles
from goniorig.records import RunData

if TYPE_CHECKING:  # types only: the report receives these, it does not make them
    from goniorig.analysis.colour import RunColour
    from goniorig.analysis.reduction import RunFlux


class Fitted(Protocol):
    """What the report reads of a fit (the library's FitOutcome; the report imports no API): the
    chosen model, its result and data, the summary's comparison and adequacy, and the warnings."""

    @property
    def chosen(self) -> str: ...

    @property
    def result(self) -> Any: ...

    @property
    def data(self) -> Any: ...

    @property
    def summary(self) -> Mapping[str, Any]: ...

    @property
    def warnings(self) -> list: ...


_CSS = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 62em; color: #222; line-height: 1.4 }
h1 { font-size: 1.6em } h2 { font-size: 1.25em; border-bottom: 1px solid #ccc; margin-top: 2em }
table { border-collapse: collapse; margin: 0.6em 0 } td, th { border: 1px solid #ccc; padding: 0.25em 0.6em }
th { background: #f3f3f3; text-align: left } td.n { text-align: right; font-variant-numeric: tabular-nums }
figure { margin: 1em 0 } figcaption { color: #555; font-size: 0.9em } img { max-width: 100%; border: 1px solid #eee }
.warn { color: #a40 } .small { color: #666; font-size: 0.85em }
.summary table td:first-child { width: 22em }
@media print {
  body { margin: 0; max-width: none; font-size: 10pt }
  .summary { break-after: page } .summary img { max-height: 120mm }
  figure img { max-height: 105mm; width: auto }  /* two diagrams to an A4 or Letter page */
  h2, h3 { break-after: avoid } tr, figure, img, li { break-inside: avoid }
  thead { display: table-header-group }
}
"""


def document(
    data: RunData,
    rf: RunFlux,
    fitted: Fitted,
    colour: RunColour | None,
    height_m: float = 3.0,
) -> Document:
    """The report of a run as a document (:mod:`goniorig.outputs.document`): the blocks both the HTML and
    the PDF are rendered from.

    Everything is handed over: the run as read once (``data``, calibrated where asked), its flux
    ``rf`` (complete, on its grid), the fit ``rig fit`` reports on the same readings and the colour
    over angle (None without a chroma meter). Nothing here reads the store or computes the flux."""
    run, points, run_id = data.run, data.points, data.run_id
    dist = rf.distribution
    assert dist is not None  # the caller refuses a run that is not whole on its grid
    if rf.power_w:
        dist = replace(dist, input_watts=rf.power_w)
    cfg = run_config(run)  # validated once per run row (goniorig.config.run_config)
    s = summary(dist, opening_from_config(cfg.luminaire))
    preferred, best, fit_data = fitted.chosen, fitted.result, fitted.data
    comparison = fitted.summary["comparison"]
    ad = {"adequate": fitted.summary["adequate"], "reasons": fitted.summary["adequacy_reasons"]}
    warnings = [*rf.warnings, *fitted.warnings, *(colour.warnings if colour else [])]
    events = data.events
    name, small = luminaire_name(run), f"run {run_id}"
    doc = Document(f"goniorig report {run_id}", css=_CSS)
    with tempfile.TemporaryDirectory() as tmp:
        first = Path(tmp) / "summary-polar.png"
        diagrams.polar(dist, first, title=name, subtitle=small)
        polar = figure(
            first.read_bytes(), "Goniometric diagram, cd/klm: C0–C180 solid, C90–C270 dashed; C0 and C90 to the right"
        )
    doc.add(
        tables.summary_page(name, run_id, tables.key_figures(rf, s, colour, cfg, run), polar),
        Heading(1, f"Photometric report — run {run_id}"),
    )
    flagged = sum(1 for p in points if p.flags)
    if warnings:
        doc.add(
            Heading(2, "Warnings", warn=True),
            Notices(tuple(Notice(w["code"], w["message"], warn=True) for w in warnings), "warnings"),
        )
    if rf.notes:  # what could not be checked (rig.checks.run_notes): not a fault, said all the same
        doc.add(Heading(2, "Notes"), Notices(tuple(Notice(w["code"], w["message"]) for w in rf.notes), "notes"))
    doc.add(
        Heading(2, "Run"),
        table(
            [
                ("status", run.status),
                ("created", run.created),
                ("luminaire", run.luminaire),
                ("operator", cfg.run.operator or "—"),
                ("test lab", cfg.run.test_lab or "—"),
                ("software", run.software),
                ("config hash", run.config_hash),
                ("C0 reference direction", cfg.arm.c0_reference),
                ("photometric distance (m)", cfg.arm.distance_m),
                ("grid (ΔC × Δγ)", cfg.scan.grid),
                ("coverage", cfg.scan.coverage),
                ("points planned / done / flagged", f"{run.points_planned} / {run.points_done} / {flagged}"),
                ("rig time (min)", run.rig_time_s / 60.0),
                ("meter", f"{cfg.photometer.driver}, class {cfg.photometer.meter_class}"),
            ]
        ),
    )
    doc.add(*_lm79_sections(run, cfg, rf, events))
    doc.add(*_flux_section(rf))
    if run.gate:
        doc.add(
            Heading(2, "Stabilisation record"),
            para(
                "Averaged readings at the reference direction before the scan (IES LM-79 / CIE S 025: "
                "stable when light and power change by less than the limit over the window)."
            ),
            table(
                [
                    (
                        g.session,
                        g.t,
                        g.lux_mean,
                        g.lux_se,
                        g.n,
                        g.power_w if g.power_w is not None else "—",
                        g.change_pct if g.change_pct is not None else "—",
                        g.change_u_pct if g.change_u_pct is not None else "—",
                        g.verdict,
                    )
                    for g in run.gate
                ],
                ["session", "rig time (s)", "lux", "SE (lx)", "n", "power (W)", "change (%)", "u (%)", "verdict"],
            ),
        )
    zones = s["zonal_lm"]
    pct = s.get("zonal_percent") or {}
    lamp = any((v or {}).get("lamp") is not None for v in pct.values())
    doc.add(
        Heading(2, "Zonal lumens"),
        table(
            [(z, lm, 100 * lm / s["flux_lm"], *((pct[z]["lamp"],) if lamp else ())) for z, lm in zones.items()],
            ["zone (°)", "lm", "% luminaire", *(("% lamp",) if lamp else ())],
        ),
    )
    code = " ".join(str(n) for n in s["cie_flux_code"])
    eff = s["efficacy_lm_per_w"]
    doc.add(
        Heading(2, "Beam, field, flux code, efficacy"),
        table(
            [
                (
                    plane,
                    s["beam_angle_deg"][plane],
                    s["field_angle_deg"][plane],
                    s["beam_angle_cie_deg"][plane],
                    s["field_angle_cie_deg"][plane],
                )
                for plane in ("C0-C180", "C90-C270")
            ],
            ["plane", "beam IES (°)", "field IES (°)", "beam CIE (°)", "field CIE (°)"],
        ),
        table(
            [
                ("CIE flux code", code),
                ("maximum intensity (cd)", s["max_cd"]),
                ("input power (W)", rf.power_w if rf.power_w else "— (no power meter)"),
                ("efficacy (lm/W)", eff if eff is not None else "—"),
            ]
        ),
    )
    doc.add(*tables.intensity_table(dist))
    doc.add(*tables.luminance_table(dist, cfg.luminaire))
    doc.add(*design_sections(s))
    if colour:
        doc.add(*_colour_section(colour))
    doc.add(*_fit_section(preferred, best, comparison, ad))
    doc.add(Heading(2, "Diagrams"), polar)  # the polar diagram drawn once, for the summary page too
    doc.add(*_diagrams(dist, best, fit_data, colour, name, small, height_m))
    doc.add(*tables.customer_events(events))
    return doc


def write_html(doc: Document, out_dir: str | Path, run_id: str) -> Path:
    """The document as ``report-RUN.html`` in ``out_dir`` (created if needed; the run id made safe
    for a file name, goniorig.files.file_stem); returns its path."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    out = out_dir / f"report-{file_stem(run_id)}.html"
    write_atomic(out, to_html(doc).encode("utf-8"))
    return out


def _flux_section(rf) -> list[Block]:
    """The luminous flux with its expanded uncertainty and the budget (JCGM 100:2008, CIE 198:2011)."""
    bud = rf.budget
    dof = "∞" if math.isinf(bud.dof_eff) else (f"{bud.dof_eff:.0f}" if bud.dof_eff < 1000 else "> 1000")
    epoch = f" at {rf.epoch_s:.0f} s of rig time" if rf.epoch_s is not None else ""
    text = para(
        Text(f"Φ = {rf.flux_lm:.1f} lm", bold=True, id="flux"),
        *((" ", Text("(a lower bound)", warn=True)) if rf.lower_bound else ()),
        ", ",
        Text(f"U = {bud.expanded_lm:.1f} lm", bold=True, id="flux-U"),
        f" (expanded uncertainty, coverage factor k = {bud.coverage_factor:.3g} for a coverage probability of "
        "about 95 %, ν",
        Text("eff", sub=True),
        f" = {dof}; JCGM 100:2008, CIE 198:2011); combined standard uncertainty {rf.flux_u_total_lm:.1f} lm; "
        f"repeatability of the measurement alone ± {rf.flux_u_lm:.1f} lm (k = 1). Method: {rf.method}. "
        "The luminaire was ",
        "stabilised" if rf.stabilised else Text("unstabilised", warn=True),
        f"; the drift correction refers to the {rf.epoch_source}{epoch}. {_zero_text(rf)}",
    )
    rows = [
        (
            c.name,
            c.quantity,
            f"{100 * c.u:.3g} %" if c.unit == "1" else f"{c.u:.3g} {c.unit}",
            f"{c.sensitivity:.4g}",
            c.u_lm,
            100 * c.u_lm / rf.flux_lm,
            c.type,
            c.distribution,
            "∞" if math.isinf(c.dof) else f"{c.dof:.0f}",
        )
        for c in bud.components
    ]
    rows.append(("combined", "u_c (k = 1)", "", "", bud.u_c, 100 * bud.u_c / rf.flux_lm, "", "", dof))
    rows.append(
        (
            "expanded",
            f"U, k = {bud.coverage_factor:.3g}",
            "",
            "",
            bud.expanded_lm,
            100 * bud.expanded_lm / rf.flux_lm,
            "",
            "",
            "",
        )
    )
    head = ["component", "input quantity", "u(x)", "c (lm per unit)", "u(Φ) (lm)", "u(Φ) (%)", "type"]
    head += ["distribution", "ν"]
    return [Heading(2, "Luminous flux"), text, table(rows, head)]


def _fit_section(preferred: str, best, comparison: dict, ad: dict) -> list[Block]:
    """The preferred model, its posterior, the model comparison and the priors."""
    params = [(k, v["median"], v["lo68"], v["hi68"], v["lo95"], v["hi95"]) for k, v in best.params.items()]
    verdict: tuple = (
        ("The model describes the data (flux, residual structure against γ and beam angle checked).",)
        if ad["adequate"]
        else (Text("The model does not describe the data: " + "; ".join(ad["reasons"]), warn=True),)
    )
    return [
        Heading(2, "Fit"),
        para(
            "Preferred model: ",
            Text(preferred, bold=True),
            " (",
            "converged" if best.converged else Text("NOT converged", warn=True),
            f", {best.chain.n_steps} steps, max τ {max(best.chain.tau):.1f}, acceptance "
            f"{best.chain.acceptance:.2f}; {len(best.residuals)} points beyond 3σ). ",
            *verdict,
        ),
        Heading(3, "Posterior"),
        table(params, ["parameter", "median", "68 % lo", "68 % hi", "95 % lo", "95 % hi"]),
        Heading(3, "Model comparison (PSIS-LOO, with WAIC)"),
        table(
            [
                (m, t["elpd_loo"], t["loo_delta"], t["loo_delta_se"], t["pareto_k_bad"], t["elpd_waic"], t["n_params"])
                for m, t in comparison.items()
                if not t.get("screened")
            ],
            ["model", "elpd (LOO)", "Δ", "SE of Δ", "k̂ > limit", "elpd (WAIC)", "parameters"],
        ),
        Heading(3, "Priors"),
        table(list(PRIORS_TEXT.items()), ["parameter", "prior"]),
    ]


def _diagrams(dist, best, fit_data, colour, name: str, small: str, height_m: float) -> list[Figure]:
    """Every diagram after the polar one, drawn as PNG."""
    figs = [
        (
            "cartesian",
            lambda p: diagrams.cartesian(dist, p, title=name, subtitle=small),
            "Intensity against γ in both plane pairs",
        ),
        (
            "isocandela",
            lambda p: diagrams.isocandela(dist, p, title=name, subtitle=small),
            "Isocandela contours, equal-area projection",
        ),
        (
            "isolux",
            lambda p: diagrams.isolux(dist, p, height_m, title=name, subtitle=small),
            f"Isolux on the floor, mounting height {height_m:g} m",
        ),
        ("fit", lambda p: diagrams.fit_plot(best, fit_data, p), "Measured intensities with the fitted model"),
        ("corner", lambda p: diagrams.corner_plot(best, p), "Posterior of the preferred model"),
    ]
    beams = beam_angles(dist, "IES").beam
    if beams["C0-C180"] is not None and beams["C90-C270"] is not None:
        figs.insert(
            3,
            (
                "cone",
                lambda p: diagrams.cone(dist, p, title=name, subtitle=small),
                "Cone diagram: the illuminance on the axis and the beam's pool at 1 to 5 m",
            ),
        )
    if colour:
        figs.append(
            (
                "cct",
                lambda p: diagrams.cct_plot(colour, p, title=name, subtitle=small),
                "Correlated colour temperature and Δu′v′ against γ",
            )
        )
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for kind, draw, caption in figs:
            path = Path(tmp) / f"{kind}.png"
            draw(path)
            out.append(figure(path.read_bytes(), caption))
    return out


def _colour_section(colour) -> list[Block]:
    """Colour over angle: the flux-weighted average, the angular uniformity against its limit, T_cp by γ."""
    from goniorig.analysis.colour import DOMAINS  # deferred: would load colour, corner, …

    a = colour.average
    within = colour.uniformity <= colour.limit
    verdict = (
        f"within the limit of {colour.limit:g}" if within else Text(f"beyond the limit of {colour.limit:g}", warn=True)
    )
    w = colour.worst
    where = f"C{w['c_deg']:.1f}° γ{w['gamma_deg']:.1f}°" if w else "—"
    return [
        Heading(2, "Colour over angle", id="colour"),
        para(
            "Flux-weighted average chromaticity (IES LM-79-08 §12) and the angular colour uniformity: the "
            "largest Δu′v′ from that average over the programme's domain, here the "
            f"{colour.category} one ({DOMAINS[colour.category]}). Uniformity ",
            Text(f"Δu′v′ = {colour.uniformity:.4f}", bold=True, id="uniformity"),
            ", ",
            verdict,
            f" (ENERGY STAR's criterion), worst at {where}; {100 * colour.flux_fraction:.1f} % of the measured "
            "flux has a colour.",
        ),
        table(
            [
                ("x, y (CIE 1931)", f"{a['x']:.4f}, {a['y']:.4f}"),
                ("u′, v′ (CIE 1976)", f"{a['u_prime']:.4f}, {a['v_prime']:.4f}"),
                ("T_cp (K)", a["cct_k"]),
                ("Δuv", f"{a['duv']:+.4f}"),
            ],
            ["average", "value"],
        ),
        table(
            [
                (r["gamma_deg"], r["cct_k_mean"], r["cct_k_min"], r["cct_k_max"], f"{r['duv_mean']:+.4f}", r["n"])
                for r in colour.by_gamma
            ],
            ["γ (°)", "T_cp mean (K)", "least", "greatest", "Δuv mean", "points"],
        ),
    ]


def _zero_text(rf) -> str:
    """What was subtracted as the zero level (dark and shadowed readings), or that nothing was."""
    z = rf.zero
    if z is None or not z.measured:
        return "No zero level was measured: stray and ambient light are not subtracted (see the warnings)."
    parts = []
    if z.dark_lx is not None:
        parts.append(f"dark {z.dark_lx:.4g} lx")
    if z.shadow_lx is not None:
        parts.append(f"shadowed {z.shadow_lx:.4g} lx")
    if z.stray_lx is not None:
        parts.append(f"stray light {z.stray_lx:.4g} lx")
    return f"Zero level subtracted from every reading: {z.offset_lx:.4g} ± {z.u_lx:.2g} lx ({', '.join(parts)})."


def _lm79_sections(run, c: RigConfig, rf, events: list[dict]) -> list[Block]:
    """The sections a test report carries (IES LM-79): the luminaire's identification, the test
    conditions (ambient temperature if entered, photometric distance and d/D, stabilisation), and
    the electrical data of the power meter's readings with the efficacy Φ / P."""
    lum = c.luminaire
    dims = (
        f"⌀ {lum.luminous_diameter_m:g} m"
        if lum.luminous_diameter_m
        else " × ".join(f"{x:g}" for x in (lum.luminous_length_m, lum.luminous_width_m, lum.luminous_height_m))
        + " m (L × W × H)"
    )
    big = lum.largest_dimension_m()
    ident = table(
        [
            ("manufacturer", lum.manufacturer or "—"),
            ("catalogue number", lum.catalogue_number or "—"),
            ("description", run.luminaire or "—"),
            ("luminous dimensions", dims if big else "not entered"),
            ("largest luminous dimension D (m)", big if big else "not entered"),
        ]
    )
    d = c.arm.distance_m
    ambient = c.run.ambient_temperature_c
    conditions = table(
        [
            ("ambient temperature (°C)", ambient if ambient is not None else "not recorded"),
            ("photometric distance d (m)", d),
            ("d / D", d / big if big else "D not entered"),
            ("stabilisation", "stabilised (gate passed)" if rf.stabilised else "unstabilised (no gate pass)"),
            ("drift reference", rf.epoch_source),
            ("scan", f"{c.scan.grid} {c.scan.coverage}, {c.scan.mode}"),
            ("meter", f"{c.photometer.driver}, class {c.photometer.meter_class}"),
        ]
    )
    readings = [e for e in events if e["kind"] == "electrical" and e.get("data")]
    if readings:
        keys = ("voltage_v", "current_a", "power_w", "power_factor", "frequency_hz")
        rows = [(e["data"].get("when", ""), *(e["data"].get(k, "—") for k in keys)) for e in readings]
        powers = [r[3] for r in rows if isinstance(r[3], int | float)]
        watts = sum(powers) / len(powers) if powers else 0.0
        electrical: list[Block] = [table(rows, ["reading", "V", "A", "W", "PF", "Hz"])]
        if watts > 0:
            electrical.append(para(f"Efficacy Φ / P = {rf.flux_lm / watts:.1f} lm/W (P the mean of these readings)."))
    else:
        electrical = [para("No power meter was used: no electrical data.")]
    return [
        Heading(2, "Luminaire identification"),
        ident,
        Heading(2, "Test conditions"),
        conditions,
        Heading(2, "Electrical data"),
        *electrical,
    ]
