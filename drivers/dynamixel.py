"""Dynamixel X-series servos over the official ``dynamixel_sdk`` (Protocol 2.0): bus, axis and gantry.

Facts: the ROBOTIS e-Manual (Protocol 2.0, the X-series control table) and dynamixel-sdk
4.1.0's source. Conversions, per axis:

    angle_deg = zero_offset_deg + direction · (ticks − 2048) · 360 / (4096 · gear_ratio)

Safety: every target is checked against the axis's soft limits (and the servo's tick range) before
any byte is sent. A hardware error (the Alert bit in a status packet) is read out of Hardware Error
Status (70) and raised as :class:`HardwareFault` naming the servo and the bits; the servo has then
already turned its torque off (shutdown), and the gantry stops the other axis where it is.

SDK 4.1.0 bugs worked around (read in its source): ``txPacket`` never byte-stuffs (``addStuffing``'s
result is thrown away), and ``removeStuffing`` is lossy for some patterns. :class:`StuffingPacketHandler`
fixes both in place, so every SDK call (including the group classes) sends stuffed packets.

Size (over 600 lines): the bus (the SDK and the mends of its bugs), the axis and the gantry are one
protocol's three levels, each using the retries of the one below.
"""

from __future__ import annotations

import math
import os
import select
import struct
from collections.abc import Callable
from dataclasses import dataclass

import serial
from dynamixel_sdk import (
    COMM_RX_CORRUPT,
    COMM_RX_TIMEOUT,
    COMM_SUCCESS,
    GroupSyncRead,
    GroupSyncWrite,
    PortHandler,
)
from dynamixel_sdk.protocol2_packet_handler import Protocol2PacketHandler

from goniorig.drivers.base import (
    Clock,
    ConfigError,
    DeviceTimeout,
    HardwareFault,
    PortError,
    ProtocolError,
    SettleTimeout,
    SoftLimitError,
)
from goniorig.drivers.dxl_codec import unstuff
from goniorig.drivers.dxl_units import (  # noqa: F401  (re-exported: the driver's units)
    CENTRE_TICK,
    EXTENDED_LIMIT,
    RPM2_PER_UNIT,
    RPM_PER_UNIT,
    TICKS_PER_REV,
    ProfileError,
    acceleration_units,
    angle_to_ticks,
    profile_time,
    tick_range,
    ticks_to_angle,
    velocity_units,
)

# control table (X series, ROBOTIS e-Manual)
MODEL, FIRMWARE, ID, BAUD, OPERATING_MODE = 0, 6, 7, 8, 11
MAX_POSITION_LIMIT, MIN_POSITION_LIMIT, SHUTDOWN = 48, 52, 63
TORQUE_ENABLE, HARDWARE_ERROR, PROFILE_ACCELERATION, PROFILE_VELOCITY = 64, 70, 108, 112
GOAL_POSITION, MOVING, MOVING_STATUS, PRESENT_POSITION = 116, 122, 123, 132
POLL_BLOCK = (116, 20)  # Goal Position … Present Position in one read


HARDWARE_ERROR_BITS = {
    0x01: "input voltage error",
    0x04: "overheating",
    0x08: "motor encoder error",
    0x10: "electrical shock",
    0x20: "overload",
}
STATUS_ERRORS = {
    1: "Result Fail",
    2: "Instruction Error",
    3: "CRC Error",
    4: "Data Range Error",
    5: "Data Length Error",
    6: "Data Limit Error",
    7: "Access Error",
}
MODELS = {
    1020: "XM430-W350",
    1030: "XM430-W210",
    1060: "XL430-W250",
    1090: "2XL430-W250",
    1000: "XH430-W350",
    1010: "XH430-W210",
    1040: "XH430-V350",
    1050: "XH430-V210",
    1001: "XD430-T350",
    1070: "XC430-W150",
    1080: "XC430-W240",
    1120: "XM540-W270",
    1130: "XM540-W150",
    1190: "XL330-M077",
    1200: "XL330-M288",
    1210: "XC330-T181",
    350: "XL-320",
}
SDK_BAUDS = (
    9600,
    19200,
    38400,
    57600,
    115200,
    230400,
    460800,
    500000,
    576000,
    921600,
    1_000_000,
    1_152_000,
    2_000_000,
    2_500_000,
    3_000_000,
    3_500_000,
    4_000_000,
)


