"""What the emulators of Konica Minolta's T-10A family share (KMSE A58U-CS.01.02E, the T-10A's
specification): a pseudo-terminal,
STX/ETX/BCC framing, PC connection mode (command 54; silent until then), hold/run (command 55 to
head 99; no reply), and the faults a serial meter shows.

Faults (each by probability per reply, seeded, or switched on directly): garbage bytes before a
reply, a dropped reply, over range, low battery, receptor head power off, and a disappearance
(silent between two rig times). With ``wire_time=True`` each reply waits for the bytes' time on a
9600-baud line (10 bits a character), scaled by the clock's speed-up.

A model's emulator subclasses :class:`KonicaEmulator` and answers its own commands in ``command``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from goniorig.drivers.t10a_codec import FrameError, frame, take_frame
from goniorig.sim.pty import Service
from goniorig.sim.virtual import DEFAULT_LATENCY_S, VirtualLine, VirtualServer, make_server
from goniorig.sim.world import World


@dataclass
class KonicaFaults:
    garbage: float = 0.0
    drop: float = 0.0
    over_range: bool = False
    low_battery: bool = False
    head_power_off: bool = False
    absent_from_s: float | None = None
    absent_until_s: float | None = None
    seed: int = 0
    injected: dict[str, int] = field(default_factory=lambda: {"garbage": 0, "drop": 0})


class KonicaEmulator(Service):
    """One meter of the family (heads given by ``heads``) on a pty; a context manager."""

    name = "konica-emulator"

    def __init__(
        self,
        world: World,
        heads=(0,),
        faults: KonicaFaults | None = None,
        wire_time: bool = False,
        check_baud: bool = True,
        transport: str = "pty",
    ):
        """``transport``: "pty" or "virtual" (in-process on the world's VirtualClock; the driver takes
        :meth:`line`, which models the wire time itself)."""
        self.world = world
        self.heads = tuple(heads)
        self.faults = faults or KonicaFaults()
        self.rng = np.random.default_rng(self.faults.seed)
        self.wire_time = wire_time
        self.check_baud = check_baud
        self.pc_mode = False
        self.hold = False
        self._buf = bytearray()
        self.received = bytearray()  # every byte the driver sent, in order (for tests)
        #: the last 10,000 requests understood: (rig time, head, command, parameters), for tests
        self.requests: deque[tuple[float, int, str, str]] = deque(maxlen=10_000)
        self._server = make_server(self._on_bytes, world.clock, self.name, transport)

    @property
    def port(self) -> str:
        return self._server.path

    def line(self, latency_s: float = DEFAULT_LATENCY_S) -> VirtualLine:
        """The driver's serial line of a virtual transport (``transport="virtual"`` only), 9600 baud."""
        return self._server.connect(9600, latency_s)

    def start(self):
        self._server.start()
        return self

    def stop(self) -> None:
        self._server.stop()

    # ------------------------------------------------------------------ wire
    def _on_bytes(self, data: bytes) -> None:
        if self.check_baud and self._server.line_speed() not in (None, 9600):
            return  # framing errors at the wrong baud: nothing is understood
        self.received += data
        self._buf += data
        while True:
            try:
                f = take_frame(self._buf)
            except FrameError:
                continue  # a damaged request is ignored, as by the meter
            if f is None:
                return
            self._handle(f)

    def _absent(self, now: float) -> bool:
        a, b = self.faults.absent_from_s, self.faults.absent_until_s
        return a is not None and a <= now < (b if b is not None else float("inf"))

    def _handle(self, f) -> None:
        now = self.world.clock.now()
        if self._absent(now):
            return
        self.requests.append((now, f.head, f.cmd, f.payload))
        if f.cmd == "54":
            self.pc_mode = True
            self.reply(frame(f.head, "54", "    "))
            return
        if not self.pc_mode:
            return
        if f.cmd == "55" and f.head == 99:
            self.hold = f.payload[0] == "1"
            return
        self.command(f, now)

    def command(self, f, now: float) -> None:
        """Answer a command of the model (PC mode is on; 54 and 55 are handled already)."""
        raise NotImplementedError

    def reply(self, data: bytes, request_len: int = 14) -> None:
        """Send a reply, unless a fault drops it; garbage may come first; wire time if asked."""
        fz = self.faults
        if fz.drop and self.rng.random() < fz.drop:
            fz.injected["drop"] += 1
            return
        delay = 0.0
        if self.wire_time and not isinstance(self._server, VirtualServer):  # a virtual line times the wire itself
            delay = (request_len + len(data)) * 10 / 9600
        if fz.garbage and self.rng.random() < fz.garbage:
            fz.injected["garbage"] += 1
            junk = bytes(self.rng.integers(0x20, 0x7F, size=int(self.rng.integers(1, 12))).tolist())
            data = junk + b"\x03\r\n" + data
        self._server.send(data, delay)

    def status_digits(self, over: bool) -> tuple[str, str]:
        """(error digit, battery digit) of a reply: head power off, over range, low battery."""
        err = "1" if self.faults.head_power_off else ("5" if over or self.faults.over_range else " ")
        return err, "1" if self.faults.low_battery else "0"
