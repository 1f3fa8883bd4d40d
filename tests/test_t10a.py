"""T-10A: frames from Konica Minolta's specification (KMSE A58U-CS.01.02E) and public
implementations, and the driver against its emulator (on the virtual line; on a pty where marked)."""

from contextlib import contextmanager
from decimal import Decimal

import pytest
from hypothesis import given
from hypothesis import strategies as st

from goniorig.drivers.base import Clock, DeviceTimeout, ManualClock
from goniorig.drivers.t10a import T10A, MeterError, OverRange, T10AConfig
from goniorig.drivers.t10a_codec import FrameError, bcc, decode_value, encode_value, frame, long_frame, take_frame
from goniorig.sim.t10a import T10AEmulator, T10AFaults
from goniorig.sim.virtual import VirtualClock
from goniorig.sim.world import MeterOptics, World, WorldConfig

pytestmark = pytest.mark.usefixtures("no_leaks")

# Communication from the reference (ErgoLux, illumeasure and cyberang3l/t10a-python; the BCCs worked by hand).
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
def meter(faults=None, heads=(0,), speedup=100.0, transport="virtual", emulator=None, **cfg):
    """The driver against its emulator: on the virtual transport (rig clock), or on a pty (``wire``).
    ``emulator``: further keywords of the emulator; ``cfg``: of the driver's T10AConfig."""
    world = World(clock=VirtualClock(0.0) if transport == "virtual" else Clock(speedup), seed=4)
    with T10AEmulator(world, heads=heads, faults=faults, transport=transport, **(emulator or {})) as emu:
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
    world = World(config=cfg, clock=VirtualClock(0.0))
    with T10AEmulator(world, transport="virtual") as emu:
        with T10A(T10AConfig(emu.port), clock=world.clock, transport=emu.line()) as m:
            r = m.read()
        assert r.range == "1" and r.value == pytest.approx(world.true_illuminance(), abs=0.006)


# --- the T-10A against Konica Minolta's specification (KMSE A58U-CS.01.02E, Rev. 1.02) -----------


def raw(emu, request: bytes, n: int) -> bytes:
    """One exchange on a new virtual line to the emulator, without the driver (the driver's line is
    no longer served after it): up to ``n`` bytes of the reply, waiting on the rig clock."""
    line = emu.line()
    line.open()
    line.timeout = None  # wait for bytes on their way, on the rig clock
    line.write(request)
    out = b""
    while len(out) < n and (chunk := line.read(n - len(out))):
        out += chunk
    line.close()
    return out


def shown(reply: bytes) -> tuple[str, Decimal | None]:
    """(status, value) of a long reply."""
    f = take_frame(bytearray(reply))
    return f.payload[:4], decode_value(f.payload[4:10])


def test_spec_value_fields():
    """The specification's own fields (pp. 21–22): mantissas not normalised, space-padded, '=' zero."""
    assert decode_value("+ 1234") == Decimal(123)  # the specification's example for 123 lx
    assert decode_value("+01234") == Decimal(123)
    assert decode_value("=00000") == 0 and decode_value("=00003") == 0
    assert encode_value(0.0) == "=00000" and encode_value(0.00004) == "=00000"
    with pytest.raises(FrameError, match="sign '='"):
        decode_value("=12344")


def test_error_digit_seven_is_normal_operation():
    """p. 27: '7' is normal operation, like a space; the emulator sends it at times, and with
    ``seven_share=1`` always."""
    with meter(emulator={"seven_share": 1.0}) as (world, emu, m):
        readings = [m.read() for _ in range(4)]
        assert all(r.ok and r.flags == () for r in readings)
        status, value = shown(raw(emu, frame(0, "10", "0200"), 32))
        assert status[1] == "7" and value is not None
    with meter() as (world, emu, m):  # the default share: both normal digits occur
        digits = {shown(raw(emu, frame(0, "10", "0200"), 32))[0][1] for _ in range(40)}
        assert digits == {" ", "7"}


def test_battery_digits_one_and_three_are_low_two_is_normal():
    """p. 27: battery '0'/'2' normal, '1'/'3' low; the emulator sends both digits of each pair."""
    with meter(T10AFaults(low_battery=True)) as (world, emu, m):
        assert all(m.read().flags == ("low_battery",) for _ in range(12))
        digits = {shown(raw(emu, frame(0, "10", "0200"), 32))[0][3] for _ in range(40)}
        assert digits == {"1", "3"}
    with meter() as (world, emu, m):
        assert all(m.read().flags == () for _ in range(12))
        digits = {shown(raw(emu, frame(0, "10", "0200"), 32))[0][3] for _ in range(40)}
        assert digits == {"0", "2"}


