"""The simulated rig on its own clock (issue 22): the same bytes, drivers and strategies on an
in-process line (:mod:`sim.virtual`), with rig time that moves only when the rig waits.

The same config and seed give the same stored readings, positions and rig times, bit for bit, with
the machine idle or busy; nothing sleeps on the wall clock, and no thread serves the serial devices.
"""

from __future__ import annotations

import json
import sqlite3
import subprocess
import sys
import threading

import pytest
from typer.testing import CliRunner

from goniorig.cli import app
from goniorig.drivers.base import DeviceTimeout
from goniorig.drivers.dynamixel import DynamixelBus, Gantry, default_azimuth, default_elevation
from goniorig.drivers.t10a import T10A, T10AConfig
from goniorig.sim.dynamixel import DynamixelBusEmulator
from goniorig.sim.faults import BusFaultConfig, BusFaults
from goniorig.sim.t10a import T10AEmulator, T10AFaults
from goniorig.sim.virtual import VirtualClock
from goniorig.sim.world import World

pytestmark = pytest.mark.usefixtures("no_leaks")


def test_a_request_costs_its_wire_time_and_the_latency_on_the_rig_clock():
    clock = VirtualClock(0.0)
    world = World(clock=clock, seed=1)
    with T10AEmulator(world, transport="virtual") as emu:
        m = T10A(T10AConfig(emu.port), clock=clock, transport=emu.line(latency_s=0.002)).open()
        try:
            t0 = clock.now()
            r = m.read()
            assert not any("emulator" in t.name for t in threading.enumerate())  # no thread serves the meter
        finally:
            m.close()
    # a 14-byte request and its 32-byte reply at 9600 baud (10 bits a byte), plus 2 ms
    assert r.ok and clock.now() - t0 == pytest.approx((14 + 32) * 10 / 9600 + 0.002, rel=1e-9)


def test_the_sdk_times_out_and_retries_on_the_rig_clock():
    """A dropped status packet: the SDK's packet timeout (about 34 ms at 1 Mbaud) passes in rig time,
    the driver retries, and a servo that never answers is a typed timeout, in no wall time to speak of."""
    clock = VirtualClock(0.0)
    world = World(clock=clock, seed=1)
    faults = BusFaults(BusFaultConfig(drop_reply=1.0, seed=1))
    with DynamixelBusEmulator(world, faults=faults, transport="virtual") as emu:
        bus = DynamixelBus(emu.port, clock=clock, port_handler=emu.port_handler(), retries=2).open()
        try:
            with pytest.raises(DeviceTimeout, match="servo 1"):
                bus.ping(1)
        finally:
            bus.close()
    assert 3 * 0.030 < clock.now() < 3 * 0.2  # three packet windows and two flushes


def test_a_move_takes_its_profile_time_and_a_late_reply_is_never_taken(tmp_path):
    clock = VirtualClock(0.0)
    world = World(clock=clock, seed=3)
    faults = BusFaults(BusFaultConfig(late_reply=0.2, seed=4))
    with DynamixelBusEmulator(world, faults=faults, transport="virtual") as emu:
        bus = DynamixelBus(emu.port, clock=clock, port_handler=emu.port_handler()).open()
        try:
            g = Gantry.two_axis(bus, default_azimuth(), default_elevation())
            g.configure()
            for c, gamma in [(90.0, 30.0), (180.0, 60.0), (10.0, 5.0)]:
                got = g.move_to(c, gamma)
                assert got == pytest.approx((c, gamma), abs=0.2)
            assert bus.retry_count > 0  # late replies were retried, none taken for the next answer
        finally:
            bus.close()


def test_a_dead_meter_is_a_timeout_in_rig_time():
    clock = VirtualClock(0.0)
    world = World(clock=clock, seed=1)
    with T10AEmulator(world, faults=T10AFaults(absent_from_s=0.0), transport="virtual") as emu:
        with pytest.raises(DeviceTimeout, match="T-10A"):
            T10A(T10AConfig(emu.port, timeout_s=0.5, retries=1), clock=clock, transport=emu.line()).open()
    assert clock.now() == pytest.approx(2 * 0.5, abs=0.05)


def _stored(db) -> tuple[list, list]:
    """Every stored point (readings, read-back positions, rig times, flags) and sample, without the
    run id and the wall-clock commit time."""
    con = sqlite3.connect(db)
    try:
        cols = [r[1] for r in con.execute("pragma table_info(points)")]
        keep = [c for c in cols if c not in ("run_id", "wall_end")]
        points = con.execute(f"select {', '.join(keep)} from points order by idx").fetchall()
        samples = con.execute("select idx, k, lux, ok, flags, t, extra from samples order by idx, k").fetchall()
    finally:
        con.close()
    return points, samples


BUSY = "import time\nend = time.monotonic() + 120\nwhile time.monotonic() < end: pass\n"


@pytest.mark.parametrize("mode", ["step", "fly"])
@pytest.mark.slow
def test_the_same_scan_is_identical_idle_and_beside_two_busy_loops(tmp_path, mode):
    cfg = tmp_path / "rig.toml"
    cfg.write_text(
        '[scan]\ngrid = "30x10"\nreference_every = 40\n[scan.stabilisation]\nenabled = false\n'
        "[sim]\nseed = 7\n[sim.faults]\nt10a = 0.02\ndynamixel = 0.02\n"
    )
    runs = []
    for busy in (False, True):
        loops = [subprocess.Popen([sys.executable, "-c", BUSY]) for _ in range(2 if busy else 0)]
        try:
            db = tmp_path / f"runs-{busy}.sqlite"
            r = CliRunner().invoke(
                app, ["scan", "--sim", "--config", str(cfg), "--mode", mode, "--db", str(db), "--json"]
            )
        finally:
            for p in loops:
                p.kill()
                p.wait()
        assert r.exit_code == 0, r.output
        out = json.loads(r.stdout)
        runs.append((out, _stored(db)))
    (a, stored_a), (b, stored_b) = runs
    assert len(stored_a[0]) >= a["points_planned"] and len(stored_a[1]) >= len(stored_a[0])
    assert stored_a == stored_b  # every reading, position and rig time, bit for bit
    assert a["flux_lm"] == b["flux_lm"] and a["rig_time_s"] == b["rig_time_s"]
    assert a["flux_u_lm"] == b["flux_u_lm"]


@pytest.mark.slow  # two whole default scans through the command
def test_the_default_scan_prints_the_same_result_line_every_time(tmp_path):
    lines = []
    for k in range(2):
        r = CliRunner().invoke(app, ["scan", "--sim", "--db", str(tmp_path / f"r{k}.sqlite")])
        assert r.exit_code == 0, r.output
        lines.append(r.stdout.strip().splitlines()[-1].split(": ", 1)[1])
    assert (
        lines[0] == lines[1] and "measured 999.2 lm, U = 115.5 lm (k = 2); repeatability ± 1.1 lm (k = 1)" in lines[0]
    )