def decode_hardware_error(value: int) -> tuple[str, ...]:
    """Names of the set bits of Hardware Error Status (70)."""
    names = tuple(name for bit, name in HARDWARE_ERROR_BITS.items() if value & bit)
    unknown = value & ~sum(HARDWARE_ERROR_BITS)
    return names + ((f"unknown bits 0x{unknown:02x}",) if unknown else ())


def model_name(model: int) -> str:
    return MODELS.get(model, f"model {model}")


class StuffingPacketHandler(Protocol2PacketHandler):
    """The SDK's Protocol 2.0 handler with its two byte-stuffing bugs fixed in place."""

    def addStuffing(self, packet):  # noqa: N802 (SDK name)
        stuffed = super().addStuffing(list(packet))
        packet[:] = stuffed
        return packet

    def removeStuffing(self, packet):  # noqa: N802 (SDK name)
        length = packet[5] | packet[6] << 8
        body = unstuff(bytes(packet[7 : 7 + length - 2]))
        crc = packet[7 + length - 2 : 7 + length]
        new_len = len(body) + 2
        packet[:] = list(packet[:5]) + [new_len & 0xFF, new_len >> 8] + list(body) + list(crc)
        return packet


#: how long a read of an empty line waits for its first byte (s): the packet timeout is checked
#: between reads, so it is seen this much late at most
READ_WAIT_S = 0.002


class WaitingPortHandler(PortHandler):
    """The SDK's PortHandler, but a read of an empty line waits (``select``, up to
    :data:`READ_WAIT_S`) for a byte to arrive. The SDK opens the port non-blocking and its
    ``rxPacket`` calls ``readPort`` in a loop until the reply or the packet timeout: a spin that keeps
    a core busy for every exchange (8,665 reads for one unanswered ping over a pty), and on the
    2-core test machine took it from the emulator that had to answer. The bytes read and the
    timeouts are the SDK's."""

    def readPort(self, length):  # noqa: N802 (the SDK's name)
        data = self.ser.read(length)
        if not data and length > 0:
            try:
                select.select([self.ser.fileno()], [], [], READ_WAIT_S)
            except (OSError, ValueError):  # a closed or unplugged line: the read says so
                pass
            data = self.ser.read(length)
        return data


