"""Modbus lux transmitter and Eastron SDM: frames from the devices' documents, and the drivers against the
emulators: over RTU on the virtual transport (pymodbus's framer and data model answering in-process on
the rig's clock), and, in the wire lane, over RTU on ptys and TCP on 127.0.0.1 with pymodbus's servers."""

import struct
from contextlib import contextmanager
from dataclasses import replace

import pytest
from hypothesis import given
from hypothesis import strategies as st

from goniorig.drivers.base import Clock, ConfigError, DeviceTimeout, ManualClock, ProtocolError
from goniorig.drivers.modbus_link import ModbusLink, SerialSettings, parse_endpoint, registers_to_uint
from goniorig.drivers.modbus_lux import PRESETS, ModbusLux, OverRange
from goniorig.drivers.sdm import SDM, float_to_registers, registers_to_float
from goniorig.sim.modbus import ModbusFaults, ModbusSim, VirtualModbusSim
from goniorig.sim.virtual import VirtualClock
from goniorig.sim.world import World

pytestmark = pytest.mark.usefixtures("no_leaks")


def crc16_modbus(data: bytes) -> bytes:
    """Independent CRC-16/MODBUS (poly 0xA001 reflected, init 0xFFFF), sent low byte first."""
    crc = 0xFFFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return struct.pack("<H", crc)


# Communication from the Seeed S-Light-01 datasheet and Eastron's SDM protocol documents (frames built by pymodbus).
SDM_VOLTAGE_REQUEST = bytes.fromhex("01 04 00 00 00 02 71 CB")
SLIGHT_REQUEST = bytes.fromhex("01 03 00 00 00 02 C4 0B")
SLIGHT_REPLY_123456 = bytes.fromhex("01 03 04 00 01 E2 40 E2 A3")


@pytest.mark.parametrize("frame", [SDM_VOLTAGE_REQUEST, SLIGHT_REQUEST, SLIGHT_REPLY_123456])
def test_reference_frames_have_valid_crcs(frame):
    assert crc16_modbus(frame[:-2]) == frame[-2:]


def test_reference_values_decode():
    assert registers_to_uint([0x0001, 0xE240]) == 123456
    assert registers_to_float([17254, 6554]) == pytest.approx(230.1, rel=1e-6)
    assert float_to_registers(230.1) == [17254, 6554]


@given(st.floats(allow_nan=False, allow_infinity=False, width=32))
def test_float32_round_trip(x):
    assert registers_to_float(float_to_registers(x)) == x


@given(st.integers(0, 2**32 - 1))
def test_uint32_word_orders(v):
    hi, lo = v >> 16, v & 0xFFFF
    assert registers_to_uint([hi, lo], "big") == v == registers_to_uint([lo, hi], "little")


def test_endpoints():
    assert parse_endpoint("127.0.0.1:5020") == ("127.0.0.1", 5020)
    assert parse_endpoint("/dev/ttyUSB0") is None
    with pytest.raises(ConfigError):
        parse_endpoint("localhost:http")


#: the RTU tests run on both transports: the virtual one in the developer's loop, ptys in the wire lane
TRANSPORTS = ["virtual", pytest.param("pty", marks=pytest.mark.wire)]


def every_port(rtu: str) -> list:
    """(transport, port key) of a device on its RTU bus (virtual, and on a pty) and on the TCP endpoint."""
    wire = pytest.mark.wire
    return [("virtual", rtu), pytest.param("pty", rtu, marks=wire), pytest.param("pty", "modbus_tcp", marks=wire)]


@contextmanager
def modbus(faults=None, clock=None, lux_map=None, transport="pty", start=0.0):
    """(world, sim, {port key: port}, {port key: line or None}) of the simulated Modbus devices.
    ``clock``: the pty world's clock (a 100x Clock by default); the virtual world's is a VirtualClock
    from ``start``."""
    if transport == "virtual":
        world = World(clock=VirtualClock(start), seed=9)
        with VirtualModbusSim(world, faults=faults, lux_map=lux_map) as sim:
            yield world, sim, sim.ports, sim.lines(0.001)
    else:
        world = World(clock=clock or Clock(100.0, start=start), seed=9)
        with ModbusSim(world, faults=faults, lux_map=lux_map) as sim:
            yield world, sim, sim.ports, dict.fromkeys(sim.ports)


