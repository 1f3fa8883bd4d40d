"""Modbus devices of the simulated rig, served by pymodbus's own server (pymodbus 3.16; the
devices' register maps from their datasheets).

- a lux transmitter (register map from ``drivers.modbus_lux``; S-Light-01 by default) whose lux
  follows the world's meter, i.e. the arm's position and the luminaire;
- an Eastron SDM120 whose power follows the luminaire's warm-up (``sim.world.Electrical``);
- a relay board on its own bus whose first channel (coil 0, closed = on) switches the world's
  luminaire (dark readings with ``[relay]``).

Transports: Modbus RTU on pseudo-terminals (a null-modem pair per bus: pymodbus's serial server on
one end, the driver on the other), and Modbus TCP bound to 127.0.0.1 only (unit 1 the lux
transmitter, unit 2 the SDM120). On the virtual transport (``transport="virtual"``, :mod:`sim.virtual`)
each RTU bus is a :class:`VirtualRTUBus` instead: pymodbus's own RTU framer, request PDUs and data
model answer each request in the driver's thread on the rig's clock, with no server, thread, pty
or socket (and no TCP endpoint). Absent unit IDs stay silent, as on a real RS-485 bus (pymodbus
answers exception 4 unless its SimCore is made strict, gotcha 5.6-3). With ``wire_time=True`` an
RTU reply waits for the request's and reply's bytes on the line (10 bits a character) plus the
3.5-character silent interval, scaled by the clock's speed-up.

Faults (seeded, per request): an exception reply, a dropped reply, garbage bytes before a reply
(RTU), over range (the lux status bit, and full scale), and a device that disappears between two
rig times and comes back.
"""

from __future__ import annotations

import asyncio
import math
import threading
from dataclasses import dataclass, field

import numpy as np
from pymodbus.constants import ExcCodes
from pymodbus.exceptions import ModbusIOException, NoSuchIdException
from pymodbus.framer import FramerRTU, FramerType
from pymodbus.pdu import DecodePDU, ExceptionResponse
from pymodbus.server import ModbusSerialServer, ModbusTcpServer
from pymodbus.simulator import DataType, SimData, SimDevice
from pymodbus.simulator.simcore import SimCore

from goniorig.drivers.modbus_link import silent_interval_s
from goniorig.drivers.modbus_lux import PRESETS, LuxRegisterMap
from goniorig.drivers.sdm import float_to_registers
from goniorig.sim.pty import PtyServer, Service
from goniorig.sim.virtual import VirtualServer
from goniorig.sim.world import World

#: the relay board's line: 9600 baud 8N1, unit 1 (the Waveshare Modbus RTU Relay's defaults)
RELAY_BAUD = 9600


@dataclass
class ModbusFaults:
    exception: float = 0.0
    drop: float = 0.0
    garbage: float = 0.0
    over_range: bool = False
    absent_from_s: float | None = None
    absent_until_s: float | None = None
    seed: int = 0
    injected: dict[str, int] = field(default_factory=lambda: {"exception": 0, "drop": 0, "garbage": 0})

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.seed)

    def absent(self, now: float) -> bool:
        a, b = self.absent_from_s, self.absent_until_s
        return a is not None and a <= now < (b if b is not None else math.inf)


class StrictSimCore(SimCore):
    """A SimCore that reports unknown unit IDs as missing, so the server stays silent for them."""

    async def async_getValues(self, device_id, func_code, address, count=1):  # noqa: N802 (pymodbus name)
        if device_id not in self.devices:
            raise NoSuchIdException(f"unit {device_id}")
        return await super().async_getValues(device_id, func_code, address, count)

    async def async_setValues(self, device_id, func_code, address, values):  # noqa: N802 (pymodbus name)
        if device_id not in self.devices:
            raise NoSuchIdException(f"unit {device_id}")
        return await super().async_setValues(device_id, func_code, address, values)


