"""From a stored run to luminous intensities and flux, with the corrections and uncertainty budget.

For each good measurement point (no ``off_position``/``no_valid_sample`` flag):

1. zero level: the mean of the shadowed points (a baffle shadowing the head: ambient and stray
   light), else of the dark points (luminaire off), is subtracted, when there are any
   (:func:`zero_level`);
2. drift correction: E / r(t), where r(t) is the reference level at time t relative to the level at
   the run's epoch, interpolated linearly between references (docs/reference.md, "The run: exactly once,
   never lost"). The epoch is the moment
   the warm-up gate passed, so the flux is the stabilised luminaire's (IES LM-79, CIE S 025); a run
   without a passing gate is ``unstabilised`` and normalised to its last reference (see
   :class:`DriftModel`). The raw values stay untouched in the store; the epoch is reported;
3. geometry: the meter sits at distance_m · û(C, γ) from the rig centre, at the read-back angles
   (C, γ) of the point, facing it; with the photometric centre at ``centre_offset_m`` the emission
   direction, the true distance d and the angle of incidence θᵢ follow, and I = E d² / cos θᵢ
   (the photometric distance law, CIE ILV 17-25-104);
4. flux: on the measured C-γ grid (when the centre is not offset and every grid point is good) with
   the kink-aware quadrature of :mod:`rig.photometry`, each value first moved from its read-back
   angles to its grid node along the interpolant; otherwise from the scattered read-back
   directions with spherical Voronoi weights.

Uncertainty (standard, k = 1): reading noise (each point's standard error, propagated with its
solid-angle weight), discretisation (grid halving and the spread of admissible interpolants), the
drift correction (the epoch reading's standard error, and the curvature the linear interpolation
misses) and, for an unstabilised run, a stabilisation term (:func:`stabilisation_u`: the
uncertainty of the stabilised level a warm-up model extrapolates, :mod:`rig.warmup`) make
``flux_u_lm``, the repeatability; with the photometer's calibration (or its DIN 5032-7 class),
the distance, the angular position and the zero level (dark and stray light, :class:`ZeroLevel`)
they make the run's GUM budget (:func:`flux_budget`, :mod:`rig.budget`): ``flux_u_total_lm`` is
its combined standard uncertainty, U = k u_c the expanded one. The run's warnings
(:mod:`rig.checks`) say what the rig could not know.

Size (over 600 lines): the corrections of one run's flux (drift, zero level, blur) and its budget
share the drift model; a split (drift, zero level, budget) is possible along those lines.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from goniorig.analysis.blur import at_nodes, deblur, fly_rings
from goniorig.analysis.budget import Budget, Component, rectangular
from goniorig.config import RigConfig, run_config
from goniorig.drivers.dxl_units import span_ticks
from goniorig.errors import DataError
from goniorig.geometry import direction
from goniorig.photometry.distribution import Distribution, Symmetry
from goniorig.photometry.quantities import FluxResult, flux, flux_scattered, intensity_at, voronoi_areas
from goniorig.records import PointRecord, RunRow
from goniorig.scanning.plan import DARK, MEASURE, REFERENCE, SHADOW
from goniorig.scanning.warmup import Extrapolation, extrapolate


def encoder_u_deg(cfg: RigConfig) -> float:
    """The rig's angle frame is known to one encoder tick: 360° / (4096 · gear) / √12 (the coarser axis)."""

    gears = (cfg.axes.azimuth.gear_ratio, cfg.axes.elevation.gear_ratio)
    return max(1.0 / span_ticks(1.0, g) for g in gears) / math.sqrt(12)


METER_CLASS_TOTAL = {"L": 0.03, "A": 0.05, "B": 0.10, "C": 0.20}
DISTANCE_U_M = 0.001


@dataclass
class RunFlux:
    """A run's flux (lm) and budget; ``flux_lm`` (and its uncertainties) None for an incomplete run."""

    flux_lm: float | None
    flux_u_lm: float | None
    flux_u_total_lm: float | None
    budget_lm: dict[str, float]
    points_used: int
    points_flagged: int
    method: str
    dark_lx: float
    drift_u_rel: float
    epoch_s: float | None
    distribution: Distribution | None
    grid_result: FluxResult | None
    power_w: float | None
    stabilised: bool = False
    epoch_source: str = ""
    warnings: list[dict] = field(default_factory=list)
    lower_bound: bool = False
    null_reason: str | None = None  # why there is no total flux (an incomplete run); None when there is one
    zone: dict | None = None  # an incomplete run's flux of its whole measured γ bands, labelled as such
    notes: list[dict] = field(default_factory=list)  # what could not be checked (rig.checks.run_notes)
    #: an unstabilised run normalised to the stabilised level a warm-up model extrapolates (rig.warmup)
    extrapolated: bool = False
    budget: Budget | None = None  # the GUM budget (rig.budget): U, k and every component
    zero: ZeroLevel | None = None  # the zero level subtracted (dark and shadowed points)

    @property
    def complete(self) -> bool:
        """Whether every planned measurement point is stored: only then is there a total flux."""
        return self.null_reason is None


def incomplete_reason(run: RunRow, points: list[PointRecord]) -> str | None:
    """Why the run has no total flux yet (measurement points planned but not stored), or None."""
    planned = {p["index"] for p in run.plan if p["kind"] == MEASURE}
    stored = {p.index for p in points if p.kind == MEASURE}
    missing = planned - stored
    if not missing:
        status = run.summary()["status"]
        if run_config(run).scan.adaptive.enabled and status != "complete":
            return (
                f"run {run.run_id} is incomplete (adaptive: stopped between rounds, status "
                f"{status}): its refinement is not finished; rig resume {run.run_id} "
                "(with the --db it is stored in) goes on with it"
            )
        return None
    return (
        f"run {run.run_id} is incomplete ({len(planned) - len(missing)} of {len(planned)} measurement points "
        f"stored, status {run.summary()['status']}): a total flux needs every direction; "
        f"rig resume {run.run_id} (with the --db it is stored in) measures the rest"
    )


def point_factor(cfg: RigConfig, p: PointRecord) -> float:
    """What the calibration multiplies a point's reading by (``[photometer.calibration]``: factor ·
    smcf, 1 without one; the stored readings stay raw) times the
    correction of the range it was read in (``range_factors``; a point whose readings spanned two
    ranges, the mean of theirs)."""
    cal = cfg.photometer.calibration
    return cal.point_factor(p.range) if cal is not None else 1.0


def with_calibration(run: RunRow, calibration: dict | None) -> RunRow:
    """The run as if its config had held ``calibration`` (a ``[photometer.calibration]`` table) or
    none: a copy to compute with, the stored run untouched (a recalibration of an old run)."""
    config = {**run.config, "photometer": {**run.config.get("photometer", {}), "calibration": calibration}}
    return dataclasses.replace(run, config=config)  # (a new row: its config is validated afresh)


def good_points(points: list[PointRecord]) -> list[PointRecord]:
    """Measurement points with at least one good sample, not read off position, none over range (a
    point with a sample over range is brighter than its good samples say: :func:`over_range_reason`)."""
    return [
        p
        for p in points
        if p.kind == MEASURE
        and p.n_ok > 0
        and p.lux_mean is not None
        and "off_position" not in p.flags
        and OVER_RANGE not in p.flags
    ]


#: the flag of a reading (and so of its point) beyond the meter's range, in every range it has
OVER_RANGE = "over_range"


