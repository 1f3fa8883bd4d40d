"""The report's section of the tables lighting designers use: CU (zonal cavity), spacing criterion,
UGR (CIE 117 / 190) and the BUG rating (TM-15-11), as the document's blocks built from a
summary's keys."""

from __future__ import annotations

from goniorig.design.ugr import format_ugr as _ugr
from goniorig.design.ugr import format_variation
from goniorig.outputs.document import Block, Heading, Text, para, table


def design_sections(s: dict) -> list[Block]:
    """The designers' sections of the summary ``s``, as blocks."""
    parts: list[Block] = []
    cu = s.get("cu_table")
    if cu:
        tables = []
        for group in (cu["rc"][:2], cu["rc"][2:]):  # two tables, so that a page holds each
            head, cols = ["RCR"], []
            for i, rc in enumerate(cu["rc"]):
                for j, rw in enumerate(cu["rw"]):
                    if rc in group and cu["values"][i][j][0] is not None:
                        head.append(f"{rc}/{rw}")
                        cols.append(cu["values"][i][j])
            tables.append(table([(k, *(c[n] for c in cols)) for n, k in enumerate(cu["rcr"])], head))
        parts += [
            Heading(2, "Coefficients of utilisation"),
            para(
                f"{cu['method']}; columns: ceiling cavity / wall reflectance (%), floor cavity {cu['floor_cavity']} %."
            ),
            *tables,
        ]
    sc = s.get("spacing_criterion")
    if sc:
        notes = s.get("spacing_criterion_notes") or {}
        halves = s.get("spacing_criterion_both_halves") or {}
        rows = [
            (
                k,
                f"{v:.2f}" if v is not None else f"— ({notes.get(k, '')})",
                f"{halves[k]:.2f}" if halves.get(k) is not None else "—",
            )
            for k, v in sc.items()
        ]
        parts += [
            Heading(2, "Spacing criterion (IES)"),
            para(f"{notes.get('convention', '')}; beside it, both opposite half-planes."),
            table(rows, ["plane", "S / MH", "both half-planes"]),
        ]
    ugr = s.get("ugr_table")
    if ugr:
        refl = ["/".join(str(x) for x in r) for r in ugr["reflectances"]]
        ref = ugr["reference"]
        rooms = [f"{x}H × {y}H" for x, y in ugr["rooms_h"]]
        parts += [
            Heading(2, "UGR table"),
            para(
                f"{ugr['method']}; {ugr['flux_lm']:.0f} lm, luminous area {ugr['luminous_area_m2']:.4g} m². "
                f"Reference (4H × 8H, 70/50/20): crosswise {_ugr(ref['crosswise'])}, endwise "
                f"{_ugr(ref['endwise'])}. Reflectances ceiling/walls/floor (%)."
            ),
        ]
        for view in ("crosswise", "endwise"):
            parts += [
                Heading(3, f"Viewed {view}"),
                table(
                    [(room, *(_ugr(x) for x in v)) for room, v in zip(rooms, ugr[view], strict=True)],
                    ["room X × Y", *refl],
                ),
            ]
        var = ugr.get("observer_variation")
        if var:
            parts += [
                Heading(3, "Variation with the observer's position"),
                para(f"{var['method']}."),
                table(
                    [
                        (f"S = {sp:g}H", format_variation(cw), format_variation(ew))
                        for sp, cw, ew in zip(var["spacings_h"], var["crosswise"], var["endwise"], strict=True)
                    ],
                    ["spacing", "crosswise", "endwise"],
                ),
            ]
    elif s.get("ugr_null_reason"):
        parts += [Heading(2, "UGR table"), para(f"No UGR table: {s['ugr_null_reason']}.")]
    bug = s.get("bug_rating")
    if bug:
        parts += [
            Heading(2, "BUG rating (outdoor)"),
            para(Text(bug["rating"], bold=True), f": {bug['method']}."),
            table([(z, lm) for z, lm in bug["zones_lm"].items()], ["zone", "lm"]),
        ]
    return parts
