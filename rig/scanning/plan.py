"""Scan plans as pure data: ordered points with stable indices, fixed before any motion.

A C-γ grid of ΔC × Δγ covers the hemisphere (γ 0–90°) or the sphere (γ 0–180°). The poles are one
direction each, measured once; at a pole the azimuth stays where it was, since every C is the same
direction there. The serpentine order sweeps γ up one C plane and down the
next, which keeps travel small; raster sweeps γ up every plane. Reference points (the reference
direction, for drift correction) are inserted every N measurement points and at the end; dark points
(luminaire off) come first and last, and shadowed points (luminaire on, a baffle between it and the
head: the room's stray light) just before the last dark points, all at the park position. Indices
are 0…n−1 in order and never change.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from goniorig.config import RigConfig
from goniorig.drivers.dxl_units import cruise_time, profile_time, span_ticks

MEASURE, REFERENCE, DARK, SHADOW = "measure", "reference", "dark", "shadow"
#: the kinds that measure the zero level, at rest at the park position (rig.analysis.zero_level)
ZERO_KINDS = (DARK, SHADOW)


@dataclass(frozen=True)
class Point:
    """One planned stop of the arm: stable index, kind, and target angles (deg)."""

    index: int
    kind: str
    c: float
    gamma: float


@dataclass(frozen=True)
class Plan:
    points: tuple[Point, ...]
    grid: tuple[float, float]
    coverage: str

    @property
    def measure_points(self) -> list[Point]:
        return [p for p in self.points if p.kind == MEASURE]

    def to_json(self) -> list[dict]:
        return [asdict(p) for p in self.points]

    @classmethod
    def from_json(cls, rows: list[dict], grid: tuple[float, float], coverage: str) -> Plan:
        return cls(tuple(Point(**r) for r in rows), grid, coverage)


def grid_directions(
    dc: float, dg: float, coverage: str | tuple[float, float], order: str = "serpentine"
) -> list[tuple[float, float]]:
    """The (C, γ) directions of a grid in scan order; each pole once.

    ``coverage``: "hemisphere" (γ 0–90), "sphere" (γ 0–180), or a (lo, hi) γ range.
    """
    lo, hi = (0.0, 90.0 if coverage == "hemisphere" else 180.0) if isinstance(coverage, str) else coverage
    n_c = int(round(360.0 / dc))
    gammas = [lo + k * dg for k in range(int(round((hi - lo) / dg)) + 1)]
    inner = [g for g in gammas if 0 < g < 180]
    out: list[tuple[float, float]] = [(0.0, 0.0)] if lo == 0 else []
    for i in range(n_c):
        c = i * dc
        ring = inner if (order == "raster" or i % 2 == 0) else inner[::-1]
        out.extend((c, g) for g in ring)
    if hi >= 180:
        out.append((0.0, 180.0) if n_c % 2 == 0 or order == "raster" else ((n_c - 1) * dc, 180.0))
    return out


def build(cfg: RigConfig, sim: bool = False) -> Plan:
    """The plan the config describes; ``sim``: for the simulated rig (``scan.dark_points`` "auto"
    then reads one dark point before and after, :meth:`rig.config.ScanConfig.dark_count`)."""
    darks = cfg.scan.dark_count(sim, cfg.relay is not None)
    dc, dg = cfg.scan.steps()
    dirs = grid_directions(dc, dg, cfg.scan.gamma_span(), cfg.scan.order)
    ref = (float(cfg.scan.reference_deg[0]), float(cfg.scan.reference_deg[1]))
    every = cfg.scan.reference_every
    rows: list[tuple[str, float, float]] = []
    park = (float(cfg.scan.park_deg[0]), float(cfg.scan.park_deg[1]))
    rows += [(DARK, *park)] * darks
    if every:
        rows.append((REFERENCE, *ref))
    rows += _with_references(dirs, cfg)
    if not cfg.scan.adaptive.enabled:  # an adaptive run's come after its last round (closing_points)
        rows += [(SHADOW, *park)] * cfg.scan.shadow_points
        rows += [(DARK, *park)] * darks
    return Plan(tuple(_points(rows, 0, rows[0][1])), (dc, dg), cfg.scan.coverage)


def _points(rows: list[tuple[str, float, float]], start: int, c_prev: float) -> list[Point]:
    """Rows (kind, C, γ) as points indexed from ``start``; at a pole every C is the same direction, so
    the azimuth stays where the previous point (C ``c_prev`` before the first) had it."""
    points = []
    for i, (kind, c, g) in enumerate(rows):
        if g in (0.0, 180.0):
            c = c_prev
        points.append(Point(start + i, kind, c, g))
        c_prev = c
    return points


def _with_references(directions: list[tuple[float, float]], cfg: RigConfig) -> list[tuple[str, float, float]]:
    """Rows (kind, C, γ) of ``directions`` to measure, with a reference after every
    ``scan.reference_every`` of them and one at the end."""
    every = cfg.scan.reference_every
    ref = (REFERENCE, float(cfg.scan.reference_deg[0]), float(cfg.scan.reference_deg[1]))
    rows: list[tuple[str, float, float]] = []
    for k, (c, g) in enumerate(directions):
        rows.append((MEASURE, c, g))
        if every and (k + 1) % every == 0:
            rows.append(ref)
    if every and (not rows or rows[-1][0] != REFERENCE):
        rows.append(ref)
    return rows


def _appended(plan: Plan, rows: list[tuple[str, float, float]]) -> list[Point]:
    """``rows`` as the points that follow ``plan``'s last."""
    return _points(rows, len(plan.points), plan.points[-1].c if plan.points else 0.0)


