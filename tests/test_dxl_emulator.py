"""The servo emulator's instruction set and control-table rules, driven by the official SDK alone,
on the virtual transport (the SDK's own packet code over :class:`sim.virtual.VirtualPortHandler`, on
the rig's clock); the pty itself is ``wire``'s."""

import struct
import time
from contextlib import contextmanager

import pytest
from dynamixel_sdk import (
    COMM_RX_TIMEOUT,
    COMM_SUCCESS,
    GroupBulkRead,
    GroupBulkWrite,
    GroupSyncRead,
    GroupSyncWrite,
    PacketHandler,
    PortHandler,
)

from goniorig.drivers.base import Clock
from goniorig.drivers.dxl_codec import packet, take_packet
from goniorig.drivers.dynamixel import StuffingPacketHandler
from goniorig.sim.dynamixel import DynamixelBusEmulator
from goniorig.sim.faults import BusFaultConfig, BusFaults, HardwareFaultEvent
from goniorig.sim.virtual import VirtualClock
from goniorig.sim.world import World

pytestmark = pytest.mark.usefixtures("no_leaks")


@contextmanager
def sdk(faults=None, transport="virtual"):
    world = World(clock=VirtualClock(0.0) if transport == "virtual" else Clock(100.0), seed=2)
    with DynamixelBusEmulator(world, faults=BusFaults(faults) if faults else None, transport=transport) as emu:
        port = emu.port_handler() if transport == "virtual" else PortHandler(emu.port)
        assert port.openPort()
        try:
            yield emu, port, StuffingPacketHandler()
        finally:
            port.closePort()


def wait_for(pred, clock=None, timeout=2.0):
    """Until ``pred()`` (rig seconds on the virtual clock, wall seconds on a pty)."""
    now = clock.now if clock is not None else time.monotonic
    t = now()
    while not pred():
        assert now() - t < timeout, "condition not met"
        (clock.sleep if clock is not None else time.sleep)(0.002)


def test_eeprom_is_locked_while_torque_is_on():
    with sdk() as (emu, port, ph):
        assert ph.write1ByteTxRx(port, 1, 11, 3) == (COMM_SUCCESS, 0)
        ph.write1ByteTxRx(port, 1, 64, 1)
        assert ph.write1ByteTxRx(port, 1, 11, 4) == (COMM_SUCCESS, 7)  # Access Error
        ph.write1ByteTxRx(port, 1, 64, 0)
        assert ph.write1ByteTxRx(port, 1, 11, 4) == (COMM_SUCCESS, 0)


def test_read_only_undefined_and_partial_writes():
    with sdk() as (emu, port, ph):
        assert ph.write2ByteTxRx(port, 1, 0, 5)[1] == 7  # Model Number is read-only
        assert ph.write1ByteTxRx(port, 1, 14, 5)[1] == 7  # undefined address
        assert ph.write2ByteTxRx(port, 1, 116, 5)[1] == 5  # 2 bytes into a 4-byte item: Data Length Error


def test_position_limits_in_mode_3_and_extended_range_in_mode_4():
    with sdk() as (emu, port, ph):
        ph.write4ByteTxRx(port, 2, 48, 3000)
        ph.write1ByteTxRx(port, 2, 64, 1)
        assert ph.write4ByteTxRx(port, 2, 116, 3500)[1] == 6  # Data Limit Error
        assert ph.write4ByteTxRx(port, 2, 116, 2900)[1] == 0
        ph.write1ByteTxRx(port, 2, 64, 0)
        ph.write1ByteTxRx(port, 2, 11, 4)
        ph.write1ByteTxRx(port, 2, 64, 1)
        assert ph.write4ByteTxRx(port, 2, 116, 100_000)[1] == 0
        assert ph.write4ByteTxRx(port, 2, 116, 1_048_576)[1] == 6


