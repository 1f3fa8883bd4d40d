"""A Modbus RTU (serial) or Modbus TCP link over pymodbus 3.16's synchronous clients, with bounded
retries and typed errors. Shared by the lux-transmitter, power-meter and relay drivers.

pymodbus 3.16 API notes (checked against the installed package): ``device_id=`` (not ``slave=``) and ``count=`` are
keyword-only; the client's own retries are turned off so that ours are counted and logged.

An RTU link can also run over an injected, already made serial-like object (``transport=``: the
``write``/``read``/``in_waiting`` surface of ``serial.Serial``), as the serial meters' links can: the
simulated rig's in-process line on its own clock (``sim.virtual``). pymodbus's client, framer and
transaction code run unchanged; only the wait for a reply is a blocking read with a timeout
(:class:`LineClient`) instead of pymodbus's poll of ``in_waiting`` against the host's clock.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

from pymodbus.client import ModbusSerialClient, ModbusTcpClient
from pymodbus.exceptions import ModbusException
from pymodbus.framer import FramerType

from goniorig.drivers.base import ConfigError, DeviceTimeout, PortError, ProtocolError

EXCEPTION_NAMES = {
    1: "illegal function",
    2: "illegal data address",
    3: "illegal data value",
    4: "device failure",
    5: "acknowledge",
    6: "device busy",
    10: "gateway path unavailable",
    11: "gateway target failed to respond",
}


@dataclass(frozen=True)
class SerialSettings:
    """RS-485 line settings: baud, parity ('N', 'E', 'O'), data bits, stop bits."""

    baud: int = 9600
    parity: str = "N"
    bytesize: int = 8
    stopbits: int = 1

    def __post_init__(self) -> None:
        if self.parity not in ("N", "E", "O"):
            raise ConfigError(f"parity must be N, E or O, got {self.parity!r}")
        if self.bytesize not in (7, 8) or self.stopbits not in (1, 2):
            raise ConfigError("data bits must be 7 or 8, stop bits 1 or 2")
        if self.baud <= 0:
            raise ConfigError("baud must be positive")


def parse_endpoint(port: str) -> tuple[str, int] | None:
    """('127.0.0.1', 5020) for "HOST:PORT"; None for a serial device path."""
    if port.startswith("/") or ":" not in port:
        return None
    host, _, num = port.rpartition(":")
    if not num.isdigit() or not host:
        raise ConfigError(f"'{port}' is neither a serial device path nor HOST:PORT")
    return host, int(num)


def silent_interval_s(baud: int) -> float:
    """The RTU frame gap t3.5 (s): 3.5 character times of 11 bits, fixed at 1.75 ms above 19,200 baud
    (Modbus over Serial Line Specification V1.02, section 2.5.1.1)."""
    return 1.75e-3 if baud > 19200 else 3.5 * 11.0 / baud


class LineClient(ModbusSerialClient):
    """pymodbus's RTU serial client over an open serial-like ``line`` instead of a port it opens itself.

    ``connect`` applies the line settings to the line (as pyserial's ``serial_for_url`` does to a
    port) and opens it; ``recv(None)`` (one reply frame) waits up to the timeout for its first byte
    with a blocking ``read``, then takes bytes until the line is silent for t3.5
    (:func:`silent_interval_s`). On a real port this is the same exchange; on a line whose reads wait
    on a simulated clock, it waits on that clock and never on the host's.
    """

    def __init__(self, line, *, baudrate: int, bytesize: int, parity: str, stopbits: int, timeout: float):
        super().__init__(
            getattr(line, "port", None) or "line",
            framer=FramerType.RTU,
            baudrate=baudrate,
            bytesize=bytesize,
            parity=parity,
            stopbits=stopbits,
            timeout=timeout,
            retries=0,
        )
        self.line = line
        self.gap_s = silent_interval_s(baudrate)

    def connect(self) -> bool:
        if self.socket is None:
            p = self.comm_params
            self.line.baudrate, self.line.bytesize = p.baudrate, p.bytesize
            self.line.parity, self.line.stopbits = p.parity, p.stopbits
            if not getattr(self.line, "is_open", True):
                self.line.open()
            self.socket = self.line
        return True

    def recv(self, size: int | None) -> bytes:
        if self.socket is None:
            return b""
        if size is not None:
            return self.socket.read(size)
        self.socket.timeout = self.comm_params.timeout_connect
        data = self.socket.read(1)
        if not data:
            return b""
        self.socket.timeout = self.gap_s
        while more := self.socket.read(max(self.socket.in_waiting, 1)):
            data += more
        return data


class ModbusLink:
    """One Modbus connection (a serial bus or a TCP endpoint) shared by the devices on it.

    ``transport``: an open serial-like object to run RTU over instead of opening ``port``
    (:class:`LineClient`); ``port`` then only names it in messages.
    """

    def __init__(
        self,
        port: str,
        serial: SerialSettings | None = None,
        timeout_s: float = 1.0,
        retries: int = 2,
        transport=None,
    ):
        self.port = port
        self.serial = serial or SerialSettings()
        self.timeout_s = timeout_s
        self.retries = retries
        self.retry_count = 0
        self.on_retry = None  # called with a message for every retry
        self.transport = transport
        endpoint = None if transport is not None else parse_endpoint(port)
        self.client: ModbusSerialClient | ModbusTcpClient
        if transport is not None:
            s = self.serial
            self.client = LineClient(
                transport, baudrate=s.baud, bytesize=s.bytesize, parity=s.parity, stopbits=s.stopbits, timeout=timeout_s
            )
        elif endpoint is None:
            s = self.serial
            self.client = ModbusSerialClient(
                port,
                framer=FramerType.RTU,
                baudrate=s.baud,
                bytesize=s.bytesize,
                parity=s.parity,
                stopbits=s.stopbits,
                timeout=timeout_s,
                retries=0,
            )
        else:
            self.client = ModbusTcpClient(endpoint[0], port=endpoint[1], timeout=timeout_s, retries=0)
        self.is_tcp = endpoint is not None

    def open(self) -> ModbusLink:
        if self.transport is None and not self.is_tcp and not os.path.exists(self.port):
            raise PortError(f"serial port {self.port} does not exist")
        if not self.client.connect():
            raise PortError(f"cannot connect to Modbus {'endpoint' if self.is_tcp else 'port'} {self.port}")
        return self

    def close(self) -> None:
        self.client.close()

    def __enter__(self) -> ModbusLink:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def line_settings(self) -> dict[str, object]:
        """The settings the serial port was actually opened with (a pty ignores them, so tests read these)."""
        sock: Any = self.client.socket  # a serial line here (a TCP client's socket is left out above)
        if self.is_tcp or sock is None:
            return {}
        return {"baud": sock.baudrate, "parity": sock.parity, "bytesize": sock.bytesize, "stopbits": sock.stopbits}

    def read_registers(self, unit: int, function: int, address: int, count: int, what: str) -> list[int]:
        """Read ``count`` registers with FC03 (holding) or FC04 (input); retries, then typed errors."""
        if function not in (3, 4):
            raise ConfigError("function must be 3 (holding) or 4 (input registers)")
        call = self.client.read_holding_registers if function == 3 else self.client.read_input_registers

        def got(rr):
            if len(rr.registers) != count:
                return None, f"{len(rr.registers)} registers returned, {count} asked"
            return list(rr.registers), None

        return self._request(unit, what, lambda: call(address, count=count, device_id=unit), got)

    def read_coils(self, unit: int, address: int, count: int, what: str) -> list[bool]:
        """Read ``count`` coils with FC01; retries, then typed errors."""

        def got(rr):
            bits = list(rr.bits)
            if len(bits) < count:
                return None, f"{len(bits)} coils returned, {count} asked"
            return [bool(b) for b in bits[:count]], None

        return self._request(unit, what, lambda: self.client.read_coils(address, count=count, device_id=unit), got)

    def write_coil(self, unit: int, address: int, value: bool, what: str) -> None:
        """Write one coil with FC05 (0xFF00 on, 0x0000 off; the reply echoes the request); retries,
        then typed errors."""

        def got(rr):
            return True, None

        self._request(unit, what, lambda: self.client.write_coil(address, bool(value), device_id=unit), got)

    def _request(self, unit: int, what: str, send, got):  # noqa: C901 (one Modbus exchange with its retry policy: each reply's failure (timeout, exception code, short frame) handled where the manual lists it)
        """One request with ``self.retries`` retries: ``send()`` returns pymodbus's response, ``got``
        turns a good one into (value, None) or (None, why it is not good)."""
        if not 0 <= unit <= 247:
            raise ConfigError(f"Modbus unit ID {unit} is outside 0–247")
        who = f"Modbus unit {unit} on {self.port}"
        last = "no reply"
        for attempt in range(self.retries + 1):
            try:
                rr = send()
            except ModbusException as exc:
                last = "no reply" if "No response" in str(exc) or "timeout" in str(exc).lower() else str(exc)
            else:
                if not rr.isError():
                    value, why = got(rr)
                    if why is None:
                        return value
                    last = why
                else:
                    code = getattr(rr, "exception_code", None)
                    if code is not None:
                        name = EXCEPTION_NAMES.get(code, "unknown")
                        last = f"exception {code} ({name})"
                        if code in (1, 2, 3):  # the request itself is wrong: retrying cannot help
                            raise ProtocolError(f"{who}: {what}: {last}")
                    else:
                        last = str(rr)
            if attempt < self.retries:
                self.retry_count += 1
                if self.on_retry:
                    self.on_retry(f"{who}: {what}: {last}; retry {attempt + 1}/{self.retries}")
                line: Any = self.client.socket
                if not self.is_tcp and line is not None:
                    line.reset_input_buffer()
        if last == "no reply":
            raise DeviceTimeout(f"{who}: {what}: no reply after {self.retries + 1} tries")
        raise ProtocolError(f"{who}: {what}: {last} after {self.retries + 1} tries")


def registers_to_uint(regs: list[int], word_order: str = "big") -> int:
    """Unsigned integer from 16-bit registers, high word first (``big``) or low word first (``little``)."""
    words = regs if word_order == "big" else list(reversed(regs))
    value = 0
    for w in words:
        value = (value << 16) | (w & 0xFFFF)
    return value


def open_link(section, ctx, default: SerialSettings) -> ModbusLink:
    """The opened link of a config section (``port``, ``baud``, ``parity``, ``timeout_s``, ``retries``),
    the section's line settings over the device's ``default``; ``ctx`` an OpenContext."""
    link = ModbusLink(
        ctx.port or section.port,
        SerialSettings(section.baud or default.baud, section.parity or default.parity),
        timeout_s=section.timeout_s,
        retries=section.retries,
        transport=ctx.transport,
    ).open()
    link.on_retry = ctx.on_retry
    return link