class NullModem(Service):
    """Two ptys joined like a null-modem cable; bytes at a baud other than the bus's are lost."""

    def __init__(self, baud: int, faults: ModbusFaults | None = None):
        self.baud = baud
        self.faults = faults
        self.log: list[tuple[str, bytes]] | None = None  # set to [] to record ("request"/"reply", bytes)
        self.server_side = PtyServer(self._from_server, name="modbus-null-modem-a")
        self.client_side = PtyServer(self._from_client, name="modbus-null-modem-b")

    @property
    def server_path(self) -> str:
        return self.server_side.path

    @property
    def client_path(self) -> str:
        return self.client_side.path

    def _from_client(self, data: bytes) -> None:
        speed = self.client_side.line_speed()
        if speed is not None and speed != self.baud:
            return
        if self.log is not None:
            self.log.append(("request", data))
        self.server_side.write(data)

    def _from_server(self, data: bytes) -> None:
        data = _add_garbage(self.faults, data)
        if self.log is not None:
            self.log.append(("reply", data))
        self.client_side.write(data)

    def start(self) -> NullModem:
        self.server_side.start()
        self.client_side.start()
        return self

    def stop(self) -> None:
        self.server_side.stop()
        self.client_side.stop()


def _add_garbage(faults: ModbusFaults | None, data: bytes) -> bytes:
    """The reply with 1–5 random bytes before it, at the faults' ``garbage`` probability (RTU)."""
    f = faults
    if f is not None and f.garbage and f.rng.random() < f.garbage:
        f.injected["garbage"] += 1
        data = bytes(f.rng.integers(0, 256, size=int(f.rng.integers(1, 6))).tolist()) + data
    return data


def _run_now(coro):
    """The result of a coroutine that never suspends (pymodbus's data model over a device action
    with no wire delay), run to its end without an event loop."""
    try:
        coro.send(None)
    except StopIteration as done:
        return done.value
    coro.close()
    raise RuntimeError("a virtual Modbus device waited on an event loop")


class VirtualRTUBus:
    """One RTU bus of emulated devices on the virtual transport: each request frame the driver writes
    is answered at once, in its thread, as pymodbus's serial server answers it (the request handler's
    steps, :class:`pymodbus.server.requesthandler.ServerRequestHandler`): the RTU framer decodes it,
    the request PDU reads pymodbus's data model (a :class:`StrictSimCore` over the devices'
    SimDevices, the faults in their actions), a unit not on the bus (or a dropped reply) stays
    silent, and the reply frame is sent after the t3.5 silent interval that ends the request.

    Bytes at a baud other than the bus's are lost, as on the null modem. ``log``: set to [] to record
    ("request"/"reply", bytes).
    """

    def __init__(self, devices: list, baud: int, clock, faults: ModbusFaults | None, name: str):
        self.baud = baud
        self.faults = faults
        self.log: list[tuple[str, bytes]] | None = None
        self.core = StrictSimCore([d.sim_device() for d in devices])
        self.framer = FramerRTU(DecodePDU(is_server=True))
        self.server = VirtualServer(self._on_request, clock, name=name)

    @property
    def client_path(self) -> str:
        return self.server.path

    def line(self, latency_s: float):
        """The driver's end of the bus (closed; the driver's link opens it)."""
        return self.server.connect(self.baud, latency_s)

    def answer(self, request: bytes) -> bytes | None:
        """The reply frame to one request frame, or None where the bus stays silent."""
        try:
            used, pdu = self.framer.handleFrame(request, 0, 0)
        except ModbusIOException as exc:
            fc = 0 if exc.fcode is None else exc.fcode
            reply = ExceptionResponse(fc, ExcCodes.ILLEGAL_FUNCTION, exc.dev_id, exc.transaction_id)
            return self.framer.buildFrame(reply)
        if not pdu or not pdu.dev_id:  # none (a damaged frame), a falsy one (as the server skips it), a broadcast
            return None
        try:
            response = _run_now(pdu.datastore_update(self.core, pdu.dev_id))
        except NoSuchIdException:
            return None
        except Exception:  # noqa: BLE001 - as the server: the datastore failed
            response = ExceptionResponse(pdu.function_code, ExcCodes.DEVICE_FAILURE)
        response.transaction_id = pdu.transaction_id
        response.dev_id = pdu.dev_id
        return self.framer.buildFrame(response)

    def _on_request(self, data: bytes) -> None:
        speed = self.server.line_speed()
        if speed is not None and speed != self.baud:
            return
        if self.log is not None:
            self.log.append(("request", data))
        reply = self.answer(data)
        if reply is None:
            return
        reply = _add_garbage(self.faults, reply)
        if self.log is not None:
            self.log.append(("reply", reply))
        self.server.send(reply, delay=silent_interval_s(self.baud))

    def start(self) -> VirtualRTUBus:
        return self

    def stop(self) -> None:
        self.server.stop()


