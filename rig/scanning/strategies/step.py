"""Stop-and-go: move to the point, wait for the arm to settle, check the read-back, read, record.

For each point: move; a read-back off target by more than the axis tolerance is moved again; after
``photometer.settle_s``, ``photometer.samples`` readings are taken, each from a measurement that
began after the arm settled, the arm's position polled with each. A meter measured on request
waits one sample interval for its first reading; a free-running one (the T-10A: back-to-back
windows, the last completed one reported) is phase-locked once (:mod:`rig.strategies.windows`) and
read just after the window that began at the first boundary after settling, then after each next
window, back to back (without a lock, at a dark point or while the value is flat, it waits two
intervals). With the windows locked and a fixed number of readings, the arm is checked as the last
window ends and sent on to the next point before that window is read (the meter reports its last
completed window): the move overlaps the read and the commit. If the arm moved while reading, or
the last window's reply cannot be placed once the arm has left, the point is measured again. After
``scan.point_retries`` failed tries the point is stored flagged ``off_position`` with no good
samples: a reading taken off-position is never stored as good. The stored angles are the median
of the read-backs during the readings (robust to a tick of encoder noise).

The meter's config section may ask for more readings than ``samples``
(:meth:`goniorig.config.PhotometerSection.more_readings`): a chroma meter's where its colour is
noisy (low light).
"""

from __future__ import annotations

import functools
import math
import statistics
from collections.abc import Iterator

from goniorig.drivers.base import MovingPositioner, SettleTimeout
from goniorig.errors import ScanFailed
from goniorig.records import PointRecord, Sample
from goniorig.scanning.plan import ZERO_KINDS, Point
from goniorig.scanning.strategies.base import Context
from goniorig.scanning.strategies.windows import DISCARDED, MeterWindows, free_running

#: after this many last windows lost once the arm was sent on (replies that could not be placed: a
#: phase known too loosely for the exchange's length), points wait at rest for their last reading
SEND_ON_LOSSES = 3
#: windows in a row a point skips when the meter says to discard them (the T-10A's range change,
#: KMSE A58U-CS.01.02E p. 27) before it keeps one as a sample that is not good
MAX_DISCARDED = 3
#: after a failed phase lock, this many points are measured with the blind wait before trying again
RELOCK_AFTER = 50


