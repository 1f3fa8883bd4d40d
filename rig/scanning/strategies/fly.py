"""On the fly: each γ ring is swept at a constant C velocity while the meter reads all the time.

The meter measures back to back in windows of T = ``photometer.sample_interval_s`` and answers with
the last completed one (the T-10A's behaviour, KMSE A58U-CS.01.02E pp. 6, 26; its free-running phase is
UNVERIFIED against Konica's document). So:

1. **Phase.** Once, at rest, the phase φ of the window boundaries t = φ + kT is found
   (:mod:`rig.strategies.windows`); it is found again after the meter was reconnected.
2. **Ring.** The ring's points (whole, or what is left of it on resume) are laid out along C as one
   increasing run of at most a turn that fits in the azimuth's soft limits with half a step and the
   acceleration's run-up at either end, chosen to cover the most points and to begin at the end
   nearer the arm. Points that do not fit (C0 under limits of 0–360°: its arc would cross a limit)
   are read at rest, one window each, at their angle within the limits nearest the run's start
   (before the sweep) or end (after it).
3. **Sweep.** The run is swept at v = ΔC / T (ΔC the plan's C step) from the arm's position (the
   rest point it was read at, when that lies behind the run-up) to half a step plus the run-up past
   its last point, the start timed so that the arm crosses the first point's arc start at a window
   boundary: every window then covers one point's arc. Rings are joined without another stop: the
   next ring's move (γ and C together) is sent as soon as the last window is read, while the arm
   still runs out.
4. **Windows.** A reading belongs to the window the meter had completed when it answered; a reply
   whose exchange spanned a boundary cannot be placed and is not used. Its angles are the means
   of the time-stamped position stream over the window. A window whose stream has a hole longer
   than T/5 (a dropped position sample, a stalled host) is not used: its angles are not known.
5. **Points.** Each planned point takes the window whose mean C is nearest (within ΔC/2); a point
   left without one is measured stop-and-go. Records carry the window as ``t_start``/``t_end``, the
   flag ``fly``, and in ``extra`` the arc swept in the window (``fly_arc_deg``, 0 at rest, for the
   blur correction of :mod:`rig.blur`) and the positions streamed during it (``fly_positions``: t, C,
   γ, from the sample before the window to the one after it); a ring's records are yielded when its
   sweep is done (a run killed mid-ring loses that ring), a rest point's at once.

Poles, references and dark points are read at rest, one window each, like every other reading of a
fly scan (the stop-and-go strategy's ``photometer.samples`` readings apply to step scans).

Size (over 600 lines): the fly strategy's steps (lock, lay out, sweep, place the windows) share one
ring's state; split by step they would hand it around.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, replace

import numpy as np

from goniorig.drivers.base import MovingPositioner, SweepingPositioner
from goniorig.errors import ScanFailed
from goniorig.records import PointRecord, Sample
from goniorig.scanning.plan import MEASURE, REFERENCE, ZERO_KINDS, Point
from goniorig.scanning.strategies.base import Context
from goniorig.scanning.strategies.step import StepStrategy, near, record
from goniorig.scanning.strategies.windows import AFTER, DISCARDED, MeterWindows, prime, read_reply

#: the margin (deg) added to the acceleration's run-up at either end of a sweep
RUN_UP_MARGIN_DEG = 2.0
#: the position stream's period during a sweep, as a fraction of the meter's window
STREAM_S = 0.05
#: a pause between position samples longer than this fraction of a window is a hole (the angles
#: of a window with a hole in it, or at an edge, are not known) …
HOLE = 0.2
#: … except in the cruise, where the arm's C is the line fitted through the stream, up to this long
CRUISE_HOLE = 0.5
#: the cruise line's slope must be the sweep's velocity within this fraction, and its kept samples
#: within this many degrees of it
CRUISE_TOL, CRUISE_RESIDUAL_DEG = 0.03, 2.0
#: the plan's references are read this many at a time, in windows back to back, on half as many
#: trips to the reference direction (a trip out of a ring and back costs up to four windows; the
#: drift is sampled every two rings instead of every ring, each level the mean of two windows)
REFS_PER_TRIP = 2


@dataclass(frozen=True)
class Layout:
    """A ring laid out for one sweep: the swept points with their angles along C (increasing when
    ``sign`` is +1, decreasing when −1), and the points read at rest before and after it."""

    swept: list[tuple[Point, float]]
    before: list[tuple[Point, float]]
    after: list[tuple[Point, float]]
    sign: float


def layout(ring: list[Point], dc: float, limits: tuple[float, float], margin: float, here: float) -> Layout:
    """Lay ``ring`` (points of one γ, C in [0, 360)) out for a sweep within the soft ``limits``.

    Every rotation of the ring (in C order) and every turn offset that puts its first point within
    the limits is tried: the points follow at increasing C, less than a turn from the first, for as
    long as the last one's arc plus ``margin`` (half a step and the run-up) stays within the limits.
    The run that holds the most points wins, then the one with an end nearest the arm's C
    ``here``; it is swept from that end. The rest are read at rest at their angle within the
    limits nearest the sweep's start (``before``) or its end (``after``), the start winning ties.
    """
    lo, hi = limits
    pts = sorted(ring, key=lambda p: p.c % 360.0)
    n = len(pts)
    best = None
    for r in range(n):
        c0 = pts[r].c % 360.0
        for turn in range(math.floor((lo - c0) / 360.0), math.ceil((hi - c0) / 360.0) + 1):
            x0 = c0 + 360.0 * turn
            if x0 - margin < lo - 1e-9 or x0 + margin > hi + 1e-9:
                continue
            run = [(pts[r], x0)]
            for j in range(1, n):
                p = pts[(r + j) % n]
                x = x0 + (p.c % 360.0 - c0) % 360.0
                if x + margin > hi + 1e-9:
                    break
                run.append((p, x))
            near_end = min(abs(here - run[0][1]), abs(here - run[-1][1]))
            key = (len(run), -near_end)
            if best is None or key > best[0]:
                best = (key, run)
    if best is None:
        return Layout([], [(p, _within(p.c, limits, here)) for p in pts], [], 1.0)
    run = best[1]
    if abs(here - run[-1][1]) < abs(here - run[0][1]):
        run = run[::-1]
    sign = 1.0 if len(run) < 2 or run[-1][1] > run[0][1] else -1.0
    taken = {p.index for p, _ in run}
    before, after = [], []
    for p in pts:
        if p.index in taken:
            continue
        at_start, at_end = _within(p.c, limits, run[0][1]), _within(p.c, limits, run[-1][1])
        if abs(at_start - run[0][1]) <= abs(at_end - run[-1][1]):
            before.append((p, at_start))
        else:
            after.append((p, at_end))
    return Layout(run, before, after, sign)


def _within(c: float, limits: tuple[float, float], near_to: float) -> float:
    """The angle ≡ c (mod 360) within the limits nearest ``near_to`` (c itself if none is)."""
    lo, hi = limits
    c0 = c % 360.0
    turns = range(math.floor((lo - c0) / 360.0), math.ceil((hi - c0) / 360.0) + 1)
    cands = [c0 + 360.0 * k for k in turns if lo - 1e-9 <= c0 + 360.0 * k <= hi + 1e-9]
    return min(cands, key=lambda x: abs(x - near_to)) if cands else c


def cruise_line(stream, start: float, end: float, sign: float, v_q: float, run_up: float):
    """(slope °/s, offset °, (t_a, t_b)): the straight line C = offset + slope·t through the stream's
    samples taken in the cruise (more than the run-up from either end), fitted by least squares with
    samples beyond 3 robust deviations (and 0.05°) left out; it holds from the end of the acceleration
    to the start of the deceleration, [t_a, t_b]. None when fewer than six remain, the slope is not
    the sweep's velocity within ``CRUISE_TOL``, or the residuals exceed ``CRUISE_RESIDUAL_DEG`` (the
    arm did not follow its profile).

    The samples' time stamps are the middles of their exchanges: a slow exchange's stamp is off by
    up to half its length, which the fit averages out where interpolating would carry it through.
    """
    ts = np.array([s[0] for s in stream])
    cs = np.array([s[1] for s in stream])
    if ts.size < 6:
        return None
    keep = (sign * (cs - start) >= run_up) & (sign * (end - cs) >= run_up)
    for _ in range(3):
        if keep.sum() < 6:
            return None
        slope, offset = np.polyfit(ts[keep], cs[keep], 1)
        res = cs - (offset + slope * ts)
        mad = 1.4826 * np.median(np.abs(res[keep] - np.median(res[keep])))
        new = keep & (np.abs(res) <= max(3 * mad, 0.05))
        if (new == keep).all():
            break
        keep = new
    if keep.sum() < 6 or abs(abs(slope) - v_q) > CRUISE_TOL * v_q or np.max(np.abs(res[keep])) > CRUISE_RESIDUAL_DEG:
        return None
    # the cruise spans the positions past the acceleration (d_acc = v²/2a, less than the run-up)
    d_acc = run_up - RUN_UP_MARGIN_DEG
    t_a = (start + sign * d_acc - offset) / slope
    t_b = (end - sign * d_acc - offset) / slope
    return float(slope), float(offset), (float(min(t_a, t_b)), float(max(t_a, t_b)))


def on_ring(p: Point) -> bool:
    """A measurement point of a γ ring (not a pole, a reference or a dark point): swept on the fly."""
    return p.kind == MEASURE and p.gamma not in (0.0, 180.0)


class FlyStrategy:
    name = "fly"

    def __init__(self) -> None:
        self.windows: MeterWindows | None = None
        self.step = StepStrategy(extra_windows=1)  # the fallback, sharing the windows once locked
        self._meter: object = None  # the photometer object the windows were locked on
        self.lag = 0.0  # s from a goal's write to the arm's start, learned from each sweep's stream
        self._order: dict[int, list[Point]] = {}

    def groups(self, todo: list[Point]) -> list[list[Point]]:
        """The rings, by γ in increasing order (the sweep direction is chosen when a ring is measured,
        from where the arm is); poles and dark points alone, the first reference with the pole
        γ = 0 (or alone) before the rings, and the others spread between them as often as the plan
        had them, ``REFS_PER_TRIP`` at a time (more when the plan has more than that per ring): the
        trips are spread evenly over the rings, the last after the last ring, each at the end of
        its ring (in the ring's group, committed with it)."""
        rings: dict[float, list[Point]] = {}
        alone: list[Point] = []
        refs: list[Point] = []
        darks: list[Point] = []
        last: list[Point] = []
        for p in todo:
            if on_ring(p):
                rings.setdefault(p.gamma, []).append(p)
            elif p.kind == MEASURE:
                alone.append(p)
            elif p.kind == REFERENCE:
                refs.append(p)
            else:  # the zero level's points keep their place: before the scan's first, or after its last
                (last if rings or alone or refs else darks).append(p)
        out: list[list[Point]] = [[p] for p in darks] + [[p] for p in alone if p.gamma == 0.0]
        if refs:
            if out and out[-1][0].kind == MEASURE:
                out[-1].append(refs.pop(0))  # at the same place as the pole: the next window, back to back
            else:
                out.append([refs.pop(0)])
        order = sorted(rings)
        trips = min(len(order), math.ceil(len(refs) / REFS_PER_TRIP))
        due = {}  # ring number: the references read at its end
        for j in range(trips):
            due[math.ceil((j + 1) * len(order) / trips) - 1] = round((j + 1) * len(refs) / trips) - round(
                j * len(refs) / trips
            )
        for k, gamma in enumerate(order):
            group = sorted(rings[gamma], key=lambda p: p.c)
            group += [refs.pop(0) for _ in range(due.get(k, 0))]
            out.append(group)
        out += [[p] for p in alone if p.gamma != 0.0]
        out += [[p] for p in refs]
        out += [[p] for p in last]
        self._order = {g[0].index: out[k + 1] for k, g in enumerate(out[:-1])}  # each group's successor
        return out

    def measure(self, ctx: Context, group: list[Point]) -> Iterator[PointRecord]:
        windows = self._windows_of(ctx)
        ring = [p for p in group if on_ring(p)]
        if len(ring) < 3:
            yield from self._rest_chain(ctx, [(p, None if p.gamma in (0.0, 180.0) else p.c) for p in group], windows)
            return
        yield self._ring(ctx, ring, [p for p in group if p not in ring], windows, self._order.get(group[0].index))

    def _rest_c(self, ctx: Context, p: Point) -> float:
        """Where the azimuth goes for a point read at rest: its C, or at a pole (where every C is the
        same direction) where the arm is, within the soft limits."""
        if p.gamma not in (0.0, 180.0):
            return p.c
        lo, hi = ctx.cfg.axes.azimuth.limits_deg
        return min(max(self._here_c(ctx, p.c), lo), hi)

    def _windows_of(self, ctx: Context) -> MeterWindows | None:
        """The meter's windows, locked (at rest, where the arm is) if not yet or if the meter was
        reconnected since; None while the phase cannot be found, or with a positioner that cannot be
        sent on while a window is read (then points are stop-and-go)."""
        if not isinstance(ctx.gantry, MovingPositioner):
            return None
        meter = getattr(ctx.photometer, "device", ctx.photometer)
        if self.windows is None or meter is not self._meter:
            self.windows = MeterWindows(ctx.cfg.photometer.sample_interval_s)
            self.step.windows = self.windows
            self._meter = meter
        if not self.windows.locked:
            try:
                phase = self.windows.lock(ctx)
            except ScanFailed as exc:
                ctx.event("retry", f"fly scan: {exc}; measuring stop-and-go until it is found")
                return None
            ctx.event("fly", f"meter windows locked: boundaries at {phase:.3f} s + k·{self.windows.period:g} s")
        return self.windows

    # ---------------------------------------------------------------- at rest
    def _at_rest(
        self,
        ctx: Context,
        p: Point,
        x: float,
        windows: MeterWindows | None,
        then: tuple[float, float] | None = None,
        still_from: PointRecord | None = None,
    ) -> PointRecord:
        """One window read at rest at C = ``x`` (≡ the point's C): move, settle, the next whole window;
        stop-and-go if the windows are not locked, the arm is off target, or the reply cannot be placed.

        ``then``: (C, γ) of the next point read at rest; the arm is sent there as soon as the window
        ends, and the window is read while it moves (the meter reports its last completed window).
        ``still_from``: the record just read at rest here, the arm sent nowhere since: this point takes
        the window that began as that one ended, back to back (no move, no settling); its positions
        start with that record's first (before both windows, the arm still since).
        """
        if windows is None:
            return self.step.measure_point(ctx, p)
        rec = self._rest_window(ctx, p, x, windows, then, still_from)
        if rec is None and (then is not None or still_from is not None):
            rec = self._rest_window(ctx, p, x, windows, None)
        if rec is None:
            ctx.event("retry", f"point {p.index}: its window at rest could not be placed or the arm moved; stop-and-go")
            return self.step.measure_point(ctx, p)
        return rec

    def _rest_window(
        self, ctx: Context, p: Point, x: float, windows: MeterWindows, then, still_from: PointRecord | None = None
    ) -> PointRecord | None:
        cfg, clock, g = ctx.cfg, ctx.clock, _moving(ctx)
        period = windows.period
        tol = (cfg.axes.azimuth.tolerance_deg, cfg.axes.elevation.tolerance_deg)
        if ctx.light_switch is not None:
            ctx.light_switch(p.kind)  # the luminaire and the baffle as the point needs (rig.darkroom)
        if still_from is not None:  # the arm stayed: the window that began as the last one here ended
            rb = g.positions()
            t_rest, b = clock.now(), still_from.t_end
        else:
            rb = g.move_to(x, p.gamma)
        if not near(rb, (p.c, p.gamma), *tol):
            return None
        if still_from is None:
            clock.sleep(cfg.photometer.settle_s)
            t_rest = clock.now()
            b = windows.safe_boundary(t_rest)
            prime(ctx, windows, b)  # the meter's range as it is here, before the window at rest
        t1 = b + period
        late = windows.read_delay  # surely past the window's end
        clock.sleep(max(0.0, t1 + windows.u_phase - clock.now()))
        t_check = clock.now()
        after = g.positions()  # still there after the window's end (nothing has moved it since)
        if then is not None:
            g.start_move({"azimuth": then[0], "elevation": then[1]})
        clock.sleep(max(0.0, t1 + late - clock.now()))
        t_ask = clock.now()
        r = read_reply(ctx)
        k = windows.window_of(t_ask, clock.now())
        if k is None or windows.bounds(k)[0] < b - 1e-9 or (then is not None and windows.bounds(k)[0] > b + 1e-9):
            return None  # not the window at rest (a slow reply, or a later window while the arm moved)
        if DISCARDED in r.flags:
            return None  # the meter changed range in it
        t0, t1 = windows.bounds(k)
        if t1 > t_check:  # a later window (a slow reply; the arm was sent nowhere): where is it now
            t_check, after = clock.now(), g.positions()
        if not near(after, (p.c, p.gamma), *tol):
            return None
        sample = Sample(r.value if r.ok else None, r.ok, tuple(r.flags), t1, r.extra if r.ok else None)
        rec = record(p, (rb[0] % 360.0, rb[1]), t0, t1, [sample], [r.range] if r.range else [], ["fly"])
        positions: list = [[round(t, 4), round(q[0], 4), round(q[1], 4)] for t, q in ((t_rest, rb), (t_check, after))]
        if still_from is not None and still_from.extra is not None:
            positions.insert(0, still_from.extra["fly_positions"][0])
        return replace(rec, extra={**(rec.extra or {}), "fly_arc_deg": 0.0, "fly_positions": positions})

    # ---------------------------------------------------------------- one ring
    def _ring(self, ctx: Context, ring: list[Point], last: list[Point], windows: MeterWindows | None, upcoming=None):
        """The records of one γ ring (swept) and of the points ``last`` (references due, read at rest
        after it) as one list: committed together, so a run killed mid-ring loses that ring.
        ``upcoming``: the group measured next; the arm is sent on to its first point at rest as soon as
        the last window here ends."""
        cfg = ctx.cfg
        period = cfg.photometer.sample_interval_s
        dc = cfg.scan.steps()[0]
        az = cfg.axes.azimuth
        v = dc / period
        g = ctx.gantry
        gamma = ring[0].gamma
        sweeper = g if isinstance(g, SweepingPositioner) else None
        sweeps = sweeper is not None
        v_min, v_max = sweeper.velocity_range("azimuth") if sweeper else (0.0, 0.0)  # deg/s: slowest, fastest
        accel = sweeper.acceleration("azimuth") if sweeper else 0.0  # deg/s²
        if windows is None or not sweeps or not v_min <= v <= v_max:
            why = (
                "the meter's windows are not locked"
                if windows is None
                else "the positioner cannot hold an axis at a set velocity"
                if not sweeps
                else f"{v:.3g}°/s is beyond the axis"
                if v > v_max
                else f"{v:.3g}°/s is below the servo's slowest profile ({v_min:.3g}°/s)"
            )
            ctx.event("retry", f"ring γ{gamma:g}: {why}; measured stop-and-go")
            return [self.step.measure_point(ctx, p) for p in ring + last]
        v_q, margin = self._sweep_speed(ctx)
        lay = layout(ring, dc, (az.limits_deg[0], az.limits_deg[1]), margin, self._here_c(ctx, 0.0))
        # at rest before the sweep: the points that do not fit in it at its start; after it, those at its
        # end, then the references due: each window read while the arm moves on to the next point
        out = self._rest_chain(ctx, lay.before, windows)
        after = lay.after + [(p, None) for p in last]  # a pole's C: wherever the arm is then
        # where the arm goes when the last window ends: the first point read after the sweep (a pole's
        # C: where the arm is), or the next ring's first point at rest
        then: tuple[float | None, float] | None
        if after:
            then = (after[0][1], after[0][0].gamma)
        else:
            then = self._first_at_rest(ctx, upcoming, lay.swept[-1][1]) if lay.swept else None
        if len(lay.swept) >= 3:
            out += list(self._sweep(ctx, lay, gamma, v, v_q, accel, windows, then))
        else:
            ctx.event("retry", f"ring γ{gamma:g}: too little of it within the soft limits; read at rest")
            out += self._rest_chain(ctx, lay.swept, windows)
        return out + self._rest_chain(ctx, after, windows, upcoming)

    def _sweep_speed(self, ctx: Context) -> tuple[float, float]:
        """(v_q, margin): the sweep's velocity as the servo sets it (deg/s) and the room a run needs at
        either end within the soft limits (deg): half a step, the acceleration's run-up and its margin,
        and the windows' drift against the nodes over half a turn (v_q·T ≠ ΔC)."""
        cfg = ctx.cfg
        period, dc = cfg.photometer.sample_interval_s, cfg.scan.steps()[0]
        g = _sweeper(ctx)
        v_q = g.achievable_velocity("azimuth", dc / period)
        accel = g.acceleration("azimuth")  # deg/s²
        drift = 0.5 * (360.0 / dc) * abs(v_q * period - dc)
        return v_q, dc / 2 + v_q * v_q / (2 * accel) + RUN_UP_MARGIN_DEG + drift

    def _rest_chain(self, ctx: Context, points, windows, upcoming=None) -> list[PointRecord]:
        """Points read at rest one after the other (C None: a pole's, where the arm is), the arm sent on
        to the next as soon as each window ends, after the last to the first point of ``upcoming`` that
        is read at rest (a ring's first point at rest, as laid out from where the arm is). A point at
        the same place as the one before it (two references; a pole and a reference) takes the next
        window, back to back, unless either is a dark point (the light switches between them)."""
        out = []
        still_from = None
        for j, (p, x) in enumerate(points):
            x = self._rest_c(ctx, p) if x is None else x
            nxt = points[j + 1] if j + 1 < len(points) else None
            stay = False
            then: tuple[float, float] | None
            if nxt is not None:
                then = (x if nxt[1] is None else nxt[1], nxt[0].gamma)
                stay = then == (x, p.gamma) and not {p.kind, nxt[0].kind} & set(ZERO_KINDS)
                then = None if stay else then
            else:
                then = self._first_at_rest(ctx, upcoming, x)
            rec = self._at_rest(ctx, p, x, windows, then, still_from)
            out.append(rec)
            still_from = rec if stay and windows is not None and "fly" in rec.flags else None
        return out

    def _first_at_rest(self, ctx: Context, group, here: float) -> tuple[float, float] | None:
        """(C, γ) of the first point of ``group`` read at rest when measured from C = ``here``, if it
        is a ring with one (None otherwise: its own move takes the arm there)."""
        if not group:
            return None
        ring = [p for p in group if on_ring(p)]
        if len(ring) < 3:
            return None
        dc = ctx.cfg.scan.steps()[0]
        limits = ctx.cfg.axes.azimuth.limits_deg
        lay = layout(ring, dc, (limits[0], limits[1]), self._sweep_speed(ctx)[1], here)
        return (lay.before[0][1], lay.before[0][0].gamma) if lay.before else None

    def _here_c(self, ctx: Context, default: float) -> float:
        """The arm's C now (``default`` if it cannot be read: this is only a preference)."""
        try:
            return float(ctx.gantry.positions()[0])
        except Exception:  # noqa: BLE001 - a device error shows again at the move that follows
            return default

    def _sweep(self, ctx: Context, lay: Layout, gamma: float, v: float, v_q: float, accel: float, windows, then):
        """Sweep the laid-out run once and yield its points' records (see the module's steps 3–5).

        The servo's velocity is set in whole units, so the arm runs at v_q (the driver says which),
        not exactly ΔC / T: the windows step by v_q·T and drift against the nodes by j·(v_q·T − ΔC).
        The start is timed so that the middle window is centred on its node (the drift split both
        ways), less the lag between the goal's write and the arm starting, learned from the
        previous sweep's position stream. ``then``: (C or None, γ) of the point read next at rest; as
        soon as the last window ends the elevation is sent there, and the azimuth too when that C
        lies ahead in the sweep's direction (the arm runs on to it without a stop; a C behind, or
        None, waits for the move that reads the point).
        """
        cfg, clock, g = ctx.cfg, ctx.clock, _sweeper(ctx)
        period, dc, sign = windows.period, cfg.scan.steps()[0], lay.sign
        az = cfg.axes.azimuth
        first, last = lay.swept[0][1], lay.swept[-1][1]
        n_windows = round(abs(last - first) / dc) + 1
        readings: dict[int, object] = {}
        stream: list[tuple[float, float, float]] = []
        try:
            g.set_velocity("azimuth", v)  # before the timed wait: it ends in the goal's write
            d_acc = v_q * v_q / (2 * accel)
            run_up = d_acc + RUN_UP_MARGIN_DEG
            mid = (n_windows - 1) // 2
            arc0 = first + sign * (mid * dc - (mid + 0.5) * v_q * period)  # where the first window begins
            start = arc0 - sign * run_up
            lo, hi = az.limits_deg
            end = min(max(arc0 + sign * (n_windows * v_q * period + run_up), lo), hi)
            here = g.positions()
            # from where the arm is when that lies behind the run-up (a rest point just read), else from the start
            behind = sign * (start - here[0])
            if not (0.0 <= behind <= 2 * dc and abs(here[1] - gamma) <= cfg.axes.elevation.tolerance_deg):
                here = g.move_to(start, gamma)
            to_first = abs(arc0 - here[0])
            t_reach = v_q / accel + (to_first - d_acc) / v_q if to_first >= d_acc else math.sqrt(2 * to_first / accel)
            t_reach += self.lag
            t_go = windows.next_boundary(clock.now() + t_reach) - t_reach
            clock.sleep(max(0.0, t_go - clock.now()))
            t_sent = clock.now()
            g.start_move({"azimuth": end})
            k_first = round((t_sent + t_reach - windows.phase) / period)  # the window of the first arc
            k_last = k_first + n_windows - 1
            t_done = windows.bounds(k_last)[1]
            limit = t_sent + 3 * abs(end - here[0]) / v_q + 10
            next_read = windows.next_boundary(clock.now()) + windows.read_delay
            while True:
                # the position stream at a fixed rate; the meter read once per window, just after its end
                t, angles, moving = g.sample()
                stream.append((t, angles["azimuth"], angles["elevation"]))
                if clock.now() >= next_read:
                    t_ask = clock.now()
                    r = read_reply(ctx)
                    k = windows.window_of(t_ask, clock.now())
                    if k is not None and DISCARDED not in r.flags:  # a discarded window: its point at rest
                        readings.setdefault(k, r)
                    next_read = windows.next_boundary(clock.now()) + windows.read_delay
                    continue  # a position sample straight after the read (the stream brackets it)
                if then is not None and t > t_done:
                    c_next, g_next = then
                    ahead = c_next is not None and sign * (c_next - angles["azimuth"]) > 0
                    g.start_move({"elevation": g_next, **({"azimuth": c_next} if ahead else {})})
                    then = None
                if max(readings, default=-1) >= k_last and t > t_done:
                    break  # the last window is read and the stream runs past it
                if not moving and clock.now() > t_done + (1 + AFTER) * period:
                    break
                if clock.now() > limit:
                    break
                clock.sleep(max(0.0, min(next_read - clock.now(), STREAM_S * period)))
        finally:
            g.restore_velocity("azimuth")
        line = cruise_line(stream, start, end, sign, v_q, run_up)
        if line is not None:
            self._learn_lag(line, arc0, t_sent + t_reach)

        found = self._windows(readings, stream, windows, line)
        used: set[int] = set()
        for p, x in lay.swept:
            best = min(
                (w for w in found if w["k"] not in used and abs(w["c"] - x) <= dc / 2),
                key=lambda w: abs(w["c"] - x),
                default=None,
            )
            if best is None:
                ctx.event("retry", f"point {p.index}: no complete window on the fly; read at rest")
                yield self._at_rest(ctx, p, x, windows)
                continue
            used.add(best["k"])
            r = best["reading"]
            sample = Sample(r.value if r.ok else None, r.ok, tuple(r.flags), best["t1"], r.extra if r.ok else None)
            rec = record(p, (best["c"] % 360.0, best["gamma"]), best["t0"], best["t1"], [sample], [], ["fly"])
            # the window's arc (for the blur correction, rig.blur) and the positions streamed during it
            yield replace(
                rec, extra={**(rec.extra or {}), "fly_arc_deg": best["arc"], "fly_positions": best["positions"]}
            )

    def _learn_lag(self, line: tuple, arc0: float, t_aimed: float) -> None:
        """How late the arm crossed the first window's start against the aim (s), from the cruise
        line; the next sweep starts that much earlier (half the new estimate taken each time)."""
        slope, offset, _ = line
        late = (arc0 - offset) / slope - t_aimed
        if abs(late) < 1.0:
            self.lag += late if self.lag == 0.0 else 0.5 * late

    def _windows(self, readings: dict, stream: list, windows: MeterWindows, line) -> list[dict]:
        """Each reading's window with the arm's mean angles over it, where the stream covers it.

        In the cruise (``line``, :func:`cruise_line`) the arm's C is the fitted line: a window there
        is known when the samples from the last one before it to the first one after it have no
        pause longer than ``CRUISE_HOLE``·T (a servo following its profile cannot stray between
        them: the line's residuals say it did not). Elsewhere (run-up, run-out, or no line) the
        stream is interpolated and a pause longer than ``HOLE``·T is a hole. A window with a hole
        (a dropped SYNC READ, a stalled host) has unknown angles and is not used: its point is
        measured stop-and-go.
        """
        period = windows.period
        if len(stream) < 2:
            return []
        ts = np.array([s[0] for s in stream])
        cs = np.array([s[1] for s in stream])
        gs = np.array([s[2] for s in stream])
        span = line[2] if line is not None else None
        out = []
        for k, r in readings.items():
            t0, t1 = windows.bounds(k)
            if ts[0] > t0 or ts[-1] < t1:
                continue
            i0 = int(np.searchsorted(ts, t0, side="right")) - 1  # the last sample at or before t0
            i1 = int(np.searchsorted(ts, t1, side="left"))  # the first at or after t1
            dt = np.diff(ts[i0 : i1 + 1])
            in_cruise = span is not None and span[0] <= t0 and t1 <= span[1]
            if dt.size == 0 or np.max(dt) > (CRUISE_HOLE if in_cruise else HOLE) * period:
                continue  # a hole in the position stream (also at an edge): this window's angles are unknown
            close = slice(i0, i1 + 1)
            fine = np.linspace(t0, t1, 41)
            if in_cruise:
                c_ends = line[1] + line[0] * np.array([t0, t1])
                c_mean = float(np.mean(c_ends))
            else:
                c_ends = np.interp([t0, t1], ts, cs)
                c_mean = float(np.mean(np.interp(fine, ts, cs)))
            out.append(
                {
                    "k": k,
                    "t0": t0,
                    "t1": t1,
                    "c": c_mean,
                    "gamma": float(np.mean(np.interp(fine, ts, gs))),
                    "arc": float(c_ends[1] - c_ends[0]),  # the arc swept in the window (deg, signed)
                    "positions": [
                        [round(float(t), 4), round(float(c), 4), round(float(g), 4)]
                        for t, c, g in zip(ts[close], cs[close], gs[close], strict=True)
                    ],
                    "reading": r,
                }
            )
        return out


def _moving(ctx: Context) -> MovingPositioner:
    """The positioner, sent on while a window is read (:meth:`FlyStrategy._windows_of` checked it can be)."""
    g = ctx.gantry
    assert isinstance(g, MovingPositioner)
    return g


def _sweeper(ctx: Context) -> SweepingPositioner:
    """The positioner, sweeping a ring (:meth:`FlyStrategy._ring` checked it can)."""
    g = ctx.gantry
    assert isinstance(g, SweepingPositioner)
    return g
