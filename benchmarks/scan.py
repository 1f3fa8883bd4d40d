"""Scan timing on the simulated rig.

1. The rig-time duration of the default scan (15° × 5° hemisphere, 3 samples a point) against its
   physical lower bound: pure travel at the axes' profile velocity plus N × the meter's time per
   reading. Target: at most 1.3×. On the virtual transport (``[sim] transport = "virtual"``, the
   rig on its own clock) the ratio is exact and the same run to run: each exchange costs its wire
   time plus the modelled host latency (``--latency``, 1 ms). The same scan on ptys (``--pty``, at
   ``--speedup``, default 10×) shows what the host adds: there every bus exchange's wall latency is
   multiplied by the speed-up when counted in rig time.
2. The wall-time overhead per point of engine plus store, with the emulators at maximum speed-up
   (physics takes no time): wall time per point minus the time inside device calls and sleeps.
   Target: under 5 ms per point.

Run: python benchmarks/scan.py [--speedup 10] [--grid 15x5] [--fast-grid 30x10]
"""

from __future__ import annotations

import argparse
import functools
import tempfile
import time
from pathlib import Path

from goniorig.config import from_dict
from goniorig.drivers.base import Clock
from goniorig.drivers.dynamixel import Gantry
from goniorig.drivers.t10a import T10A
from goniorig.scanning.plan import build, summarize
from goniorig.scanning.runner import execute, new_run, plan_or_refuse
from goniorig.store import Store


def run(grid: str, speedup: float, db: Path, transport: str = "virtual", latency_s: float = 0.001):
    # the scan's own speed: the warm-up gate (its own, idle, wait) is off here
    sim = {"speedup": speedup, "transport": transport, "latency_s": latency_s}
    cfg = from_dict({"scan": {"grid": grid, "stabilisation": {"enabled": False}}, "sim": sim})
    with Store(db) as st:
        run_id = new_run(st, cfg, {"file": None, "overrides": {}, "sim": True}, plan_or_refuse(cfg))
        t = time.perf_counter()
        result = execute(st, run_id, cfg, sim=True)
        wall = time.perf_counter() - t
        rig = st.run(run_id).rig_time_s
    return cfg, result, wall, rig


def part1(grid: str, speedup: float, tmp: Path, transport: str, latency_s: float) -> None:
    cfg, result, wall, rig = run(grid, speedup, tmp / f"p1-{transport}.sqlite", transport, latency_s)
    s = summarize(build(cfg), cfg)
    where = f"virtual clock, {latency_s * 1e3:g} ms an exchange" if transport == "virtual" else f"ptys at {speedup:g}×"
    print(
        f"default scan ({grid}, {s.points} points) on {where}: rig time {rig:.1f} s, physical lower bound "
        f"{s.lower_bound_s:.0f} s, ratio {rig / s.lower_bound_s:.3f} (target ≤ 1.3); plan estimate "
        f"{s.duration_s:.0f} s; wall {wall:.1f} s; flux {result.flux.flux_lm:.1f} ± {result.flux.flux_u_lm:.1f} lm"
    )


class _Timer:
    def __init__(self):
        self.io = 0.0

    def wrap(self, cls, name):
        inner = getattr(cls, name)
        timer = self

        @functools.wraps(inner)
        def timed(*a, **k):
            t = time.perf_counter()
            try:
                return inner(*a, **k)
            finally:
                timer.io += time.perf_counter() - t

        setattr(cls, name, timed)
        return inner


def part2(grid: str, tmp: Path) -> None:
    timer = _Timer()
    saved = [
        (cls, name, timer.wrap(cls, name))
        for cls, name in (
            (Gantry, "move_axes"),
            (Gantry, "start_move"),
            (Gantry, "positions"),
            (T10A, "read"),
            (Clock, "sleep"),
        )
    ]
    try:
        cfg, result, wall, rig = run(grid, 10_000.0, tmp / "p2.sqlite", "pty")
    finally:
        for cls, name, inner in saved:
            setattr(cls, name, inner)
    n = result.outcome.points_done
    per_point = (wall - timer.io) / n
    print(
        f"engine + store overhead at 10000× ({grid}, {n} points): {per_point * 1e3:.2f} ms per point "
        f"(device calls and sleeps excluded; total wall {wall:.2f} s); target < 5 ms: "
        f"{per_point / 0.005:.2f}× of the limit"
    )


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--speedup", type=float, default=10.0)
    ap.add_argument("--grid", default="15x5")
    ap.add_argument("--fast-grid", default="15x5")
    ap.add_argument("--latency", type=float, default=0.001, help="modelled host latency per exchange (s)")
    ap.add_argument("--pty", action="store_true", help="also the same scan on ptys at --speedup (wall-time figure)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        part2(args.fast_grid, Path(d))
        part1(args.grid, args.speedup, Path(d), "virtual", args.latency)
        if args.pty:
            part1(args.grid, args.speedup, Path(d), "pty", args.latency)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