def over_range_reason(points: list[PointRecord], limit: int = 8) -> str | None:
    """Why a run with readings over the meter's range has no total flux, naming the points, or None.

    A measurement point over range is brighter than the meter can read: its intensity is unknown,
    and (being the brightest, or it would have been in range) it is where the flux is; leaving it out
    would report a flux that is confidently too low. A reference over range leaves the drift
    normalisation without its level: it is refused, not guessed.
    """
    over = [p for p in points if OVER_RANGE in p.flags and p.kind in (MEASURE, REFERENCE)]
    if not over:
        return None

    def where(p: PointRecord) -> str:
        return f"{p.index} (C{p.target_c:g} γ{p.target_gamma:g})"

    parts = []
    for kind, what in ((MEASURE, "measurement point"), (REFERENCE, "drift reference")):
        these = [p for p in over if p.kind == kind]
        if these:
            names = ", ".join(where(p) for p in these[:limit]) + (
                f" and {len(these) - limit} more" if len(these) > limit else ""
            )
            parts.append(f"{len(these)} {what}{'s' if len(these) > 1 else ''} {names}")
    refused = (
        "; drift normalisation without its reference level is refused" if any(p.kind == REFERENCE for p in over) else ""
    )
    return (
        f"read over the meter's range: {'; '.join(parts)}. The total flux is unknown (the brightest "
        f"directions were not measured{refused}); measure further away (arm.distance_m) or with a meter of a "
        "higher range"
    )


#: a shadowed reading is one direction's stray light: elsewhere it is taken as the same, to within
#: this fraction of it (a rectangular bound) in the budget
SHADOW_SPREAD = 0.5


@dataclass(frozen=True)
class ZeroLevel:
    """What is subtracted from every reading (lx), from the run's dark and shadowed points.

    The dark points (luminaire off) read the room's own light and the meter's zero; the shadowed
    points (luminaire on, a baffle between it and the head) add the luminaire's light the room
    reflects, the stray light. The offset subtracted is the shadowed level where there is one (it
    holds the dark level too), else the dark level, else nothing (``measured`` False: the flux then
    carries an ``stray_light_uncorrected`` warning and a bound in its budget).

    ``u_lx``: the offset's standard uncertainty: the standard error of its readings' mean (the larger
    of the points' own and their scatter), the change between the readings before and after the
    scan (the level in between is known only within them: a rectangular half-width of half the
    change), and for a shadowed level :data:`SHADOW_SPREAD` of its stray light as a rectangular
    bound (it is one direction's).
    """

    offset_lx: float = 0.0
    u_lx: float = 0.0
    dark_lx: float | None = None
    shadow_lx: float | None = None
    dof: float = math.inf

    @property
    def measured(self) -> bool:
        return self.dark_lx is not None or self.shadow_lx is not None

    @property
    def stray_lx(self) -> float | None:
        """The luminaire's light the room reflects to the head: shadowed minus dark (lx), when both."""
        if self.dark_lx is None or self.shadow_lx is None:
            return None
        return self.shadow_lx - self.dark_lx


def _level(ps: list[PointRecord], first_measure_t: float | None) -> tuple[float, float, float]:
    """(mean, u, dof) of a set of zero-level points (see :class:`ZeroLevel`)."""
    means = np.array([p.lux_mean for p in ps], dtype=float)
    own = [((p.lux_std or 0.0) / math.sqrt(p.n_ok)) if p.n_ok > 1 else 0.0 for p in ps]
    within = math.sqrt(sum(x * x for x in own)) / len(ps)
    between = float(np.std(means, ddof=1)) / math.sqrt(len(ps)) if len(ps) > 1 else 0.0
    u = max(within, between)
    dof = float(len(ps) - 1) if between >= within and len(ps) > 1 else float(max(sum(p.n_ok - 1 for p in ps), 1))
    if first_measure_t is not None:
        before = [p.lux_mean for p in ps if p.t_end <= first_measure_t]
        after = [p.lux_mean for p in ps if p.t_end > first_measure_t]
        if before and after:
            u = math.hypot(u, 0.5 * abs(float(np.mean(after)) - float(np.mean(before))) / math.sqrt(3.0))
    return float(np.mean(means)), u, dof


def zero_level(points: list[PointRecord]) -> ZeroLevel:
    """The run's zero level from its dark and shadowed points (see :class:`ZeroLevel`)."""
    darks = [p for p in points if p.kind == DARK and p.lux_mean is not None and p.n_ok > 0]
    shadows = [p for p in points if p.kind == SHADOW and p.lux_mean is not None and p.n_ok > 0]
    t0 = min((p.t_start for p in points if p.kind == MEASURE), default=None)
    dark = _level(darks, t0) if darks else None
    shadow = _level(shadows, t0) if shadows else None
    if shadow is not None:
        stray = shadow[0] - dark[0] if dark is not None else shadow[0]
        u = math.hypot(shadow[1], SHADOW_SPREAD * abs(stray) / math.sqrt(3.0))
        return ZeroLevel(shadow[0], u, dark[0] if dark else None, shadow[0], shadow[2])
    if dark is not None:
        return ZeroLevel(dark[0], dark[1], dark[0], None, dark[2])
    return ZeroLevel()


@dataclass(frozen=True)
class DriftModel:
    """The drift correction of a run: r(t) = ref(t) / ref(epoch), ref interpolated linearly.

    Nodes are the reference points (dark subtracted) and each session's passing reading of the
    warm-up gate, their levels smoothed (:func:`smoothed_levels`). The epoch is the gate's passing
    reading when the run stabilised (the luminaire's stabilised state, IES LM-79 / CIE S 025), its
    level the smoothed one there; for a run that did not (gate off or timed out) it is the last
    reference (its smoothed level), the state nearest to stable that the run saw, and the run is
    ``unstabilised``.
    """

    dark: float
    t: np.ndarray
    v: np.ndarray
    se: np.ndarray
    epoch_s: float | None
    epoch_lux: float | None
    epoch_se: float
    stabilised: bool
    epoch_source: str
    sessions: np.ndarray | None = None  # each node's session (-1: stored before sessions were recorded)
    single_rel: float = 0.0  # relative SD of one reading, from the references' scatter (single_reading_se)
    raw: np.ndarray | None = None  # the nodes' levels as measured, before smoothing
    #: an unstabilised run's stabilised level from a warm-up model (rig.warmup): then ``epoch_lux``
    #: is that level and its uncertainty the stabilisation term
    extrapolation: Extrapolation | None = None
    #: which nodes are the gate's passing readings (None: not recorded); a line's slope is taken
    #: from the others (see :func:`_discrepancy_spline`'s ``slope_from``)
    gate_nodes: np.ndarray | None = None

    def at(self, t: float, session: int | None = None) -> float:
        """r(t) for a point of ``session``: interpolated between that session's own nodes only, so drift
        is never interpolated across a restart (the lamp may have cooled, the clock may have jumped); a
        session with no node of its own uses every node (and the run says so, :meth:`orphans`)."""
        if self.epoch_lux is None or not self.t.size:
            return 1.0
        t_n, v_n = self.t, self.v
        if session is not None and self.sessions is not None:
            own = self.sessions == session
            if own.any():
                t_n, v_n = self.t[own], self.v[own]
        return float(np.interp(t, t_n, v_n) / self.epoch_lux)

    def orphans(self, points: list[PointRecord]) -> list[int]:
        """Sessions with measurement points but no drift node of their own."""
        if self.sessions is None or not self.t.size:
            return []
        have = set(self.sessions.tolist())
        return sorted({p.session for p in points if p.kind == MEASURE and p.session is not None} - have)


