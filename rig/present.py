"""How results look at a terminal: the texts and rich tables the ``rig`` commands print.

Each function takes the plain data the API returns (the ``--json`` objects) and gives lines of text
or rich renderables; ``rig.cli`` prints them, a notebook may too (``rich.print(*renderables)``).
"""

from __future__ import annotations

import re

from rich.table import Table


def _deg(v) -> str:
    return "—" if v is None else f"{v:.1f}°"


_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]")


def _ugr(value) -> str:
    """A UGR value as the tables print it (:func:`rig.ugr.format_ugr`; imported here, since rig.ugr
    loads numpy and a listing need not)."""
    from goniorig.design.ugr import format_ugr  # deferred: would load numpy, scipy

    return format_ugr(value)


def printable(text: str) -> str:
    """Text as it may reach a terminal: control characters (ESC, BEL, the C1 set …) shown as
    ``\\xNN``, so a string stored in a run or a file (a run id, ``[run] luminaire``, a keyword) cannot
    set the terminal's title or colours."""
    return _CONTROL.sub(lambda m: f"\\x{ord(m.group()):02x}", text)


def _table(title: str, columns, rows, justify: str = "left") -> Table:
    t = Table(title=printable(title))
    for col in columns:
        t.add_column(col, justify=justify)
    for r in rows:
        t.add_row(*(printable(x) if isinstance(x, str) else x for x in r))
    return t


def summary(r: dict) -> list:
    """``rig integrate``: total, down and up flux, peak, symmetry, flux code, efficacy; angles; zones."""
    u = r["flux_u_lm"]
    head = Table(title=f"{r['source']}", show_header=False, box=None)
    if r["flux_lm"] is None:
        head.add_row("total flux", f"— ({r['flux_null_reason']})")
        if r.get("flux_zone"):
            head.add_row("  measured", zone_text(r["flux_zone"]))
        return [head]
    head.add_row("total flux", f"{r['flux_lm']:.1f} lm" + (f" ± {u:.2g} lm (discretisation)" if u is not None else ""))
    head.add_row("  down / up", f"{r['flux_down_lm']:.1f} lm / {r['flux_up_lm']:.1f} lm")
    head.add_row("max intensity", f"{r['max_cd']:.1f} cd")
    head.add_row("symmetry", f"{r['symmetry']} ({r['n_c']} C × {r['n_gamma']} γ, {r['interpolation']} cubic)")
    head.add_row("CIE flux code", " ".join(str(n) for n in r["cie_flux_code"]))
    eff = r["efficacy_lm_per_w"]
    head.add_row("efficacy", "— (no input watts in the file)" if eff is None else f"{eff:.1f} lm/W")
    keys = ("beam_angle_deg", "field_angle_deg", "beam_angle_cie_deg", "field_angle_cie_deg")
    beams = _table(
        "beam and field angles",
        ("plane", "beam (IES)", "field (IES)", "beam (CIE)", "field (CIE)"),
        [(plane, *(_deg(r[k][plane]) for k in keys)) for plane in ("C0-C180", "C90-C270")],
        "right",
    )
    pct = r.get("zonal_percent") or {}
    lamp = any((v or {}).get("lamp") is not None for v in pct.values())
    zones = _table(
        "zonal lumens",
        ("zone", "lm", "% luminaire", *(("% lamp",) if lamp else ())),
        [
            (
                f"{z}°",
                f"{lm:.1f}",
                f"{100 * lm / r['flux_lm']:.1f}",
                *((f"{pct[z]['lamp']:.1f}",) if lamp else ()),
            )
            for z, lm in r["zonal_lm"].items()
        ],
        "right",
    )
    return [head, beams, zones, *design_tables(r)]