def test_a_dark_head_reads_zero_sent_with_the_sign_equals():
    """pp. 21–22: a zero reading is sent as '='; the driver reads it as 0 lx, a good reading."""
    optics = MeterOptics(noise_rel=0.0, noise_abs_lx=0.0, ambient_lx=0.0)
    world = World(config=WorldConfig(meter=optics), clock=VirtualClock(0.0), seed=4)
    world.light_on = False
    with T10AEmulator(world, transport="virtual") as emu:
        with T10A(T10AConfig(emu.port, timeout_s=0.2), clock=world.clock, transport=emu.line()) as m:
            r = m.read()
        assert r.ok and r.value == 0.0 and r.range == "1"
        reply = raw(emu, frame(0, "10", "0200"), 32)
        assert reply[9:15] == b"=00000"


@pytest.mark.parametrize(("rng", "wait"), [(0, 3.0), (3, 1.0)])
def test_open_sets_the_conditions_discards_the_reply_and_waits(rng, wait):
    """p. 7: the first command 10 sets the measurement conditions; its reply carries the previous
    conditions' data and is discarded, and no reading is asked for 3 s (auto) or 1 s (fixed)."""
    with meter(range=rng) as (world, emu, m):
        r = m.read()
    reads = [(t, p) for t, _, cmd, p in emu.requests if cmd == "10"]
    assert reads[0][1] == f"02{rng}0"  # the conditions: run, CCF off, the range
    assert reads[1][0] - reads[0][0] >= wait
    assert r.ok and r.value == pytest.approx(world.true_illuminance(), rel=0.03)


@contextmanager
def dark_room():
    """A noise-free T-10A emulator on the virtual line, in PC mode, the luminaire switched off."""
    optics = MeterOptics(noise_rel=0.0, noise_abs_lx=0.0)
    world = World(config=WorldConfig(meter=optics), clock=VirtualClock(0.0), seed=4)
    world.light_on = False
    with T10AEmulator(world, transport="virtual") as emu:
        raw(emu, frame(0, "54", "1   "), 14)
        yield world, world.clock, emu


def test_the_emulator_serves_the_old_conditions_data_until_the_wait_is_over():
    """The emulator as the specification has it (p. 7): after new conditions its saved data are not
    updated for 3 s in auto range, so a reader that did not wait would read the dark room."""
    with dark_room() as (world, clock, emu):
        clock.advance(1.0)
        _, dark = shown(raw(emu, frame(0, "10", "0200"), 32))  # the conditions: old data
        world.light_on = True
        clock.advance(2.0)
        assert shown(raw(emu, frame(0, "10", "0200"), 32))[1] == dark  # 2 s on: still the old data
        clock.advance(1.5)
        status, bright = shown(raw(emu, frame(0, "10", "0200"), 32))
    assert dark == Decimal("0.05") and bright > 1000 and status[2] == "3"


def test_an_auto_range_change_is_discarded_and_read_again():
    """p. 27: a reading whose range differs from the previous one's is discarded. The emulator's
    window in which auto range changes is clipped at the old range's top (29.99 lx); the driver
    discards it and reads the next window, in the new range."""
    with meter() as (world, emu, m):
        world.light_on = False
        world.clock.advance(1.0)
        dark = m.read()
        world.light_on = True
        world.clock.advance(0.5)  # the next window: the one in which auto range changes
        n = len(emu.requests)
        bright = m.read()
        reads = [(t, p) for t, _, cmd, p in list(emu.requests)[n:] if cmd == "10"]
    assert dark.ok and dark.range == "1" and dark.value < 0.1
    assert bright.ok and bright.range == "3" and bright.value == pytest.approx(world.true_illuminance(), rel=0.03)
    assert len(reads) == 2 and reads[1][0] - reads[0][0] >= 0.5  # the discarded one, and one period on
    assert m.retry_count == 0  # a range change is the meter's normal working, not a fault


def test_the_emulator_clips_the_window_of_an_auto_range_change():
    with dark_room() as (world, clock, emu):
        raw(emu, frame(0, "10", "0200"), 32)
        clock.advance(3.5)
        assert shown(raw(emu, frame(0, "10", "0200"), 32))[0][2] == "1"
        world.light_on = True
        clock.advance(0.5)  # the next window
        status, switching = shown(raw(emu, frame(0, "10", "0200"), 32))
        clock.advance(0.5)
        status2, settled = shown(raw(emu, frame(0, "10", "0200"), 32))
    assert status[2] == "3" and switching == Decimal("30")  # 29.99 at range 1, shown at range 3's 1 lx
    assert status2[2] == "3" and settled > 1000
