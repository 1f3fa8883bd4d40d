"""Gantry timing against the wire-level emulator on a pty, at an emulator speed-up of 100×.

Prints:
- wall time per SYNC READ of both axes (median, p99). Target: under 2 ms.
- per move-and-settle of 5° (both axes): wall time, rig time, the physical minimum (profile +
  settling below tolerance + dwell, from the servo kinematics), and where the wall time went:
  in the bus (SDK calls, the pty and the emulator), sleeping (the rig's own time, scaled), and in our
  code (the rest). The ratio of our code's wall time to the emulated time is the software overhead.
  Target: under 5 %.

Run: python benchmarks/gantry.py [--moves N] [--reads N]
"""

from __future__ import annotations

import argparse
import statistics
import time

from goniorig.drivers.base import Clock
from goniorig.drivers.dynamixel import DynamixelBus, Gantry, default_azimuth, default_elevation
from goniorig.sim.dynamixel import DynamixelBusEmulator
from goniorig.sim.world import World

SPEEDUP = 100.0


class TimedClock(Clock):
    """A Clock that adds up the wall time it sleeps."""

    slept = 0.0

    def sleep(self, rig_seconds: float) -> None:
        t = time.perf_counter()
        super().sleep(rig_seconds)
        self.slept += time.perf_counter() - t


def _timed(bus: DynamixelBus):
    """Wrap the bus's transactions to add up the wall time spent in them."""
    spent = {"bus": 0.0}
    for name in ("sync_read", "sync_write"):
        inner = getattr(bus, name)

        def wrapper(*a, _inner=inner, **k):
            t = time.perf_counter()
            try:
                return _inner(*a, **k)
            finally:
                spent["bus"] += time.perf_counter() - t

        setattr(bus, name, wrapper)
    return spent


def pct(values, q):
    s = sorted(values)
    return s[min(len(s) - 1, int(q * len(s)))]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--moves", type=int, default=60)
    ap.add_argument("--reads", type=int, default=2000)
    args = ap.parse_args()
    clock = TimedClock(SPEEDUP)
    world = World(clock=clock, seed=1)
    with DynamixelBusEmulator(world) as emu, DynamixelBus(emu.port, clock=clock) as bus:
        g = Gantry.two_axis(bus, default_azimuth(), default_elevation())
        g.configure()
        g.move_to(0.0, 10.0)
        reads = []
        for _ in range(args.reads):
            t = time.perf_counter()
            g.positions()
            reads.append(time.perf_counter() - t)
        med, p99 = statistics.median(reads) * 1e3, pct(reads, 0.99) * 1e3
        print(
            f"SYNC READ of both axes: median {med:.3f} ms, p99 {p99:.3f} ms "
            f"(limit 2 ms: median at {med / 2.0:.2f}× of it, p99 at {p99 / 2.0:.2f}×)"
        )

        spent = _timed(bus)
        walls, rigs, phys, ours, in_bus, slept = [], [], [], [], [], []
        c, gam = 0.0, 10.0
        az, el = g.axes["azimuth"].cfg, g.axes["elevation"].cfg
        for k in range(args.moves):
            c, gam = (c + 5.0) % 360.0, 10.0 + 5.0 * ((k + 1) % 2)
            spent["bus"], clock.slept = 0.0, 0.0
            t_wall, t_rig = time.perf_counter(), clock.now()
            g.move_to(c, gam)
            wall = time.perf_counter() - t_wall
            rig = clock.now() - t_rig
            m_az, m_el = world.motion[az.servo_id], world.motion[el.servo_id]
            settle = _settle_time(world, max(az.tolerance_deg, el.tolerance_deg))
            minimum = max(m_az.t_total, m_el.t_total) + settle + max(az.dwell_s, el.dwell_s)
            walls.append(wall)
            rigs.append(rig)
            phys.append(minimum)
            in_bus.append(spent["bus"])
            slept.append(clock.slept)
            ours.append(wall - spent["bus"] - clock.slept)
        emulated = statistics.median(rigs) / SPEEDUP
        print(
            f"move-and-settle of 5° (median of {args.moves}): wall {statistics.median(walls) * 1e3:.2f} ms "
            f"(p99 {pct(walls, 0.99) * 1e3:.2f} ms), rig {statistics.median(rigs) * 1e3:.1f} ms, "
            f"physical minimum {statistics.median(phys) * 1e3:.1f} ms rig"
        )
        bus_ms, sleep_ms = statistics.median(in_bus) * 1e3, statistics.median(slept) * 1e3
        print(
            f"  wall time: bus {bus_ms:.3f} ms, sleeping {sleep_ms:.3f} ms, "
            f"our code {statistics.median(ours) * 1e3:.3f} ms"
        )
        ratio = statistics.median(ours) / emulated
        print(
            f"  software overhead (our code's wall time / emulated time): {100 * ratio:.2f} % (target < 5 %: "
            f"{ratio / 0.05:.2f}× of the limit)"
        )
        lat = statistics.median(rigs) / statistics.median(phys)
        print(
            f"  rig time / physical minimum: {lat:.3f} (bus exchanges at 100× cost "
            f"{med * SPEEDUP:.0f} ms of rig time each)"
        )
    return 0


def _settle_time(world, tol_deg: float) -> float:
    """Rig time after the profile until the settling oscillation and velocity are below tolerance/threshold."""
    dyn = world.config.servo
    import math

    amp = dyn.settle_amplitude_ticks
    tol_ticks = tol_deg * 4096 / 360.0
    t_pos = dyn.settle_tau_s * math.log(amp / tol_ticks) if amp > tol_ticks else 0.0
    threshold = 10 * 0.229 / 60 * 4096  # default Moving Threshold
    peak_v = amp * 2 * math.pi * dyn.settle_freq_hz
    t_vel = dyn.settle_tau_s * math.log(peak_v / threshold) if peak_v > threshold else 0.0
    return max(t_pos, t_vel)


if __name__ == "__main__":
    raise SystemExit(main())
