"""A Dynamixel Protocol 2.0 bus emulator on a pseudo-terminal, backed by ``sim.world``.

It serves several X-series servos (XM430-W350, model 1020, by default), each with the control table
of the ROBOTIS e-Manual, and answers the instructions PING, READ, WRITE, REG WRITE, ACTION, FACTORY
RESET, REBOOT, SYNC READ/WRITE and BULK READ/WRITE byte for byte, with CRC checks and byte stuffing
both ways. Behaviour modelled:

- status error numbers: Instruction Error for unknown instructions, CRC Error for damaged packets,
  Data Length Error for a write that covers part of an item, Data Limit Error for a goal outside the
  position limits (mode 3) or ±1,048,575 (mode 4), Access Error for read-only or undefined
  addresses and for EEPROM writes (address < 64) while torque is on;
- the Alert bit (0x80) in every status while Hardware Error Status (70) is non-zero; a hardware
  error whose bit is enabled in Shutdown (63) turns torque off, stops the shaft, and refuses torque
  until REBOOT;
- Status Return Level (68) 0/1/2, Return Delay Time (9), Homing Offset (20);
- operating modes 3 (position) and 4 (extended position): Goal Position starts a trapezoidal
  profile in the world; Present Position, Present Velocity, Moving and Moving Status follow it;
- the baud rate: a servo ignores bytes sent at a line speed other than its own (the pty carries the
  driver's termios speed even though it does not time the bytes);
- a strict receiver: an instruction whose body holds an unstuffed FF FF FD is taken as a broken
  packet and ignored, as the protocol requires stuffing (the SDK 4.1.0 forgets it: its txPacket
  never calls addStuffing).

Not modelled: Fast Sync/Bulk Read (0x8A/0x9A, wire format unverified), velocity/current/PWM control
modes (accepted and stored, no motion), Drive Mode reverse, indirect addresses, Clear (0x10).
"""

from __future__ import annotations

import struct
import threading
from dataclasses import dataclass

from goniorig.drivers.dxl_codec import BROADCAST_ID, crc16, status, take_packet
from goniorig.drivers.dxl_units import CENTRE_TICK, EXTENDED_LIMIT, RPM_PER_UNIT, TICKS_PER_REV
from goniorig.sim.faults import BusFaults
from goniorig.sim.pty import Service
from goniorig.sim.virtual import DEFAULT_LATENCY_S, VirtualPortHandler, VirtualServer, make_server
from goniorig.sim.world import ServoMotion, World

BAUD_CODES = {0: 9600, 1: 57600, 2: 115200, 3: 1_000_000, 4: 2_000_000, 5: 3_000_000, 6: 4_000_000, 7: 4_500_000}

# instruction codes
PING, READ, WRITE, REG_WRITE, ACTION, FACTORY_RESET, REBOOT, CLEAR = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x08, 0x10
SYNC_READ, SYNC_WRITE, BULK_READ, BULK_WRITE = 0x82, 0x83, 0x92, 0x93
# error numbers
RESULT_FAIL, INSTRUCTION_ERROR, CRC_ERROR, DATA_RANGE, DATA_LENGTH, DATA_LIMIT, ACCESS = 1, 2, 3, 4, 5, 6, 7
ALERT = 0x80


@dataclass(frozen=True)
class Item:
    addr: int
    size: int
    name: str
    writable: bool
    default: int = 0
    signed: bool = False


