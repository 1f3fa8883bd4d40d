"""The Dynamixel driver, tested only through the wire-level emulator (no mocks of our code): on the
virtual transport (the same bytes in-process, on the rig's own clock, :mod:`sim.virtual`), and on a
pty where the point is the real transport (``wire``)."""

import struct
from contextlib import contextmanager

import pytest
from dynamixel_sdk import COMM_RX_TIMEOUT, COMM_SUCCESS, PacketHandler, PortHandler

from goniorig.drivers.base import Clock, DeviceTimeout, HardwareFault, ProtocolError, SettleTimeout, SoftLimitError
from goniorig.drivers.dynamixel import (
    GOAL_POSITION,
    PRESENT_POSITION,
    TORQUE_ENABLE,
    AxisConfig,
    DynamixelBus,
    Gantry,
    decode_hardware_error,
    default_azimuth,
    default_elevation,
)
from goniorig.sim.dynamixel import DynamixelBusEmulator
from goniorig.sim.faults import BusFaultConfig, BusFaults, ExchangeFault, HardwareFaultEvent
from goniorig.sim.virtual import VirtualClock
from goniorig.sim.world import AxisMechanics, World, WorldConfig

pytestmark = pytest.mark.usefixtures("no_leaks")


@contextmanager
def rig(faults=None, speedup=100.0, world_config=None, transport="virtual", **bus_kw):
    clock = VirtualClock(0.0) if transport == "virtual" else Clock(speedup)
    world = World(config=world_config, clock=clock, seed=3)
    emu = DynamixelBusEmulator(world, faults=BusFaults(faults) if faults else None, transport=transport)
    emu.start()
    bus = DynamixelBus(emu.port, clock=clock, port_handler=_handler(emu, transport), **bus_kw)
    try:
        bus.open()
        yield world, emu, bus
    finally:
        bus.close()
        emu.stop()


def _handler(emu, transport):
    return emu.port_handler() if transport == "virtual" else None


def gantry(bus, **kw):
    g = Gantry.two_axis(bus, default_azimuth(), default_elevation(), **kw)
    g.configure()
    return g


# ------------------------------------------------------------------ the manual's bytes, from the driver


def test_driver_sends_the_manual_bytes():
    with rig() as (world, emu, bus):
        emu.log_packets = True
        bus.ping(1)
        assert emu.received[0] == bytes.fromhex("FF FF FD 00 01 03 00 01 19 4E")
        emu.received.clear()
        bus.read(1, PRESENT_POSITION, 4)
        assert emu.received == [bytes.fromhex("FF FF FD 00 01 07 00 02 84 00 04 00 1D 15")]
        emu.received.clear()
        emu.sent.clear()
        bus.write(1, GOAL_POSITION, 4, 512)
        assert emu.received == [bytes.fromhex("FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89")]
        assert emu.sent == [bytes.fromhex("FF FF FD 00 01 04 00 55 00 A1 0C")]


def test_emulator_answers_the_manual_bytes():
    with rig() as (world, emu, bus):
        emu.log_packets = True
        servo = emu.servo(1)
        servo.model = 1030
        servo.put(0, 1030)
        servo.put(6, 38)
        bus.ping(1)
        assert emu.sent[0] == bytes.fromhex("FF FF FD 00 01 07 00 55 00 06 04 26 65 5D")
        world.config.servo.encoder_noise_ticks = 0.0
        world.motion[1].freeze(world.clock.now())
        world.motion[1].p0 = world.motion[1].goal = 166.0
        emu.sent.clear()
        assert bus.read(1, PRESENT_POSITION, 4) == 166
        assert emu.sent == [bytes.fromhex("FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0")]


@pytest.mark.wire
def test_official_sdk_talks_to_the_emulator_without_our_driver():
    with rig(transport="pty") as (world, emu, _bus):
        _bus.close()
        port, ph = PortHandler(emu.port), PacketHandler(2.0)
        assert port.openPort()

        def tried(call):
            # the SDK waits 34 ms of the host's time for a reply (twice its 16 ms USB latency timer, plus
            # 2 ms); on a loaded host the emulator's thread may not run within that, so a first try can
            # time out, and a user of the SDK tries again: up to five tries, as a driver's retries would
            for _ in range(5):
                out = call()
                if out[1] != COMM_RX_TIMEOUT:
                    return out
            return out

        try:
            model, comm, err = tried(lambda: ph.ping(port, 1))
            assert (model, comm, err) == (1020, COMM_SUCCESS, 0)
            pos, comm, err = tried(lambda: ph.read4ByteTxRx(port, 2, PRESENT_POSITION))
            assert comm == COMM_SUCCESS and abs(pos - 1024) <= 2  # elevation at nadir: γ = 0 ↔ tick 1024
        finally:
            port.closePort()


# ------------------------------------------------------------------ stuffing


def _far_azimuth(start_ticks: float) -> WorldConfig:
    cfg = WorldConfig()
    cfg.axes["azimuth"] = AxisMechanics(servo_id=1, start_deg=(start_ticks - 2048) * 360 / 4096)
    return cfg