def drift_model(run: RunRow | None, points: list[PointRecord]) -> DriftModel:
    """The run's dark level and drift correction (see :class:`DriftModel`)."""
    dark = zero_level(points).offset_lx
    refs = sorted(
        (p for p in points if p.kind == REFERENCE and p.lux_mean and OVER_RANGE not in p.flags), key=lambda p: p.t_start
    )
    single, dof = reference_noise(refs, dark)
    nodes = [
        (
            0.5 * (p.t_start + p.t_end),
            p.lux_mean - dark,
            max((p.lux_std or 0.0) / math.sqrt(p.n_ok), single) if p.n_ok > 1 else single,
            -1 if p.session is None else p.session,
            False,
        )
        for p in refs
    ]
    gate = [g for g in (run.gate if run is not None else []) if g.verdict == "stable"]
    legacy = all(p.session is None for p in points)  # stored before schema 5: one session's clock
    # the gate's readings are taken at rest in one position, so their own scatter misses what moves
    # between references (the return to the reference direction on a steep beam, slow flicker): like
    # a reference, a gate node is known no better than the references' scatter between readings, or
    # a line through the nodes pivots on it (a spot's gate reading 0.25 % below its references with
    # a within-window se of 0.03 % tilted the line by 3 of its slope's standard errors)
    nodes += [(g.t, g.lux_mean - dark, max(g.lux_se, single), -1 if legacy else g.session, True) for g in gate]
    nodes.sort()
    at_gate = np.array([n[4] for n in nodes], dtype=bool)
    t = np.array([n[0] for n in nodes])
    v = np.array([n[1] for n in nodes])
    se = np.array([n[2] for n in nodes])
    sessions = None if legacy else np.array([n[3] for n in nodes], dtype=int)
    raw = v
    # references read once (a fly scan's) have only the estimated noise as their error: its own
    # uncertainty (dof) widens the tests of a drift; references with their own scatter do not
    once = bool(refs) and all(p.n_ok <= 1 for p in refs)
    v = smoothed_levels(t, v, sessions, se, dof if once else None, ~at_gate, line=bool(gate))
    level = float(np.mean([p.lux_mean - dark for p in refs])) if refs else 0.0
    rel = single / level if level > 0 else 0.0
    if gate:
        # the epoch's level is the smoothed one at the gate's passing reading, not that reading as
        # measured: the gate stops on the reading that makes the light look stable, so a reading whose
        # noise offsets the lamp's last drift is chosen more often than its share (a selection bias
        # of up to a few tenths of a per cent that every point would carry); its session's other
        # nodes (references) average it out
        e = gate[0]
        k = next(j for j, n in enumerate(nodes) if n[0] == e.t and n[1] == e.lux_mean - dark)
        own = np.ones(t.size, bool) if sessions is None else sessions == sessions[k]
        e_se = max(e.lux_se, single)
        level_se = e_se if own.sum() < 2 else min(e_se, float(np.median(se[own])) / math.sqrt(int(own.sum())))
        return DriftModel(
            dark,
            t,
            v,
            se,
            e.t,
            float(v[k]),
            level_se,
            True,
            "stabilisation gate",
            sessions,
            rel,
            raw,
            gate_nodes=at_gate,
        )
    if nodes:
        last = nodes[-1]
        # the last session's own references (a restart may have cooled the lamp) give the warm-up
        own = np.ones(t.size, bool) if sessions is None else sessions == sessions[-1]
        ext = extrapolate(t[own], raw[own], se[own], last[0])
        if ext is None:
            level, level_se, source = v[-1], last[2], "last reference (unstabilised)"
        else:  # the level's uncertainty is the stabilisation term (stabilisation_u), not the epoch's
            level, level_se = ext.level, 0.0
            source = (
                "stabilised level, extrapolated by a warm-up model from the references up to the last (unstabilised)"
            )
        return DriftModel(dark, t, v, se, last[0], level, level_se, False, source, sessions, rel, raw, ext, at_gate)
    return DriftModel(dark, t, v, se, None, None, 0.0, False, "none (no reference readings)", sessions, rel, raw)


#: a session's drift nodes are smoothed when it has at least this many
SMOOTH_MIN_NODES = 5


def smoothed_levels(
    t: np.ndarray,
    v: np.ndarray,
    sessions: np.ndarray | None,
    se: np.ndarray | None = None,
    dof: float | None = None,
    slope_from: np.ndarray | None = None,
    line: bool = False,
) -> np.ndarray:
    """The reference levels with their noise smoothed out, each session on its own (drift is not
    continuous across a restart): a cubic smoothing spline through a session's nodes (at least
    ``SMOOTH_MIN_NODES``; scipy.interpolate.make_smoothing_spline), which follows a real drift (a
    warming lamp) and flattens the scatter of references that only differ by noise. Without it every
    point would be scaled by the noise of the reference nearest it (and the unstabilised epoch by one
    reading's), an error shared by all the points near that reference.

    With the nodes' standard errors ``se`` the drift is the simplest the data allow
    (:func:`_discrepancy_spline`): a constant, a line, or the smoothest spline whose residuals have
    χ² = Σ((v − s)/se)² no larger than the number of nodes; ``dof``: the degrees of freedom of
    ``se`` when it is an estimate (:func:`reference_noise`), which widens the tests accordingly;
    ``slope_from``: the nodes a line's slope is fitted to (the references, not the gate's readings);
    ``line``: a stabilised run (its epoch on the smoothed levels, so their level cancels): if it
    has one session, its drift is a line at least, never a constant (see ``level`` there).
    Generalised cross-validation,
    used without ``se``, can interpolate a dozen noisy levels (a fly scan's single-window references,
    0.5 % apart, were followed reading for reading).
    """
    from scipy.interpolate import make_smoothing_spline  # deferred: would load scipy

    out = np.array(v, dtype=float)
    groups = [np.arange(t.size)] if sessions is None else [np.flatnonzero(sessions == s) for s in np.unique(sessions)]
    level = not (line and len(groups) == 1)  # a stabilised run of one session: a line at least
    for idx in groups:
        if idx.size < 2 or np.any(np.diff(t[idx]) <= 0):
            continue
        ti, vi = t[idx], v[idx]
        sig = None if se is None else np.asarray(se, dtype=float)[idx]
        own = None if slope_from is None else np.asarray(slope_from, dtype=bool)[idx]
        if idx.size < SMOOTH_MIN_NODES:
            # a short session (a run resumed after a kill): its few nodes are still only as good as
            # their noise, so a constant or a line where they allow one, else as measured
            if sig is not None and np.all(sig > 0):
                out[idx] = _discrepancy_spline(ti, vi, sig, dof, spline=False, level=level, slope_from=own)
            continue
        try:
            if sig is None or not np.all(sig > 0):
                out[idx] = make_smoothing_spline(ti, vi)(ti)
                continue
            out[idx] = _discrepancy_spline(ti, vi, sig, dof, level=level, slope_from=own)
        except (ValueError, np.linalg.LinAlgError):
            continue  # a degenerate set of nodes: left as measured
    return out