def test_goal_moves_the_world_and_moving_flags_follow():
    with sdk() as (emu, port, ph):
        ph.write4ByteTxRx(port, 2, 112, 50)  # slow profile: ~11 rpm
        ph.write1ByteTxRx(port, 2, 64, 1)
        ph.write4ByteTxRx(port, 2, 116, 2048)
        moving, _, _ = ph.read1ByteTxRx(port, 2, 122)
        status, _, _ = ph.read1ByteTxRx(port, 2, 123)
        assert moving == 1 and status & 0x02  # profile ongoing
        wait_for(clock=emu.world.clock, pred=lambda: ph.read1ByteTxRx(port, 2, 122)[0] == 0)
        pos, _, _ = ph.read4ByteTxRx(port, 2, 132)
        assert abs(pos - 2048) <= 2
        assert ph.read1ByteTxRx(port, 2, 123)[0] & 0x01  # in position


def test_reg_write_and_action():
    with sdk() as (emu, port, ph):
        assert ph.regWriteTxRx(port, 1, 65, 1, [1]) == (COMM_SUCCESS, 0)
        assert ph.read1ByteTxRx(port, 1, 69)[0] == 1 and ph.read1ByteTxRx(port, 1, 65)[0] == 0
        ph.action(port, 0xFE)
        wait_for(clock=emu.world.clock, pred=lambda: ph.read1ByteTxRx(port, 1, 65)[0] == 1)
        assert ph.read1ByteTxRx(port, 1, 69)[0] == 0


def test_sync_and_bulk_read_and_write():
    with sdk() as (emu, port, ph):
        sw = GroupSyncWrite(port, ph, 108, 4)
        sw.addParam(1, list(struct.pack("<I", 11)))
        sw.addParam(2, list(struct.pack("<I", 22)))
        assert sw.txPacket() == COMM_SUCCESS
        wait_for(clock=emu.world.clock, pred=lambda: emu.servo(2).get(108) == 22)
        sr = GroupSyncRead(port, ph, 108, 4)
        sr.addParam(1)
        sr.addParam(2)
        assert sr.txRxPacket() == COMM_SUCCESS
        assert (sr.getData(1, 108, 4), sr.getData(2, 108, 4)) == (11, 22)
        bw = GroupBulkWrite(port, ph)
        bw.addParam(1, 65, 1, [1])
        bw.addParam(2, 112, 4, list(struct.pack("<I", 77)))
        assert bw.txPacket() == COMM_SUCCESS
        wait_for(clock=emu.world.clock, pred=lambda: emu.servo(2).get(112) == 77)
        br = GroupBulkRead(port, ph)
        br.addParam(1, 65, 1)
        br.addParam(2, 112, 4)
        assert br.txRxPacket() == COMM_SUCCESS
        assert (br.getData(1, 65, 1), br.getData(2, 112, 4)) == (1, 77)


def test_status_return_level():
    with sdk() as (emu, port, ph):
        ph.write1ByteTxRx(port, 1, 68, 1)  # answer PING and READ only
        comm, _ = ph.write1ByteTxRx(port, 1, 65, 1)
        assert comm == COMM_RX_TIMEOUT  # the write happened, but no status comes back
        assert ph.read1ByteTxRx(port, 1, 65)[:2] == (1, COMM_SUCCESS)
        ph.write1ByteTxOnly(port, 1, 68, 0)
        wait_for(clock=emu.world.clock, pred=lambda: emu.servo(1).get(68) == 0)
        assert ph.read1ByteTxRx(port, 1, 65)[1] == COMM_RX_TIMEOUT
        assert ph.ping(port, 1)[1] == COMM_SUCCESS  # PING is always answered


def _raw_exchange(emu, port, data: bytes, timeout=0.5) -> bytes:
    clock = emu.world.clock
    port.clearPort()
    port.writePort(list(data))
    buf = bytearray()
    t = clock.now()
    port.setPacketTimeoutMillis(timeout * 1000)
    while clock.now() - t < timeout:
        buf += bytes(port.readPort(64))
        if take_packet(bytearray(buf)) is not None:
            return bytes(buf)
        clock.sleep(0.001)
    return bytes(buf)