def design_tables(r: dict) -> list:
    """The CU table (reflectance pairs × RCR), spacing criterion, UGR table and BUG rating."""
    out = []
    sc = r.get("spacing_criterion")
    if sc:
        notes = r.get("spacing_criterion_notes") or {}
        text = ", ".join(f"{k} {v:.2f}" if v is not None else f"{k} — ({notes.get(k, '')})" for k, v in sc.items())
        convention = "Photometric Toolbox's" if "Toolbox" in notes.get("convention", "") else "both half-planes"
        halves = r.get("spacing_criterion_both_halves") or {}
        other = ", ".join(f"{k} {v:.2f}" for k, v in halves.items() if v is not None)
        out.append(
            f"spacing criterion (S/MH, {convention} convention): {text}"
            + (f"; both half-planes: {other}" if other and halves != sc else "")
        )
    bug = r.get("bug_rating")
    if bug:
        side = {"ies": "street side centred on H0 (LM-63)", "ldt": "street side centred on C90 (EULUMDAT)"}
        where = side.get(bug.get("street_side"), "street side centred on C90 (CIE)")
        out.append(f"BUG rating (TM-15-11, outdoor): {bug['rating']}, {where}")
    cu = r.get("cu_table")
    if cu:
        rows = [
            (f"{rc}/{rw}", *(str(v) for v in cu["values"][i][j]))
            for i, rc in enumerate(cu["rc"])
            for j, rw in enumerate(cu["rw"])
            if cu["values"][i][j][0] is not None
        ]
        out.append(
            _table(
                f"coefficients of utilisation (%), floor cavity {cu['floor_cavity']} %",
                ("ρc/ρw \\ RCR", *(str(k) for k in cu["rcr"])),
                rows,
                "right",
            )
        )
    ugr = r.get("ugr_table")
    if ugr:
        refl = ["/".join(str(x) for x in v) for v in ugr["reflectances"]]
        rows = [
            (f"{x}H×{y}H", *(_ugr(v) for v in cross), *(_ugr(v) for v in end))
            for (x, y), cross, end in zip(ugr["rooms_h"], ugr["crosswise"], ugr["endwise"], strict=True)
        ]
        ref = ugr["reference"]
        title = (
            f"UGR (CIE 117/190, S = {ugr['spacing_h']:g}H), crosswise | endwise; "
            f"4H×8H 70/50/20: {_ugr(ref['crosswise'])} | {_ugr(ref['endwise'])}"
        )
        out.append(_table(title, ("room", *refl, *refl), rows, "right"))
        var = ugr.get("observer_variation")
        if var:
            from goniorig.design.ugr import format_variation  # deferred: would load numpy, scipy

            text = "; ".join(
                f"S = {s:g}H: {format_variation(c)} crosswise, {format_variation(e)} endwise"
                for s, c, e in zip(var["spacings_h"], var["crosswise"], var["endwise"], strict=True)
            )
            out.append(f"UGR variation with the observer's position (UNVERIFIED method): {text}")
    elif r.get("ugr_null_reason"):
        out.append(f"UGR table: — ({r['ugr_null_reason']})")
    return out


def servos(rows: list[dict], port: str, baud: int) -> Table:
    return _table(
        f"servos on {port} at {baud} baud",
        ("ID", "model", "number", "firmware"),
        [(str(r["id"]), r["model_name"], str(r["model"]), str(r["firmware"])) for r in rows],
        "right",
    )


def reading(row: dict) -> str:
    """One meter reading: lux (with a chroma meter's colour) and its flags, or a power meter's values."""
    if "lux" in row:
        flags = f" ({', '.join(row['flags'])})" if row["flags"] else ""
        c = row.get("colour") or {}
        colour = f"  x {c['x']:.4f} y {c['y']:.4f}  u′ {c['u_prime']:.4f} v′ {c['v_prime']:.4f}" if "x" in c else ""
        colour += f"  {c['cct_k']:.0f} K Δuv {c['duv']:+.4f}" if "cct_k" in c else ""
        return f"{row['lux']:.4g} lx{colour}{flags}" if row["ok"] else f"no valid reading{flags}"
    return (
        f"{row['voltage_v']:.1f} V  {row['current_a']:.4f} A  {row['power_w']:.2f} W  PF {row['power_factor']:.3f}  "
        f"{row['frequency_hz']:.2f} Hz  {row['energy_kwh']:.4f} kWh"
    )


