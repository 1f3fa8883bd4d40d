"""A Konica Minolta T-10A emulator on a pseudo-terminal, backed by ``sim.world`` (PROTOCOLS.md §3).

It answers command 54 (PC connection mode; until then it is silent), 10 and 11 (long replies with
the illuminance of the world's meter), 28 (short reply) and 55 to head 99 (hold/run, no reply).
The meter measures every ``measure_interval_s`` (500 ms); a reply carries the latest measurement.

Ranges (a model, UNVERIFIED against the specification): range k = 1…5 shows up to
29.99·10^(k−1) lx with 4 digits; auto range picks the smallest that holds the value; a value above
the range in use is over range (error digit '5'). After a fixed-range change the first reply
repeats the previous value and range, as the real meter is reported to do.

Faults (each by probability per reply, seeded, or switched on directly): garbage bytes before a
reply, a dropped reply, over range, low battery, receptor head power off, and a disappearance
(silent between two rig times). With ``wire_time=True`` each reply waits for the bytes' time on a
9600-baud line (10 bits a character), scaled by the clock's speed-up.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from drivers.t10a_codec import FrameError, encode_value, frame, long_frame, take_frame
from sim.pty import PtyServer, Service
from sim.world import World

RANGE_MAX = {k: 29.99 * 10 ** (k - 1) for k in range(1, 6)}


@dataclass
class T10AFaults:
    garbage: float = 0.0
    drop: float = 0.0
    over_range: bool = False
    low_battery: bool = False
    head_power_off: bool = False
    absent_from_s: float | None = None
    absent_until_s: float | None = None
    seed: int = 0
    injected: dict[str, int] = field(default_factory=lambda: {"garbage": 0, "drop": 0})


class T10AEmulator(Service):
    """One T-10A (heads given by ``heads``) on a pty; a context manager."""

    def __init__(
        self,
        world: World,
        heads=(0,),
        faults: T10AFaults | None = None,
        wire_time: bool = False,
        measure_interval_s: float = 0.5,
        check_baud: bool = True,
    ):
        self.world = world
        self.heads = tuple(heads)
        self.faults = faults or T10AFaults()
        self.rng = np.random.default_rng(self.faults.seed)
        self.wire_time = wire_time
        self.measure_interval_s = measure_interval_s
        self.check_baud = check_baud
        self.pc_mode = False
        self.hold = False
        self.held: dict[int, tuple[float, bool]] = {}
        self.range_in_use = {h: 0 for h in self.heads}
        self._last: dict[int, tuple[float, float, bool]] = {}  # head → (time, lux, over range)
        self._buf = bytearray()
        self.received: list[bytes] = []
        self._server = PtyServer(self._on_bytes, name="t10a-emulator")

    @property
    def port(self) -> str:
        return self._server.path

    def start(self) -> T10AEmulator:
        self._server.start()
        return self

    def stop(self) -> None:
        self._server.stop()

    # ------------------------------------------------------------------ wire
    def _on_bytes(self, data: bytes) -> None:
        if self.check_baud and self._server.line_speed() not in (None, 9600):
            return  # framing errors at the wrong baud: nothing is understood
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
        if f.cmd == "54":
            self.pc_mode = True
            self._reply(frame(f.head, "54", "    "), request_len=14)
            return
        if not self.pc_mode:
            return
        if f.cmd == "55" and f.head == 99:
            self.hold = f.payload[0] == "1"
            return
        if f.head not in self.heads:
            return
        if f.cmd == "28":
            self._reply(frame(f.head, "28", "    "), request_len=14)
        elif f.cmd in ("10", "11"):
            self._reply(self._measurement(f.head, f.cmd, f.payload, now), request_len=14)

    def _measurement(self, head: int, cmd: str, params: str, now: float) -> bytes:
        asked = int(params[2]) if params[2].isdigit() else 0
        last_t, lux, _ = self._last.get(head, (-1e9, 0.0, False))
        if now - last_t >= self.measure_interval_s or head not in self._last:
            sample = self.world.read_meter()
            lux = sample.lux
            last_t = now
            self._last[head] = (last_t, lux, sample.over_range)
        repeat_old = asked and self.range_in_use.get(head) not in (asked, 0) and head in self.held
        if self.hold and head in self.held:
            lux = self.held[head][0]
        if repeat_old:  # the first reply after a range change repeats the old value and range
            rng, lux = self.range_in_use[head], self.held[head][0]
            self.range_in_use[head] = asked
        else:
            rng = asked or next((k for k in range(1, 6) if abs(lux) <= RANGE_MAX[k]), 5)
            self.range_in_use[head] = rng
            self.held[head] = (lux, False)
        over = self.faults.over_range or abs(lux) > RANGE_MAX[rng]
        err = "1" if self.faults.head_power_off else ("5" if over else " ")
        status = f"{1 if self.hold else 0}{err}{rng}{1 if self.faults.low_battery else 0}"
        value = None if over or err == "1" else _quantise(lux, rng)
        data = encode_value(value) + " " * 12
        return long_frame(head, cmd, status, data)

    def _reply(self, data: bytes, request_len: int) -> None:
        fz = self.faults
        if fz.drop and self.rng.random() < fz.drop:
            fz.injected["drop"] += 1
            return
        if self.wire_time:
            time.sleep((request_len + len(data)) * 10 / 9600 / self.world.clock.speedup)
        if fz.garbage and self.rng.random() < fz.garbage:
            fz.injected["garbage"] += 1
            junk = bytes(self.rng.integers(0x20, 0x7F, size=int(self.rng.integers(1, 12))).tolist())
            data = junk + b"\x03\r\n" + data
        self._server.write(data)


def _quantise(lux: float, rng: int) -> float:
    step = 10.0 ** (rng - 3)  # range 1: 0.01 lx … range 5: 100 lx
    return round(round(lux / step) * step, 6)
