"""T-10A: frames from PROTOCOLS.md §3, and the driver against its emulator on a pty."""

from contextlib import contextmanager
from decimal import Decimal

import pytest
from hypothesis import given
from hypothesis import strategies as st

from drivers.base import Clock, DeviceTimeout, ManualClock
from drivers.t10a import T10A, MeterError, OverRange, T10AConfig
from drivers.t10a_codec import FrameError, bcc, decode_value, encode_value, frame, long_frame, take_frame
from sim.t10a import T10AEmulator, T10AFaults
from sim.virtual import VirtualClock
from sim.world import MeterOptics, World, WorldConfig

pytestmark = pytest.mark.usefixtures("no_leaks")

# Communication from the reference (PROTOCOLS.md §3.3–3.4, BCC verified there).
READY_MADE = [
    ((0, "54", "1   "), b"\x0200541   \x0313\r\n"),
    ((0, "10", "0200"), b"\x0200100200\x0300\r\n"),
    ((1, "10", "0200"), b"\x0201100200\x0301\r\n"),
    ((29, "10", "0200"), b"\x0229100200\x030B\r\n"),
    ((0, "28", "    "), b"\x020028    \x0309\r\n"),
    ((99, "55", "1  0"), b"\x0299551  0\x0302\r\n"),
    ((99, "55", "0  0"), b"\x0299550  0\x0303\r\n"),
]


@pytest.mark.parametrize(("args", "wire"), READY_MADE)
def test_ready_made_frames(args, wire):
    assert frame(*args) == wire


def test_reference_replies_decode():
    f = take_frame(bytearray(b"\x0200100 30+12344            \x030A\r\n"))
    assert f.payload[:4] == "0 30" and decode_value(f.payload[4:10]) == Decimal(1234)
    f = take_frame(bytearray(b"\x0200100531+56781            \x0313\r\n"))
    status = f.payload[:4]
    assert status[1] == "5" and status[3] == "1" and decode_value(f.payload[4:10]) == Decimal("5.678")
    assert bcc(b"00541   \x03") == 0x13


def test_bcc_is_accepted_in_lower_case_and_checked():
    good = bytearray(long_frame(0, "10", "0 30", "+12344" + " " * 12))
    low = bytearray(good)
    low[-4:-2] = low[-4:-2].lower()
    assert take_frame(low) is not None
    bad = bytearray(good)
    bad[10] ^= 1
    with pytest.raises(FrameError, match="BCC mismatch"):
        take_frame(bad)


def test_garbage_before_a_frame_is_skipped():
    buf = bytearray(b"\x13\x7fxx\x03\r\n" + frame(0, "54", "    "))
    assert take_frame(buf).cmd == "54"  # junk without STX is dropped
    buf = bytearray(b"\x02001" + frame(0, "54", "    "))  # a frame cut short by a new STX
    with pytest.raises(FrameError, match="truncated"):
        take_frame(buf)
    assert take_frame(buf).cmd == "54"


@given(st.integers(0, 9999), st.integers(0, 9))
def test_value_field_round_trip(m, e):
    value = Decimal(m).scaleb(e - 4)
    field = encode_value(float(value))
    assert float(decode_value(field)) == pytest.approx(float(value), rel=1e-3, abs=1e-4)


@given(st.text(min_size=6, max_size=6))
def test_value_decoder_never_crashes(field):
    try:
        decode_value(field)
    except FrameError:
        pass


def test_blank_value_is_none():
    assert decode_value("      ") is None


@contextmanager
def meter(faults=None, heads=(0,), speedup=100.0, transport="virtual", **cfg):
    """The driver against its emulator: on the virtual transport (rig clock), or on a pty (``wire``)."""
    world = World(clock=VirtualClock(0.0) if transport == "virtual" else Clock(speedup), seed=4)
    with T10AEmulator(world, heads=heads, faults=faults, transport=transport) as emu:
        line = emu.line() if transport == "virtual" else None
        with T10A(T10AConfig(emu.port, heads=heads, timeout_s=0.2, **cfg), clock=world.clock, transport=line) as m:
            yield world, emu, m


@pytest.mark.wire
def test_line_settings_are_7e1_at_9600():
    with meter(transport="pty") as (world, emu, m):
        assert (m.ser.baudrate, m.ser.bytesize, m.ser.parity, m.ser.stopbits) == (9600, 7, "E", 1)
        assert not m.ser.xonxoff and not m.ser.rtscts


