"""Meter read timing against the wire-time limit, with the emulators timing the line (speed-up 1).

The limit for one exchange is its bytes × 10 bits / baud (start, 7 or 8 data bits, parity or not,
stop: 10 bits a character either way) plus the device's documented response time:
- T-10A reading: a 14-byte request and a 32-byte reply at 9600 baud; the meter's response delay is
  not documented (UNVERIFIED), so 0 is used.
- SDM120 power read: three FC04 requests (32, 4 and 2 registers) at 2400 baud, each 8 bytes out and
  5 + 2·count back, plus Modbus RTU's 3.5-character silent interval before each reply.
Target: median within 1.5× of the limit.

Run: python benchmarks/meters.py [--t10a N] [--sdm N]
"""

from __future__ import annotations

import argparse
import statistics
import time
from contextlib import ExitStack

from goniorig.drivers.base import Clock
from goniorig.drivers.modbus_link import ModbusLink, SerialSettings
from goniorig.drivers.sdm import SDM
from goniorig.drivers.t10a import T10A, T10AConfig
from goniorig.sim.modbus import ModbusSim
from goniorig.sim.t10a import T10AEmulator
from goniorig.sim.world import World

T10A_LIMIT = (14 + 32) * 10 / 9600
SDM_LIMIT = sum((8 + 5 + 2 * n + 3.5) * 10 / 2400 for n in (32, 4, 2))


def timed(fn, n):
    out = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--t10a", type=int, default=20)
    ap.add_argument("--sdm", type=int, default=8)
    args = ap.parse_args()
    world = World(clock=Clock(1.0), seed=1)
    with ExitStack() as stack:
        t10a = stack.enter_context(T10AEmulator(world, wire_time=True, measure_interval_s=0.0, free_running=False))
        modbus = stack.enter_context(ModbusSim(world, wire_time=True))
        meter = stack.enter_context(T10A(T10AConfig(t10a.port), clock=world.clock))
        link = stack.enter_context(ModbusLink(modbus.ports["sdm_rtu"], SerialSettings(2400), timeout_s=2.0))
        sdm = SDM(link)
        t = statistics.median(timed(meter.read, args.t10a))
        s = statistics.median(timed(sdm.read_power, args.sdm))
    print(
        f"T-10A reading: median {t * 1e3:.1f} ms, wire-time limit {T10A_LIMIT * 1e3:.1f} ms, "
        f"ratio {t / T10A_LIMIT:.2f} (target ≤ 1.5)"
    )
    print(
        f"SDM120 power read (3 requests): median {s * 1e3:.1f} ms, wire-time limit {SDM_LIMIT * 1e3:.1f} ms, "
        f"ratio {s / SDM_LIMIT:.2f} (target ≤ 1.5)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