def test_unknown_instruction_and_damaged_packet_get_error_numbers():
    with sdk() as (emu, port, ph):
        reply = take_packet(bytearray(_raw_exchange(emu, port, packet(1, 0x7E))))
        assert reply.params[0] & 0x7F == 2  # Instruction Error
        bad = bytearray(packet(1, 0x02, struct.pack("<HH", 132, 4)))
        bad[-1] ^= 0xFF
        reply = take_packet(bytearray(_raw_exchange(emu, port, bytes(bad))))
        assert reply.params[0] & 0x7F == 3  # CRC Error


def test_shutdown_alert_and_reboot():
    faults = BusFaultConfig(hardware=[HardwareFaultEvent(servo_id=1, kind="overload", at_rig_s=0.0)])
    with sdk(faults) as (emu, port, ph):
        _, comm, err = ph.read1ByteTxRx(port, 1, 64)
        assert comm == COMM_SUCCESS and err & 0x80  # Alert bit
        assert ph.read1ByteTxRx(port, 1, 70)[0] == 0x20
        assert ph.write1ByteTxRx(port, 1, 64, 1)[1] & 0x7F == 1  # torque refused until reboot
        ph.reboot(port, 1)
        emu.world.clock.sleep(0.1)  # the servo reboots in 50 ms of rig time
        _, comm, err = ph.read1ByteTxRx(port, 1, 70)
        assert (comm, err) == (COMM_SUCCESS, 0)
        assert ph.write1ByteTxRx(port, 1, 64, 1) == (COMM_SUCCESS, 0)


def test_broadcast_ping_finds_both_servos_in_id_order():
    with sdk() as (emu, port, ph):
        emu.log_packets = True
        found, comm = PacketHandler(2.0).broadcastPing(port)
        assert comm == COMM_SUCCESS and sorted(found) == [1, 2]
        assert [take_packet(bytearray(p)).dxl_id for p in emu.sent] == [1, 2]


def test_factory_reset_keeps_id_and_baud_with_option_2():
    with sdk() as (emu, port, ph):
        ph.write1ByteTxRx(port, 2, 9, 10)  # Return Delay Time
        assert ph.factoryReset(port, 2, 0x02) == (COMM_SUCCESS, 0)
        wait_for(clock=emu.world.clock, pred=lambda: emu.servo(2).get(9) == 250)
        assert emu.servo(2).id == 2


@pytest.mark.wire
def test_emulator_closes_everything():
    world = World(clock=Clock(1.0))
    emu = DynamixelBusEmulator(world).start()
    emu.stop()
    emu.stop()  # idempotent; no_leaks checks every descriptor and thread is gone
    assert not emu._server._thread.is_alive()


@pytest.mark.wire  # a pty
def test_the_port_waits_for_a_reply_instead_of_spinning():
    """The SDK opens the port non-blocking and reads in a loop until its packet timeout (about 34 ms):
    a spin of thousands of reads a ping, a core taken from the emulator (or the rest of a Raspberry
    Pi). WaitingPortHandler's read of an empty line waits for a byte (up to READ_WAIT_S): a ping that
    nobody answers still times out as the SDK's, after a few dozen reads."""
    import os

    from dynamixel_sdk import COMM_RX_TIMEOUT

    from goniorig.drivers.dynamixel import READ_WAIT_S, WaitingPortHandler

    master, slave = os.openpty()
    try:
        port = WaitingPortHandler(os.ttyname(slave))
        assert port.openPort() and port.setBaudRate(57600)
        reads = 0
        inner = port.readPort

        def counted(length):
            nonlocal reads
            reads += 1
            return inner(length)

        port.readPort = counted
        try:
            _, comm, _ = StuffingPacketHandler().ping(port, 7)
        finally:
            port.closePort()
        assert comm == COMM_RX_TIMEOUT
        timeout_ms = port.packet_timeout or 34.0  # the SDK zeroes it once passed
        assert 1 <= reads <= 4 * (timeout_ms / 1e3) / READ_WAIT_S + 10, reads
    finally:
        os.close(master)
        os.close(slave)