def _discrepancy_spline(
    t: np.ndarray,
    v: np.ndarray,
    se: np.ndarray,
    dof: float | None = None,
    spline: bool = True,
    level: bool = True,
    slope_from: np.ndarray | None = None,
) -> np.ndarray:
    """The simplest drift the nodes allow, weights 1/se²: a constant level, else a straight line,
    each kept unless its χ² exceeds the 95 % point of the χ² distribution for its degrees of
    freedom ν (the data show a drift beyond the noise), or, when ``se`` is an estimate with
    ``dof`` degrees of freedom, the 95 % point of ν·F(ν, dof) (the noise estimate's own scatter:
    a low estimate would otherwise call noise a drift, and the spline that follows it moves the
    epoch by a reading's noise); else the smoothest smoothing spline with χ² ≤ n (bisection on
    log λ); with ``spline`` False (too few nodes for one), the nodes as measured instead.

    With ``level`` False (a stabilised run of one session, three nodes or more, whose epoch level is on
    the smoothed levels and cancels in r(t) = s(t)/s(t_e)) the constant is not tried: the
    weighted least-squares line is the simplest drift. A constant chosen because a test did not see
    the slope is a pre-test estimator: its error is the slope the test missed, which the stated drift
    term (the line's slope error, :func:`_affine_ratio_u`) describes only in the mean over slopes,
    too wide for a lamp with none and too narrow for one just below the test's threshold. The line's
    fitted slope has exactly that error, so the term is the standard uncertainty of what is applied
    (GUM 4.2: the estimate whose spread the term states).

    ``slope_from`` (three nodes or more): the nodes the line's slope is fitted to and tested on, its
    level then fitted to every node. The gate stops on the reading that makes the light look stable,
    so its passing reading is a selected one, off by up to a couple of its standard errors; at the end
    of the nodes it has the most leverage on a slope (a gate reading 2 se high among four
    references tilted the line by 0.17 % over the session), and the level cancels in r(t)."""
    from scipy.interpolate import make_smoothing_spline  # deferred: would load scipy

    from goniorig.analysis.quantiles import chi2_ppf, f_ppf  # deferred: would load scipy

    def limit(nu: int) -> float:
        return chi2_ppf(0.95, nu) if not dof else nu * f_ppf(0.95, nu, dof)

    w = 1.0 / se**2
    n = t.size
    const = np.full(n, float(np.sum(w * v) / np.sum(w)))
    if (level or n < 3) and np.sum(w * (v - const) ** 2) <= limit(n - 1):
        return const
    if n < 3:  # two nodes that differ beyond their noise: the line through them is the nodes
        return np.array(v, dtype=float)
    m = np.ones(n, bool) if slope_from is None or int(np.sum(slope_from)) < 3 else np.asarray(slope_from, bool)
    tc = t - t[m].mean()
    slope = float(np.polyfit(tc[m], v[m], 1, w=np.sqrt(w[m]))[0])
    line = float(np.sum(w * (v - slope * tc)) / np.sum(w)) + slope * tc
    if np.sum(w[m] * (v[m] - line[m]) ** 2) <= limit(int(np.sum(m)) - 2):
        return line
    if not spline:
        return np.array(v, dtype=float)
    x = (t - t.mean()) / (float(np.ptp(t)) or 1.0)  # time on a unit span: λ from 1e-10 (interpolation)
    ww = w / w.mean()  # to 1e3 (a straight line already; larger λ is numerically unsound)

    def fitted(log_lam: float) -> tuple[np.ndarray, float]:
        s = make_smoothing_spline(x, v, w=ww, lam=10.0**log_lam)(x)
        return s, float(np.sum(w * (v - s) ** 2))

    lo, hi = -10.0, 3.0
    s_lo, chi_lo = fitted(lo)
    if chi_lo > n:
        return s_lo
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        s_mid, chi = fitted(mid)
        if chi <= n:
            lo, s_lo = mid, s_mid
        else:
            hi = mid
    return s_lo


def reference_noise(refs: list[PointRecord], dark: float = 0.0) -> tuple[float, float]:
    """(σ, its degrees of freedom): the standard error of one reference reading, from the references
    (in time order) themselves. Two references read in windows back to back (a fly scan reads them
    in pairs) differ by noise alone, Δ = v₂ − v₁ with variance 2σ²; the others contribute their
    second differences (:func:`single_reading_se`). The two variance estimates are pooled by their
    counts; the degrees of freedom are the pairs' count plus half the second differences' (adjacent
    second differences share readings). Each part is the larger of its robust (1.4826 · median)
    and its RMS estimate, as in :func:`single_reading_se`."""
    levels = [p.lux_mean - dark for p in refs]
    diffs = [
        b.lux_mean - a.lux_mean
        for a, b in zip(refs, refs[1:], strict=False)
        if abs(b.t_start - a.t_end) < 1e-6 and a.session == b.session
    ]
    n_d = max(0, len(levels) - 2)
    var_d = single_reading_se(levels) ** 2
    var_p = 0.0
    if diffs:
        var_p = _spread(np.asarray(diffs, dtype=float)) ** 2 / 2.0
    n_p = len(diffs)
    if n_p + n_d == 0:
        return 0.0, 0.0
    return math.sqrt((n_p * var_p + n_d * var_d) / (n_p + n_d)), n_p + 0.5 * n_d


def single_reading_se(levels: list[float]) -> float:
    """The standard error of a reference taken as one reading (a fly scan's one window), where its
    own scatter cannot be seen: the scatter of the references' second differences d = v₋ − 2v + v₊
    (a drift smooth over three references cancels; the noise of each adds 1 + 4 + 1 times its
    variance), σ = max(1.4826 · median |d|, √mean d²) / √6: the robust estimate, unless the RMS one
    is larger (readings quantised by the meter's last digit make many d zero, and the median then
    falls short of the noise). 0 with fewer than three references."""
    v = np.asarray(levels, dtype=float)
    if v.size < 3:
        return 0.0
    d = v[:-2] - 2 * v[1:-1] + v[2:]
    return _spread(d) / math.sqrt(6.0)


def _spread(d: np.ndarray) -> float:
    """The scale of zero-mean differences: max(1.4826 · median |d|, √mean d²), the robust estimate
    unless the RMS one is larger (quantised readings make many d zero)."""
    return float(max(1.4826 * np.median(np.abs(d)), np.sqrt(np.mean(d**2))))


def _angles(p: PointRecord) -> tuple[float, float]:
    """The read-back (C, γ) of a point (deg), or its targets when no read-back was stored."""
    if p.c is None or p.gamma is None:
        return p.target_c, p.target_gamma
    return p.c, p.gamma


def drift_corrected(
    run: RunRow, points: list[PointRecord], m: DriftModel | None = None
) -> list[tuple[float, float, float]]:
    """(C, γ, E) of the good points at their read-back angles: dark subtracted, drift corrected, lx (≥ 0);
    the whole rings read on the fly deconvolved along C (:mod:`rig.blur`)."""
    m = m or drift_model(run, points)
    good = good_points(points)
    cfg = run_config(run)
    e = np.array(
        [point_factor(cfg, p) * (p.lux_mean - m.dark) / m.at(0.5 * (p.t_start + p.t_end), p.session) for p in good]
    )
    e, _ = deblur(good, e)
    nodes = at_nodes(good)
    return [
        (*(_node_angles(p) if k in nodes else _angles(p)), max(float(v), 0.0))
        for k, (p, v) in enumerate(zip(good, e, strict=True))
    ]


def _node_angles(p: PointRecord) -> tuple[float, float]:
    """A deblurred fly point's angles: its node's C (the deconvolution put its value there), its
    window's mean γ."""
    return p.target_c, (p.gamma if p.gamma is not None else p.target_gamma)


def intensities(run: RunRow, points: list[PointRecord], m: DriftModel | None = None, deblurred: bool = True):
    """(directions (n, 3), I (n,), u_I (n,), records, dark, drift u, epoch) of the good points, corrected.

    The meter's position follows from the read-back angles of each point (what was measured, not
    what was asked). Whole rings read on the fly are deconvolved along C (``deblurred``; the readings
    are arc averages, :mod:`rig.blur`), their uncertainties propagated through the same map.
    """
    cfg = run_config(run)
    good = good_points(points)
    m = m or drift_model(run, points)
    d = cfg.arm.distance_m
    centre = np.asarray(cfg.arm.centre_offset_m, dtype=float)
    dirs, values, unc = [], [], []
    for p in good:
        k_cal = point_factor(cfg, p)
        e_dir, dist, cos_i = _meter_geometry(d, centre, p)
        r = m.at(0.5 * (p.t_start + p.t_end), p.session)
        e = (p.lux_mean - m.dark) / r
        # one reading (a fly window): its own scatter is not seen, the references' is (DriftModel.single_rel)
        se = ((p.lux_std or 0.0) / math.sqrt(p.n_ok) if p.n_ok > 1 else m.single_rel * abs(p.lux_mean)) / r
        dirs.append(e_dir)
        values.append(k_cal * e * dist * dist / cos_i)
        unc.append(k_cal * se * dist * dist / cos_i)
    values_a, unc_a = np.array(values), np.array(unc)
    if deblurred:
        values_a, unc_a = deblur(good, values_a, unc_a)
        nodes = at_nodes(good)  # their values are now at their nodes' C: so are their directions
        for k in nodes:
            v = d * direction(*_node_angles(good[k])) - centre
            dirs[k] = v / float(np.linalg.norm(v))
        good = [dataclasses.replace(p, c=p.target_c) if k in nodes else p for k, p in enumerate(good)]
    return (
        np.array(dirs),
        np.maximum(values_a, 0.0),
        unc_a,
        good,
        m.dark,
        drift_u(m),
        m.epoch_s,
    )