class DynamixelBus:
    """One serial port with Protocol 2.0 servos, with bounded retries on corrupt or missing replies.

    ``on_retry(message)`` is called for every retry, so a caller can log it.
    """

    def __init__(
        self,
        port: str,
        baud: int = 1_000_000,
        retries: int = 3,
        clock: Clock | None = None,
        on_retry: Callable[[str], None] | None = None,
        flush_s: float = 0.03,
        port_handler: PortHandler | None = None,
    ):
        """``port_handler``: an SDK PortHandler to use instead of opening ``port`` (the simulated rig's
        line on its own clock, :class:`sim.virtual.VirtualPortHandler`)."""
        if baud not in SDK_BAUDS:
            raise ConfigError(
                f"baud {baud} is not supported by dynamixel-sdk (use one of {', '.join(map(str, SDK_BAUDS))})"
            )
        self.port_name = port
        self.baud = baud
        self.retries = retries
        self.clock = clock or Clock(1.0)
        self.on_retry = on_retry
        self.flush_s = flush_s  # wall seconds to let a late reply arrive before flushing it
        self.retry_count = 0
        self.ph = StuffingPacketHandler()
        self.port: PortHandler | None = None
        self._given = port_handler

    # -------------------------------------------------------------- port
    def open(self) -> DynamixelBus:
        if self._given is not None:
            self._given.baudrate = self.baud
            if not self._given.setBaudRate(self.baud):
                raise ConfigError(f"dynamixel-sdk refused baud {self.baud}")
            self.port = self._given
            return self
        if not os.path.exists(self.port_name):
            raise PortError(f"serial port {self.port_name} does not exist")
        port = WaitingPortHandler(self.port_name)
        port.baudrate = self.baud
        try:
            ok = port.setBaudRate(self.baud)
        except (serial.SerialException, OSError) as exc:
            raise PortError(f"cannot open serial port {self.port_name}: {exc}") from None
        if not ok:
            raise ConfigError(f"dynamixel-sdk refused baud {self.baud}")
        self.port = port
        return self

    def close(self) -> None:
        if self.port is not None:
            try:
                self.port.closePort()
            except Exception:  # noqa: BLE001 - closing must never raise
                pass
            self.port = None

    def __enter__(self) -> DynamixelBus:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def _port(self) -> PortHandler:
        if self.port is None:
            raise PortError(f"serial port {self.port_name} is not open")
        return self.port

    # -------------------------------------------------------------- transactions
    def _transact(self, what: str, servo: int | None, fn: Callable[[], tuple], check_alert: bool = True):
        """Run fn() → (*values, comm, err) with retries; raise typed errors naming the servo."""
        who = f"servo {servo}" if servo is not None else "bus"
        last = ""
        for attempt in range(self.retries + 1):
            *values, comm, err = fn()
            if comm == COMM_SUCCESS and (err & 0x7F) != 3:
                if err & 0x80 and check_alert and servo is not None:
                    raise self.hardware_fault(servo)  # the root cause of any error number with it
                if err & 0x7F:
                    raise ProtocolError(
                        f"{who}: {what} refused: {STATUS_ERRORS.get(err & 0x7F, f'error {err & 0x7F}')}"
                    )
                return values[0] if len(values) == 1 else tuple(values)
            last = (
                "no reply"
                if comm == COMM_RX_TIMEOUT
                else ("CRC Error reported by the servo" if comm == COMM_SUCCESS else self.ph.getTxRxResult(comm))
            )
            if attempt < self.retries:
                self.retry_count += 1
                if self.on_retry:
                    self.on_retry(f"{who}: {what}: {last}; retry {attempt + 1}/{self.retries}")
                self._flush(comm)
        if last == "no reply":
            raise DeviceTimeout(f"{who}: {what}: no reply after {self.retries + 1} tries")
        raise ProtocolError(f"{who}: {what}: {last} after {self.retries + 1} tries")

    def _flush(self, comm: int) -> None:
        """After a missing or corrupt reply, let any late bytes arrive, then drop them."""
        if comm in (COMM_RX_TIMEOUT, COMM_RX_CORRUPT):
            self.clock.wait_wall(self.flush_s)
        self._port().clearPort()

    def hardware_error(self, servo: int) -> int:
        """Hardware Error Status (70) of a servo, read without treating its Alert bit as a fault."""
        return self._transact(
            "read Hardware Error Status",
            servo,
            lambda: self.ph.read1ByteTxRx(self._port(), servo, HARDWARE_ERROR),
            check_alert=False,
        )

    def hardware_fault(self, servo: int) -> HardwareFault:
        """Read Hardware Error Status and make the typed fault (the servo's torque is off by now)."""
        value = self.hardware_error(servo)
        bits = decode_hardware_error(value) or ("alert without error bits",)
        return HardwareFault(
            f"servo {servo}: hardware error: {', '.join(bits)}; torque is off until reboot",
            device=f"servo {servo}",
            bits=bits,
        )

    def ping(self, servo: int) -> tuple[int, int]:
        """(model number, firmware version) of one servo."""
        _check_id(servo)

        def fn():
            model, comm, err = self.ph.ping(self._port(), servo)
            fw = 0
            if comm == COMM_SUCCESS:
                fw, c2, _ = self.ph.read1ByteTxRx(self._port(), servo, FIRMWARE)
                fw = fw if c2 == COMM_SUCCESS else 0
            return model, fw, comm, err

        return self._transact("ping", servo, fn, check_alert=False)

    def scan(self) -> dict[int, tuple[int, int]]:
        """Every servo on the bus: {id: (model, firmware)} by broadcast ping (takes the SDK's full window)."""
        found, comm = self.ph.broadcastPing(self._port())
        if comm != COMM_SUCCESS and not found:
            return {}
        return {int(k): (int(v[0]), int(v[1])) for k, v in sorted(found.items())}

    def read(self, servo: int, addr: int, size: int, signed: bool = False) -> int:
        _check_id(servo)
        fn = {1: self.ph.read1ByteTxRx, 2: self.ph.read2ByteTxRx, 4: self.ph.read4ByteTxRx}[size]
        value = self._transact(f"read address {addr}", servo, lambda: fn(self._port(), servo, addr))
        return _signed(value, size) if signed else value

    def write(self, servo: int, addr: int, size: int, value: int) -> None:
        _check_id(servo)
        fn = {1: self.ph.write1ByteTxRx, 2: self.ph.write2ByteTxRx, 4: self.ph.write4ByteTxRx}[size]
        raw = int(value) & ((1 << (8 * size)) - 1)
        self._transact(f"write address {addr}", servo, lambda: (*fn(self._port(), servo, addr, raw),))

    def sync_write(self, addr: int, size: int, values: dict[int, int]) -> None:
        """One SYNC WRITE (no status replies come back)."""
        group = GroupSyncWrite(self._port(), self.ph, addr, size)
        for servo, value in values.items():
            _check_id(servo)
            group.addParam(
                servo,
                list(struct.pack("<I", int(value) & 0xFFFFFFFF)[:size])
                if size == 4
                else list((int(value) & ((1 << (8 * size)) - 1)).to_bytes(size, "little")),
            )
        comm = group.txPacket()
        if comm != COMM_SUCCESS:
            raise ProtocolError(f"bus: SYNC WRITE failed: {self.ph.getTxRxResult(comm)}")

    def sync_read(self, addr: int, size: int, servos: list[int]) -> dict[int, bytes]:
        """One SYNC READ: {id: raw bytes}; retried whole on a missing or corrupt reply; alerts → HardwareFault."""
        for s in servos:
            _check_id(s)
        group = GroupSyncRead(self._port(), self.ph, addr, size)
        for s in servos:
            group.addParam(s)

        def fn():
            comm = group.txPacket()
            if comm != COMM_SUCCESS:
                return {}, [], comm, 0
            out, alerts = {}, []
            for s in servos:
                data, comm, err = self.ph.readRx(self._port(), s, size)
                if comm != COMM_SUCCESS:
                    return {}, [], comm, 0
                if err & 0x7F:
                    return {}, [], COMM_SUCCESS, err  # reported below (CRC Error is retried)
                if err & 0x80:
                    alerts.append(s)
                out[s] = bytes(data)
            return out, alerts, COMM_SUCCESS, 0

        out, alerts = self._transact(f"SYNC READ of address {addr}", None, fn)
        if alerts:
            raise self.hardware_fault(alerts[0])
        return out

    def reboot(self, servo: int) -> None:
        _check_id(servo)
        self._transact("reboot", servo, lambda: (*self.ph.reboot(self._port(), servo),), check_alert=False)