ITEMS = [
    Item(0, 2, "Model Number", False, 1020),
    Item(2, 4, "Model Information", False, 0),
    Item(6, 1, "Firmware Version", False, 48),
    Item(7, 1, "ID", True, 1),
    Item(8, 1, "Baud Rate", True, 1),
    Item(9, 1, "Return Delay Time", True, 250),
    Item(10, 1, "Drive Mode", True, 0),
    Item(11, 1, "Operating Mode", True, 3),
    Item(12, 1, "Secondary ID", True, 255),
    Item(13, 1, "Protocol Type", True, 2),
    Item(20, 4, "Homing Offset", True, 0, True),
    Item(24, 4, "Moving Threshold", True, 10),
    Item(31, 1, "Temperature Limit", True, 80),
    Item(32, 2, "Max Voltage Limit", True, 160),
    Item(34, 2, "Min Voltage Limit", True, 95),
    Item(36, 2, "PWM Limit", True, 885),
    Item(38, 2, "Current Limit", True, 1193),
    Item(44, 4, "Velocity Limit", True, 200),
    Item(48, 4, "Max Position Limit", True, 4095),
    Item(52, 4, "Min Position Limit", True, 0),
    Item(63, 1, "Shutdown", True, 0x34),
    Item(64, 1, "Torque Enable", True, 0),
    Item(65, 1, "LED", True, 0),
    Item(68, 1, "Status Return Level", True, 2),
    Item(69, 1, "Registered Instruction", False, 0),
    Item(70, 1, "Hardware Error Status", False, 0),
    Item(76, 2, "Velocity I Gain", True, 1920),
    Item(78, 2, "Velocity P Gain", True, 100),
    Item(80, 2, "Position D Gain", True, 0),
    Item(82, 2, "Position I Gain", True, 0),
    Item(84, 2, "Position P Gain", True, 800),
    Item(88, 2, "Feedforward 2nd Gain", True, 0),
    Item(90, 2, "Feedforward 1st Gain", True, 0),
    Item(98, 1, "Bus Watchdog", True, 0),
    Item(100, 2, "Goal PWM", True, 885, True),
    Item(102, 2, "Goal Current", True, 1193, True),
    Item(104, 4, "Goal Velocity", True, 0, True),
    Item(108, 4, "Profile Acceleration", True, 0),
    Item(112, 4, "Profile Velocity", True, 0),
    Item(116, 4, "Goal Position", True, CENTRE_TICK, True),
    Item(120, 2, "Realtime Tick", False, 0),
    Item(122, 1, "Moving", False, 0),
    Item(123, 1, "Moving Status", False, 0),
    Item(124, 2, "Present PWM", False, 0, True),
    Item(126, 2, "Present Current", False, 0, True),
    Item(128, 4, "Present Velocity", False, 0, True),
    Item(132, 4, "Present Position", False, 0, True),
    Item(136, 4, "Velocity Trajectory", False, 0, True),
    Item(140, 4, "Position Trajectory", False, 0, True),
    Item(144, 2, "Present Input Voltage", False, 120),
    Item(146, 1, "Present Temperature", False, 30),
]
ITEM_AT = {it.addr: it for it in ITEMS}
TABLE_SIZE = 1024
_FMT = {(1, False): "<B", (2, False): "<H", (4, False): "<I", (1, True): "<b", (2, True): "<h", (4, True): "<i"}