class StepStrategy:
    """Today's stop-and-go step, one point at a time.

    ``extra_windows``: further meter intervals waited after settling before the first reading, where
    the meter's windows are not locked (a free-running meter needs at least one, so that the first
    window reported began after the arm had settled). ``windows``: the meter's windows, shared with
    another strategy that locked them (the fly strategy's).
    """

    name = "step"

    def __init__(self, extra_windows: int = 0, windows: MeterWindows | None = None):
        self.extra_windows = extra_windows
        self.windows = windows
        self._since_failed_lock: int | None = None
        self._next: dict[int, Point] = {}  # each point's successor in the order measured (groups)
        self._lost_sends = 0  # last windows lost after the arm was sent on (after SEND_ON_LOSSES: no more)

    def _locked(self, ctx: Context, p: Point) -> MeterWindows | None:
        """The meter's windows, locked here at rest if not yet (None: the meter is not free-running,
        or its phase could not be found)."""
        if not free_running(ctx):
            return None
        if self.windows is None:
            self.windows = MeterWindows(ctx.cfg.photometer.sample_interval_s)
        if self.windows.locked:
            return self.windows
        if p.kind in ZERO_KINDS or (self._since_failed_lock is not None and self._since_failed_lock < RELOCK_AFTER):
            self._since_failed_lock = None if self._since_failed_lock is None else self._since_failed_lock + 1
            return None
        try:
            phase = self.windows.lock(ctx)
        except ScanFailed as exc:
            self._since_failed_lock = 0
            ctx.event("retry", f"point {p.index}: {exc}; waiting two intervals per point for now")
            return None
        self._since_failed_lock = None
        where = f"boundaries at {phase:.3f} s + k·{self.windows.period:g} s"
        ctx.event("fly" if ctx.cfg.scan.mode == "fly" else "check", f"meter windows locked: {where}")
        return self.windows

    def groups(self, todo: list[Point]) -> list[list[Point]]:
        """One point at a time, in plan order (each point's successor noted: the arm is sent on to it
        as its last window ends)."""
        self._next = {p.index: q for p, q in zip(todo, todo[1:], strict=False)}
        return [[p] for p in todo]

    def measure(self, ctx: Context, group: list[Point]) -> Iterator[PointRecord]:
        for p in group:
            yield self.measure_point(ctx, p, self._next.get(p.index))

    def measure_point(self, ctx: Context, p: Point, nxt: Point | None = None) -> PointRecord:  # noqa: C901 (the stop-and-go point: move, verify, settle, read each window, send on; one retry loop)
        """One point stop-and-go; ``nxt``: the point measured after it, to which the arm is sent on as
        the last window ends (None: the arm waits here for the next move)."""
        cfg, clock = ctx.cfg, ctx.clock
        ph, sc = cfg.photometer, cfg.scan
        g = ctx.gantry
        tol = (cfg.axes.azimuth.tolerance_deg, cfg.axes.elevation.tolerance_deg)
        t_start = clock.now()
        flags: list[str] = []
        samples: list[Sample] = []
        ranges: list[str] = []
        rb: tuple[float, float] = (math.nan, math.nan)  # no read-back yet
        if ctx.light_switch is not None:
            ctx.light_switch(p.kind)  # the luminaire and the baffle as the point needs (rig.darkroom)
        for attempt in range(sc.point_retries + 1):
            try:
                rb = g.move_to(p.c, p.gamma)
            except SettleTimeout as exc:
                if attempt >= sc.point_retries:
                    raise ScanFailed(f"point {p.index}: {exc}") from None
                ctx.event("retry", f"point {p.index}: {exc}; moving again")
                continue
            if not near(rb, (p.c, p.gamma), *tol):
                ctx.event(
                    "retry",
                    f"point {p.index}: read back C{rb[0]:.2f} γ{rb[1]:.2f}, target C{p.c:g} γ{p.gamma:g}; moving again",
                )
                continue
            windows = self._locked(ctx, p)
            if windows is None:
                extra = max(self.extra_windows, 1 if free_running(ctx) else 0)
                clock.sleep(ph.settle_s + (1 + extra) * ph.sample_interval_s)
            else:
                clock.sleep(ph.settle_s)
            after = clock.now()  # each reading's window begins at or after this
            samples, ranges = [], []
            seen: list[tuple[float, float]] = [rb]
            k = 0
            at_boundary = False  # after the first reading: its window's end, where the next one begins
            sent: list[bool] = []  # [True] once the arm is sent on to the next point at the last window's end
            lost = False  # … and that window's reply could not be placed
            skipped = 0  # windows the meter said to discard (a range change), read again
            fixed = ph.fixed_count  # the count is known: no readings added where the meter's section asks
            while k < ph.samples or ph.more_readings(samples):
                if windows is not None:
                    at_end = None
                    early = attempt == 0 and self._lost_sends < SEND_ON_LOSSES  # a retry reads at rest
                    early = early and ctx.provides(g, MovingPositioner)  # one that can be sent on
                    if early and fixed and nxt is not None and k == ph.samples - 1:
                        at_end = functools.partial(_send_on, g, (p.c, p.gamma), nxt, tol, seen, sent)
                    r, _, t_end = windows.read_after(ctx, after, at_boundary, at_end)
                    discarded = DISCARDED in r.flags and t_end is not None  # the meter changed range in it
                    lost = bool(sent) and (t_end is None or discarded)  # read again: the arm has left
                    self._lost_sends += lost
                    after, at_boundary = (t_end, True) if t_end is not None else (clock.now(), False)
                    if discarded and not lost and skipped < MAX_DISCARDED:
                        skipped += 1
                        continue  # not a sample: the next window, back to back
                else:
                    if k:
                        clock.sleep(ph.sample_interval_s)
                    r = ctx.photometer.read()
                k += 1
                samples.append(Sample(r.value if r.ok else None, r.ok, tuple(r.flags), r.t, r.extra if r.ok else None))
                if r.range is not None and r.range not in ranges:
                    ranges.append(r.range)
                if not sent:
                    seen.append(g.positions())  # where the arm is during the readings (at the last
                    # window's end instead, when the arm was sent on then)
            if not lost and all(near(q, (p.c, p.gamma), *tol) for q in seen[1:]):
                rb = median_position(seen)
                break
            last_seen = seen[-1]
            why = (
                "the reply to its last window could not be placed, and the arm had left"
                if lost
                else f"the arm moved while reading (C{last_seen[0]:.2f} γ{last_seen[1]:.2f})"
            )
            ctx.event("retry", f"point {p.index}: {why}; measuring again")
        else:
            flags.append("off_position")
            samples = [Sample(None, False, ("off_position", *s.flags), s.t) for s in samples]  # no colour either
            ctx.event(
                "fault",
                f"point {p.index}: still off position after {sc.point_retries + 1} tries; "
                "stored flagged, without good samples",
            )
        return record(p, rb, t_start, clock.now(), samples, ranges, flags)