def drift_u(m: DriftModel, sessions=None, flux_w=None, times=None) -> float:
    """Relative uncertainty left after the drift correction.

    The normalisation to the epoch carries that reading's standard error, and the smoothed level
    the points are divided by carries its own: about that of the mean of the nodes, median(se)/√n.
    Each session is normalised by its own nodes (drift is not interpolated across a restart), so a
    run of several sessions carries each session's level error on its share of the flux:
    √Σ (Φ_k/Φ · median(se_k)/√n_k)², the shares from ``sessions`` (each good point's) and
    ``flux_w`` (its I·ω) where given, else by the sessions' node counts. The linear interpolation
    between nodes errs where the drift curves, estimated by how far each inner node lies from the
    straight line through its neighbours (halved).
    """
    if m.epoch_lux is None or not m.t.size:
        return 0.0
    if times is not None and flux_w is not None and (affine := _affine_ratio_u(m, times, flux_w)) is not None:
        return affine
    se_epoch = math.hypot(m.epoch_se, _levels_se(m, sessions, flux_w)) / m.epoch_lux
    curve = 0.0
    for k in range(1, m.t.size - 1):
        t0, t1, t2 = m.t[k - 1], m.t[k], m.t[k + 1]
        v0, v1, v2 = m.v[k - 1], m.v[k], m.v[k + 1]
        line = v0 + (v2 - v0) * (t1 - t0) / (t2 - t0) if t2 > t0 else v1
        curve = max(curve, 0.5 * abs(v1 - line) / m.epoch_lux)
    return math.hypot(se_epoch, curve)


def _affine_ratio_u(m: DriftModel, times, flux_w) -> float | None:
    """The drift term of a run of one session whose smoothed levels are a constant or a straight
    line (the drift the data allow, :func:`_discrepancy_spline`), and whose epoch level is on that
    line (the gate's smoothed level, or the last reference's): every point is divided by
    r(t) = s(t)/s(t_e) with s = a + b t, in which the line's level a cancels. What is left is its
    slope's error σ_b (weighted least squares through the nodes as measured, se as weights, an
    undetected slope for a constant): δr(t) = σ_b (t − t_e)/s(t_e), common to every point, so
    δΦ/Φ = σ_b |Σ wᵢ (tᵢ − t_e)| / (Σ wᵢ s(t_e)) with wᵢ = Iᵢ ωᵢ. None where this does not apply
    (several sessions, a curved drift, an extrapolated level, no epoch on the line)."""
    if m.extrapolation is not None or m.t.size < 3 or m.epoch_s is None:
        return None
    if m.sessions is not None and np.unique(m.sessions).size > 1:
        return None
    tc = m.t - m.t.mean()
    fit = np.polyval(np.polyfit(tc, m.v, 1), tc)
    if np.max(np.abs(fit - m.v)) > 1e-9 * max(abs(m.epoch_lux), 1e-300):
        return None  # the smoothed drift curves: the general term
    on_line = float(np.interp(m.epoch_s, m.t, m.v))
    if abs(on_line - m.epoch_lux) > 1e-9 * abs(m.epoch_lux):
        return None
    se = np.asarray(m.se, dtype=float)
    if not np.all(se > 0):
        return None
    use = np.ones(m.t.size, bool)  # the nodes the slope was fitted to (_discrepancy_spline's slope_from)
    if m.gate_nodes is not None and int(np.sum(~m.gate_nodes)) >= 3:
        use = ~m.gate_nodes
    w, tn = 1.0 / se[use] ** 2, m.t[use]
    tw = tn - float(np.sum(w * tn) / np.sum(w))
    sigma_b = 1.0 / math.sqrt(float(np.sum(w * tw**2)))
    fw = np.asarray(flux_w, dtype=float)
    t = np.asarray(times, dtype=float)
    if fw.size != t.size or np.sum(fw) <= 0:
        return None
    lever = abs(float(np.sum(fw * (t - m.epoch_s)) / np.sum(fw)))
    return sigma_b * lever / m.epoch_lux


def _levels_se(m: DriftModel, sessions=None, flux_w=None) -> float:
    """The error of the levels the points are divided by, as lux (see :func:`drift_u`)."""
    if m.sessions is None or np.unique(m.sessions).size < 2:
        return float(np.median(m.se)) / math.sqrt(m.t.size)
    ids = np.unique(m.sessions)
    per = {int(k): float(np.median(m.se[m.sessions == k])) / math.sqrt(int(np.sum(m.sessions == k))) for k in ids}
    if sessions is not None and flux_w is not None and len(sessions) == len(flux_w) and np.sum(flux_w) > 0:
        s = np.asarray(sessions)
        w = np.asarray(flux_w, dtype=float)
        share = {k: float(np.sum(w[s == k]) / np.sum(w)) for k in per}
        own = float(np.sum(w[np.isin(s, list(per))]) / np.sum(w))
        orphan = 1.0 - own  # points of sessions without nodes: every node, their mean's error
        pooled = float(np.median(m.se)) / math.sqrt(m.t.size)
        return math.sqrt(sum((share[k] * per[k]) ** 2 for k in per) + (orphan * pooled) ** 2)
    counts = {int(k): int(np.sum(m.sessions == k)) for k in ids}
    total = sum(counts.values())
    return math.sqrt(sum((counts[k] / total * per[k]) ** 2 for k in per))


def stabilisation_u(m: DriftModel, window_s: float) -> float:
    """Relative uncertainty of an unstabilised run's level: the luminaire had not been shown stable.

    Where a warm-up model could be fitted to the run's references (:mod:`rig.warmup`), the flux is
    normalised to the stabilised level it extrapolates, and this is that level's standard
    uncertainty. Otherwise a bound: at least the largest drift the run saw relative to its epoch,
    and at least the change its drift rate could make over one stabilisation window: the slope of
    a least-squares line through all the run's reference levels as measured, taken one standard
    error steeper (the levels scatter; a short run's slope is poorly known and may even point the
    wrong way), times the window. A warming lamp decelerates, so its rate over the run bounds what
    it still had to drift; a short run of a drifting lamp gets a large term, which is the honest
    answer when the rig never saw it settle. The slope's standard error is σ / √Σ(t − t̄)² with σ
    the larger of the levels' standard errors (median) and their
    scatter about the line (of two levels, their difference / √2).
    """
    if m.stabilised or m.epoch_lux is None or m.t.size < 2:
        return 0.0
    if m.extrapolation is not None:
        return m.extrapolation.u_rel
    seen = float(np.max(np.abs(m.v / m.epoch_lux - 1.0)))
    heading = 0.0
    if np.ptp(m.t) > 0:
        tc = m.t - m.t.mean()
        levels = m.v if m.raw is None else m.raw  # as measured: smoothing to a constant would hide a slope
        slope, offset = np.polyfit(tc, levels, 1)
        sigma = float(np.median(m.se)) if m.se.size else 0.0
        if m.t.size >= 3:
            sigma = max(sigma, float(np.sqrt(np.sum((levels - (offset + slope * tc)) ** 2) / (m.t.size - 2))))
        else:  # two levels: their difference is all that shows their scatter
            sigma = max(sigma, float(abs(levels[1] - levels[0])) / math.sqrt(2.0))
        se_slope = sigma / float(np.sqrt(np.sum(tc**2)))
        heading = (abs(float(slope)) + se_slope) * window_s / m.epoch_lux
    return max(seen, heading)