def _wire_delay(baud: int | None, request_bytes: int, reply_bytes: int, speedup: float) -> float:
    if baud is None:
        return 0.0
    return (request_bytes + reply_bytes + 3.5) * 10.0 / baud / speedup


class _Device:
    """Shared fault handling and timing for an emulated Modbus device."""

    def __init__(self, world: World, faults: ModbusFaults | None, rtu_baud: int | None):
        self.world = world
        self.faults = faults or ModbusFaults()
        self.rtu_baud = rtu_baud

    async def action(self, function_code, start_address, address, count, registers, values):
        """pymodbus's SimDevice action: faults and line timing, then fresh values from the world."""
        if values:
            return None  # writes (configuration registers) are accepted as they are
        gate = await self._gate(count)
        if gate is None:
            self.fill(function_code, start_address, registers)
        return gate

    def fill(self, function_code: int, start_address: int, registers: list[int]) -> None:
        raise NotImplementedError

    async def _gate(self, count: int) -> ExcCodes | None:
        f = self.faults
        if f.absent(self.world.clock.now()):
            raise NoSuchIdException("absent")
        r = f.rng.random()
        if r < f.drop:
            f.injected["drop"] += 1
            raise NoSuchIdException("dropped")
        if r < f.drop + f.exception:
            f.injected["exception"] += 1
            return ExcCodes.DEVICE_FAILURE
        delay = _wire_delay(self.rtu_baud, 8, 5 + 2 * count, self.world.clock.speedup)
        if delay > 0:
            await asyncio.sleep(delay)
        return None


class LuxDevice(_Device):
    """A lux transmitter with a register map."""

    def __init__(self, world, regmap: LuxRegisterMap, unit: int, faults=None, rtu_baud=None):
        super().__init__(world, faults, rtu_baud)
        self.map = regmap
        self.unit = unit

    def sim_device(self) -> SimDevice:
        m = self.map
        top = max(m.address + m.count, (m.status_address or 0) + 1)
        blocks = [SimData(0, count=top, values=0, datatype=DataType.REGISTERS)]
        return SimDevice(id=self.unit, simdata=blocks, action=self.action)

    def fill(self, function_code, start_address, registers):
        m = self.map
        sample = self.world.read_meter()
        lux = sample.lux
        over = self.faults.over_range or sample.over_range or lux >= m.full_scale_lx
        raw = int(round(min(lux, m.full_scale_lx) / m.scale)) & ((1 << m.width) - 1)
        words = [(raw >> (16 * k)) & 0xFFFF for k in reversed(range(m.count))]
        if m.word_order == "little":
            words.reverse()
        for k, w in enumerate(words):
            registers[m.address + k - start_address] = w
        if m.status_address is not None:
            bit = (1 << m.over_range_bit) if over and m.over_range_bit is not None else 0
            registers[m.status_address - start_address] = bit


class SDMDevice(_Device):
    """An Eastron SDM120 reading the world's electrical model."""

    INPUTS = 0x0160

    def __init__(self, world, unit: int, faults=None, rtu_baud=None):
        super().__init__(world, faults, rtu_baud)
        self.unit = unit

    def sim_device(self) -> SimDevice:
        bits = [SimData(0, values=[False] * 16, datatype=DataType.BITS)]
        holding = [SimData(0x0012, count=12, values=0, datatype=DataType.REGISTERS)]
        inputs = [SimData(0, count=self.INPUTS, values=0, datatype=DataType.REGISTERS)]
        return SimDevice(id=self.unit, simdata=(bits, bits, holding, inputs), action=self.action)

    def values(self) -> dict[int, float]:
        w, e = self.world, self.world.config.electrical
        t = w.clock.now()
        p = w.power_w(t)
        v, pf = e.voltage_v, e.power_factor
        s = p / pf
        return {
            0x0000: v,
            0x0006: s / v,
            0x000C: p,
            0x0012: s,
            0x0018: math.sqrt(max(s * s - p * p, 0.0)),
            0x001E: pf,
            0x0024: math.degrees(math.acos(pf)),
            0x0046: e.frequency_hz,
            0x0048: w.energy_kwh(t),
            0x004A: 0.0,
            0x0054: p,
            0x0156: w.energy_kwh(t),
            0x0158: 0.0,
        }

    def fill(self, function_code, start_address, registers):
        if function_code == 4:
            for addr, value in self.values().items():
                if start_address <= addr and addr + 1 < start_address + len(registers):
                    registers[addr - start_address : addr - start_address + 2] = float_to_registers(value)