def record(p: Point, rb, t_start: float, t_end: float, samples: list[Sample], ranges, flags: list[str]) -> PointRecord:
    """The point's record: the mean and standard deviation of its good samples, every flag seen."""
    flags = list(flags)
    good = [s.lux for s in samples if s.ok and s.lux is not None]
    for s in samples:
        for f in s.flags:
            if f not in flags:
                flags.append(f)
    if not good and "off_position" not in flags:
        flags.append("no_valid_sample")
    return PointRecord(
        index=p.index,
        kind=p.kind,
        target_c=p.c,
        target_gamma=p.gamma,
        c=rb[0],
        gamma=rb[1],
        t_start=t_start,
        t_end=t_end,
        lux_mean=statistics.fmean(good) if good else None,
        lux_std=statistics.stdev(good) if len(good) > 1 else (0.0 if good else None),
        n_ok=len(good),
        samples=samples,
        range=",".join(ranges) or None,
        flags=tuple(flags),
        extra=extra_means([s.extra for s in samples if s.ok and s.extra]),
    )


def extra_means(extras: list[dict[str, float]]) -> dict[str, float] | None:
    """The mean of each further quantity over the good samples that have it (with its count as ``n_<name>``)."""
    names = sorted({k for e in extras for k in e})
    out: dict[str, float] = {}
    for k in names:
        vals = [e[k] for e in extras if k in e]
        out[k] = statistics.fmean(vals)
        out[f"n_{k}"] = len(vals)
    return out or None


def median_position(seen: list[tuple[float, float]]) -> tuple[float, float]:
    """The median of read-back (C, γ) positions in degrees, C taken across the 0/360 seam."""
    c0 = seen[0][0]
    dc = [(q[0] - c0 + 180.0) % 360.0 - 180.0 for q in seen]
    return (c0 + statistics.median(dc), statistics.median(q[1] for q in seen))


def _send_on(g, target, nxt: Point, tol, seen: list, sent: list) -> None:
    """At the end of a point's last window: note where the arm is and, if it is on ``target``, send
    it on to the next point ``nxt`` (its goals checked against the soft limits by the gantry)."""
    seen.append(g.positions())
    if near(seen[-1], target, *tol):
        g.start_move({"azimuth": nxt.c, "elevation": nxt.gamma})
        sent.append(True)


def near(got, want, az_tol: float, el_tol: float) -> bool:
    """Whether read-back (C, γ) is within the axes' tolerances of the target (any C at a pole)."""
    if got[0] is None or got[1] is None:
        return False
    d_c = abs((got[0] - want[0] + 180.0) % 360.0 - 180.0)
    at_pole = want[1] in (0.0, 180.0)
    return (at_pole or d_c <= az_tol) and abs(got[1] - want[1]) <= el_tol and math.isfinite(got[1])
