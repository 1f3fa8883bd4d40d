"""Diagrams of a luminous intensity distribution (matplotlib, no display needed).

Each function draws one figure, saves it (.png or .svg), and returns the numbers the picture
encodes, so tests can check what is drawn, not just that a file exists:

- ``polar``: the goniometric diagram — C0–C180 solid, C90–C270 dashed, nadir down, in cd/klm (or cd),
  with the beam angle marked (IES: 50 % of the maximum);
- ``cartesian``: I against γ in both plane pairs, for narrow beams;
- ``isocandela``: contours of I over a Lambert equal-area projection of each measured hemisphere;
- ``cone``: the cone diagram of a downlight: at mounting heights of 1 to 5 m, the illuminance on
  the axis E = I(0°)/h² and the diameter of the beam's pool, 2 h tan(β/2), β the IES beam angle
  (50 % of the maximum) in each plane pair;
- ``isolux``: horizontal illuminance E = I cos³γ / h² on the floor at mounting height h, labelled in lux;
- ``fit``: the measured intensities against γ with the posterior median curve and its 68 %/95 % bands;
- ``corner``: the posterior of a fit;
- ``cct``: correlated colour temperature against γ (a run measured with a chroma meter), with Δu′v′
  from the flux-weighted average on a second axis.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from goniorig.errors import DataError, UsageError  # noqa: E402
from goniorig.files import check_destination, write_atomic
from goniorig.photometry.distribution import Distribution  # noqa: E402
from goniorig.photometry.quantities import beam_angles, flux, intensity_at, plane_pair_profile  # noqa: E402

KINDS = ("polar", "cartesian", "isocandela", "isolux", "cone", "fit", "corner", "cct")
#: the mounting heights of a cone diagram (m)
CONE_HEIGHTS_M = (1.0, 2.0, 3.0, 4.0, 5.0)
_PLANES = {"C0–C180": (0.0, 180.0, "-"), "C90–C270": (90.0, 270.0, "--")}


def _plain_text(draw):
    """Draw with text as it is: a title or label taken from a file or a run (a luminaire's name, a
    file name) may hold ``$``, which matplotlib would parse as mathtext (and fail on, or garble)."""

    @functools.wraps(draw)
    def drawn(*args, **kwargs):
        with matplotlib.rc_context({"text.parse_math": False}):
            return draw(*args, **kwargs)

    return drawn


#: the image files a diagram is written to
SUFFIXES = (".png", ".svg", ".pdf")


def check_out(path: str | Path | None) -> Path | None:
    """The diagram's file, checked before any drawing (None: no file, the figure is returned)."""

    if path is None:
        return None
    p = Path(path)
    if p.suffix.lower() not in SUFFIXES:
        raise UsageError(f"{p}: unsupported image type '{p.suffix or '(none)'}'; use .png, .svg or .pdf")
    return check_destination(p)


def _save(fig, out: Path | None) -> None:
    """Save atomically (:func:`rig.files.write_atomic`), and close the figure in any case; with no
    ``out`` the figure is left open for the caller (a notebook shows it), in the result's
    ``"figure"``."""

    if out is None:
        return
    try:
        write_atomic(out, lambda f: fig.savefig(f, dpi=130, format=out.suffix[1:].lower()))
    finally:
        plt.close(fig)


def _small_print(fig, text: str) -> None:
    """The diagram's provenance (a run id, a file name) in small print under its title (a figure's
    suptitle; :func:`_axes_title` where the title is the axes')."""
    if text:
        fig.text(0.5, 0.935, text, ha="center", va="top", fontsize=7, color="0.35")


def _axes_title(ax, title: str, subtitle: str) -> None:
    """An axes' title with the small print between it and the axes' frame: the title is padded by
    the small print's height, so a tight layout leaves room for both and neither overlaps the plot."""
    ax.set_title(title, fontsize=11, pad=15 if subtitle else 6)
    if subtitle:
        ax.text(0.5, 1.012, subtitle, transform=ax.transAxes, ha="center", va="bottom", fontsize=7, color="0.35")


