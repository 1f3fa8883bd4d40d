"""The simulated rig on its own clock (issue 22): an in-process transport on a discrete-event clock.

On ptys, an emulator answers in a thread while the driver waits on the wall clock; every host delay
becomes ``speedup`` times longer in rig time, so a run depends on the machine's load. Here the same
emulators and the same drivers exchange the same bytes, but nothing runs beside the driver:

- :class:`VirtualClock` is rig time that moves only when the driver waits (a sleep, a settle, a
  meter window, a reply on the wire). Nothing sleeps on the wall clock.
- :class:`VirtualLine` is the driver's side of a serial line (the ``write``/``read``/``in_waiting``
  surface of ``serial.Serial`` that the drivers use). A request costs its wire time at the line's
  baud (10 bits a byte) plus a configurable per-exchange latency (the host's USB adapter and
  scheduler, modelled instead of inherited from the load); the emulator then answers it at once, as
  a function of the request bytes and the rig's time, and its reply's bytes arrive one character
  time apart, as on the wire. A read waits on the clock (for its bytes, or out its timeout).
- :class:`VirtualServer` is the emulator's side, in place of :class:`sim.pty.PtyServer` (same
  ``send``/``line_speed``/``start``/``stop``), so an emulator does not know which it serves.
- :class:`VirtualPortHandler` is a ``dynamixel_sdk.PortHandler`` over a :class:`VirtualLine`: the
  SDK's own packet code runs unchanged, its packet timeout measured on the rig's clock.

So the same config and seed give the same bytes at the same rig times on any machine under any load.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from dynamixel_sdk import PortHandler

from goniorig.drivers.base import ManualClock
from goniorig.sim.pty import PtyServer

#: the default modelled latency of one exchange (s): a USB serial adapter's turnaround
DEFAULT_LATENCY_S = 0.001


class VirtualClock(ManualClock):
    """Rig time that advances only when the rig waits: ``sleep``, ``idle`` and the transport's wire
    time move it; nothing else does. ``wall()`` is the same time: a driver's reply timeout is
    measured on it, since no host stands between the driver and the emulator."""

    virtual = True

    def wall(self) -> float:
        return self.t

    def wait_wall(self, seconds: float) -> None:
        self.sleep(seconds)

    def sleep_until(self, t: float) -> None:
        """Wait until rig time ``t`` exactly (a ``sleep(t - now)`` can fall one rounding short)."""
        self.t = max(self.t, float(t))


class VirtualServer:
    """The emulator's end of a virtual line: ``on_bytes(data)`` is called synchronously for every
    write of the driver; ``write`` queues the reply on the line (after ``delay`` rig seconds)."""

    def __init__(self, on_bytes: Callable[[bytes], None], clock: VirtualClock, name: str = "virtual-emulator"):
        self._on_bytes = on_bytes
        self.clock = clock
        self.name = name
        self.path = f"virtual:{name}"
        self.line: VirtualLine | None = None

    def start(self) -> VirtualServer:
        return self

    def stop(self) -> None:
        if self.line is not None:
            self.line.close()

    def line_speed(self) -> int | None:
        """The baud rate the driver's line is set to (as termios shows it on a pty)."""
        return None if self.line is None or not self.line.is_open else self.line.baudrate

    def write(self, data: bytes) -> None:
        self.send(data)

    def send(self, data: bytes, delay: float = 0.0) -> None:
        """Send ``data`` to the driver, ``delay`` rig seconds after now (a slow or late reply)."""
        if self.line is not None and self.line.is_open:
            self.line.deliver(bytes(data), delay)

    def connect(self, baudrate: int, latency_s: float = DEFAULT_LATENCY_S) -> VirtualLine:
        """The driver's end: a closed line to open (as a serial port is opened)."""
        self.line = VirtualLine(self, baudrate, latency_s)
        return self.line

    def received(self, data: bytes) -> None:
        self._on_bytes(data)