class RelayDevice(_Device):
    """An eight-channel Modbus RTU relay board (coils 0–7) with the world's luminaire wired through
    its first channel, coil 0: closed is on. The coils start as the luminaire is (on), so that a run
    that never switches measures as it would without the relay."""

    LUMINAIRE_COIL = 0

    def __init__(self, world, unit: int = 1, faults=None, rtu_baud=None):
        super().__init__(world, faults, rtu_baud)
        self.unit = unit
        self.stuck = False  # a welded contact: writes are answered, and the coil stays as it was

    def sim_device(self) -> SimDevice:
        coils = [SimData(0, values=[bool(self.world.light_on)] + [False] * 15, datatype=DataType.BITS)]
        inputs = [SimData(0, values=[False] * 16, datatype=DataType.BITS)]
        regs = [SimData(0, count=1, values=0, datatype=DataType.REGISTERS)]
        return SimDevice(id=self.unit, simdata=(coils, inputs, regs, regs), action=self.action)

    async def action(self, function_code, start_address, address, count, registers, values):
        """Faults and line timing for every request; a write of coil 0 switches the luminaire."""
        gate = await self._gate(count)
        if gate is not None:
            return gate
        if function_code in (5, 15) and values and address <= self.LUMINAIRE_COIL < address + len(values):
            k = self.LUMINAIRE_COIL - address
            if self.stuck:  # pymodbus writes ``values`` after this action: the coil keeps its state
                values[k] = bool(self.world.light_on)
            self.world.light_on = bool(values[k])
        return None


class ModbusSim(Service):
    """The lux transmitter and the SDM120 on two RTU buses and one TCP endpoint; a context manager."""

    def __init__(
        self,
        world: World,
        lux_map: LuxRegisterMap | None = None,
        lux_unit: int = 1,
        sdm_unit: int = 1,
        sdm_baud: int = 2400,
        faults: ModbusFaults | None = None,
        wire_time: bool = False,
    ):
        self.world = world
        self.lux_map = lux_map or PRESETS["s-light-01"]
        self.faults = faults or ModbusFaults()
        lux_baud = self.lux_map.baud
        self.lux_bus = NullModem(lux_baud, self.faults)
        self.sdm_bus = NullModem(sdm_baud, self.faults)
        timing = (lambda b: b) if wire_time else (lambda b: None)
        self.lux_rtu = LuxDevice(world, self.lux_map, lux_unit, self.faults, timing(lux_baud))
        self.sdm_rtu = SDMDevice(world, sdm_unit, self.faults, timing(sdm_baud))
        self.relay_bus = NullModem(RELAY_BAUD, self.faults)
        self.relay_rtu = RelayDevice(world, 1, self.faults, timing(RELAY_BAUD))
        self.lux_tcp = LuxDevice(world, PRESETS["s-light-01"], 1, self.faults)
        self.sdm_tcp = SDMDevice(world, 2, self.faults)
        self.sdm_baud = sdm_baud
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._run, name="modbus-sim", daemon=True)
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._servers = []
        self.tcp_port: int | None = None

    @property
    def ports(self) -> dict[str, str]:
        return {
            "lux_rtu": self.lux_bus.client_path,
            "sdm_rtu": self.sdm_bus.client_path,
            "relay_rtu": self.relay_bus.client_path,
            "modbus_tcp": f"127.0.0.1:{self.tcp_port}",
        }

    def start(self) -> ModbusSim:
        self.lux_bus.start()
        self.sdm_bus.start()
        self.relay_bus.start()
        self._thread.start()
        self._ready.wait(10)
        if self._error is not None:
            self.stop()
            raise RuntimeError(f"Modbus simulator failed to start: {self._error}")
        return self

    def _run(self) -> None:
        asyncio.set_event_loop(self._loop)
        try:
            self._loop.run_until_complete(self._start())
        except BaseException as exc:  # noqa: BLE001 - reported to start()
            self._error = exc
            self._ready.set()
            return
        self._ready.set()
        self._loop.run_forever()
        self._loop.run_until_complete(self._shutdown())
        self._loop.close()

    async def _start(self) -> None:
        for bus, dev, baud in (
            (self.lux_bus, self.lux_rtu, self.lux_map.baud),
            (self.sdm_bus, self.sdm_rtu, self.sdm_baud),
            (self.relay_bus, self.relay_rtu, RELAY_BAUD),
        ):
            devices = [dev.sim_device()]
            server = ModbusSerialServer(
                devices,
                framer=FramerType.RTU,
                port=bus.server_path,
                baudrate=baud,
                bytesize=8,
                parity="N",
                stopbits=1,
                ignore_missing_devices=True,
            )
            server.context = StrictSimCore(devices)
            await server.serve_forever(background=True)
            self._servers.append(server)
        devices = [self.lux_tcp.sim_device(), self.sdm_tcp.sim_device()]
        tcp = ModbusTcpServer(devices, address=("127.0.0.1", 0), ignore_missing_devices=True)
        tcp.context = StrictSimCore(devices)
        await tcp.serve_forever(background=True)
        self.tcp_port = tcp.transport.sockets[0].getsockname()[1]
        self._servers.append(tcp)

    async def _shutdown(self) -> None:
        for server in self._servers:
            try:
                await server.shutdown()
            except Exception:  # noqa: BLE001 - best effort on the way out
                pass
        pending = [t for t in asyncio.all_tasks(self._loop) if t is not asyncio.current_task()]
        for t in pending:
            t.cancel()
        if pending:
            await asyncio.gather(*pending, return_exceptions=True)

    def stop(self) -> None:
        if self._thread.is_alive():
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(timeout=10)
        self.lux_bus.stop()
        self.sdm_bus.stop()
        self.relay_bus.stop()