def flux(row: dict) -> str:
    """The flux of a run: the number, its uncertainty, whether a lower bound, the simulator's truth."""
    if row["flux_lm"] is None:
        over = any(w.get("code") == "over_range" for w in row.get("warnings") or [])
        why = ": readings over the meter's range" if over else ""
        return f"no total flux{why}" + (f" ({zone_text(row['flux_zone'])})" if row.get("flux_zone") else "")
    bound = " (a lower bound)" if row["flux_is_lower_bound"] else ""
    codes = {w.get("code") for w in row.get("warnings") or []}
    bound += " (uncalibrated)" if "uncalibrated" in codes else ""
    if row.get("flux_U_lm") is not None:  # the certificate's form: U at k, then the repeatability, labelled
        text = (
            f"{row['flux_lm']:.1f} lm, U = {row['flux_U_lm']:.1f} lm (k = {row['coverage_factor']:.3g}){bound}; "
            f"repeatability ± {row['flux_u_lm']:.1f} lm (k = 1)"
        )
    else:
        text = f"{row['flux_lm']:.1f} ± {row['flux_u_lm']:.1f} lm (k = 1){bound}"
    if "sim_truth_flux_lm" in row:
        return f"measured {text}, simulated truth {row['sim_truth_flux_lm']:.1f} lm"
    return f"flux {text}"


def budget_table(row: dict) -> Table:
    """The flux's GUM budget (rig.budget): each component's u(x), its sensitivity and u(Φ)."""
    rows = []
    for c in row["uncertainty_budget"]:
        rows.append(
            (
                c["name"],
                f"{100 * c['u']:.3g} %" if c["unit"] == "1" else f"{c['u']:.3g} {c['unit']}",
                f"{c['sensitivity']:.4g}",
                f"{c['u_lm']:.3g}",
                c["type"],
                c["distribution"],
                "∞" if c["dof"] is None else f"{c['dof']:.0f}",
            )
        )
    dof = "∞" if row.get("dof_eff") is None else (f"{row['dof_eff']:.0f}" if row["dof_eff"] < 1000 else "> 1000")
    rows.append(("combined (k = 1)", "", "", f"{row['flux_u_total_lm']:.3g}", "", "", dof))
    rows.append((f"expanded U (k = {row['coverage_factor']:.3g}, 95 %)", "", "", f"{row['flux_U_lm']:.3g}", "", "", ""))
    return _table(
        "uncertainty budget (GUM; u(Φ) = |c| · u(x))",
        ("component", "u(x)", "c (lm/unit)", "u(Φ) lm", "type", "distrib.", "ν"),
        rows,
    )


def zone_text(zone: dict) -> str:
    """An incomplete run's (or partial file's) flux of its measured zone, labelled as only that."""
    lo, hi = zone["gamma_deg"]
    u = f" ± {zone['flux_u_lm']:.1f}" if zone.get("flux_u_lm") is not None else ""
    return f"measured zone γ {lo:g}–{hi:g}°: {zone['flux_lm']:.1f}{u} lm, that zone only"


def colour(c: dict) -> str:
    a, ok = c["average"], "within" if c["uniformity_passes"] else "BEYOND"
    return (
        f"colour: {a['cct_k']:.0f} K, Δuv {a['duv']:+.4f}, u′v′ ({a['u_prime']:.4f}, {a['v_prime']:.4f})"
        f" flux-weighted; angular uniformity Δu′v′ {c['uniformity_duv']:.4f}, {ok} the limit {c['uniformity_limit']:g}"
    )


def result(row: dict) -> list[str]:
    """``rig scan`` / ``rig resume``: the run's state, flux and colour, and how to go on."""
    lines = [f"run {row['run_id']}: {row['status']}, {row['points_done']}/{row['points_planned']} points, {flux(row)}"]
    if row["colour"]:
        lines.append(colour(row["colour"]))
    if row["status"] == "interrupted":
        lines.append(f"resume with: {row.get('resume_command') or 'rig resume ' + row['run_id']}")
    return lines