class EmulatedServo:
    """One X-series servo: its control table and its behaviour on the bus."""

    def __init__(self, servo_id: int, world: World, model: int = 1020, baud_code: int = 3, reboot_s: float = 0.05):
        self.world = world
        self.model = model
        self.reboot_s = reboot_s
        self.table = bytearray(TABLE_SIZE)
        self._defaults(servo_id, baud_code)
        self.registered: tuple[int, bytes] | None = None
        self.moves: list[float] = []  # rig times of Goal Position writes
        self.profile_writes: list[tuple[int, int]] = []  # (address, value) of every accepted write to 108/112
        self.silent_until = -1.0
        if servo_id not in world.motion:
            world.motion[servo_id] = ServoMotion(CENTRE_TICK, world.config.servo)
        self.motion_id = servo_id

    def _defaults(self, servo_id: int, baud_code: int, keep: tuple[int, ...] = ()) -> None:
        saved = {a: self.table[a] for a in keep}
        for it in ITEMS:
            if it.addr >= 64 or not keep or it.addr not in keep:
                self.put(it.addr, it.default)
        self.put(0, self.model)
        self.put(7, servo_id)
        self.put(8, baud_code)
        for a, v in saved.items():
            self.table[a] = v

    # -------------------------------------------------------------- table access
    def get(self, addr: int) -> int:
        it = ITEM_AT[addr]
        return struct.unpack_from(_FMT[(it.size, it.signed)], self.table, addr)[0]

    def put(self, addr: int, value: int) -> None:
        it = ITEM_AT[addr]
        struct.pack_into(_FMT[(it.size, it.signed)], self.table, addr, int(value))

    @property
    def id(self) -> int:
        return self.table[7]

    @property
    def baud(self) -> int:
        return BAUD_CODES.get(self.table[8], 57600)

    @property
    def alert(self) -> bool:
        return self.table[70] != 0

    def error_byte(self, number: int = 0) -> int:
        return number | (ALERT if self.alert else 0)

    # -------------------------------------------------------------- physics
    def check_faults(self, faults: BusFaults | None, now: float) -> None:
        if faults is None:
            return
        bits, when = faults.hardware_due(self.id, now, self.moves)
        if bits:
            self.table[70] |= bits
            if bits & self.table[63]:
                self.put(64, 0)
                with self.world.lock:
                    self.world.motion[self.motion_id].freeze(when)

    def refresh(self, now: float) -> None:
        """Write the live registers (position, velocity, moving, tick …) from the world."""
        motion = self.world.motion[self.motion_id]
        with self.world.lock:
            pos, vel, ongoing = motion.state(now)
            enc = self.world.encoder_ticks(self.motion_id)
        offset = self.get(20)
        unit = RPM_PER_UNIT / 60.0 * TICKS_PER_REV
        threshold = self.get(24) * unit
        moving = ongoing or abs(vel) > threshold
        self.put(120, int(now * 1000) % 32768)
        self.put(122, 1 if moving else 0)
        goal_shaft = self.get(116) - offset
        in_pos = abs(pos - goal_shaft) <= 2.0 and not ongoing
        self.put(123, (0x01 if in_pos else 0) | (0x02 if ongoing else 0) | motion.profile_type)
        self.put(128, int(round(vel / unit)))
        self.put(132, enc + offset)
        self.put(136, int(round(vel / unit)))
        self.put(140, int(round(pos)) + offset)
        self.put(126, int(5 + abs(vel) / 200.0) if self.get(64) else 0)
        self.put(124, int(50 + abs(vel) / 20.0) if self.get(64) else 0)
        self.put(146, 82 if self.table[70] & 0x04 else 30)
        self.put(144, 90 if self.table[70] & 0x01 else 120)

    # -------------------------------------------------------------- instructions
    def read(self, addr: int, n: int, now: float) -> tuple[int, bytes]:
        if n < 1 or addr + n > TABLE_SIZE:
            return self.error_byte(DATA_LENGTH if n < 1 else ACCESS), b""
        self.refresh(now)
        return self.error_byte(), bytes(self.table[addr : addr + n])

    def write(self, addr: int, data: bytes, now: float) -> int:
        """Apply a write; returns the status error byte (0 = accepted)."""
        err = self._validate(addr, data)
        if err:
            return self.error_byte(err)
        pos = addr
        while pos < addr + len(data):
            it = ITEM_AT[pos]
            raw = data[pos - addr : pos - addr + it.size]
            value = struct.unpack(_FMT[(it.size, it.signed)], raw)[0]
            err = self._apply(it, value, now)
            if err:
                return self.error_byte(err)
            pos += it.size
        return self.error_byte()

    def _validate(self, addr: int, data: bytes) -> int:
        end = addr + len(data)
        pos = addr
        while pos < end:
            it = ITEM_AT.get(pos)
            if it is None:
                return ACCESS
            if not it.writable:
                return ACCESS
            if pos + it.size > end:
                return DATA_LENGTH
            if it.addr < 64 and self.get(64):
                return ACCESS  # EEPROM area is locked while torque is on
            pos += it.size
        return 0

    def _apply(self, it: Item, value: int, now: float) -> int:  # noqa: C901 (the X-series control table's write rules, one per item, as the e-Manual lists them)
        a = it.addr
        if a == 7 and not 0 <= value <= 252:
            return DATA_RANGE
        if a == 8 and value not in BAUD_CODES:
            return DATA_RANGE
        if a == 11 and value not in (0, 1, 3, 4, 5, 16):
            return DATA_RANGE
        if a == 68 and value not in (0, 1, 2):
            return DATA_RANGE
        if a == 64:
            if value and self.alert:
                return RESULT_FAIL  # only REBOOT clears a shutdown
            if not value:
                with self.world.lock:
                    self.world.motion[self.motion_id].freeze(now)
            self.put(64, 1 if value else 0)
            return 0
        if a == 116:
            mode = self.get(11)
            if mode == 3 and not self.get(52) <= value <= self.get(48):
                return DATA_LIMIT
            if mode == 4 and abs(value) > EXTENDED_LIMIT:
                return DATA_LIMIT
            self.put(116, value)
            if self.get(64) and mode in (3, 4):
                self.moves.append(now)
                with self.world.lock:
                    self.world.motion[self.motion_id].start(value - self.get(20), now, self.get(112), self.get(108))
            return 0
        if a in (108, 112):
            self.profile_writes.append((a, value))
        self.put(a, value)
        return 0

    def reboot(self, now: float) -> None:
        """Clear errors and RAM, torque off, and stay silent for ``reboot_s`` of rig time."""
        with self.world.lock:
            self.world.motion[self.motion_id].freeze(now)
        eeprom = bytes(self.table[:64])
        self._defaults(self.id, self.table[8])
        self.table[:64] = eeprom
        self.registered = None
        self.silent_until = now + self.reboot_s

    def factory_reset(self, option: int) -> None:
        keep = {0x01: (7,), 0x02: (7, 8)}.get(option, ())
        self._defaults(1 if 7 not in keep else self.id, 1 if 8 not in keep else self.table[8], keep)