def _link(port, baud=None, transport=None, **kw):
    return ModbusLink(
        port, SerialSettings(baud) if baud else None, timeout_s=kw.pop("timeout_s", 0.3), transport=transport, **kw
    )


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_driver_sends_the_reference_frames_on_the_wire(transport):
    with modbus(transport=transport) as (world, sim, ports, lines):
        sim.sdm_bus.log = []
        with _link(ports["sdm_rtu"], 2400, lines["sdm_rtu"]) as link:
            link.read_registers(1, 4, 0x0000, 2, "read voltage")
        assert sim.sdm_bus.log[0] == ("request", SDM_VOLTAGE_REQUEST)
        reply = sim.sdm_bus.log[1][1]
        assert reply[:3] == bytes.fromhex("01 04 04") and crc16_modbus(reply[:-2]) == reply[-2:]
        assert registers_to_float(list(struct.unpack(">HH", reply[3:7]))) == pytest.approx(230.0)
        sim.lux_bus.log = []
        with _link(ports["lux_rtu"], 9600, lines["lux_rtu"]) as link:
            link.read_registers(1, 3, 0x0000, 2, "read lux")
        assert sim.lux_bus.log[0] == ("request", SLIGHT_REQUEST)


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_line_settings_are_what_was_asked(transport):
    with modbus(transport=transport) as (world, sim, ports, lines):
        with ModbusLink(ports["sdm_rtu"], SerialSettings(2400, "N", 8, 1), transport=lines["sdm_rtu"]) as link:
            assert link.line_settings() == {"baud": 2400, "parity": "N", "bytesize": 8, "stopbits": 1}


def test_a_virtual_exchange_costs_its_wire_time_on_the_rig_clock():
    """An SDM voltage read at 2400 baud 8N1: the 8-byte request and 9-byte reply at 10 bits a byte,
    the modelled 1 ms latency and the device's t3.5 silent interval (3.5 character times of 11 bits,
    Modbus over Serial Line Specification V1.02, section 2.5.1.1); then the client's own t3.5 wait
    for more bytes that shows the frame has ended."""
    with modbus(transport="virtual", start=5.0) as (world, sim, ports, lines):
        with _link(ports["sdm_rtu"], 2400, lines["sdm_rtu"]) as link:
            t0 = world.clock.now()
            link.read_registers(1, 4, 0x0000, 2, "read voltage")
            took = world.clock.now() - t0
        gap = 3.5 * 11 / 2400
        assert took == pytest.approx((8 + 9) * 10 / 2400 + 0.001 + gap + gap, abs=1e-9)


@pytest.mark.wire
def test_the_virtual_bus_answers_byte_for_byte_as_pymodbus_own_server():
    """The same requests (a good read of each function, an absent register, a count of 0, an absent
    unit, a broadcast, a damaged CRC, an unknown function) to pymodbus's serial server on a pty and to
    the virtual bus, on worlds of the same seed at the same rig time: the same reply bytes, or the
    same silence.

    The unknown function comes last: pymodbus's server reads a byte stream, cannot size a frame of a
    function it does not know, and keeps those bytes, so it misses the frames after it. The virtual
    bus frames by write (as a device framing by the t3.5 silence) and answers the next frame."""
    requests = [
        SLIGHT_REQUEST,
        bytes.fromhex("01 04 00 00 00 02"),
        bytes.fromhex("01 03 40 00 00 02"),
        bytes.fromhex("01 03 00 00 00 00"),
        bytes.fromhex("07 03 00 00 00 02"),
        bytes.fromhex("00 03 00 00 00 02"),
    ]
    framed = [r if r == SLIGHT_REQUEST else r + crc16_modbus(r) for r in requests]
    framed += [SLIGHT_REQUEST[:-1] + b"\x00", bytes.fromhex("01 41 00 00 00 02 bc 04")]
    replies = {}
    for transport in ("virtual", "pty"):
        with modbus(transport=transport, clock=ManualClock(50.0), start=50.0) as (world, sim, ports, lines):
            sim.lux_bus.log = []
            with _link(ports["lux_rtu"], 9600, lines["lux_rtu"], retries=0, timeout_s=0.3) as link:
                for frame in framed:
                    link.client.send(frame)
                    link.client.recv(None)
            replies[transport] = sim.lux_bus.log
    assert [k for k, _ in replies["virtual"]].count("reply") == 4  # two reads, two exceptions
    assert replies["virtual"] == replies["pty"]


def test_the_virtual_bus_answers_the_frame_after_an_unknown_function():
    """A frame of a function no device knows gets silence, and the next good frame its reply."""
    with modbus(transport="virtual", start=50.0) as (world, sim, ports, lines):
        with _link(ports["lux_rtu"], 9600, lines["lux_rtu"], retries=0, timeout_s=0.3) as link:
            link.client.send(bytes.fromhex("01 41 00 00 00 02 bc 04"))
            assert link.client.recv(None) == b""
            link.client.send(SLIGHT_REQUEST)
            assert link.client.recv(None)[:3] == bytes.fromhex("01 03 04")