def _check_id(servo: int) -> None:
    if not isinstance(servo, int) or not 0 <= servo <= 252:
        raise ConfigError(f"servo ID {servo!r} is outside 0–252")


def _signed(value: int, size: int) -> int:
    bits = 8 * size
    return value - (1 << bits) if value >= 1 << (bits - 1) else value


@dataclass
class AxisConfig:
    """One axis of the gantry: which servo, how its ticks map to degrees, its limits and its motion.

    ``profile_velocity_rpm`` and ``profile_acceleration_rpm2`` are the servo shaft's, each at least one
    register unit (0.229 rpm, 214.577 rev/min²) and at most 32,767 units: a smaller value would be
    written as 0, which the servo takes as no limit (:func:`drivers.dxl_units.profile_units`);
    ``tolerance_deg`` and ``dwell_s`` (rig seconds) define "settled"; ``timeout_s`` bounds a move.
    """

    name: str
    servo_id: int
    zero_offset_deg: float = 0.0
    gear_ratio: float = 1.0
    direction: int = 1
    limits_deg: tuple[float, float] = (0.0, 180.0)
    mode: int = 3
    profile_velocity_rpm: float = 30.0
    profile_acceleration_rpm2: float = 10_000.0
    tolerance_deg: float = 0.2
    dwell_s: float = 0.05
    timeout_s: float = 15.0
    home_deg: float = 0.0

    def __post_init__(self) -> None:
        if self.direction not in (1, -1):
            raise ConfigError(f"{self.name}: direction must be 1 or -1")
        if not self.gear_ratio > 0:
            raise ConfigError(f"{self.name}: gear ratio must be positive")
        if self.mode not in (3, 4):
            raise ConfigError(f"{self.name}: operating mode must be 3 (position) or 4 (extended position)")
        lo, hi = self.limits_deg
        if not lo < hi:
            raise ConfigError(f"{self.name}: lower soft limit {lo} must be below the upper {hi}")
        _check_id(self.servo_id)
        try:
            velocity_units(self.profile_velocity_rpm)
            acceleration_units(self.profile_acceleration_rpm2)
        except ProfileError as exc:
            raise ConfigError(f"{self.name}: {exc}") from None
        for edge in (lo, hi):
            if not self.ticks_in_range(self.raw_ticks(edge)):
                raise ConfigError(f"{self.name}: soft limit {edge}° is beyond the servo's range in mode {self.mode}")

    @classmethod
    def from_section(cls, name: str, s) -> AxisConfig:
        """From a config section with the rig's axis keys (``id``, ``velocity_rpm``, … ; see rig.toml)."""
        return cls(
            name=name,
            servo_id=s.id,
            zero_offset_deg=s.zero_offset_deg,
            gear_ratio=s.gear_ratio,
            direction=s.direction,
            limits_deg=tuple(s.limits_deg),
            mode=s.mode,
            profile_velocity_rpm=s.velocity_rpm,
            profile_acceleration_rpm2=s.acceleration_rpm2,
            tolerance_deg=s.tolerance_deg,
            dwell_s=s.dwell_s,
            timeout_s=s.timeout_s,
            home_deg=s.home_deg,
        )

    def raw_ticks(self, deg: float) -> float:
        return angle_to_ticks(deg, self.zero_offset_deg, self.direction, self.gear_ratio)

    def to_ticks(self, deg: float) -> int:
        """Goal Position for an axis angle (deg)."""
        return int(round(self.raw_ticks(deg)))

    def to_deg(self, ticks: int) -> float:
        """Axis angle (deg) for a Present Position."""
        return ticks_to_angle(ticks, self.zero_offset_deg, self.direction, self.gear_ratio)

    def ticks_in_range(self, ticks: float) -> bool:
        lo, hi = tick_range(self.mode)
        return lo <= ticks <= hi

    def check(self, deg: float) -> int:
        """The Goal Position for ``deg``, or SoftLimitError; nothing is sent."""
        lo, hi = self.limits_deg
        if not math.isfinite(deg) or not lo <= deg <= hi:
            raise SoftLimitError(f"{self.name}: target {deg}° is outside the soft limits {lo}° to {hi}°")
        return self.to_ticks(deg)