def run_flux(run: RunRow, points: list[PointRecord]) -> RunFlux:
    """Total flux of a run (lm) with its uncertainty budget and its warnings."""
    from goniorig.analysis import checks  # deferred: would load colour, scipy

    cfg = run_config(run)
    if not points:
        raise DataError(f"run {run.run_id} has no measured points yet")
    model = drift_model(run, points)
    dirs, i_cd, u_cd, good, dark, drift_rel, epoch = intensities(run, points, model)
    measured = [p for p in points if p.kind == MEASURE]
    flagged = len(measured) - len(good)
    if len(good) < 4:
        raise DataError(f"run {run.run_id}: only {len(good)} good measurement points; need at least 4")
    lo, hi = cfg.scan.gamma_span()
    coverage = "hemisphere" if hi <= 90.0 else ("upper" if lo >= 90.0 else "sphere")
    dc, dg = cfg.scan.steps()
    planned = [p for p in run.plan if p["kind"] == MEASURE]
    missing = incomplete_reason(run, points) or over_range_reason(points)
    if missing:
        return _incomplete(run, cfg, points, model, (dirs, i_cd, u_cd, good, dark, drift_rel, epoch), missing)
    dist = grid = None
    offset = any(abs(x) > 0 for x in cfg.arm.centre_offset_m)
    notes = checks.run_notes(cfg, run)
    if cfg.scan.adaptive.enabled and not offset:
        from goniorig.photometry.scattered import resample  # deferred: would load scipy

        # the flux is the resampled grid's: on the adaptive points the Voronoi weights are first-order
        # where the refinement changes the spacing, which is where the light changes (a cos² spot:
        # Voronoi +0.17 %, the resampled cubic +0.004 %, benchmarks/adaptive.py). Its discretisation u:
        # the resampled grid's own (its interpolants' disagreement), or, where it is larger, the flux
        # of the points' piecewise-linear interpolant (the other admissible one, on the same
        # triangles) against the cubic's, as a rectangular distribution's half width: on a 2° beam the
        # grid's own term alone covered a fifth of the error (benchmarks/adaptive.py)
        dist, linear, note = resample(good, i_cd, cfg)
        grid = flux(dist, measured=True)
        phi, method = grid.flux_lm, "adaptive"
        u_disc = max(grid.u_lm or 0.0, abs(phi - flux(linear, measured=True).flux_lm) / math.sqrt(3))
        notes.append(note)
    elif not offset and len(good) == len(planned):
        dist = _readback_grid(good, i_cd, dc, dg, (lo, hi))
        grid = flux(dist, measured=True)
        phi, u_disc, method = grid.flux_lm, grid.u_lm or 0.0, "grid"
    else:
        dirs = onto_span(dirs, coverage)
        phi = flux_scattered(dirs, i_cd, hemisphere=coverage != "sphere")
        u_disc, method = _half_set_uncertainty(dirs, i_cd, coverage), "voronoi"
    weights = solid_angles(dirs, coverage)
    u_noise = float(np.sqrt(np.sum((weights * u_cd) ** 2)))
    sessions = [-1 if p.session is None else p.session for p in good]
    mid = [0.5 * (p.t_start + p.t_end) for p in good]
    u_drift = drift_u(model, sessions if model.sessions is not None else None, weights * i_cd, mid) * phi
    u_stab = stabilisation_u(model, cfg.scan.stabilisation.window_s) * phi
    u_blur = _blur_u(run, points, model, good, dc, dg, (lo, hi), phi) if method == "grid" else 0.0
    zero = zero_level(points)
    per_lx = cd_per_lx(cfg, good, model)
    c_offset = float(np.sum(weights * per_lx))  # ∂Φ/∂b: the flux per lux of offset in every reading
    bound = None if zero.measured else stray_bound(cfg, good)
    budget = flux_budget(
        cfg,
        run,
        phi,
        {"noise": u_noise, "discretisation": u_disc, "drift": u_drift, "stabilisation": u_stab, "blur": u_blur},
        _noise_dof(good, points),
        max(len(model.t) - 1, 1),
        zero,
        bound,
        c_offset,
        _angle_sensitivity(good, i_cd, weights),
    )
    powers = [p.power_w for p in points if p.power_w is not None]
    gammas = np.array([p.target_gamma for p in good])
    warnings = checks.run_warnings(cfg, run, model, gammas, i_cd) + _orphan_warnings(model, points)
    if bound is not None:
        warnings.append(checks.stray_light_warning(bound, c_offset, phi))
    if w := checks.range_table_warning(cfg, good):
        warnings.append(w)
    if fly := checks.fly_warning(cfg, points):
        warnings.append(fly)
    if dist is not None and (unresolved := checks.resolution_warning(dist)):
        warnings.append(unresolved)
    return RunFlux(
        phi,
        budget.repeatability_lm,
        budget.u_c,
        budget.lm(),
        len(good),
        flagged,
        method,
        dark,
        drift_rel,
        epoch,
        dist,
        grid,
        float(np.mean(powers)) if powers else None,
        stabilised=model.stabilised,
        epoch_source=model.epoch_source,
        extrapolated=model.extrapolation is not None,
        warnings=warnings,
        lower_bound=any(w["code"] in checks.LOWER_BOUND_CODES for w in warnings),
        notes=notes,
        budget=budget,
        zero=zero,
    )


#: DIN 5032-7 class limits of linearity (a fraction), the part of the class's total error that a
#: calibration at one illuminance does not remove (the DIN 5032-7 class table as reproduced in the
#: MX-Elektronik Minilux user manual)
METER_CLASS_LINEARITY = {"L": 0.002, "A": 0.01, "B": 0.02, "C": 0.05}