class DynamixelBusEmulator(Service):
    """Several emulated servos on one pty; start() it, give ``port`` to the driver, stop() it.

    Use as a context manager so its thread and descriptors are always closed.
    """

    def __init__(
        self,
        world: World,
        ids=(1, 2),
        faults: BusFaults | None = None,
        baud: int = 1_000_000,
        model: int = 1020,
        strict_stuffing: bool = True,
        check_baud: bool = True,
        transport: str = "pty",
    ):
        """``transport``: "pty" (a pseudo-terminal served by a thread) or "virtual" (in-process, on the
        world's :class:`sim.virtual.VirtualClock`; the driver takes :meth:`port_handler`)."""
        code = {v: k for k, v in BAUD_CODES.items()}.get(baud)
        if code is None:
            raise ValueError(f"baud {baud} is not an X-series rate")
        self.world = world
        self.faults = faults
        self.strict_stuffing = strict_stuffing
        self.check_baud = check_baud
        self.servos = [EmulatedServo(i, world, model=model, baud_code=code) for i in ids]
        self.received: list[bytes] = []  # raw instruction packets, for transcript tests
        self.sent: list[bytes] = []  # raw status packets as sent (before any injected fault)
        self.log_packets = False
        self._buf = bytearray()
        self._lock = threading.Lock()
        self._server = make_server(self._on_bytes, world.clock, "dynamixel-emulator", transport)

    @property
    def port(self) -> str:
        return self._server.path

    def port_handler(self, baud: int = 1_000_000, latency_s: float = DEFAULT_LATENCY_S) -> VirtualPortHandler:
        """The SDK PortHandler of a virtual transport's line (``transport="virtual"`` only)."""
        return VirtualPortHandler(self._server.connect(baud, latency_s))

    def servo(self, servo_id: int) -> EmulatedServo:
        return next(s for s in self.servos if s.id == servo_id)

    def start(self) -> DynamixelBusEmulator:
        self._server.start()
        return self

    def stop(self) -> None:
        self._server.stop()

    # -------------------------------------------------------------- wire
    def _on_bytes(self, data: bytes) -> None:
        with self._lock:
            self._buf += data
            while (pkt := take_packet(self._buf)) is not None:
                if self.log_packets:
                    self.received.append(pkt.raw)
                self._handle(pkt)

    def _listening(self, now: float) -> list[EmulatedServo]:
        speed = self._server.line_speed() if self.check_baud else None
        return [s for s in self.servos if now >= s.silent_until and (speed is None or speed == s.baud)]

    def _send(self, servo: EmulatedServo, error: int, params: bytes, scheduled: str | None) -> None:
        action = self.faults.reply_action(scheduled) if self.faults else "ok"
        if action == "drop":
            return
        delay = servo.table[9] * 2e-6  # Return Delay Time (rig s)
        pkt = bytearray(status(servo.id, error, params))
        if self.log_packets:
            self.sent.append(bytes(pkt))
        if action == "corrupt":
            pkt[-1] ^= 0x5A
        if action == "late":  # late_by_s is wall seconds past the SDK's window: rig seconds on ptys
            late = self.faults.config.late_by_s
            delay += late if isinstance(self._server, VirtualServer) else late * self.world.clock.speedup
        self._server.send(bytes(pkt), delay)

    def _handle(self, pkt) -> None:
        now = self.world.clock.now()
        scheduled = self.faults.next_exchange() if self.faults else None
        servos = self._listening(now)
        for s in servos:
            s.check_faults(self.faults, now)
        damaged = not pkt.crc_ok or (self.faults is not None and self.faults.request_corrupted(scheduled))
        if damaged or (self.strict_stuffing and not pkt.stuffing_ok):
            if damaged and pkt.dxl_id != BROADCAST_ID:
                for s in servos:
                    if s.id == pkt.dxl_id and s.table[68] == 2:
                        self._send(s, s.error_byte(CRC_ERROR), b"", None)
            return
        inst, p, target = pkt.inst, pkt.params, pkt.dxl_id
        if inst in (SYNC_READ, SYNC_WRITE, BULK_READ, BULK_WRITE):
            if target == BROADCAST_ID:
                self._group(inst, p, servos, now, scheduled)
            return
        addressed = [s for s in servos if target in (s.id, BROADCAST_ID)]
        for s in sorted(addressed, key=lambda x: x.id):
            self._single(s, inst, p, now, target == BROADCAST_ID, scheduled)
            scheduled = None

    def _single(self, s: EmulatedServo, inst: int, p: bytes, now: float, broadcast: bool, scheduled) -> None:  # noqa: C901 (Protocol 2.0's single-servo instructions, one branch each, in the e-Manual's order)
        srl = s.table[68]

        def reply(err: int, data: bytes = b"", is_read: bool = False) -> None:
            if inst == PING or (not broadcast and (srl == 2 or (srl == 1 and is_read))):
                self._send(s, err, data, scheduled)

        if inst == PING:
            reply(s.error_byte(), struct.pack("<HB", s.get(0), s.get(6)))
        elif inst == READ:
            if len(p) != 4:
                reply(s.error_byte(DATA_LENGTH), is_read=True)
                return
            addr, n = struct.unpack("<HH", p)
            err, data = s.read(addr, n, now)
            reply(err, data, is_read=True)
        elif inst == WRITE:
            if len(p) < 3:
                reply(s.error_byte(DATA_LENGTH))
                return
            addr = p[0] | p[1] << 8
            old_id, old_baud = s.id, s.table[8]
            err = s.write(addr, p[2:], now)
            if addr <= 8 < addr + len(p) - 2 or addr <= 7 < addr + len(p) - 2:
                # the reply goes out under the old ID and baud; the new ones apply after it
                new_id, new_baud = s.table[7], s.table[8]
                s.table[7], s.table[8] = old_id, old_baud
                reply(err)
                s.table[7], s.table[8] = new_id, new_baud
            else:
                reply(err)
        elif inst == REG_WRITE:
            if len(p) < 3:
                reply(s.error_byte(DATA_LENGTH))
                return
            addr = p[0] | p[1] << 8
            err = s._validate(addr, p[2:])
            if not err:
                s.registered = (addr, bytes(p[2:]))
                s.table[69] = 1
            reply(s.error_byte(err))
        elif inst == ACTION:
            if s.registered is None:
                reply(s.error_byte(INSTRUCTION_ERROR))
                return
            addr, data = s.registered
            s.registered = None
            s.table[69] = 0
            reply(s.write(addr, data, now))
        elif inst == REBOOT:
            reply(s.error_byte())
            s.reboot(now)
        elif inst == FACTORY_RESET:
            if broadcast and p[:1] == b"\xff":
                return
            reply(s.error_byte())
            s.factory_reset(p[0] if p else 0xFF)
        else:
            reply(s.error_byte(INSTRUCTION_ERROR))

    def _group(self, inst: int, p: bytes, servos: list[EmulatedServo], now: float, scheduled) -> None:  # noqa: C901 (Protocol 2.0's sync and bulk instructions, one branch each, in the e-Manual's order)
        by_id = {s.id: s for s in servos}
        if inst == SYNC_READ and len(p) >= 5:
            addr, n = struct.unpack("<HH", p[:4])
            for dxl_id in p[4:]:
                s = by_id.get(dxl_id)
                if s is not None and s.table[68] >= 1:
                    err, data = s.read(addr, n, now)
                    self._send(s, err, data, scheduled)
                    scheduled = None
        elif inst == SYNC_WRITE and len(p) >= 5:
            addr, n = struct.unpack("<HH", p[:4])
            body = p[4:]
            for k in range(0, len(body) - n, n + 1):
                s = by_id.get(body[k])
                if s is not None:
                    s.write(addr, body[k + 1 : k + 1 + n], now)
        elif inst == BULK_READ:
            for k in range(0, len(p) - 4, 5):
                dxl_id, addr, n = p[k], p[k + 1] | p[k + 2] << 8, p[k + 3] | p[k + 4] << 8
                s = by_id.get(dxl_id)
                if s is not None and s.table[68] >= 1:
                    err, data = s.read(addr, n, now)
                    self._send(s, err, data, scheduled)
                    scheduled = None
        elif inst == BULK_WRITE:
            k = 0
            while k + 5 <= len(p):
                dxl_id, addr, n = p[k], p[k + 1] | p[k + 2] << 8, p[k + 3] | p[k + 4] << 8
                s = by_id.get(dxl_id)
                if s is not None:
                    s.write(addr, p[k + 5 : k + 5 + n], now)
                k += 5 + n


__all__ = ["DynamixelBusEmulator", "EmulatedServo", "ITEMS", "BAUD_CODES", "crc16"]