def dry_run(row: dict) -> list[str]:
    """``rig scan --dry-run``: the plan's size, duration estimate, travel and soft-limit violations."""
    lines = [
        f"{row['points']} points ({row['measure']} measurement, {row['reference']} reference, {row['dark']} dark"
        + (f", {row['shadow']} shadowed" if row.get("shadow") else "")
        + ")"
        f" on a {row['grid']} grid over the {row['coverage']}",
        f"estimated duration {row['duration_s'] / 60:.1f} min (lower bound {row['lower_bound_s'] / 60:.1f} min); "
        f"travel azimuth {row['travel_deg']['azimuth']:.0f}°, elevation {row['travel_deg']['elevation']:.0f}°",
        f"on the fly: {row['duration_fly_s'] / 60:.1f} min (physical bound "
        f"{row['fly_bound_s'] / 60:.1f} min), sweeping C at {row['fly_velocity_deg_s']:.3g}°/s",
    ]
    if row.get("warmup_max_s"):
        then = "the run fails" if row["warmup_on_timeout"] == "fail" else "the run goes on, unstabilised"
        lines.append(
            f"before the first point, the warm-up gate: at least {row['warmup_min_s'] / 60:.1f} min (up to "
            f"{row['warmup_max_s'] / 60:.0f} min, then {then}); in all at least "
            f"{(row['warmup_min_s'] + row['duration_s']) / 60:.1f} min stepping, "
            f"{(row['warmup_min_s'] + row['duration_fly_s']) / 60:.1f} min on the fly"
        )
    else:
        lines.append("the warm-up gate is off: the run will be marked unstabilised")
    if a := row.get("adaptive"):
        lines[0] = "adaptive: first pass " + lines[0]
        budget = f"at most {a['at_most_points']} measurement points" + (
            "" if a["max_points"] is not None else f" (the {a['reference_grid']} grid's {a['reference_grid_points']})"
        )
        if a["max_rig_time_s"] is not None:
            budget += f" and {a['max_rig_time_s'] / 60:.1f} min of rig time"
        lines.insert(
            1,
            f"then rounds where the light changes, until {a['target']}; budget: {budget}, "
            f"about {a['at_most_s'] / 60:.0f} min at the first pass's pace",
        )
    if row["violations"]:
        lines.append(f"{len(row['violations'])} soft-limit violations; nothing would move:")
        lines += [f"  {v}" for v in row["violations"][:20]]
    else:
        lines.append("every point is within the soft limits")
    return lines


def runs(rows: list[dict], plain: bool = False) -> Table | list[str]:
    """``rig runs``: one row per run. Ids are never cut: a terminal's table keeps the id column
    whole (the others wrap), and ``plain`` (stdout not a terminal: a pipe, a file) gives aligned text
    lines, one per run, that ``cut``, ``awk`` and a paste into another command can take."""
    columns = ("run", "status", "points", "created", "luminaire")
    body = [
        (r["run_id"], r["status"], f"{r['points_done']}/{r['points_planned']}", r["created"][:19], r["luminaire"] or "")
        for r in rows
    ]
    if plain:
        widths = [max([len(c)] + [len(printable(str(b[k]))) for b in body]) for k, c in enumerate(columns)]
        fmt = lambda cells: "  ".join(printable(str(x)).ljust(w) for x, w in zip(cells, widths, strict=True)).rstrip()  # noqa: E731
        return [fmt(columns)] + [fmt(b) for b in body]
    t = Table(title="runs")
    t.add_column("run", no_wrap=True, min_width=max([3] + [len(b[0]) for b in body]))
    t.add_column("status", no_wrap=True)
    t.add_column("points", no_wrap=True)
    for col in columns[3:]:
        t.add_column(col, overflow="fold")
    for b in body:  # the date and the time of day on lines of their own where the column wraps
        t.add_row(*(printable(x) for x in (*b[:3], b[3].replace("T", " "), b[4])))
    return t