def round_points(plan: Plan, directions: list[tuple[float, float]], cfg: RigConfig) -> list[Point]:
    """An adaptive round's points (:mod:`rig.scanning.adaptive`), appended to ``plan``: its
    directions, with a reference every ``scan.reference_every`` of them and one at its end."""
    return _appended(plan, _with_references(directions, cfg)) if directions else []


def closing_points(plan: Plan, cfg: RigConfig, sim: bool) -> list[Point]:
    """The shadowed and dark points an adaptive run reads after its last round (those a uniform plan
    ends with), appended to ``plan``."""
    park = (float(cfg.scan.park_deg[0]), float(cfg.scan.park_deg[1]))
    darks = cfg.scan.dark_count(sim, cfg.relay is not None)
    return _appended(plan, [(SHADOW, *park)] * cfg.scan.shadow_points + [(DARK, *park)] * darks)


@dataclass(frozen=True)
class PlanSummary:
    points: int
    measure: int
    reference: int
    dark: int
    travel_deg: dict[str, float]
    duration_s: float
    lower_bound_s: float
    violations: list[str]
    shadow: int = 0


def summarize(plan: Plan, cfg: RigConfig) -> PlanSummary:
    """Point counts, travel per axis, the estimated duration (rig s) and every soft-limit violation.

    Duration per point: the slower axis's trapezoidal profile for its move, its dwell, the meter's
    settle time, and ``samples`` measurement intervals (the first reading must come from a
    measurement that started after the arm arrived), plus half an interval on average for a
    free-running meter (the T-10A) to reach its next window boundary. The lower bound counts only
    pure travel at the profile velocity plus the readings.
    """
    az, el = cfg.axes.azimuth, cfg.axes.elevation
    here = (az.home_deg, el.home_deg)
    travel = {"azimuth": 0.0, "elevation": 0.0}
    total = bound = 0.0
    violations = []
    ph = cfg.photometer
    read_time = ph.settle_s + ph.samples * ph.sample_interval_s
    if getattr(ph, "driver", "") == "t10a":  # free-running: the wait for the next window boundary
        read_time += 0.5 * ph.sample_interval_s
    for p in plan.points:
        for name, ax, target in (("azimuth", az, p.c), ("elevation", el, p.gamma)):
            lo, hi = ax.limits_deg
            if not lo <= target <= hi:
                violations.append(
                    f"point {p.index} ({p.kind} C{p.c:g} γ{p.gamma:g}): {name} {target:g}° "
                    f"outside the soft limits {lo:g}° to {hi:g}°"
                )
        d_az, d_el = abs(p.c - here[0]), abs(p.gamma - here[1])
        travel["azimuth"] += d_az
        travel["elevation"] += d_el
        t_az = _move_time(d_az, az)
        t_el = _move_time(d_el, el)
        total += max(t_az, t_el) + read_time
        bound += max(_travel_time(d_az, az), _travel_time(d_el, el)) + ph.samples * ph.sample_interval_s
        here = (p.c, p.gamma)
    counts = {k: sum(1 for p in plan.points if p.kind == k) for k in (MEASURE, REFERENCE, DARK, SHADOW)}
    return PlanSummary(
        len(plan.points),
        counts[MEASURE],
        counts[REFERENCE],
        counts[DARK],
        travel,
        total,
        bound,
        violations,
        counts[SHADOW],
    )