@pytest.mark.parametrize(("transport", "port"), every_port("lux_rtu"))
def test_lux_matches_the_world(transport, port):
    with modbus(transport=transport) as (world, sim, ports, lines):
        with _link(ports[port], 9600 if port == "lux_rtu" else None, lines.get(port)) as link:
            lux = ModbusLux(link, PRESETS["s-light-01"], unit=1)
            readings = [lux.read() for _ in range(5)]
            truth = world.true_illuminance()
        assert all(r.ok for r in readings)
        for r in readings:
            assert r.value == pytest.approx(truth, rel=0.03)


@pytest.mark.parametrize(("transport", "port"), every_port("sdm_rtu"))
def test_sdm_matches_the_world(transport, port):
    with modbus(transport=transport, clock=ManualClock(120.0), start=120.0) as (world, sim, ports, lines):
        with _link(ports[port], 2400 if port == "sdm_rtu" else None, lines.get(port)) as link:
            t = world.clock.now()
            p = SDM(link, unit=1 if port == "sdm_rtu" else 2).read_power()
            t_end = world.clock.now()
        e = world.config.electrical
        # the power is read first: on the virtual line it is the world's power when the request arrives
        assert p["power_w"] == pytest.approx(world.power_w(t), rel=1e-6)
        assert p["voltage_v"] == pytest.approx(e.voltage_v, rel=1e-6)
        assert p["power_factor"] == pytest.approx(e.power_factor, rel=1e-6)
        assert p["current_a"] == pytest.approx(p["power_w"] / (p["voltage_v"] * p["power_factor"]), rel=1e-5)
        assert p["frequency_hz"] == pytest.approx(50.0)
        # the energy is read by the third request, some rig time later (0.4 s at 2400 baud): the
        # world's energy at a time within the read (a float32 register: 1e-6)
        assert world.energy_kwh(t) * (1 - 1e-6) <= p["energy_kwh"] <= world.energy_kwh(t_end) * (1 + 1e-6)
        assert p["energy_kwh"] == pytest.approx(world.energy_kwh(t), rel=1e-2)


@pytest.mark.parametrize("transport", TRANSPORTS)
@pytest.mark.parametrize("preset", ["s-light-01", "sen0644", "rs-gz-n01"])
def test_every_preset_map(preset, transport):
    regmap = replace(PRESETS[preset], baud=9600)
    with modbus(lux_map=regmap, transport=transport) as (world, sim, ports, lines):
        with _link(ports["lux_rtu"], 9600, lines["lux_rtu"]) as link:
            r = ModbusLux(link, regmap).read()
        assert r.ok and r.value == pytest.approx(world.true_illuminance(), rel=0.03)


@pytest.mark.parametrize(
    ("transport", "port"), [("virtual", "lux_rtu"), pytest.param("pty", "modbus_tcp", marks=pytest.mark.wire)]
)
def test_over_range_is_flagged_or_raised(transport, port):
    with modbus(ModbusFaults(over_range=True), transport=transport) as (world, sim, ports, lines):
        with _link(ports[port], 9600 if port == "lux_rtu" else None, lines.get(port)) as link:
            lux = ModbusLux(link, PRESETS["s-light-01"])
            r = lux.read()
            assert not r.ok and r.flags == ("over_range",) and r.value != r.value
            lux.over_range = "error"
            with pytest.raises(OverRange):
                lux.read()


@pytest.mark.parametrize("transport", TRANSPORTS)
@pytest.mark.parametrize("kind", ["exception", "drop", "garbage"])
def test_transient_faults_are_retried(kind, transport):
    with modbus(ModbusFaults(**{kind: 0.2, "seed": 5}), transport=transport) as (world, sim, ports, lines):
        with _link(ports["sdm_rtu"], 2400, lines["sdm_rtu"], retries=8, timeout_s=0.2) as link:
            for _ in range(4):
                assert SDM(link).read_power()["voltage_v"] == pytest.approx(230.0)
        assert sim.faults.injected[kind] > 0 and link.retry_count > 0


@pytest.mark.parametrize(
    ("transport", "port", "unit"),
    [("virtual", "sdm_rtu", 1), pytest.param("pty", "modbus_tcp", 2, marks=pytest.mark.wire)],
)
def test_persistent_exception_reply_is_a_typed_error(transport, port, unit):
    with modbus(ModbusFaults(exception=1.0), transport=transport) as (world, sim, ports, lines):
        with _link(ports[port], 2400 if port == "sdm_rtu" else None, lines.get(port), retries=1) as link:
            with pytest.raises(ProtocolError, match=rf"unit {unit} .*exception 4 \(device failure\) after 2 tries"):
                SDM(link, unit=unit).read_power()