def _plane_profile(dist: Distribution, c_a: float, c_b: float) -> tuple[np.ndarray, np.ndarray]:
    """(signed angle from nadir, I) on a 0.25° grid of the kink-aware cubic: + on plane a, − on plane b."""
    t, prof = plane_pair_profile(dist, c_a, c_b)
    fine = np.arange(t[0], t[-1] + 1e-9, 0.25)
    return fine, np.maximum(prof(fine), 0.0)


def _scale(dist: Distribution, units: str) -> tuple[float | None, float]:
    """(total flux, the factor to the drawn units); cd/klm needs a total flux, which a distribution
    that does not cover its hemisphere lacks (DataError, suggesting cd)."""
    from goniorig.photometry.quantities import coverage_gap  # deferred: would load scipy

    gap = coverage_gap(dist)
    if gap is not None:
        if units == "cd/klm":
            raise DataError(f"{gap}; draw it in cd (--units cd)")
        return None, 1.0
    phi = flux(dist).flux_lm
    return phi, 1000.0 / phi if units == "cd/klm" else 1.0


@_plain_text
def polar(
    dist: Distribution, out: str | Path | None, units: str = "cd/klm", title: str = "", subtitle: str = ""
) -> dict:
    out = check_out(out)
    phi, scale = _scale(dist, units)
    beams = beam_angles(dist, "IES").beam
    fig = plt.figure(figsize=(6.4, 6.8))
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("S")
    ax.set_theta_direction(1)
    peak = 0.0
    for (label, (ca, cb, style)), key in zip(_PLANES.items(), ("C0-C180", "C90-C270"), strict=True):
        t, i = _plane_profile(dist, ca, cb)
        ax.plot(np.radians(t), i * scale, style, color="black", lw=1.6, label=label)
        peak = max(peak, float(np.max(i * scale)))
        b = beams[key]
        if b is not None and key == "C0-C180":
            for sgn in (1, -1):
                ax.plot([sgn * math.radians(b / 2)] * 2, [0, peak * 1.05], ":", color="tab:red", lw=1.0)
    ax.set_rlim(0, peak * 1.08)
    # the halves: a positive angle from nadir is drawn to the right (counter-clockwise from the
    # bottom), on plane C0 (solid) or C90 (dashed); the left half is C180 and C270
    halves = {"right": ["C0", "C90"], "left": ["C180", "C270"]}
    ax.text(math.radians(-135), peak * 1.2, "C180 (solid), C270 (dashed)", ha="center", fontsize=8)
    ax.text(math.radians(135), peak * 1.2, "C0 (solid), C90 (dashed)", ha="center", fontsize=8)
    ax.set_thetagrids(np.arange(0, 360, 30), [f"{abs(((a + 180) % 360) - 180):.0f}°" for a in range(0, 360, 30)])
    ax.set_rlabel_position(100)
    ax.tick_params(axis="y", labelsize=8)
    b0 = beams["C0-C180"]
    beam_text = f"beam angle (C0–C180) {b0:.1f}°" if b0 is not None else "no beam angle (I never falls to 50 %)"
    ax.legend(loc="upper right", bbox_to_anchor=(1.12, 1.08), fontsize=9, frameon=False)
    fig.suptitle(title or "Luminous intensity distribution", fontsize=12, y=0.98)
    fig.text(0.5, 0.03, f"{units}  ·  Φ = {phi:.0f} lm  ·  {beam_text} (dotted)", ha="center", fontsize=9)
    _small_print(fig, subtitle)
    _save(fig, out)
    return {
        "figure": fig if out is None else None,
        "units": units,
        "peak": peak,
        "beam_angle_deg": b0,
        "flux_lm": phi,
        "halves": halves,
    }