def _move_time(deg: float, ax) -> float:
    if deg <= 0:
        return 0.0
    return profile_time(span_ticks(deg, ax.gear_ratio), ax.velocity_rpm, ax.acceleration_rpm2 or math.inf) + ax.dwell_s


def _travel_time(deg: float, ax) -> float:
    """Pure travel at the profile velocity (no acceleration, no settling)."""
    return cruise_time(span_ticks(deg, ax.gear_ratio), ax.velocity_rpm)


@dataclass(frozen=True)
class FlyEstimate:
    """The on-the-fly scan of a plan: ring sweeps at constant C velocity, the meter reading all the time."""

    rings: int
    velocity_deg_s: float  # C velocity: one measurement interval per C step (contiguous windows)
    duration_s: float  # estimate: sweeps, joins between rings, poles and references as step points
    bound_s: float  # the physical bound: max(travel at the profile velocity, readings × interval)


#: an on-the-fly scan reads the plan's references this many at a time, back to back, on half as many
#: trips to the reference direction (rig.strategies.fly)
FLY_REFS_PER_TRIP = 2


def fly_estimate(plan: Plan, cfg: RigConfig) -> FlyEstimate:
    """How long the plan takes on the fly (rig s), as :mod:`rig.strategies.fly` measures it.

    Each γ ring of measurement points is swept once at v = ΔC / T (T the meter's interval; capped
    by the azimuth's profile velocity), so that every reading's window covers one C step: a ring of
    n points (those read at rest at a soft limit included) takes max(n ΔC / v, n T), plus one
    window for the run-up from its first point at rest. Moving on to a point at rest (the next
    ring's, a reference) costs the move (its profile and dwell), the meter's settle time and the
    wait for the next window boundary, T/2 on average. Rings are joined by the elevation step;
    the references go ``FLY_REFS_PER_TRIP`` at a time (one window each, back to back) on trips
    spread over the rings, out to the reference direction and back, at the rings' mean γ from
    it; poles and dark points are one window each at rest after a move of half the scanned γ.
    The bound is max(all travel at the azimuth's profile velocity, every reading × T).
    """
    az, el = cfg.axes.azimuth, cfg.axes.elevation
    ph = cfg.photometer
    dc, dg = plan.grid
    interval = max(ph.sample_interval_s, 1e-3)
    v_max = az.velocity_rpm * 6.0 / az.gear_ratio  # deg/s of the axis
    v = min(dc / interval, v_max)

    def hop(deg: float) -> float:  # a move to a point at rest, settled, until its window begins
        return _move_time(deg, el) + ph.settle_s + 0.5 * interval

    rings: dict[float, int] = {}
    refs = others = 0
    for p in plan.points:
        if p.kind == MEASURE and p.gamma not in (0.0, 180.0):
            rings[p.gamma] = rings.get(p.gamma, 0) + 1
        elif p.kind == REFERENCE:
            refs += 1
        else:
            others += 1
    total = others * (hop(0.5 * plan_span(plan)) + interval)
    travel = readings = 0.0
    for n in rings.values():
        total += max(n * dc / v, n * interval) + interval + hop(dg)
        travel += n * dc
        readings += n
    if refs:
        total += refs * interval
        trips = min(len(rings), math.ceil((refs - 1) / FLY_REFS_PER_TRIP)) if rings else refs
        ref_gamma = cfg.scan.reference_deg[1]
        mean_gap = sum(abs(g - ref_gamma) for g in rings) / len(rings) if rings else 0.0
        total += trips * (2 * hop(mean_gap) - hop(dg))  # out and back instead of the ring's join
    bound = max(travel / v_max, (readings + refs + others) * interval)
    return FlyEstimate(len(rings), v, total, bound)


def plan_span(plan: Plan) -> float:
    """The γ range the plan's points cover (deg)."""
    gs = [p.gamma for p in plan.points]
    return max(gs) - min(gs) if gs else 0.0