@pytest.mark.parametrize(
    ("transport", "port"), [("virtual", "lux_rtu"), pytest.param("pty", "modbus_tcp", marks=pytest.mark.wire)]
)
def test_absent_unit_is_silent(transport, port):
    with modbus(transport=transport) as (world, sim, ports, lines):
        with _link(ports[port], 9600 if port == "lux_rtu" else None, lines.get(port), retries=0, timeout_s=0.2) as link:
            with pytest.raises(DeviceTimeout, match="unit 9 .*no reply"):
                link.read_registers(9, 4, 0, 2, "read")


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_wrong_baud_is_silent(transport):
    with modbus(transport=transport) as (world, sim, ports, lines):
        with _link(ports["sdm_rtu"], 9600, lines["sdm_rtu"], retries=0, timeout_s=0.2) as link:
            with pytest.raises(DeviceTimeout):
                SDM(link).read_power()


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_device_that_disappears_and_comes_back(transport):
    faults = ModbusFaults(absent_from_s=20.0, absent_until_s=30.0)
    with modbus(faults, clock=ManualClock(10.0), start=10.0, transport=transport) as (world, sim, ports, lines):
        with _link(ports["lux_rtu"], 9600, lines["lux_rtu"], retries=0, timeout_s=0.2) as link:
            lux = ModbusLux(link, PRESETS["s-light-01"])
            assert lux.read().ok
            world.clock.advance(15.0)
            with pytest.raises(DeviceTimeout):
                lux.read()
            world.clock.advance(10.0)
            assert lux.read().ok


@pytest.mark.parametrize(
    ("transport", "port"), [("virtual", "lux_rtu"), pytest.param("pty", "modbus_tcp", marks=pytest.mark.wire)]
)
def test_illegal_address_is_not_retried(transport, port):
    with modbus(transport=transport) as (world, sim, ports, lines):
        with _link(ports[port], 9600 if port == "lux_rtu" else None, lines.get(port), retries=3) as link:
            with pytest.raises(ProtocolError, match="exception 2 \\(illegal data address\\)$"):
                link.read_registers(1, 3, 0x4000, 2, "read nowhere")
            assert link.retry_count == 0


# FC05 Write Single Coil (Modbus Application Protocol V1.1b3 §6.5): coil 0 of unit 1, 0xFF00 closes,
# 0x0000 opens; the reply echoes the request. The CRCs are checked independently (crc16_modbus).
RELAY_CLOSE = bytes.fromhex("01 05 00 00 FF 00 8C 3A")
RELAY_OPEN = bytes.fromhex("01 05 00 00 00 00 CD CA")


@pytest.mark.parametrize("frame", [RELAY_CLOSE, RELAY_OPEN])
def test_relay_frames_have_valid_crcs(frame):
    assert crc16_modbus(frame[:-2]) == frame[-2:]


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_the_relay_switches_the_worlds_luminaire_with_the_documents_frames(transport):
    from goniorig.drivers.modbus_relay import ModbusRelay

    with modbus(transport=transport) as (world, sim, ports, lines):
        sim.relay_bus.log = []
        with _link(ports["relay_rtu"], 9600, lines["relay_rtu"]) as link:
            relay = ModbusRelay(link, unit=1, coil=0)
            assert relay.light_is_on() and world.light_on  # the board starts as the luminaire is
            relay.set_light(False)
            assert not world.light_on and not relay.light_is_on()
            relay.set_light(True)
            assert world.light_on
        sent = [b for kind, b in sim.relay_bus.log if kind == "request"]
        assert RELAY_OPEN in sent and RELAY_CLOSE in sent
        replies = [b for kind, b in sim.relay_bus.log if kind == "reply"]
        assert RELAY_OPEN in replies and RELAY_CLOSE in replies  # FC05's reply echoes the request


def test_a_relay_wired_the_other_way_and_one_that_does_not_act():
    """``closed_is_on`` False opens the contact to switch on; a welded contact (the write answered,
    the coil unchanged) is found by the read-back, and an absent unit times out: neither is ever
    taken for a switched luminaire."""
    from goniorig.drivers.modbus_relay import ModbusRelay

    with modbus(transport="virtual") as (world, sim, ports, lines):
        with _link(ports["relay_rtu"], 9600, lines["relay_rtu"], retries=0) as link:
            inverted = ModbusRelay(link, unit=1, coil=0, closed_is_on=False)
            inverted.set_light(True)  # opens coil 0: the simulated luminaire (closed = on) goes off
            assert not world.light_on
            ModbusRelay(link).set_light(True)
            sim.relay_rtu.stuck = True
            with pytest.raises(ProtocolError, match="does not read back open"):
                ModbusRelay(link).set_light(False)
            assert world.light_on  # still on, and said so
            with pytest.raises(DeviceTimeout):
                ModbusRelay(link, unit=7, coil=0).set_light(False)