@_plain_text
def cartesian(
    dist: Distribution, out: str | Path | None, units: str = "cd", title: str = "", subtitle: str = ""
) -> dict:
    out = check_out(out)
    phi, scale = _scale(dist, units)
    fig, ax = plt.subplots(figsize=(7.2, 4.4))
    peak = 0.0
    for label, (ca, cb, style) in _PLANES.items():
        fine, i = _plane_profile(dist, ca, cb)
        vals = i * scale
        ax.plot(fine, vals, style, color="black", lw=1.5, label=label)
        peak = max(peak, float(vals.max()))
    b = beam_angles(dist, "IES").beam["C0-C180"]
    if b is not None:
        ax.axvspan(-b / 2, b / 2, color="tab:red", alpha=0.08, label=f"beam {b:.1f}° (C0–C180)")
    span = max(15.0, min(float(dist.gamma_deg[-1]), 1.6 * (beam_angles(dist, "IES").field["C0-C180"] or 180.0)))
    ax.set_xlim(-span, span)
    ax.set_ylim(0, peak * 1.05)
    ax.set_xlabel("γ from nadir (°); C180 / C270 side negative")
    ax.set_ylabel(f"luminous intensity ({units})")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=9, frameon=False)
    _axes_title(ax, title or "Luminous intensity", subtitle)
    fig.tight_layout()
    _save(fig, out)
    return {"figure": fig if out is None else None, "units": units, "peak": peak, "beam_angle_deg": b}


def _hemispheres(dist: Distribution) -> list[tuple[str, float, float]]:
    """The measured hemispheres that hold light (at least 1 % of the peak intensity)."""
    g = dist.gamma_deg
    peak = float(np.max(dist.cd))
    out = []
    if g[0] < 90 and np.max(dist.cd[:, g <= 90]) >= 0.01 * peak:
        out.append(("lower hemisphere (γ 0–90°)", 0.0, 90.0))
    if g[-1] > 90 and np.max(dist.cd[:, g >= 90]) >= 0.01 * peak:
        out.append(("upper hemisphere (γ 90–180°)", 90.0, 180.0))
    return out


@_plain_text
def isocandela(dist: Distribution, out: str | Path | None, title: str = "", subtitle: str = "") -> dict:
    out = check_out(out)
    halves = _hemispheres(dist)
    fig, axes = plt.subplots(1, len(halves), figsize=(5.6 * len(halves), 5.6), squeeze=False)
    i_max = float(np.max(dist.cd))
    levels = _nice_levels(i_max)
    labelled: list[float] = []
    for ax, (name, lo, hi) in zip(axes[0], halves, strict=True):
        c = np.linspace(0.0, 360.0, 181)
        g = np.linspace(lo, hi, 91)
        cc, gg = np.meshgrid(c, g)
        i = intensity_at(dist, cc, gg)
        polar_angle = np.radians(gg if lo == 0 else 180.0 - gg)
        r = 2 * np.sin(polar_angle / 2)  # Lambert azimuthal equal-area
        x, y = r * np.cos(np.radians(cc)), r * np.sin(np.radians(cc))
        cs = ax.contour(x, y, i, levels=levels, colors="black", linewidths=1.0)
        texts = ax.clabel(cs, fmt=lambda v: f"{v:g} cd", fontsize=8)
        labelled.extend(float(t.get_text().split()[0]) for t in texts)
        edge = 2 * math.sin(math.radians(45))
        th = np.linspace(0, 2 * math.pi, 361)
        ax.plot(edge * np.cos(th), edge * np.sin(th), color="grey", lw=0.8)
        for ring in (30, 60):
            rr = 2 * math.sin(math.radians(ring / 2))
            ax.plot(rr * np.cos(th), rr * np.sin(th), color="grey", lw=0.4, alpha=0.6)
            label = ring if lo == 0 else 180 - ring
            ax.text(
                rr * math.cos(math.radians(-70)),
                rr * math.sin(math.radians(-70)),
                f"γ {label}°",
                fontsize=7,
                color="dimgrey",
                ha="left",
                va="top",
            )
        for a in range(0, 360, 45):
            ax.plot(
                [0, edge * math.cos(math.radians(a))],
                [0, edge * math.sin(math.radians(a))],
                color="grey",
                lw=0.4,
                alpha=0.6,
            )
            ax.text(
                1.1 * edge * math.cos(math.radians(a)),
                1.1 * edge * math.sin(math.radians(a)),
                f"C{a}",
                ha="center",
                va="center",
                fontsize=8,
                color="dimgrey",
            )
        ax.set_aspect("equal")
        ax.set_xlim(-1.6, 1.6)
        ax.set_ylim(-1.6, 1.6)
        ax.axis("off")
        ax.set_title(name, fontsize=10)
    fig.suptitle(title or "Isocandela diagram (equal-area projection)", fontsize=12)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    _small_print(fig, subtitle)
    _save(fig, out)
    return {"figure": fig if out is None else None, "levels_cd": levels, "labelled_cd": labelled}