def test_goal_whose_bytes_need_stuffing_reaches_the_servo():
    goal = -131073  # FF FF FD FF
    with rig(world_config=_far_azimuth(goal + 40)) as (world, emu, bus):
        emu.log_packets = True
        az = AxisConfig(name="azimuth", servo_id=1, mode=4, limits_deg=(-20000.0, 20000.0))
        g = Gantry.two_axis(bus, az, default_elevation())
        g.configure()
        target = az.to_deg(goal)
        emu.received.clear()
        c, _ = g.move_to(target, 0.0)
        sent = emu.received[0]
        assert b"\xff\xff\xfd\xfd\xff" in sent  # stuffed on the wire
        assert emu.servo(1).get(GOAL_POSITION) == goal
        assert c == pytest.approx(target, abs=0.2)
        # the status packets coming back also need stuffing, and are read back exactly
        world.config.servo.encoder_noise_ticks = 0.0
        assert bus.read(1, PRESENT_POSITION, 4, signed=True) == goal


def test_unpatched_sdk_forgets_stuffing_and_the_strict_servo_ignores_it():
    goal = -131073
    with rig(world_config=_far_azimuth(goal)) as (world, emu, bus):
        bus.write(1, 11, 1, 4)  # extended position mode
        bus.write(1, TORQUE_ENABLE, 1, 1)
        port, ph = bus.port, PacketHandler(2.0)
        comm, _err = ph.write4ByteTxRx(port, 1, GOAL_POSITION, goal & 0xFFFFFFFF)
        assert comm == COMM_RX_TIMEOUT
        assert emu.servo(1).get(GOAL_POSITION) != goal


# ------------------------------------------------------------------ motion


def test_moves_across_the_whole_range():
    with rig() as (world, emu, bus):
        g = gantry(bus)
        for c, gam in [(0, 0), (90, 45), (180, 90), (270, 135), (359, 180), (360, 0), (15, 5)]:
            got = g.move_to(c, gam)
            assert got == pytest.approx((c, gam), abs=0.2)
            true_c, true_g = world.meter_angles()
            assert (true_c, true_g) == pytest.approx((c, gam), abs=0.2)
            assert g.positions() == pytest.approx((c, gam), abs=0.2)


def test_gear_ratio_and_direction():
    cfg = WorldConfig()
    cfg.axes["elevation"] = AxisMechanics(
        servo_id=2, zero_offset_deg=90.0, gear_ratio=2.0, direction=-1, start_deg=90.0
    )
    with rig(world_config=cfg) as (world, emu, bus):
        el = AxisConfig(
            name="elevation",
            servo_id=2,
            zero_offset_deg=90.0,
            gear_ratio=2.0,
            direction=-1,
            limits_deg=(1.0, 179.0),
            tolerance_deg=0.1,
        )  # 2:1 gear: 178° fills a turn
        g = Gantry.two_axis(bus, default_azimuth(), el)
        g.configure()
        g.move_to(10.0, 135.0)
        assert world.meter_angles()[1] == pytest.approx(135.0, abs=0.1)
        assert emu.servo(2).get(GOAL_POSITION) == 2048 - 2 * 45 * 4096 // 360


def test_limits_refused_before_any_byte_is_sent():
    with rig() as (world, emu, bus):
        g = gantry(bus)
        emu.log_packets = True
        for c, gam in [(-1, 0), (361, 0), (0, 180.5), (0, -0.1), (float("nan"), 0)]:
            with pytest.raises(SoftLimitError, match="outside the soft limits"):
                g.move_to(c, gam)
        assert emu.received == []


def test_settle_timeout_names_the_axis():
    with rig() as (world, emu, bus):
        el = AxisConfig(name="elevation", servo_id=2, zero_offset_deg=90.0, limits_deg=(0.0, 180.0), timeout_s=0.05)
        az = AxisConfig(name="azimuth", servo_id=1, mode=4, limits_deg=(0.0, 360.0), timeout_s=0.05)
        g = Gantry.two_axis(bus, az, el)
        g.configure()
        with pytest.raises(SettleTimeout, match=r"elevation \(servo 2\): not settled within 0.05 s"):
            g.move_to(0.0, 170.0)


# ------------------------------------------------------------------ faults


@pytest.mark.parametrize("kind", ["corrupt_reply", "drop_reply", "late_reply", "corrupt_request"])
def test_transient_faults_are_retried_and_recovered(kind):
    # 5 % of exchanges; a SYNC READ has two replies, so allow 6 retries to make a spurious failure ~1e-8
    with rig(BusFaultConfig(**{kind: 0.05, "seed": 11}), retries=6) as (world, emu, bus):
        retries = []
        bus.on_retry = retries.append
        g = gantry(bus)
        for c, gam in [(30, 10), (60, 20), (90, 30)]:
            assert g.move_to(c, gam) == pytest.approx((c, gam), abs=0.2)
            assert world.meter_angles() == pytest.approx((c, gam), abs=0.2)
        assert emu.faults.injected[kind.split("_")[0] if kind != "corrupt_request" else kind] > 0
        assert retries and bus.retry_count == len(retries)