class VirtualModbusSim(Service):
    """The lux transmitter and the SDM120 on two RTU buses of the virtual transport
    (:class:`VirtualRTUBus`), on the world's :class:`sim.virtual.VirtualClock`; the same register maps,
    units, bauds and faults as :class:`ModbusSim`, without its TCP endpoint. A context manager."""

    def __init__(
        self,
        world: World,
        lux_map: LuxRegisterMap | None = None,
        lux_unit: int = 1,
        sdm_unit: int = 1,
        sdm_baud: int = 2400,
        faults: ModbusFaults | None = None,
    ):
        if not getattr(world.clock, "virtual", False):
            raise ValueError("the virtual transport needs the world on a VirtualClock")
        self.world = world
        self.lux_map = lux_map or PRESETS["s-light-01"]
        self.faults = faults or ModbusFaults()
        self.lux_rtu = LuxDevice(world, self.lux_map, lux_unit, self.faults)
        self.sdm_rtu = SDMDevice(world, sdm_unit, self.faults)
        self.lux_bus = VirtualRTUBus([self.lux_rtu], self.lux_map.baud, world.clock, self.faults, "modbus-lux")
        self.sdm_bus = VirtualRTUBus([self.sdm_rtu], sdm_baud, world.clock, self.faults, "modbus-sdm")
        self.relay_rtu = RelayDevice(world, 1, self.faults)
        self.relay_bus = VirtualRTUBus([self.relay_rtu], RELAY_BAUD, world.clock, self.faults, "modbus-relay")

    @property
    def ports(self) -> dict[str, str]:
        return {
            "lux_rtu": self.lux_bus.client_path,
            "sdm_rtu": self.sdm_bus.client_path,
            "relay_rtu": self.relay_bus.client_path,
        }

    def lines(self, latency_s: float) -> dict[str, object]:
        """{"lux_rtu", "sdm_rtu", "relay_rtu": the driver's end of each bus}."""
        return {
            "lux_rtu": self.lux_bus.line(latency_s),
            "sdm_rtu": self.sdm_bus.line(latency_s),
            "relay_rtu": self.relay_bus.line(latency_s),
        }

    def start(self) -> VirtualModbusSim:
        return self

    def stop(self) -> None:
        self.lux_bus.stop()
        self.sdm_bus.stop()
        self.relay_bus.stop()


def modbus_sim(world: World, transport: str = "pty", **kw) -> ModbusSim | VirtualModbusSim:
    """The Modbus devices of the simulated rig on ``transport`` ("pty": ptys and 127.0.0.1 with
    pymodbus's servers; "virtual": :class:`VirtualModbusSim`); ``kw`` as :class:`ModbusSim` takes."""
    if transport == "virtual":
        kw.pop("wire_time", None)  # the virtual line always costs the wire time
        return VirtualModbusSim(world, **kw)
    if transport != "pty":
        raise ValueError(f"transport must be 'pty' or 'virtual', got {transport!r}")
    return ModbusSim(world, **kw)