class VirtualLine:
    """The driver's end of a serial line to an emulator, on the rig's clock (module docstring).

    A reply the emulator sends crosses the wire a byte at a time: byte ``i`` of a reply that starts at
    rig time ``t0`` has arrived at ``t0 + (i + 1)·τ`` (τ: one character time, :meth:`wire_time`), so a
    reader sees its first byte long before a long reply has ended, as on a real port. ``read(size)``
    is pyserial's: it returns once ``size`` bytes have arrived or its ``timeout`` (s) has passed on
    the clock, whichever is first (``timeout=0``: what has arrived, at once).
    """

    def __init__(self, server: VirtualServer, baudrate: int, latency_s: float = DEFAULT_LATENCY_S):
        self.server = server
        self.clock = server.clock
        self.baudrate = int(baudrate)
        self.latency_s = float(latency_s)
        self.timeout: float | None = 0.01
        self.parity, self.bytesize, self.stopbits = "N", 8, 1  # as the driver sets them (pyserial's names)
        self.is_open = False
        self.port = server.path
        self._rx: list[list] = []  # [rig time the first byte starts, character time, bytes, bytes taken]
        self.bytes_sent = 0

    # ------------------------------------------------------------------ serial.Serial's surface
    def open(self) -> None:
        self.is_open = True
        self._rx.clear()

    def close(self) -> None:
        self.is_open = False
        self._rx.clear()

    def wire_time(self, n: int) -> float:
        """Rig seconds ``n`` bytes take on the line: a start bit, the data bits, a parity bit unless
        the parity is "N", and the stop bits, a byte (8N1 and 7E1: 10 bits)."""
        bits = 1 + self.bytesize + (self.parity != "N") + self.stopbits
        return n * bits / self.baudrate

    def write(self, data: bytes) -> int:
        """Send a request: its wire time and the exchange's latency pass, then the emulator answers."""
        if not self.is_open:
            raise OSError(f"{self.port} is not open")
        data = bytes(data)
        self.bytes_sent += len(data)
        self.clock.sleep(self.wire_time(len(data)) + self.latency_s)
        self.server.received(data)
        return len(data)

    def deliver(self, data: bytes, delay: float) -> None:
        """(the emulator) Queue a reply: it starts ``delay`` after now (or when the last queued bytes
        have crossed), a byte every character time."""
        tau = self.wire_time(1)
        start = self.clock.now() + max(delay, 0.0)
        if self._rx:
            t0, dt, chunk, _ = self._rx[-1]
            start = max(start, t0 + len(chunk) * dt)
        self._rx.append([start, tau, bytes(data), 0])

    @staticmethod
    def _arrived(entry: list, now: float) -> int:
        """How many bytes of a queued reply have arrived by ``now``: the ``n`` with ``t0 + n·dt ≤ now``,
        by the same expression :meth:`_due` gives, so a wait to a due time always sees its byte."""
        t0, dt, chunk, _ = entry
        n = min(len(chunk), max(0, math.floor((now - t0) / dt)))
        while n < len(chunk) and t0 + (n + 1) * dt <= now:
            n += 1
        while n > 0 and t0 + n * dt > now:
            n -= 1
        return n

    @property
    def in_waiting(self) -> int:
        now = self.clock.now()
        return sum(self._arrived(e, now) - e[3] for e in self._rx)

    def _due(self, count: int) -> float:
        """The rig time at which ``count`` more bytes than have been taken will have arrived (inf if
        fewer are queued)."""
        for t0, dt, chunk, taken in self._rx:
            left = len(chunk) - taken
            if count <= left:
                return t0 + (taken + count) * dt
            count -= left
        return math.inf

    def read(self, size: int = 1) -> bytes:
        """Up to ``size`` bytes: once ``size`` have arrived, or what has when the timeout ends."""
        if not self.is_open:
            raise OSError(f"{self.port} is not open")
        if self.in_waiting < size:
            now = self.clock.now()
            until = min(self._due(size), now + (self.timeout if self.timeout is not None else math.inf))
            if not math.isfinite(until):  # no timeout and never enough: a real port would hang here
                until = self._due(max(self.in_waiting, 1)) if self._rx else now
            if math.isfinite(until):
                self.clock.sleep_until(until)
        return self._take(size)

    def _take(self, size: int) -> bytes:
        now = self.clock.now()
        out = bytearray()
        while self._rx and len(out) < size:
            entry = self._rx[0]
            got = self._arrived(entry, now)
            n = min(got - entry[3], size - len(out))
            out += entry[2][entry[3] : entry[3] + n]
            entry[3] += n
            if entry[3] < len(entry[2]):
                break
            self._rx.pop(0)
        return bytes(out)

    def reset_input_buffer(self) -> None:
        """Drop what has arrived (bytes still on the wire arrive later, as on a real port)."""
        now = self.clock.now()
        for e in self._rx:
            e[3] = self._arrived(e, now)
        self._rx = [e for e in self._rx if e[3] < len(e[2])]

    def flush(self) -> None:
        pass


class VirtualPortHandler(PortHandler):
    """``dynamixel_sdk.PortHandler`` over a :class:`VirtualLine`: the SDK's packet handler, group
    classes and timeouts run unchanged, with the packet timeout counted on the rig's clock."""

    def __init__(self, line: VirtualLine):
        super().__init__(line.port)
        self.line = line
        self.baudrate = line.baudrate

    def openPort(self) -> bool:  # noqa: N802 (SDK names)
        return self.setBaudRate(self.baudrate)

    def closePort(self) -> None:  # noqa: N802
        self.line.close()
        self.is_open = False

    def clearPort(self) -> None:  # noqa: N802
        self.line.reset_input_buffer()

    def setBaudRate(self, baudrate) -> bool:  # noqa: N802
        if self.getCFlagBaud(baudrate) <= 0:  # the SDK's own list of rates
            return False
        self.baudrate = baudrate
        self.line.baudrate = baudrate
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        self.line.open()
        self.is_open = True
        return True

    def getBytesAvailable(self) -> int:  # noqa: N802
        return self.line.in_waiting

    def readPort(self, length) -> list[int]:  # noqa: N802
        """``length`` bytes, or what has arrived when the packet timeout ends (the SDK's loop then
        sees the timeout): the wait is on the rig's clock."""
        left = (self.packet_start_time + self.packet_timeout - self.getCurrentTime()) / 1000.0
        self.line.timeout = max(left, 0.0) + 1e-6
        data = self.line.read(length)
        return list(data)

    def writePort(self, packet) -> int:  # noqa: N802
        return self.line.write(bytes(packet))

    def getCurrentTime(self) -> float:  # noqa: N802
        """Rig milliseconds (the SDK's packet timeout is counted on them)."""
        return self.line.clock.now() * 1000.0

    def setupPort(self, cflag_baud) -> bool:  # noqa: N802
        return True


def make_server(on_bytes: Callable[[bytes], None], clock, name: str, transport: str = "pty"):
    """The emulator's end of its line: a :class:`sim.pty.PtyServer` (``transport="pty"``) or a
    :class:`VirtualServer` on a :class:`VirtualClock` (``"virtual"``)."""
    if transport == "virtual":
        if not getattr(clock, "virtual", False):
            raise ValueError("the virtual transport needs the world on a VirtualClock")
        return VirtualServer(on_bytes, clock, name=name)
    if transport != "pty":
        raise ValueError(f"transport must be 'pty' or 'virtual', got {transport!r}")

    return PtyServer(on_bytes, name=name, clock=clock)