@_plain_text
def isolux(
    dist: Distribution, out: str | Path | None, height_m: float = 3.0, title: str = "", subtitle: str = ""
) -> dict:
    if not height_m > 0:
        raise UsageError(f"mounting height must be positive, got {height_m}")
    out = check_out(out)
    from goniorig.photometry.quantities import illuminance_on_plane  # deferred: would load scipy

    half = 2.5 * height_m
    xs = np.linspace(-half, half, 241)
    xx, yy = np.meshgrid(xs, xs)
    e = illuminance_on_plane(dist, xx, yy, height_m)
    nadir = float(illuminance_on_plane(dist, 0.0, 0.0, height_m))
    levels = _nice_levels(nadir)
    fig, ax = plt.subplots(figsize=(6.4, 6.0))
    cs = ax.contour(xx, yy, e, levels=levels, colors="black", linewidths=1.0)
    texts = ax.clabel(cs, fmt=lambda v: f"{v:g} lx", fontsize=8)
    ax.plot(0, 0, "+", color="tab:red", ms=10)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m), along C0")
    ax.set_ylabel("y (m), along C90")
    ax.grid(alpha=0.3)
    _axes_title(ax, title or "Isolux diagram, horizontal illuminance on the floor", subtitle)
    fig.text(
        0.5,
        0.01,
        f"mounting height h = {height_m:g} m  ·  E = I cos³γ / h²  ·  at nadir {nadir:.1f} lx",
        ha="center",
        fontsize=9,
    )
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    _save(fig, out)
    return {
        "figure": fig if out is None else None,
        "height_m": height_m,
        "nadir_lux": nadir,
        "levels_lux": levels,
        "labelled_lux": [float(t.get_text().split()[0]) for t in texts],
    }