class Axis:
    """One servo axis on a bus: configure, move and settle, read back, torque, stop, recover."""

    def __init__(self, bus: DynamixelBus, config: AxisConfig):
        self.bus = bus
        self.cfg = config

    def configure(self) -> None:
        """Set mode and servo-side position limits (EEPROM), profile (RAM), and turn torque on.

        The EEPROM items are written only if they differ, because that needs torque off, and an arm
        without torque may sag; on an already configured servo torque is never dropped.
        """
        c, sid = self.cfg, self.cfg.servo_id
        eeprom = [(OPERATING_MODE, 1, c.mode)]
        if c.mode == 3:
            lo, hi = sorted((c.to_ticks(c.limits_deg[0]), c.to_ticks(c.limits_deg[1])))
            eeprom += [(MIN_POSITION_LIMIT, 4, max(0, lo)), (MAX_POSITION_LIMIT, 4, min(4095, hi))]
        changes = [(a, n, v) for a, n, v in eeprom if self.bus.read(sid, a, n) != v]
        if changes:
            self.bus.write(sid, TORQUE_ENABLE, 1, 0)
            for a, n, v in changes:
                self.bus.write(sid, a, n, v)
        self.bus.write(sid, PROFILE_VELOCITY, 4, self._units(velocity_units, c.profile_velocity_rpm))
        self.bus.write(sid, PROFILE_ACCELERATION, 4, self._units(acceleration_units, c.profile_acceleration_rpm2))
        self.bus.write(sid, TORQUE_ENABLE, 1, 1)

    def _units(self, convert, value: float) -> int:
        """Register units of a profile value, or ConfigError naming the servo; nothing is sent."""
        try:
            return convert(value)
        except ProfileError as exc:
            raise ConfigError(f"{self.cfg.name} (servo {self.cfg.servo_id}): {exc}") from None

    @staticmethod
    def achievable_velocity(rpm: float) -> float:
        """The Profile Velocity (servo rpm) that :meth:`set_velocity` sets for ``rpm``: the nearest whole
        unit of 0.229 rpm; below one unit (or beyond the register) ConfigError."""
        try:
            return velocity_units(rpm) * RPM_PER_UNIT
        except ProfileError as exc:
            raise ConfigError(str(exc)) from None

    def set_velocity(self, rpm: float) -> float:
        """Profile Velocity (servo rpm), e.g. for a constant-speed sweep; returns the velocity set
        (:meth:`achievable_velocity`). A velocity the register cannot hold is refused before any byte."""
        units = self._units(velocity_units, rpm)
        self.bus.write(self.cfg.servo_id, PROFILE_VELOCITY, 4, units)
        return units * RPM_PER_UNIT

    def restore_velocity(self) -> None:
        """The configured Profile Velocity again."""
        self.set_velocity(self.cfg.profile_velocity_rpm)

    def position(self) -> float:
        """Read-back angle (deg)."""
        return self.cfg.to_deg(self.bus.read(self.cfg.servo_id, PRESENT_POSITION, 4, signed=True))

    def torque(self, on: bool) -> None:
        self.bus.write(self.cfg.servo_id, TORQUE_ENABLE, 1, 1 if on else 0)

    def stop(self) -> None:
        """Hold where it is now (Goal Position = Present Position)."""
        here = self.bus.read(self.cfg.servo_id, PRESENT_POSITION, 4, signed=True)
        self.bus.write(self.cfg.servo_id, GOAL_POSITION, 4, here)

    def recover(self) -> None:
        """Opt-in recovery after a hardware error: REBOOT, wait for it, check it is clear, reconfigure."""
        sid = self.cfg.servo_id
        self.bus.reboot(sid)
        t0 = self.bus.clock.now()
        while True:
            self.bus.clock.sleep(0.1)
            try:
                self.bus.ping(sid)
                break
            except DeviceTimeout:
                if self.bus.clock.now() - t0 > 5.0:
                    raise
        err = self.bus.hardware_error(sid)
        if err:
            raise HardwareFault(
                f"servo {sid}: hardware error persists after reboot: {', '.join(decode_hardware_error(err))}",
                device=f"servo {sid}",
                bits=decode_hardware_error(err),
            )
        self.configure()

    def move_to(self, deg: float) -> float:
        """Move and wait until settled; returns the read-back angle."""
        return Gantry(self.bus, [self]).move_axes({self.cfg.name: deg})[self.cfg.name]


