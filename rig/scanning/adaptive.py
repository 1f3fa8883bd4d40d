"""Adaptive refinement (``[scan.adaptive]``): measure where the light changes.

A coarse first pass (the config's ``scan.grid``), then rounds that add points where the measured
distribution is least known, until its discretisation is as well known as a uniform reference grid's
(``scan.adaptive.reference_grid``, 2.5° × 2.5° by default), or a point or rig-time budget is spent.

**Cells.** The first pass's grid divides the C-γ rectangle into cells (a cell at a pole is a
triangle on the sphere: its two pole corners are the one pole point). A round splits cells in two,
along C or along γ, or in four; a split's new corners are the new points. A cell's corners are
always measured points, so a leaf cell's values are its four corners' intensities.

**Where the distribution is least known.** Two admissible interpolants of the measured intensities
are compared at each leaf cell's edge midpoints: the linear one along the edge (what the cell's own
corners say) and a C¹ cubic over every point (Clough-Tocher, scipy, on the C-γ plane, periodic in
C). Their difference, times the cell's solid angle, is the cell's indicator in lm along each
direction: e_C (edges of constant γ: the change along C) and e_γ. A cell is split along the
direction(s) whose indicator is at least half its largest. Cells across the beam's and the field's
edges (I = 50 % and 10 % of the maximum between their corners) are split along γ until their γ
extent is ``edge_step_deg``, so that the beam and field angles are read between points that close.

**Stopping.** The sum E = Σ (e_C + e_γ) over the leaf cells estimates the flux's discretisation
error. The same estimator over the cells of the reference grid, with every value taken from the
cubic interpolant of the measured points, gives E_ref: the reference grid's discretisation on this
luminaire, as well as it can be told from the points so far. The scan stops when E ≤ E_ref (or
``flux_target_rel`` × Φ, where the user sets it) and no beam or field edge is open, or when the next
round would pass ``max_points`` or ``max_rig_time_s``, or no cell can be split any further
(``min_step_deg``). A round takes the cells of largest indicator first, at most ``round_points``
new points (0: a third of the points so far, at least 40).

**Replay.** Each round's decisions are a function of the stored readings of the rounds before it
alone (their intensities computed from those records only, references included), so a resumed run
replays every earlier round from the store, checks that it gives the plan as stored, and makes the
same next decision the uninterrupted run would have made. No state but the plan and the readings is
kept.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from goniorig.analysis.reduction import drift_model, intensities
from goniorig.config import RigConfig, parse_grid
from goniorig.photometry.scattered import Interpolant, key, node_values
from goniorig.scanning.plan import DARK, MEASURE, Plan, build, closing_points, grid_directions, round_points

#: the intensity thresholds (fractions of the maximum) whose crossings give the beam and field angles
EDGES = (0.5, 0.1)


@dataclass(frozen=True)
class Cell:
    """A cell of the C-γ plane (deg): C from ``c0`` to ``c1`` (c1 may be 360), γ from ``g0`` to ``g1``."""

    c0: float
    c1: float
    g0: float
    g1: float

    def solid_angle(self) -> float:
        """Ω = ΔC (rad) · (cos γ₀ − cos γ₁), in sr."""
        return math.radians(self.c1 - self.c0) * (math.cos(math.radians(self.g0)) - math.cos(math.radians(self.g1)))

    def corners(self) -> list[tuple[float, float]]:
        return [(self.c0, self.g0), (self.c1, self.g0), (self.c0, self.g1), (self.c1, self.g1)]

    def split(self, along: str) -> list[Cell]:
        """The halves along "C" or "γ", or the quarters ("both")."""
        cm, gm = 0.5 * (self.c0 + self.c1), 0.5 * (self.g0 + self.g1)
        if along == "C":
            return [Cell(self.c0, cm, self.g0, self.g1), Cell(cm, self.c1, self.g0, self.g1)]
        if along == "γ":
            return [Cell(self.c0, self.c1, self.g0, gm), Cell(self.c0, self.c1, gm, self.g1)]
        return [q for half in self.split("C") for q in half.split("γ")]


def first_cells(dc: float, dg: float, span: tuple[float, float]) -> list[Cell]:
    """The cells of the first pass's grid, ΔC × Δγ over γ ``span``, in C then γ order."""
    lo, hi = span
    n_c, n_g = int(round(360.0 / dc)), int(round((hi - lo) / dg))
    return [Cell(i * dc, (i + 1) * dc, lo + j * dg, lo + (j + 1) * dg) for i in range(n_c) for j in range(n_g)]