def flux_budget(
    cfg: RigConfig,
    run: RunRow,
    phi: float,
    measured: dict[str, float],
    noise_dof: float,
    drift_dof: float,
    zero: ZeroLevel,
    bound: dict | None,
    c_offset: float,
    c_angle: float,
) -> Budget:
    """The GUM budget of a run's flux Φ (lm) (:mod:`rig.budget`): the measurement's own terms
    (``measured``, lm: noise, discretisation, drift, stabilisation, blur), then the photometer's
    calibration, spectral mismatch and linearity (or, without a calibration, its DIN 5032-7 class as
    a whole), its temperature where entered, the distance, the angular position and stray light."""
    comps = [
        Component(
            "noise",
            "the readings' noise (each point's standard error)",
            measured["noise"],
            "lm",
            1.0,
            "A",
            "normal",
            noise_dof,
            True,
        ),
        Component(
            "discretisation",
            "the angular sampling (grid halving, admissible interpolants)",
            measured["discretisation"],
            "lm",
            1.0,
            "B",
            "rectangular",
            math.inf,
            True,
        ),
        Component(
            "drift", "the drift correction (references)", measured["drift"], "lm", 1.0, "A", "normal", drift_dof, True
        ),
        Component(
            "stabilisation",
            "the stabilised level of an unstabilised run",
            measured["stabilisation"],
            "lm",
            1.0,
            "B",
            "normal",
            math.inf,
            True,
        ),
        Component(
            "blur", "the on-the-fly blur correction", measured["blur"], "lm", 1.0, "B", "rectangular", math.inf, True
        ),
    ]
    ph = cfg.photometer
    cal = ph.calibration
    if cal is None:  # the class's total error bounds calibration, f1', f2, linearity and fatigue at once
        comps.append(
            Component(
                "meter_class",
                f"the meter's DIN 5032-7 class {ph.meter_class} (its total error: no calibration entered)",
                rectangular(METER_CLASS_TOTAL[ph.meter_class]),
                "1",
                phi,
                "B",
                "rectangular",
            )
        )
    else:
        comps += [
            Component(
                "calibration",
                f"the calibration factor (certificate {cal.certificate or 'unnamed'})",
                cal.u_rel,
                "1",
                phi,
                "B",
                "normal",
            ),
            Component(
                "spectral_mismatch",
                "the spectral mismatch to the luminaire (f1' or the correction's u)",
                cal.spectral_u_rel(),
                "1",
                phi,
                "B",
                "normal" if cal.smcf_u_rel is not None else "rectangular",
            ),
            Component(
                "linearity",
                f"linearity and range changes (DIN 5032-7 class {ph.meter_class})",
                rectangular(METER_CLASS_LINEARITY[ph.meter_class]),
                "1",
                phi,
                "B",
                "rectangular",
            ),
        ]
        t = cfg.run.ambient_temperature_c
        if cal.temperature_coefficient_per_k is not None and t is not None:
            comps.append(
                Component(
                    "temperature",
                    f"the meter at {t:g} °C, calibrated at {cal.temperature_c:g} °C",
                    rectangular(cal.temperature_coefficient_per_k * abs(t - cal.temperature_c)),
                    "1",
                    phi,
                    "B",
                    "rectangular",
                )
            )
    comps.append(
        Component(
            "distance",
            "the photometric distance (E d², δI/I = 2 δd/d)",
            DISTANCE_U_M,
            "m",
            2 * phi / cfg.arm.distance_m,
            "B",
            "normal",
        )
    )
    comps.append(
        Component(
            "angular_position",
            "the arm's angle frame and read-back (one encoder tick / √12)",
            encoder_u_deg(run_config(run)),
            "deg",
            c_angle,
            "B",
            "rectangular",
        )
    )
    if zero.measured:
        what = "the zero level (dark" + (" and shadowed" if zero.shadow_lx is not None else "") + " readings)"
        comps.append(Component("stray_light", what, zero.u_lx, "lx", c_offset, "A", "normal", zero.dof))
    else:
        comps.append(
            Component(
                "stray_light",
                "stray and ambient light, not measured (a bound, not corrected)",
                rectangular(bound["offset_lx"]),
                "lx",
                c_offset,
                "B",
                "rectangular",
            )
        )
    return Budget(tuple(comps))


def cd_per_lx(cfg: RigConfig, good: list[PointRecord], m: DriftModel) -> np.ndarray:
    """For each good point, its intensity per lux of (offset-corrected) reading, k d² / (cos θᵢ r(t))
    (cd/lx): what an offset in every reading does to each intensity (see :func:`intensities`)."""
    d = cfg.arm.distance_m
    centre = np.asarray(cfg.arm.centre_offset_m, dtype=float)
    out = []
    for p in good:
        _, dist, cos_i = _meter_geometry(d, centre, p)
        out.append(point_factor(cfg, p) * dist * dist / (cos_i * m.at(0.5 * (p.t_start + p.t_end), p.session)))
    return np.array(out)


def _meter_geometry(d: float, centre: np.ndarray, p: PointRecord) -> tuple[np.ndarray, float, float]:
    """(emission direction, true distance (m), cos θᵢ) of a point: the meter at d · û(C, γ) of its
    read-back angles, facing the rig centre (its normal −û), seen from the photometric centre."""
    u = direction(*_angles(p))
    v = d * u - centre
    dist = float(np.linalg.norm(v))
    e_dir = v / dist
    return e_dir, dist, float(np.dot(e_dir, u))


def stray_bound(cfg: RigConfig, good: list[PointRecord]) -> dict:
    """How large an offset (stray and ambient light) in every reading could be when no zero level
    was measured: the luminaire's light is never negative, so no offset exceeds what the dimmest
    γ ring reads (its mean), and none below the meter's resolution can be seen at all; the bound is
    the larger. {"offset_lx", "gamma_deg" (the dimmest ring), "ring_lx", "resolution_lx"}."""
    rings: dict[float, list[float]] = {}
    for p in good:
        rings.setdefault(p.target_gamma, []).append(p.lux_mean)
    gamma, lux = min(((g, float(np.mean(v))) for g, v in rings.items()), key=lambda x: x[1])
    res = cfg.photometer.resolution_lx()
    return {"offset_lx": max(lux, res), "gamma_deg": gamma, "ring_lx": lux, "resolution_lx": res}


def _noise_dof(good: list[PointRecord], points: list[PointRecord]) -> float:
    """The noise term's degrees of freedom: Σ (nᵢ − 1) of the points' own readings, or, where each
    point is one reading (a fly window), those of the references' scatter (:func:`reference_noise`)."""
    own = sum(max(p.n_ok - 1, 0) for p in good)
    if own > 0:
        return float(own)
    refs = sorted((p for p in points if p.kind == REFERENCE and p.lux_mean), key=lambda p: p.t_start)
    return max(reference_noise(refs)[1], 1.0)


def _angle_sensitivity(good: list[PointRecord], i_cd: np.ndarray, weights: np.ndarray) -> float:
    """∂Φ/∂γ (lm/deg) for an error of the angle frame: each intensity is really ∂I/∂γ · δγ away
    from where it is taken to be, so Φ moves by Σ wᵢ ∂I/∂γᵢ δγ for a common error (the frame's
    zero), and by √Σ (wᵢ ∂I/∂γᵢ)² δγ for independent ones (each read-back's quantisation): the
    root sum of both. ∂I/∂γ by finite differences along each C plane's γ (the poles in every plane)."""
    grad = np.zeros(len(good))
    poles = [k for k, p in enumerate(good) if p.target_gamma in (0.0, 180.0)]
    planes: dict[float, list[int]] = {}
    for k, p in enumerate(good):
        if p.target_gamma not in (0.0, 180.0):
            planes.setdefault(round(p.target_c, 6), []).append(k)
    for idx in planes.values():
        ks = sorted(idx + poles, key=lambda k: good[k].target_gamma)
        g = np.array([good[k].target_gamma for k in ks])
        if g.size < 2 or np.any(np.diff(g) <= 0):
            continue
        d = np.gradient(i_cd[ks], g)
        for j, k in enumerate(ks):
            if k not in poles:
                grad[k] = d[j]
    wg = weights * grad
    return math.hypot(float(np.sum(wg)), float(np.sqrt(np.sum(wg**2))))


def _blur_u(run, points, model, good, dc, dg, span, phi: float) -> float:
    """The blur term (lm): how far the flux moves when the fly rings' deconvolution is undone. The
    correction keeps each ring's mean, so this is small where the sampling resolves the beam; where
    it does not, it grows with the aliasing the correction cannot remove."""
    if not fly_rings(good):
        return 0.0
    raw = intensities(run, points, model, deblurred=False)[1]
    try:
        return abs(flux(_readback_grid(good, raw, dc, dg, span), measured=True).flux_lm - phi)
    except DataError:
        return 0.0


def _orphan_warnings(model: DriftModel, points: list[PointRecord]) -> list[dict]:
    orphans = model.orphans(points)
    if not orphans:
        return []
    text = ", ".join(str(k) for k in orphans)
    return [
        {
            "code": "drift_across_restart",
            "message": f"session {text} took no reference or gate reading of its own: its drift correction is "
            "interpolated across a restart (enable scan.stabilisation or scan.reference_every)",
        }
    ]