class Gantry:
    """Axes on one bus moved with one SYNC WRITE and read with one SYNC READ.

    ``move_to(c, γ)`` for the usual two-axis rig (the axes named "azimuth" and "elevation").
    """

    def __init__(self, bus: DynamixelBus, axes: list[Axis], auto_recover: bool = False, max_resends: int = 3):
        self.bus = bus
        self.axes = {a.cfg.name: a for a in axes}
        self.auto_recover = auto_recover
        self.max_resends = max_resends
        self._last_ticks: dict[str, int] = {}
        self._pending: dict[str, tuple[int, float, int | None]] = {}  # axis: (goal, sent at, ticks then)

    @classmethod
    def two_axis(cls, bus: DynamixelBus, azimuth: AxisConfig, elevation: AxisConfig, **kw) -> Gantry:
        return cls(bus, [Axis(bus, azimuth), Axis(bus, elevation)], **kw)

    def configure(self) -> None:
        for a in self.axes.values():
            a.configure()

    def positions(self) -> tuple[float, float]:
        """(C, γ) read back with one SYNC READ."""
        p = self.read_positions()
        return p["azimuth"], p["elevation"]

    def read_positions(self) -> dict[str, float]:
        ids = [a.cfg.servo_id for a in self.axes.values()]
        raw = self.bus.sync_read(PRESENT_POSITION, 4, ids)
        ticks = {n: struct.unpack("<i", raw[a.cfg.servo_id])[0] for n, a in self.axes.items()}
        self._last_ticks.update(ticks)
        return {n: self.axes[n].cfg.to_deg(t) for n, t in ticks.items()}

    def move_to(self, c_deg: float, gamma_deg: float) -> tuple[float, float]:
        got = self.move_axes({"azimuth": c_deg, "elevation": gamma_deg})
        return got["azimuth"], got["elevation"]

    def start_move(self, targets: dict[str, float]) -> None:
        """Send the goals (checked against the soft limits first) in one SYNC WRITE and return at once:
        the non-blocking move of a sweep; follow it with :meth:`sample` and :meth:`moving`."""
        goals = {name: self.axes[name].cfg.check(deg) for name, deg in targets.items()}
        self.bus.sync_write(GOAL_POSITION, 4, {self.axes[n].cfg.servo_id: g for n, g in goals.items()})
        now = self.bus.clock.now()
        self._pending.update({n: (g, now, self._last_ticks.get(n)) for n, g in goals.items()})

    # a SweepingPositioner (drivers.base): the axis's velocity in deg/s, set as the servo's
    # Profile Velocity in whole register units (0.229 rpm at the shaft, through the gear)
    def velocity_range(self, axis: str) -> tuple[float, float]:
        """(one unit of Profile Velocity, the configured velocity) of ``axis``, in deg/s."""
        cfg = self.axes[axis].cfg
        return RPM_PER_UNIT * 6.0 / cfg.gear_ratio, cfg.profile_velocity_rpm * 6.0 / cfg.gear_ratio

    def achievable_velocity(self, axis: str, deg_s: float) -> float:
        """The velocity (deg/s) :meth:`set_velocity` sets for ``deg_s``: the nearest whole unit."""
        gear = self.axes[axis].cfg.gear_ratio
        return self.axes[axis].achievable_velocity(deg_s / 6.0 * gear) * 6.0 / gear

    def acceleration(self, axis: str) -> float:
        """The configured Profile Acceleration of ``axis`` (deg/s²)."""
        cfg = self.axes[axis].cfg
        return cfg.profile_acceleration_rpm2 / 3600.0 * 360.0 / cfg.gear_ratio

    def set_velocity(self, axis: str, deg_s: float) -> float:
        """Profile Velocity of ``axis`` for ``deg_s``; returns the velocity set (deg/s)."""
        gear = self.axes[axis].cfg.gear_ratio
        return self.axes[axis].set_velocity(deg_s / 6.0 * gear) * 6.0 / gear

    def restore_velocity(self, axis: str) -> None:
        self.axes[axis].restore_velocity()

    def sample(self) -> tuple[float, dict[str, float], bool]:
        """(rig time, {axis: angle}, any axis moving) from one SYNC READ of Goal…Present Position;
        the time is the middle of the exchange on the bus's clock."""
        by_id = {a.cfg.servo_id: n for n, a in self.axes.items()}
        t0 = self.bus.clock.now()
        raw = self.bus.sync_read(POLL_BLOCK[0], POLL_BLOCK[1], list(by_id))
        t = 0.5 * (t0 + self.bus.clock.now())
        angles, moving = {}, False
        for sid, data in raw.items():
            name = by_id[sid]
            pos = struct.unpack_from("<i", data, 16)[0]
            self._last_ticks[name] = pos
            angles[name] = self.axes[name].cfg.to_deg(pos)
            moving = moving or bool(data[6])
        return t, angles, moving

    def home(self) -> dict[str, float]:
        return self.move_axes({n: a.cfg.home_deg for n, a in self.axes.items()})

    def torque(self, on: bool) -> None:
        for a in self.axes.values():
            a.torque(on)

    def stop(self) -> None:
        """Stop every axis where it is, at once; also after an exchange was cut short by an interrupt."""
        if self.bus.port is not None:
            self.bus.port.is_using = False  # the SDK's in-flight flag of an exchange that never finished
        for a in self.axes.values():
            try:
                a.stop()
            except HardwareFault:
                pass  # a shut-down servo is already stopped

    def close(self) -> None:
        self.bus.close()

    def describe(self) -> dict:
        return {
            "driver": "dynamixel",
            "port": self.bus.port_name,
            "baud": self.bus.baud,
            "axes": {
                n: {"id": a.cfg.servo_id, "mode": a.cfg.mode, "limits_deg": list(a.cfg.limits_deg)}
                for n, a in self.axes.items()
            },
        }

    def move_axes(self, targets: dict[str, float]) -> dict[str, float]:
        """Check every target, send all goals in one SYNC WRITE, wait until all have settled."""
        goals = {name: self.axes[name].cfg.check(deg) for name, deg in targets.items()}
        try:
            return self._move(targets, goals)
        except HardwareFault:
            if not self.auto_recover:
                self._safe_stop()
                raise
            self._recover_all()
            return self._move(targets, goals)

    def _safe_stop(self) -> None:
        """After a fault: the faulted servo has cut its torque; hold every other axis where it is."""
        for a in self.axes.values():
            try:
                if not self.bus.hardware_error(a.cfg.servo_id):
                    a.stop()
            except Exception:  # noqa: BLE001 - best effort while already failing
                pass

    def _recover_all(self) -> None:
        for a in self.axes.values():
            if self.bus.hardware_error(a.cfg.servo_id):
                a.recover()

    def _move(self, targets: dict[str, float], goals: dict[str, int]) -> dict[str, float]:
        axes = {n: self.axes[n] for n in goals}
        by_id = {a.cfg.servo_id: n for n, a in axes.items()}
        self.bus.sync_write(GOAL_POSITION, 4, {a.cfg.servo_id: goals[n] for n, a in axes.items()})
        clock = self.bus.clock
        t0 = clock.now()
        timeout = max(a.cfg.timeout_s for a in axes.values())
        dwell = max(a.cfg.dwell_s for a in axes.values())
        # sleep through most of the profile instead of polling the bus during it (less what has run of a
        # move to the same goal started earlier with start_move)
        expected = max((self._expected_s(a, goals[n], t0) for n, a in axes.items()), default=0.0)
        self._pending.clear()
        clock.sleep(0.9 * expected)
        resends = 0
        settled_since: float | None = None
        while True:
            raw = self.bus.sync_read(POLL_BLOCK[0], POLL_BLOCK[1], list(by_id))
            state = {}
            lost = {}
            for sid, data in raw.items():
                goal, moving, pos = struct.unpack_from("<i", data, 0)[0], data[6], struct.unpack_from("<i", data, 16)[0]
                name = by_id[sid]
                if goal != goals[name]:
                    lost[sid] = goals[name]
                state[name] = (moving, axes[name].cfg.to_deg(pos))
                self._last_ticks[name] = pos
            if lost:
                if resends >= self.max_resends:
                    raise ProtocolError(f"servo(s) {sorted(lost)}: Goal Position not taken after {resends} resends")
                resends += 1
                self.bus.retry_count += 1
                if self.bus.on_retry:
                    self.bus.on_retry(f"servo(s) {sorted(lost)}: Goal Position lost; resending")
                self.bus.sync_write(GOAL_POSITION, 4, lost)
                continue
            ok = all(m == 0 and abs(p - targets[n]) <= axes[n].cfg.tolerance_deg for n, (m, p) in state.items())
            now = clock.now()
            if ok and settled_since is not None and now - settled_since >= dwell:
                return {n: p for n, (_, p) in state.items()}
            if ok and settled_since is None:
                settled_since = now
                clock.sleep(dwell)  # then one more read confirms it is still there
                continue
            if not ok:
                settled_since = None
            if now - t0 > timeout:
                worst = max(state, key=lambda n: abs(state[n][1] - targets[n]))
                raise SettleTimeout(
                    f"{worst} (servo {axes[worst].cfg.servo_id}): not settled within {timeout:g} s: "
                    f"at {state[worst][1]:.2f}°, target {targets[worst]:.2f}°"
                )
            clock.sleep(0.005)

    def _expected_s(self, axis: Axis, goal: int, now: float) -> float:
        """Duration (rig s) of the trapezoidal profile from the last known position to ``goal``, 0 if unknown;
        for a goal already sent by :meth:`start_move`, what is left at ``now`` of the profile from where
        the axis was then."""
        name = axis.cfg.name
        last, since = self._last_ticks.get(name), 0.0
        pending = self._pending.get(name)
        if pending is not None and pending[0] == goal and pending[2] is not None:
            last, since = pending[2], now - pending[1]
        if last is None:
            return 0.0
        full = profile_time(abs(goal - last), axis.cfg.profile_velocity_rpm, axis.cfg.profile_acceleration_rpm2)
        return max(0.0, full - since)


