"""The serial link of Konica Minolta's T-10A family (T-10A, CL-200A): 9600 baud 7E1, STX/ETX/BCC
frames (:mod:`drivers.t10a_codec`), PC connection mode, hold, and a bounded retry of each exchange
(KMSE A58U-CS.01.02E, the T-10A's communication specification).

A driver of the family owns a :class:`KonicaLink` and asks it for exchanges; what the replies mean
is the driver's.
"""

from __future__ import annotations

import serial

from goniorig.drivers.base import Clock, DeviceTimeout, PortError, ProtocolError
from goniorig.drivers.t10a_codec import Frame, FrameError, frame, take_frame

BAUD, BYTESIZE, PARITY, STOPBITS = 9600, serial.SEVENBITS, serial.PARITY_EVEN, serial.STOPBITS_ONE


class KonicaLink:
    """One meter on one serial port. ``model`` names it in messages ("T-10A", "CL-200A").

    ``timeout_s`` is the wall time a reply may take; ``retries`` how often a failed exchange is
    repeated (each repeat is counted and reported to ``on_retry``); ``settle_after_mode_s`` the rig
    time waited after a mode change (PC connection, hold), 500 ms by the public implementations.
    ``transport``: an open serial-like object (``write``, ``read(n)``, ``in_waiting``,
    ``reset_input_buffer``, ``close``) used instead of opening ``port``: byte-level tests inject one.
    """

    def __init__(
        self,
        port: str,
        model: str,
        clock: Clock | None = None,
        timeout_s: float = 1.0,
        retries: int = 3,
        settle_after_mode_s: float = 0.5,
        transport=None,
    ):
        self.port = port
        self.transport = transport
        self.model = model
        self.clock = clock or Clock(1.0)
        self.timeout_s = timeout_s
        self.retries = retries
        self.settle_after_mode_s = settle_after_mode_s
        self.ser: serial.Serial | None = None
        self._buf = bytearray()
        self.retry_count = 0
        self.on_retry = None  # called with a message for every retry
        self.on_note = None  # called with a message for a re-read that is the meter's normal working

    def open(self) -> KonicaLink:
        """Open the port and put the meter in PC connection mode (command 54, then 500 ms)."""
        if self.transport is not None and not getattr(self.transport, "is_open", True):
            self.transport.open()  # a line closed by an earlier close() is opened again
        try:
            self.ser = self.transport or serial.Serial(
                self.port,
                baudrate=BAUD,
                bytesize=BYTESIZE,
                parity=PARITY,
                stopbits=STOPBITS,
                timeout=0.01,
                xonxoff=False,
                rtscts=False,
            )
        except (serial.SerialException, OSError) as exc:
            raise PortError(f"cannot open {self.model} port {self.port}: {exc}") from None
        try:
            f = self.exchange(frame(0, "54", "1   "), "PC connection mode (command 54)", expect_long=False)
            if f.payload.strip():
                raise ProtocolError(f"{self.model} refused PC connection mode: status '{f.payload}'")
            self.clock.sleep(self.settle_after_mode_s)
        except BaseException:
            self.close()
            raise
        return self

    def _line(self) -> serial.Serial:
        """The open serial line (PortError once the meter has been closed)."""
        if self.ser is None:
            raise PortError(f"{self.model} port {self.port} is not open")
        return self.ser

    def close(self) -> None:
        if self.ser is not None:
            self.ser.close()
            self.ser = None

    def send(self, request: bytes) -> None:
        """Send a frame that gets no reply (a command to head 99)."""
        self._line().write(request)

    def set_hold(self, hold: bool) -> None:
        """Hold or run every head (command 55 to head 99; no reply), then wait 500 ms."""
        self.send(frame(99, "55", "1  0" if hold else "0  0"))
        self.clock.sleep(self.settle_after_mode_s)

    def exchange(self, request: bytes, what: str, expect_long: bool) -> Frame:
        """Send ``request`` and return its reply frame (same command; long or short as expected).

        Garbage and bad frames are resynchronised on the next STX and the request repeated, up to
        ``retries`` times; then DeviceTimeout (nothing came) or ProtocolError (only bad replies).
        """
        last = "no reply"
        for attempt in range(self.retries + 1):
            line = self._line()
            line.reset_input_buffer()
            self._buf.clear()
            line.write(request)
            try:
                f = self._read_frame(32 if expect_long else 14)
            except FrameError as exc:
                f, last = None, str(exc)
            else:
                last = "no reply" if f is None else last
            if f is not None and (len(f.payload) == 22) == expect_long and f.cmd == request[3:5].decode():
                return f
            if f is not None:
                last = f"unexpected reply to command {f.cmd}"
            if attempt < self.retries:
                self.retried(f"{self.model} {what}: {last}; retry {attempt + 1}/{self.retries}")
        if last == "no reply":
            raise DeviceTimeout(f"{self.model} {what}: no reply after {self.retries + 1} tries")
        raise ProtocolError(f"{self.model} {what}: {last} after {self.retries + 1} tries")

    def retried(self, message: str) -> None:
        """Count a retry and report it to ``on_retry``."""
        self.retry_count += 1
        if self.on_retry:
            self.on_retry(message)

    def note(self, message: str) -> None:
        """Report a re-read that is the meter's normal working, not a fault (a range change): to
        ``on_note``, not counted as a retry."""
        if self.on_note:
            self.on_note(message)

    def _read_frame(self, length: int) -> Frame | None:
        """The next whole frame within ``timeout_s``, None if none came. ``length``: the bytes the
        expected reply has (14 short, 32 long): once a first byte has come, the rest is asked for in
        one read, which returns when they are there or at the port's timeout (a shorter or garbled
        reply is still taken, on the next STX)."""
        deadline = self.clock.wall() + self.timeout_s
        while self.clock.wall() < deadline:
            line = self._line()
            chunk = line.read(1)  # waits up to the port timeout (10 ms) for a first byte
            if chunk:
                chunk += line.read(max(line.in_waiting, length - len(self._buf) - 1, 0))
                self._buf += chunk
                f = take_frame(self._buf)
                if f is not None:
                    return f
        return None