def test_persistent_silence_is_a_typed_timeout_naming_the_servo():
    with rig(BusFaultConfig(exchanges=[ExchangeFault(k, "drop") for k in range(1, 5)])) as (world, emu, bus):
        with pytest.raises(DeviceTimeout, match=r"servo 1: read address 132: no reply after 4 tries"):
            bus.read(1, PRESENT_POSITION, 4)


def test_persistent_corruption_is_a_typed_protocol_error():
    with rig(BusFaultConfig(exchanges=[ExchangeFault(k, "corrupt") for k in range(1, 5)])) as (world, emu, bus):
        with pytest.raises(ProtocolError, match=r"servo 2: read address 132: .* after 4 tries"):
            bus.read(2, PRESENT_POSITION, 4)


def test_late_reply_is_never_taken_for_the_next_answer():
    faults = BusFaultConfig(exchanges=[ExchangeFault(1, "late")])
    with rig(faults) as (world, emu, bus):
        world.config.servo.encoder_noise_ticks = 0.0
        assert bus.read(2, 11, 1) == 3  # late reply to this read is flushed, the retry answers
        assert bus.read(2, PRESENT_POSITION, 4) == pytest.approx(1024, abs=1)


def test_hardware_error_mid_move_leaves_torque_off_and_is_reported():
    faults = BusFaultConfig(hardware=[HardwareFaultEvent(servo_id=2, kind="overload", during_move=2, into_move_s=0.1)])
    with rig(faults) as (world, emu, bus):
        g = gantry(bus)
        g.move_to(10.0, 10.0)  # move 1
        with pytest.raises(HardwareFault, match=r"servo 2: hardware error: overload; torque is off") as exc:
            g.move_to(20.0, 120.0)  # move 2: overload 0.1 s in
        assert exc.value.bits == ("overload",)
        assert emu.servo(2).get(TORQUE_ENABLE) == 0
        stopped_at = world.meter_angles()[1]
        assert 10.0 < stopped_at < 120.0  # stopped part-way, not at the target
        # the azimuth axis was told to hold where it was; torque stays on there
        assert emu.servo(1).get(TORQUE_ENABLE) == 1
        # and the servo stays shut down: torque cannot be turned back on without a reboot
        with pytest.raises(HardwareFault):
            bus.write(2, TORQUE_ENABLE, 1, 1)


def test_overheating_at_a_chosen_time():
    faults = BusFaultConfig(hardware=[HardwareFaultEvent(servo_id=1, kind="overheating", at_rig_s=0.0)])
    with rig(faults) as (world, emu, bus):
        with pytest.raises(HardwareFault, match="servo 1: hardware error: overheating"):
            gantry(bus).move_to(5.0, 5.0)


def test_opt_in_reboot_and_recover():
    faults = BusFaultConfig(hardware=[HardwareFaultEvent(servo_id=2, kind="overload", during_move=1, into_move_s=0.05)])
    with rig(faults) as (world, emu, bus):
        g = gantry(bus, auto_recover=True)
        assert g.move_to(30.0, 60.0) == pytest.approx((30.0, 60.0), abs=0.2)
        assert emu.servo(2).get(70) == 0 and emu.servo(2).get(TORQUE_ENABLE) == 1


def test_decode_hardware_error_names_bits():
    assert decode_hardware_error(0x24) == ("overheating", "overload")
    assert decode_hardware_error(0x41) == ("input voltage error", "unknown bits 0x40")


@pytest.mark.parametrize("transport", ["virtual", pytest.param("pty", marks=pytest.mark.wire)])
def test_wrong_baud_finds_nothing(transport):
    with rig(transport=transport) as (world, emu, _):
        _.close()
        bus = DynamixelBus(emu.port, baud=57600, retries=0, clock=world.clock, port_handler=_handler(emu, transport))
        with bus:
            with pytest.raises(DeviceTimeout):
                bus.ping(1)


def test_sync_read_and_write_of_both_axes_in_one_exchange_each():
    with rig() as (world, emu, bus):
        g = gantry(bus)
        emu.log_packets = True
        emu.received.clear()
        g.positions()
        assert [p[7] for p in emu.received] == [0x82]
        emu.received.clear()
        g.move_to(5.0, 5.0)
        assert emu.received[0][7] == 0x83
        assert struct.unpack_from("<HH", emu.received[0], 8) == (GOAL_POSITION, 4)


def test_torque_off_and_stop():
    with rig() as (world, emu, bus):
        g = gantry(bus)
        g.torque(False)
        assert emu.servo(1).get(TORQUE_ENABLE) == 0 and emu.servo(2).get(TORQUE_ENABLE) == 0
        g.torque(True)
        el = g.axes["elevation"]
        bus.write(2, GOAL_POSITION, 4, el.cfg.to_ticks(170.0))  # start a long move by hand …
        world.clock.sleep(0.1)
        el.stop()  # … and stop it: the goal becomes where it is now
        world.clock.sleep(0.5)
        held = world.meter_angles()[1]
        assert 0.0 < held < 170.0
        assert el.position() == pytest.approx(held, abs=0.2)