@_plain_text
def cone(dist: Distribution, out: str | Path | None, title: str = "", subtitle: str = "") -> dict:
    """The cone diagram: per mounting height h (:data:`CONE_HEIGHTS_M`), E on the axis = I(C, 0°)/h²
    (lx; I at nadir, the mean over C) and the pool's diameter 2 h tan(β/2) in the C0–C180 and
    C90–C270 plane pairs (IES beam angles β). DataError without a beam angle in either pair."""
    out = check_out(out)
    beams = beam_angles(dist, "IES").beam
    b0, b90 = beams["C0-C180"], beams["C90-C270"]
    if b0 is None or b90 is None:
        raise DataError("no IES beam angle in both plane pairs (the intensity does not fall to 50 %): no cone diagram")
    c_full, _ = dist.expanded()
    i0 = float(np.mean([intensity_at(dist, float(c), 0.0) for c in c_full]))
    h = np.array(CONE_HEIGHTS_M)
    e0 = i0 / h**2
    d0, d90 = (2 * h * math.tan(math.radians(b / 2)) for b in (b0, b90))
    fig, ax = plt.subplots(figsize=(7.2, 5.4))
    fig.subplots_adjust(top=0.86, bottom=0.2)
    half = 0.5 * max(float(d0[-1]), float(d90[-1]))
    ax.plot([0, -0.5 * d0[-1]], [0, -h[-1]], "-", color="black", lw=1.2)
    ax.plot([0, 0.5 * d0[-1]], [0, -h[-1]], "-", color="black", lw=1.2)
    ax.plot([0, -0.5 * d90[-1]], [0, -h[-1]], "--", color="0.4", lw=1.0)
    ax.plot([0, 0.5 * d90[-1]], [0, -h[-1]], "--", color="0.4", lw=1.0)
    for hk, ek, a, b in zip(h, e0, d0, d90, strict=True):
        ax.plot([-0.5 * a, 0.5 * a], [-hk, -hk], "-", color="tab:orange", lw=2.0)
        ax.text(half * 1.08, -hk, f"{hk:g} m: {ek:.4g} lx, ⌀ {a:.2f} m × {b:.2f} m", va="center", fontsize=9)
    ax.set_xlim(-half * 1.1, half * 3.2)
    ax.set_ylim(-h[-1] * 1.08, h[-1] * 0.05)
    ax.set_xlabel("m")
    ax.set_ylabel("mounting height (m)")
    ax.set_yticks(-h, [f"{x:g}" for x in h])
    ax.set_aspect("equal")
    fig.suptitle(title or "Cone diagram", fontsize=12, y=0.98)
    fig.text(
        0.5,
        0.03,
        f"on the axis E = I(0°)/h², I(0°) = {i0:.4g} cd\n⌀ where I is 50 % of the maximum: beam angle "
        f"{b0:.1f}° (C0–C180, solid) × {b90:.1f}° (C90–C270, dashed)",
        ha="center",
        fontsize=8,
    )
    _small_print(fig, subtitle)
    _save(fig, out)
    return {
        "figure": fig if out is None else None,
        "heights_m": h.tolist(),
        "centre_lx": e0.tolist(),
        "diameter_m": {"C0-C180": d0.tolist(), "C90-C270": d90.tolist()},
        "beam_angle_deg": {"C0-C180": b0, "C90-C270": b90},
        "intensity_nadir_cd": i0,
    }


def _nice_levels(top: float) -> list[float]:
    """Round contour levels below ``top`` (1-2-5 steps, at most 8)."""
    if top <= 0:
        return [1.0]
    out = []
    for exp in range(int(math.floor(math.log10(top))) - 3, int(math.floor(math.log10(top))) + 1):
        for m in (1, 2, 5):
            v = m * 10**exp
            if v < top * 0.95:
                out.append(float(v))
    return out[-8:]