def _edge_mid_gaps(
    cells: list[Cell], corner: Callable | None, f: Interpolant, noise: Callable | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Per cell, |cubic − linear| at the midpoints of its edges of constant γ (mean of the two: the
    change along C) and of constant C (the change along γ), in cd. ``noise``: the corners' standard
    uncertainties (cd); a gap within twice theirs (mean of the edge's two) counts as none, so that the
    refinement does not chase the meter's noise, and a reading's noise does not move a decision."""
    n = len(cells)
    c0 = np.array([x.c0 for x in cells])
    c1 = np.array([x.c1 for x in cells])
    g0 = np.array([x.g0 for x in cells])
    g1 = np.array([x.g1 for x in cells])
    if corner is None:  # every value from the cubic, in one call
        v = np.column_stack([f(a, b) for a, b in ((c0, g0), (c1, g0), (c0, g1), (c1, g1))])
    else:
        v = np.array([[corner(c, g) for c, g in x.corners()] for x in cells]).reshape(n, 4)
    u = np.array([[noise(c, g) for c, g in x.corners()] for x in cells]).reshape(n, 4) if noise else np.zeros((n, 4))
    cm, gm = 0.5 * (c0 + c1), 0.5 * (g0 + g1)

    def gap(at, a, b):  # |cubic − linear| at an edge's midpoint, less twice its corners' noise
        return np.maximum(np.abs(at - 0.5 * (v[:, a] + v[:, b])) - (u[:, a] + u[:, b]), 0.0)

    along_c = 0.5 * (gap(f(cm, g0), 0, 1) + gap(f(cm, g1), 2, 3))
    along_g = 0.5 * (gap(f(c0, gm), 0, 2) + gap(f(c1, gm), 1, 3))
    return along_c, along_g


@dataclass(frozen=True)
class Decision:
    """One round's decision: the new directions (C, γ) in measuring order, or none with the reason."""

    directions: list[tuple[float, float]]
    e_lm: float  # the discretisation estimate E of the points so far (lm)
    target_lm: float  # what E must reach (lm): the reference grid's, or flux_target_rel × Φ
    open_edges: int  # beam and field edge cells still wider than edge_step_deg
    reason: str  # why the scan goes on, or stops


class Refiner:
    """The cells of an adaptive run, refined round by round (:meth:`decide`)."""

    def __init__(self, cfg: RigConfig) -> None:
        self.cfg = cfg
        a = cfg.scan.adaptive
        self.span = cfg.scan.gamma_span()
        dc, dg = cfg.scan.steps()
        self.ref = parse_grid(a.reference_grid)
        self.edge_step = a.edge_step_deg if a.edge_step_deg is not None else 0.5 * self.ref[1]
        self.min_step = a.min_step_deg
        self.cells = first_cells(dc, dg, self.span)
        self.c_scale = dg / dc  # the first pass's cells square on the interpolant's plane
        self.ref_cells = first_cells(*self.ref, self.span)  # E_ref's cells (:meth:`_target`)
        self.ref_omega = np.array([x.solid_angle() for x in self.ref_cells])
        lo, hi = cfg.axes.azimuth.limits_deg
        self._c_ok = lambda c: lo <= c <= hi or lo <= c - 360.0 <= hi or lo <= c + 360.0 <= hi

    def decide(
        self, values: dict[tuple[float, float], float], points_so_far: int, rig_time_s: float, u: dict | None = None
    ) -> Decision:
        """The next round from the intensities measured so far (``values``: key → cd, every corner of
        every leaf cell among them; ``u``: their standard uncertainties, cd); the cells are split as
        decided (call once per round)."""
        a = self.cfg.scan.adaptive
        f = Interpolant(values, self.span, self.c_scale)

        def corner(c, g):
            return values[key(c, g)]

        along_c, along_g = _edge_mid_gaps(self.cells, corner, f, (lambda c, g: u.get(key(c, g), 0.0)) if u else None)
        omega = np.array([x.solid_angle() for x in self.cells])
        e_c, e_g = omega * along_c, omega * along_g
        e_total = float(np.sum(e_c + e_g))
        target = self._target(f, values)
        peak = max(values.values()) if values else 0.0
        open_edge = np.array([self._open_edge(x, corner, peak) for x in self.cells], dtype=bool)
        n_open = int(np.sum(open_edge))
        if e_total <= target and n_open == 0:
            return Decision([], e_total, target, 0, f"E = {e_total:.4g} lm ≤ {target:.4g} lm and every edge resolved")
        size = a.round_points or max(40, points_so_far // 3)
        # decided on the indicators to two significant figures (below 10⁻⁴ of the target: none), cells
        # of equal rank taken together: a symmetric beam's equal cells are refined alike, and a change
        # in the readings far below their noise (a resumed session's) does not reorder them
        q_c, q_g = _coarse(e_c, 1e-4 * target), _coarse(e_g, 1e-4 * target)
        rank = q_c + q_g
        order = sorted(range(len(self.cells)), key=lambda k: (not open_edge[k], -rank[k], k))
        new: dict[tuple[float, float], tuple[float, float]] = {}
        split: dict[int, str] = {}
        last: tuple | None = None
        for k in order:
            here = (bool(open_edge[k]), rank[k])
            if len(new) >= size and here != last:
                break  # the round is full, and the cells of the last rank taken are all in it
            x = self.cells[k]
            if not open_edge[k] and rank[k] <= 0.0:
                break
            last = here
            along = self._direction(x, q_c[k], q_g[k], open_edge[k])
            if along is None:
                continue
            kids = x.split(along)
            nodes = {key(c, g): (c % 360.0, g) for kid in kids for c, g in kid.corners()}
            fresh = {kk: v for kk, v in nodes.items() if kk not in values and kk not in new}
            if any(not self._c_ok(c) for c, _ in fresh.values()):
                continue  # a new point beyond the azimuth's soft limits: this cell stays as it is
            new.update(fresh)
            split[k] = along
        if not split:
            return Decision([], e_total, target, n_open, "no cell can be split further (scan.adaptive.min_step_deg)")
        n_after = points_so_far + len(new)
        if a.max_points is not None and n_after > a.max_points:
            return Decision([], e_total, target, n_open, f"the next round would pass max_points ({a.max_points})")
        if a.max_rig_time_s is not None and rig_time_s + self._round_time(len(new)) > a.max_rig_time_s:
            return Decision(
                [], e_total, target, n_open, f"the next round would pass max_rig_time_s ({a.max_rig_time_s:g} s)"
            )
        self.cells = [kid for k, x in enumerate(self.cells) for kid in (x.split(split[k]) if k in split else [x])]
        return Decision(
            serpentine(list(new.values())),
            e_total,
            target,
            n_open,
            f"E = {e_total:.4g} lm against {target:.4g} lm, {n_open} edge cells open: {len(new)} points",
        )

    def _direction(self, x: Cell, e_c: float, e_g: float, edge: bool) -> str | None:
        """Along which direction(s) cell ``x`` is split, None where it is as fine as allowed."""
        widest = 1.0 if x.g0 <= 90.0 <= x.g1 else max(math.sin(math.radians(x.g0)), math.sin(math.radians(x.g1)))
        can_c = (x.c1 - x.c0) * widest > self.min_step  # the arc along C where the cell is widest
        can_g = (x.g1 - x.g0) > self.min_step
        want_g = can_g and (e_g >= 0.5 * max(e_c, e_g) or (edge and x.g1 - x.g0 > self.edge_step))
        want_c = can_c and e_c >= 0.5 * max(e_c, e_g) and e_c > 0.0
        if want_c and want_g:
            return "both"
        return "C" if want_c else "γ" if want_g else None

    def _open_edge(self, x: Cell, corner: Callable, peak: float) -> bool:
        """Whether ``x`` lies across the beam's or the field's edge and is wider in γ than edge_step_deg."""
        if x.g1 - x.g0 <= self.edge_step or peak <= 0.0 or x.g1 - x.g0 <= self.min_step:
            return False
        v = [corner(c, g) for c, g in x.corners()]
        return any(min(v) < t * peak <= max(v) for t in EDGES)

    def _target(self, f: Interpolant, values: dict) -> float:
        """E_ref (lm): the estimator over the reference grid's cells, every value from the cubic; or
        ``flux_target_rel`` × the flux of the points so far (Σ Ω I over the leaf cells' corners)."""
        a = self.cfg.scan.adaptive
        if a.flux_target_rel is not None:
            flux = sum(
                x.solid_angle() * float(np.mean([values[key(c, g)] for c, g in x.corners()])) for x in self.cells
            )
            return a.flux_target_rel * flux
        along_c, along_g = _edge_mid_gaps(self.ref_cells, None, f)
        return float(np.sum(self.ref_omega * (along_c + along_g)))

    def _round_time(self, n: int) -> float:
        """A round's rig time, roughly: n points at the meter's time per point, plus its references."""
        ph = self.cfg.photometer
        per = ph.settle_s + (ph.samples + 1) * ph.sample_interval_s + 0.2
        every = self.cfg.scan.reference_every
        return (n + (n // every + 1 if every else 0)) * per


def _coarse(e: np.ndarray, floor: float) -> np.ndarray:
    """``e`` to two significant figures, and 0 below ``floor``."""
    return np.array([float(f"{x:.2g}") if x >= floor else 0.0 for x in e])


def serpentine(dirs: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The directions in a travel-saving order: by C, γ up one C and down the next."""
    by_c: dict[float, list[float]] = {}
    for c, g in dirs:
        by_c.setdefault(c, []).append(g)
    out = []
    for i, c in enumerate(sorted(by_c)):
        gs = sorted(by_c[c], reverse=bool(i % 2))
        out += [(c, g) for g in gs]
    return out


def reference_points(cfg: RigConfig) -> int:
    """How many points the reference grid has (its directions, each pole once)."""
    dc, dg = parse_grid(cfg.scan.adaptive.reference_grid)
    return len(grid_directions(dc, dg, cfg.scan.gamma_span()))


class PlanMismatch(Exception):
    """A stored adaptive plan that its readings do not replay to (edited, or made by other code)."""


@dataclass(frozen=True)
class Next:
    """What an adaptive run measures next: ``points`` to append to the plan (a round, or the closing
    shadowed and dark points; none: the run is done), and the decision that gave them."""

    points: list
    decision: Decision | None
    rounds: int  # refinement rounds in the plan (those stored, and this one if it is one)


def next_points(run, records: list, plan, cfg: RigConfig) -> Next:
    """Replay an adaptive run's rounds from its stored readings and decide the next.

    ``run``: the stored run (its config, for the intensities); ``records``: its points, every planned
    point measured; ``plan``: its plan (:class:`rig.scanning.plan.Plan`). Each round is decided from
    the records of the rounds before it alone, so the replay gives the plan as stored
    (:class:`PlanMismatch` where it does not) and the decision an uninterrupted run would make.
    """
    lead = 0
    for p in plan.points:
        if p.kind != DARK:
            break
        lead += 1
    first = build(cfg, sim=lead > 0)
    n0 = len(first.points)
    if tuple(plan.points[:n0]) != first.points:
        raise PlanMismatch("its first pass is not the one its config gives")
    refiner = Refiner(cfg)
    start, rounds = n0, 0
    while True:
        prior = [r for r in records if r.index < start]
        decision = None
        measure = [r for r in prior if r.kind == MEASURE]
        if measure:
            _, i_cd, u_cd, good, *_ = intensities(run, prior, drift_model(run, prior), deblurred=False)
            values = node_values(good, i_cd, refiner.span, refiner.c_scale)
            u = {key(p.target_c, p.target_gamma): float(x) for p, x in zip(good, u_cd, strict=True)}
            t = max((r.t_end for r in prior), default=0.0)
            decision = refiner.decide(_complete(values, refiner, plan, start), len(measure), t, u)
        head = Plan(plan.points[:start], plan.grid, plan.coverage)
        new = round_points(head, decision.directions, cfg) if decision and decision.directions else []
        if not new:
            new = closing_points(head, cfg, sim=lead > 0)
            stored = list(plan.points[start:])
            if stored and stored != new:
                raise PlanMismatch(f"its points from index {start} are not the closing ones its readings give")
            return Next([] if stored else new, decision if not stored else None, rounds)
        rounds += 1
        stored = list(plan.points[start : start + len(new)])
        if not stored:
            return Next(new, decision, rounds)
        if stored != new:
            raise PlanMismatch(f"its round {rounds} (from index {start}) is not the one its readings give")
        start += len(new)


def _complete(values: dict, refiner: Refiner, plan, start: int) -> dict:
    """``values`` with a value at every leaf cell's corner: a planned direction without a good reading
    (stored off position) takes the cubic interpolant's value of the good ones."""
    need = {key(c, g) for x in refiner.cells for c, g in x.corners()}
    missing = [k for k in need if k not in values]
    if not missing:
        return values
    f = Interpolant(values, refiner.span, refiner.c_scale)
    at = np.array(missing, dtype=float)
    return {**values, **dict(zip(missing, (float(v) for v in f(at[:, 0], at[:, 1])), strict=True))}
