"""On the fly: each γ ring is swept at a constant C velocity while the meter reads all the time.

The meter measures back to back in windows of T = ``photometer.sample_interval_s`` and answers with
the last completed one (the T-10A's behaviour, PROTOCOLS.md §3.3; its free-running phase is
UNVERIFIED against Konica's document). So:

1. **Phase.** Once, at rest, the meter is polled until its value has changed several times; each
   change puts a window boundary between two polls, and the intersection of those intervals
   (modulo T) gives the phase φ of the boundaries t = φ + kT.
2. **Sweep.** A ring of n points ΔC apart is swept at v = ΔC / T from half a step (plus the run-up of
   the acceleration) before its first point to as far after its last, the start timed so that the
   arm crosses c₁ − ΔC/2 at a window boundary: every window then covers one point's arc.
3. **Windows.** Each reading belongs to the window before it (readings too close to a boundary to
   say which are dropped); its angles are the means of the time-stamped position stream over the
   window. A window whose stream has a hole longer than T/5 (a dropped position sample, a stalled
   host) is not used: its angles are not known.
4. **Points.** Each planned point takes the window whose mean C is nearest (within ΔC/2); a point
   left without one is measured stop-and-go. Records carry the window as ``t_start``/``t_end``, the
   flag ``fly``, and in ``extra`` the arc swept in the window (``fly_arc_deg``, for the blur
   correction of :mod:`rig.blur`) and the positions streamed during it (``fly_positions``: t, C, γ,
   from the sample before the window to the one after it);
   a ring is yielded when its sweep is done (a run killed mid-ring loses that ring).

Poles, references and dark points are measured stop-and-go, waiting one window more after settling
(a free-running meter's last completed window may have begun while the arm was still moving).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import replace

import numpy as np

from rig.errors import ScanFailed
from rig.plan import MEASURE, Point
from rig.store import PointRecord, Sample
from rig.strategies.base import Context
from rig.strategies.step import StepStrategy, record


class FlyStrategy:
    name = "fly"

    def __init__(self) -> None:
        self.step = StepStrategy(extra_windows=1)  # the meter free-runs: its window must begin at rest
        self.phase: float | None = None

    def groups(self, todo: list[Point]) -> list[list[Point]]:
        """The rings, by γ, swept in alternate directions of C (serpentine in γ); poles, dark points and
        references alone, the references spread between the rings as often as the plan had them."""
        rings: dict[float, list[Point]] = {}
        alone, refs = [], []
        for p in todo:
            if p.kind == MEASURE and p.gamma not in (0.0, 180.0):
                rings.setdefault(p.gamma, []).append(p)
            elif p.kind == MEASURE:
                alone.append(p)
            else:
                refs.append(p)
        measures = sum(1 for p in todo if p.kind == MEASURE)
        every = max(1, measures // max(1, len(refs))) if refs else 0
        out: list[list[Point]] = [[p] for p in alone if p.gamma == 0.0]
        if refs:
            out.append([refs.pop(0)])
        done = 0
        for k, gamma in enumerate(sorted(rings)):
            ring = sorted(rings[gamma], key=lambda p: p.c, reverse=bool(k % 2))
            out.append(ring)
            done += len(ring)
            while refs and done >= every:
                out.append([refs.pop(0)])
                done -= every
        out += [[p] for p in alone if p.gamma != 0.0]
        out += [[p] for p in refs]
        return out

    def measure(self, ctx: Context, group: list[Point]) -> Iterator[PointRecord]:
        if len(group) < 3:
            for p in group:
                yield self.step.measure_point(ctx, p)
            return
        yield from self._sweep(ctx, group)

    # ---------------------------------------------------------------- phase
    def _lock_phase(self, ctx: Context, period: float) -> float:
        """φ of the meter's window boundaries, from where its value changes between polls.

        Each change puts a boundary in (t_prev, t]; the phase is the one that the most of these
        intervals (taken modulo T, widened by the reply latency of 1 % of T) contain, the middle of
        that run. Six changes are gathered, within at most 32 windows; a failed poll is skipped (the
        change after it is bracketed by the last good poll).
        """
        spans = []
        last = ctx.devices.photometer.read()
        t_last = ctx.clock.now()
        deadline = t_last + 32 * period
        while ctx.clock.now() < deadline and len(spans) < 6:
            r = ctx.devices.photometer.read()
            t = ctx.clock.now()
            if not r.ok:
                continue  # a failed poll: the next change is bracketed by the last good one (a wider span)
            if last.ok and r.value != last.value:
                spans.append((t_last, t))
            last, t_last = r, t
        if len(spans) < 3:
            raise ScanFailed("fly scan: the meter's value hardly changes, so its window phase cannot be found")
        grid = np.linspace(0.0, period, 1000, endpoint=False)
        margin = 0.01 * period
        count = np.zeros(grid.size)
        for a, b in spans:
            rel = (grid - (a - margin)) % period
            count += rel <= (b - a) + 2 * margin
        best = grid[count == count.max()]
        # the middle of the best-covered run, minding the wrap at T
        centre = np.angle(np.mean(np.exp(2j * np.pi * best / period))) / (2 * np.pi) * period
        return float(centre % period)

    # ---------------------------------------------------------------- one ring
    def _sweep(self, ctx: Context, ring: list[Point]) -> Iterator[PointRecord]:
        cfg, clock = ctx.cfg, ctx.clock
        g = ctx.devices.gantry
        period = cfg.photometer.sample_interval_s
        dc = abs((ring[1].c - ring[0].c + 180.0) % 360.0 - 180.0)
        sign = 1.0 if (ring[1].c - ring[0].c) % 360.0 < 180.0 else -1.0
        nominal = [ring[0].c + sign * k * dc for k in range(len(ring))]  # unwrapped along the sweep
        az = cfg.axes.azimuth
        v = dc / period
        v_max = az.velocity_rpm * 6.0 / az.gear_ratio
        accel = (az.acceleration_rpm2 or 1e9) / 3600.0 * 360.0 / az.gear_ratio  # deg/s²
        if v > v_max:
            ctx.event("retry", f"ring γ{ring[0].gamma:g}: {v:.3g}°/s is beyond the axis; measured stop-and-go")
            for p in ring:
                yield self.step.measure_point(ctx, p)
            return
        run_up = v * v / (2 * accel) + 0.5
        lo_lim, hi_lim = az.limits_deg
        start = min(max(nominal[0] - sign * (dc / 2 + run_up), lo_lim), hi_lim)
        end = min(max(nominal[-1] + sign * (dc / 2 + run_up), lo_lim), hi_lim)
        lo_c, hi_c = min(start, end) + run_up, max(start, end) - run_up
        covered = [j for j, c in enumerate(nominal) if lo_c <= c - dc / 2 and c + dc / 2 <= hi_c]
        if len(covered) < 3:
            ctx.event("retry", f"ring γ{ring[0].gamma:g}: too little of it within the soft limits; stop-and-go")
            for p in ring:
                yield self.step.measure_point(ctx, p)
            return
        gamma = ring[0].gamma
        g.move_to(start, gamma)
        if self.phase is None:
            try:
                self.phase = self._lock_phase(ctx, period)
            except ScanFailed as exc:  # not found here (faults, a flat reading): this ring at rest, try again later
                ctx.event("retry", f"ring γ{ring[0].gamma:g}: {exc}; measured stop-and-go")
                for p in ring:
                    yield self.step.measure_point(ctx, p)
                return
            ctx.event("fly", f"meter windows locked: boundaries at {self.phase:.3f} s + k·{period:g} s")
        # start so that the arm crosses the first covered point's arc start at a window boundary
        d_acc = v * v / (2 * accel)
        to_first = abs(nominal[covered[0]] - sign * dc / 2 - start)
        t_reach = v / accel + (to_first - d_acc) / v if to_first >= d_acc else math.sqrt(2 * to_first / accel)
        axis = g.axes["azimuth"]
        readings: dict[int, object] = {}
        stream: list[tuple[float, float, float]] = []
        try:
            axis.set_velocity(v / 6.0 * az.gear_ratio)  # before the timed wait: the wait ends in the goal's write
            clock.sleep((self.phase - (clock.now() + t_reach)) % period)
            g.start_move({"azimuth": end})
            t_sweep = clock.now()
            while True:
                t, angles, moving = g.sample()
                stream.append((t, angles["azimuth"], angles["elevation"]))
                r = ctx.devices.photometer.read()
                k = math.floor((r.t - self.phase) / period) - 1  # the last window completed before the reply
                margin = (r.t - self.phase) % period
                if 0.02 * period < margin < 0.98 * period:
                    readings.setdefault(k, r)
                t, angles, moving = g.sample()
                stream.append((t, angles["azimuth"], angles["elevation"]))
                if not moving and abs(angles["azimuth"] - end) < 1.0:
                    break
                if clock.now() - t_sweep > 3 * abs(end - start) / v + 10:
                    break
        finally:
            axis.restore_velocity()
        windows = self._windows(readings, stream, period)
        used: set[int] = set()
        for p, c_nom in zip(ring, nominal, strict=True):
            best = min(
                (w for w in windows if w["k"] not in used and abs(w["c"] - c_nom) <= dc / 2),
                key=lambda w: abs(w["c"] - c_nom),
                default=None,
            )
            if best is None:
                ctx.event("retry", f"point {p.index}: no complete window on the fly; measured stop-and-go")
                yield self.step.measure_point(ctx, p)
                continue
            used.add(best["k"])
            r = best["reading"]
            sample = Sample(r.value if r.ok else None, r.ok, tuple(r.flags), best["t1"], r.extra if r.ok else None)
            rec = record(p, (best["c"] % 360.0, best["gamma"]), best["t0"], best["t1"], [sample], [], ["fly"])
            # the window's arc (for the blur correction, rig.blur) and the positions streamed during it
            yield replace(
                rec, extra={**(rec.extra or {}), "fly_arc_deg": best["arc"], "fly_positions": best["positions"]}
            )

    def _windows(self, readings: dict, stream: list, period: float) -> list[dict]:
        """Each reading's window with the arm's mean angles over it, where the stream covers it."""
        if len(stream) < 2:
            return []
        ts = np.array([s[0] for s in stream])
        cs = np.array([s[1] for s in stream])
        gs = np.array([s[2] for s in stream])
        # a hole: a pause between position samples beyond a fifth of a window (a dropped SYNC READ, a
        # stalled host); shorter ones are bridged by interpolation, the sweep's velocity being constant
        gap = 0.2 * period
        out = []
        for k, r in readings.items():
            t1 = self.phase + (k + 1) * period
            t0 = t1 - period
            inside = (ts >= t0) & (ts <= t1)
            if ts[0] > t0 or ts[-1] < t1 or not inside.any():
                continue
            close = (ts >= t0 - gap) & (ts <= t1 + gap)
            near = ts[close]
            if near.size < 2 or near[0] > t0 or near[-1] < t1 or np.max(np.diff(near)) > gap:
                continue  # a hole in the position stream (also at an edge): this window's angles are unknown
            fine = np.linspace(t0, t1, 41)
            c_ends = np.interp([t0, t1], ts, cs)
            out.append(
                {
                    "k": k,
                    "t0": t0,
                    "t1": t1,
                    "c": float(np.mean(np.interp(fine, ts, cs))),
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