def test_reading_matches_the_world_within_noise():
    with meter() as (world, emu, m):
        readings = [m.read() for _ in range(5)]
        truth = world.true_illuminance()
        for r in readings:
            assert r.ok and r.flags == ()
            assert r.value == pytest.approx(truth, rel=0.03)  # 0.5 % noise, 4 digits, 3 % warm-up band


def test_several_heads_in_turn():
    with meter(heads=(0, 1, 2)) as (world, emu, m):
        out = m.read_heads()
        assert len(out) == 3 and all(r.ok for r in out)


def test_fixed_range_and_stale_value_after_a_range_change():
    with meter(range=3) as (world, emu, m):
        assert m.read().range == "3"
        m.cfg.range = 4  # a new range is set first, its reply (the old range's data) discarded
        r = m.read()
        assert r.ok and r.range == "4"
        assert m.retry_count == 0  # so the stale reply the meter repeats after a change is never taken


def test_over_range_is_flagged_or_raised():
    with meter(T10AFaults(over_range=True)) as (world, emu, m):
        r = m.read()
        assert not r.ok and "over_range" in r.flags
        assert r.value != r.value  # NaN: never a plain number
        m.cfg.over_range = "error"
        with pytest.raises(OverRange, match="over range"):
            m.read()


def test_fixed_range_too_low_is_read_again_in_the_range_that_holds_it():
    with meter(range=1) as (world, emu, m):  # ~1475 lx on the 29.99 lx range: over ranges 1 and 2
        r = m.read()
        assert r.ok and r.range == "3" and r.flags == ()
        assert r.value == pytest.approx(world.true_illuminance(), rel=0.03)


def test_low_battery_is_flagged_or_raised():
    with meter(T10AFaults(low_battery=True)) as (world, emu, m):
        r = m.read()
        assert r.ok and r.flags == ("low_battery",)
        m.cfg.low_battery = "error"
        with pytest.raises(MeterError, match="battery low"):
            m.read()


def test_head_power_off_is_an_error():
    with meter(T10AFaults(head_power_off=True)) as (world, emu, m):
        with pytest.raises(MeterError, match="receptor head power off"):
            m.read()


def test_garbage_and_dropped_replies_are_retried():
    with meter(T10AFaults(garbage=0.3, drop=0.2, seed=3), retries=6) as (world, emu, m):
        for _ in range(10):
            assert m.read().ok
        assert emu.faults.injected["garbage"] > 0 and emu.faults.injected["drop"] > 0
        assert m.retry_count > 0


@pytest.mark.wire
def test_meter_that_disappears_and_comes_back():
    world = World(clock=ManualClock(), seed=1)
    with T10AEmulator(world) as emu:
        with T10A(T10AConfig(emu.port, timeout_s=0.1, retries=1), clock=world.clock) as m:
            assert m.read().ok
            emu.faults.absent_from_s, emu.faults.absent_until_s = world.clock.now(), world.clock.now() + 5.0
            with pytest.raises(DeviceTimeout, match="no reply after 2 tries"):
                m.read()
            world.clock.advance(6.0)
            assert m.read().ok


@pytest.mark.wire
def test_silent_until_pc_mode_and_at_the_wrong_baud():
    import serial

    world = World(clock=Clock(100.0))
    with T10AEmulator(world) as emu:
        with serial.Serial(emu.port, 9600, bytesize=7, parity="E", timeout=0.2) as ser:
            ser.write(frame(0, "10", "0200"))
            assert ser.read(32) == b""  # not in PC mode yet
        with serial.Serial(emu.port, 19200, bytesize=7, parity="E", timeout=0.2) as ser:
            ser.write(frame(0, "54", "1   "))
            assert ser.read(14) == b""  # wrong baud: nothing understood


def test_dim_scene_uses_fine_resolution():
    cfg = WorldConfig(distance_m=20.0, meter=MeterOptics(noise_rel=0.0, noise_abs_lx=0.0))
    world = World(config=cfg, clock=Clock(100.0))
    with T10AEmulator(world) as emu, T10A(T10AConfig(emu.port), clock=world.clock) as m:
        r = m.read()
        assert r.range == "1" and r.value == pytest.approx(world.true_illuminance(), abs=0.006)