def default_azimuth() -> AxisConfig:
    """The default rig's azimuth axis (C): servo ID 1, extended position mode, C = 0° at tick 2048."""
    return AxisConfig(name="azimuth", servo_id=1, mode=4, limits_deg=(0.0, 360.0))


def default_elevation() -> AxisConfig:
    """The default rig's elevation axis (γ): servo ID 2, position mode, γ = 90° at tick 2048 (nadir at 1024)."""
    return AxisConfig(name="elevation", servo_id=2, mode=3, zero_offset_deg=90.0, limits_deg=(0.0, 180.0))


def open_from_config(axes, ctx) -> Gantry:
    """The two-axis gantry of a rig's ``[axes]`` section (``azimuth`` and ``elevation`` on one bus):
    opened, every servo pinged and configured. ``ctx``: a :class:`drivers.base.OpenContext`."""
    az, el = axes.azimuth, axes.elevation
    bus = DynamixelBus(
        ctx.port or az.port,
        baud=az.baud,
        retries=az.retries,
        clock=ctx.clock,
        on_retry=ctx.on_retry,
        port_handler=ctx.transport,
    )
    return open_gantry(bus, AxisConfig.from_section("azimuth", az), AxisConfig.from_section("elevation", el))


def open_gantry(bus: DynamixelBus, azimuth: AxisConfig, elevation: AxisConfig) -> Gantry:
    """Open the bus, ping and configure both servos; the bus is closed again if any of it fails."""
    bus.open()
    try:
        g = Gantry.two_axis(bus, azimuth, elevation)
        for axis in g.axes.values():
            bus.ping(axis.cfg.servo_id)
        g.configure()
    except BaseException:
        bus.close()
        raise
    return g