@_plain_text
def fit_plot(res, data, out: str | Path | None, title: str = "") -> dict:
    """Measured intensities against γ, the posterior median model and its 68 %/95 % bands (no tilt)."""
    out = check_out(out)
    from goniorig.analysis.fit import Posterior  # deferred: would load colour, corner, …

    post = Posterior(res.spec, data)
    i_meas = data.lux / np.where(data.geom > 0, data.geom, np.inf)
    gam = np.degrees(np.arccos(np.clip(-data.u[:, 2], -1, 1)))
    g_line = np.linspace(0, 90 if np.max(gam) <= 90.0001 else 180, 361)
    cos_line = np.cos(np.radians(g_line))[None, :]
    x = res.chain.samples[:: max(1, len(res.chain.samples) // 800)]
    saved = x.copy()
    for name in ("tilt_x", "tilt_y"):
        if name in post.ix:
            saved[:, post.ix[name]] = 0.0
    curves = post.intensity(saved, dirs_cos=np.repeat(cos_line, saved.shape[0], axis=0))
    q = np.percentile(curves, [2.5, 16, 50, 84, 97.5], axis=0)
    fig, ax = plt.subplots(figsize=(7.2, 4.4))
    ax.fill_between(g_line, q[0], q[4], color="tab:blue", alpha=0.18, label="95 %")
    ax.fill_between(g_line, q[1], q[3], color="tab:blue", alpha=0.35, label="68 %")
    ax.plot(g_line, q[2], color="tab:blue", lw=1.6, label=f"{res.spec.model} model, posterior median")
    ax.plot(gam, i_meas, ".", color="black", ms=3, alpha=0.6, label="measured")
    ax.set_xlabel("γ from nadir (°)")
    ax.set_ylabel("luminous intensity (cd)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=9, frameon=False)
    p = res.params
    s = f", s = {p['s']['median']:.3g}" if "s" in p else ""
    ax.set_title(title or f"Fit: Φ = {p['flux_lm']['median']:.1f} lm{s}", fontsize=11)
    fig.tight_layout()
    _save(fig, out)
    return {"figure": fig if out is None else None, "median_curve_cd": q[2], "gamma_deg": g_line}


@_plain_text
def corner_plot(res, out: str | Path | None, title: str = "") -> dict:
    out = check_out(out)
    import corner  # deferred: would load corner

    from goniorig.analysis.fit import Posterior, derived  # deferred: would load colour, corner, …

    post = Posterior(res.spec, res.data)
    d = derived(post, res.chain.samples)
    keys = [k for k in ("flux_lm", "s", "tilt_deg", "offset_lx", "gain", "noise_f", "noise_sigma0_lx") if k in d]
    samples = np.column_stack([d[k] for k in keys])
    fig = corner.corner(
        samples,
        labels=keys,
        quantiles=[0.16, 0.5, 0.84],
        show_titles=True,
        title_fmt=".3g",
        title_kwargs={"fontsize": 8},
        label_kwargs={"fontsize": 9},
    )
    fig.suptitle(title or f"Posterior, {res.spec.model} model", fontsize=11, x=0.7, y=0.95)
    _save(fig, out)
    return {"figure": fig if out is None else None, "parameters": keys, "n_samples": int(samples.shape[0])}


@_plain_text
def cct_plot(colour, out: str | Path | None, title: str = "", subtitle: str = "") -> dict:
    """T_cp against γ: each C plane's points, the ring means, and Δu′v′ from the average (right axis).

    ``colour`` is a :class:`rig.colour.RunColour`.
    """
    out = check_out(out)
    rows = [r for r in colour.points if r["cct_k"] is not None]
    g = np.array([r["gamma_deg"] for r in rows])
    t = np.array([r["cct_k"] for r in rows])
    rings = colour.by_gamma
    fig, ax = plt.subplots(figsize=(7.2, 4.4))
    ax.plot(g, t, ".", color="0.55", ms=3, label="each direction")
    ax.plot(
        [r["gamma_deg"] for r in rings],
        [r["cct_k_mean"] for r in rings],
        "-",
        color="tab:orange",
        lw=1.8,
        label="mean over C",
    )
    ax.axhline(colour.average["cct_k"], color="tab:orange", lw=0.8, ls=":", label="flux-weighted average")
    ax.set_xlabel("γ from nadir (°)")
    ax.set_ylabel("correlated colour temperature (K)")
    ax.grid(alpha=0.3)
    right = ax.twinx()
    right.plot(
        [r["gamma_deg"] for r in colour.points],
        [r["delta_uv"] for r in colour.points],
        "x",
        color="tab:blue",
        ms=3,
        alpha=0.5,
    )
    right.axhline(colour.limit, color="tab:blue", lw=0.8, ls="--")
    right.set_ylabel("Δu′v′ from the average (×, dashed: limit)", color="tab:blue")
    ax.legend(fontsize=9, frameon=False, loc="lower left")
    _axes_title(
        ax,
        title
        or f"Colour over angle: {colour.average['cct_k']:.0f} K average, uniformity Δu′v′ {colour.uniformity:.4f}",
        subtitle,
    )
    fig.tight_layout()
    _save(fig, out)
    return {
        "figure": fig if out is None else None,
        "gamma_deg": [r["gamma_deg"] for r in rings],
        "cct_k_mean": [r["cct_k_mean"] for r in rings],
    }