def _incomplete(run: RunRow, cfg: RigConfig, points, model: DriftModel, measured, reason: str) -> RunFlux:
    """A run with no total flux (null, with the reason: incomplete, or read over range), only the flux
    of the γ bands whose every planned point is stored and good, labelled as that zone's and nothing
    more; an ``incomplete_run`` and an ``over_range`` warning say which applies."""
    from goniorig.analysis import checks  # deferred: would load colour, scipy

    dirs, i_cd, u_cd, good, dark, drift_rel, epoch = measured
    measured_points = [p for p in points if p.kind == MEASURE]
    warnings = checks.run_warnings(cfg, run, model, np.array([p.target_gamma for p in good]), i_cd)
    if fly := checks.fly_warning(cfg, points):
        warnings.append(fly)
    over = over_range_reason(points)
    if over:  # the edge rings are judged against a maximum the meter could not read: not at all
        warnings = [w for w in warnings if w["code"] not in checks.LOWER_BOUND_CODES]
    for code, why in ((OVER_RANGE, over), ("incomplete_run", incomplete_reason(run, points))):
        if why:
            warnings.insert(0, {"code": code, "message": why})
    powers = [p.power_w for p in points if p.power_w is not None]
    return RunFlux(
        None,
        None,
        None,
        {},
        len(good),
        len(measured_points) - len(good),
        "none",
        dark,
        drift_rel,
        epoch,
        None,
        None,
        float(np.mean(powers)) if powers else None,
        stabilised=model.stabilised,
        epoch_source=model.epoch_source,
        extrapolated=model.extrapolation is not None,
        warnings=warnings,
        null_reason=reason,
        zone=_zone_flux(run, cfg, good, dirs, i_cd, u_cd, drift_rel),
        notes=checks.run_notes(cfg, run),
    )


def _zone_flux(run: RunRow, cfg: RigConfig, good, dirs, i_cd, u_cd, drift_rel: float) -> dict | None:
    """The flux between the first and last γ ring of the widest band of consecutive whole rings (every
    planned point of each stored and good), on the measured grid; None when no band of two rings
    exists, or the photometric centre is offset (the grid then does not hold)."""
    if any(abs(x) > 0 for x in cfg.arm.centre_offset_m):
        return None
    dc, dg = cfg.scan.steps()
    ok = {p.index for p in good}
    rings: dict[float, bool] = {}
    for p in run.plan:
        if p["kind"] == MEASURE:
            g = round(float(p["gamma"]), 6)
            rings[g] = rings.get(g, True) and p["index"] in ok
    gammas = sorted(rings)
    best: tuple[int, int] | None = None
    start = None
    for k, g in enumerate([*gammas, None]):
        whole = g is not None and rings[g]
        if whole and start is None:
            start = k
        if not whole and start is not None:
            if k - start >= 2 and (best is None or k - start > best[1] - best[0]):
                best = (start, k)
            start = None
    if best is None:
        return None
    lo, hi = gammas[best[0]], gammas[best[1] - 1]
    sel = [k for k, p in enumerate(good) if lo - 1e-6 <= p.target_gamma <= hi + 1e-6]
    band = [good[k] for k in sel]
    try:
        dist = _readback_grid(band, i_cd[sel], dc, dg, (lo, hi))
        fr = flux(dist, measured=True)
    except DataError:
        return None
    weights = solid_angles(dirs, "sphere" if max(gammas) > 90 else "hemisphere")[sel]
    u = math.sqrt(float(np.sum((weights * u_cd[sel]) ** 2)) + (fr.u_lm or 0.0) ** 2 + (drift_rel * fr.flux_lm) ** 2)
    return {
        "gamma_deg": [lo, hi],
        "flux_lm": fr.flux_lm,
        "flux_u_lm": u,
        "label": f"flux of the measured zone γ {lo:g}–{hi:g}° only, not the luminaire's total",
    }


def _readback_grid(
    good: list[PointRecord], i_cd: np.ndarray, dc: float, dg: float, span: tuple[float, float]
) -> Distribution:
    """The grid distribution at the nominal angles, from intensities measured at the read-back angles.

    Servo goals are whole ticks, so a point is measured up to ±0.04° (and the encoder's noise) away
    from its grid node. Each value is moved to its node along the distribution's own interpolant:
    I(node) ≈ I(read-back) + Î(node) − Î(read-back), with Î the cubic interpolant of the current
    estimate; three passes converge for offsets this small.
    """
    dist = _grid_distribution(good, i_cd, dc, dg, span)
    rb = np.array([_angles(p) for p in good])
    nominal = np.array([(p.target_c, p.target_gamma) for p in good])
    if np.allclose(rb, nominal, atol=1e-9):
        return dist
    # beyond the grid's γ range the interpolant is not defined: there the offset is reflected,
    # Î(node) − Î(node + δ) ≈ Î(node − δ) − Î(node), which agrees to first order
    lo, hi = span
    outside = (rb[:, 1] < lo) | (rb[:, 1] > hi)
    mirrored = rb.copy()
    mirrored[outside] = 2 * nominal[outside] - rb[outside]
    values = i_cd
    for _ in range(3):
        at_node = values  # the interpolant passes through its nodes
        at_rb = intensity_at(dist, mirrored[:, 0], mirrored[:, 1])
        shift = np.where(outside, at_rb - at_node, at_node - at_rb)
        values = np.maximum(i_cd + shift, 0.0)
        dist = _grid_distribution(good, values, dc, dg, span)
    return dist


def _grid_distribution(
    good: list[PointRecord], i_cd: np.ndarray, dc: float, dg: float, span: tuple[float, float]
) -> Distribution:
    lo, hi = span
    c_vals = np.arange(0.0, 360.0 - 1e-9, dc)
    g_vals = np.arange(lo, hi + 1e-9, dg)
    grid = np.full((c_vals.size, g_vals.size), np.nan)
    for p, v in zip(good, i_cd, strict=True):
        j = int(round((p.target_gamma - lo) / dg))
        if p.target_gamma in (0.0, 180.0):
            grid[:, j] = v  # the pole is one direction
        else:
            grid[int(round(p.target_c / dc)) % c_vals.size, j] = v
    if np.isnan(grid).any():
        raise DataError("grid has holes")
    return Distribution(c_vals, g_vals, grid, Symmetry.NONE)


def onto_span(dirs: np.ndarray, coverage: str) -> np.ndarray:
    """Directions read back a hair beyond the scanned hemisphere's edge (a servo goal rounds to a
    whole tick: γ 90.04°) put on the edge, so the hemisphere's Voronoi cells end there."""
    if coverage == "sphere":
        return dirs
    d = np.array(dirs, dtype=float)
    d[:, 2] = np.minimum(d[:, 2], 0.0) if coverage == "hemisphere" else np.maximum(d[:, 2], 0.0)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def solid_angles(dirs: np.ndarray, coverage: str) -> np.ndarray:
    """The solid angle (sr) each direction stands for: its spherical Voronoi cell (a hemisphere's
    directions are mirrored across the horizon first, and those on it counted half)."""
    pts = onto_span(dirs, coverage)
    if coverage in ("hemisphere", "upper"):
        # on the horizon to within 0.2″ (a fly window's mean γ reads 90° ± 1e-7): its mirror image
        # would be the same generator
        on_eq = np.abs(pts[:, 2]) <= 1e-6
        mirror = pts[~on_eq] * np.array([1.0, 1.0, -1.0])
        areas = voronoi_areas(np.vstack([pts, mirror]))[: len(pts)]
        return np.where(on_eq, 0.5, 1.0) * areas
    return voronoi_areas(pts)


def _half_set_uncertainty(dirs, i_cd, coverage) -> float:
    """For scattered points: |Φ(all) − Φ(every other point)|, a rough discretisation estimate."""
    if len(dirs) < 12:
        return 0.0
    full = flux_scattered(dirs, i_cd, hemisphere=coverage != "sphere")
    half = flux_scattered(dirs[::2], i_cd[::2], hemisphere=coverage != "sphere")
    return abs(full - half)