def show(row: dict) -> list:
    """``rig show``: state and rig time, flux with both uncertainties, stabilisation, warnings, colour, events."""
    out: list = [
        f"run {row['run_id']}: {row['status']}, {row['points_done']}/{row['points_planned']} points "
        f"({row['points_flagged']} flagged), {row['rig_time_s'] / 60:.1f} min of rig time"
    ]
    if row["flux_lm"] is None and row.get("flux_null_reason"):
        out.append(f"{flux(row)}: {row['flux_null_reason']}")
    if row["flux_lm"] is not None:
        out.append(flux(row))
        if row.get("uncertainty_budget"):
            out.append(budget_table(row))
        state = "stabilised" if row["stabilised"] else "UNSTABILISED"
        epoch = f" at {row['epoch_s']:.0f} s" if row["epoch_s"] is not None else ""
        out.append(f"{state}; the drift correction refers to the {row['epoch_source']}{epoch}")
        out += [f"warning: {w['message']} [{w['code']}]" for w in row["warnings"]]
    out += [f"note: {w['message']} [{w['code']}]" for w in row.get("notes") or []]
    if row["colour"]:
        out.append(colour(row["colour"]))
    events = [(f"{e['t']:.1f} s" if e["t"] is not None else "", e["kind"], e["message"]) for e in row["events"][-200:]]
    out.append(_table("events", ("rig time", "kind", "message"), events))
    return out


def fit(out: dict) -> list:
    """``rig fit``: the chosen model, its posterior, the model comparison, adequacy and residuals."""
    shown = out["variant"]
    why = "preferred" if shown == out["preferred"] else f"as asked; the preferred model is {out['preferred']}"
    posterior = _table(
        f"posterior of the {shown} model",
        ("parameter", "median", "68 %", "95 %"),
        [
            (n, f"{v['median']:.4g}", f"{v['lo68']:.4g} – {v['hi68']:.4g}", f"{v['lo95']:.4g} – {v['hi95']:.4g}")
            for n, v in out["params"].items()
        ],
        "right",
    )
    rows = []
    for name, v in out["comparison"].items():
        if v.get("screened"):
            mark = "†" if v.get("undetermined") else f"{-v['below_best']:.0f}*"
            rows.append((name, "screened", mark, "", "", "", ""))
            continue
        rows.append(
            (
                name,
                f"{v['elpd_loo']:.1f}",
                f"{v['loo_delta']:.1f}",
                f"{v['loo_delta_se']:.1f}",
                str(v["pareto_k_bad"]),
                f"{v['elpd_waic']:.1f}",
                str(v["n_params"]),
            )
        )
    comparison = _table(
        "model comparison (PSIS-LOO; WAIC beside it)",
        ("model", "elpd_loo", "Δ", "± SE", "k̂ bad", "elpd_waic", "params"),
        rows,
        "right",
    )
    r = out["residuals"]
    lines = [
        f"{out['source']}: {shown} model ({why}), {'converged' if out['converged'] else 'NOT converged'} after "
        f"{out['n_steps']} steps, acceptance {out['acceptance']:.2f}",
        posterior,
        comparison,
    ]
    screened = [v for v in out["comparison"].values() if v.get("screened")]
    if any(not v.get("undetermined") for v in screened):
        lines.append("* screened out, not sampled: its best log-likelihood lies this far below the best")
    vague = sorted({v["undetermined"] for v in screened if v.get("undetermined")})
    if vague:
        lines.append(
            f"† screened out, not sampled: the data do not determine its {' or '.join(vague)} "
            "(as uncertain as its prior), and the model without it says the same"
        )
    lines.append(out["adequacy"])
    lines.append(f"{r['n_beyond_3sigma']} of {r['n_points']} points beyond 3σ of the posterior-predictive median")
    return lines


def doctor_answer(row: dict) -> str:
    """``rig doctor``: what one device answered, in a few words."""
    a = row["answer"] or {}
    if row["role"] == "positioner":
        return f"C {a['c_deg']:.2f}°, γ {a['gamma_deg']:.2f}°"
    if row["role"] == "photometer":
        return f"{a['lux']:.5g} lx" if a.get("lux") is not None else f"a flagged reading ({', '.join(a['flags'])})"
    if row["role"] == "power":
        return f"{a['voltage_v']:.1f} V, {a['power_w']:.2f} W"
    if row["role"] == "relay":
        return f"the luminaire is {'on' if a['light_on'] else 'off'}"
    return "answered"
