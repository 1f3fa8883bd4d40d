"""A Konica Minolta T-10A emulator, backed by ``sim.world`` (Konica Minolta's
"Illuminance Meter T-10A Communication Specifications", KMSE A58U-CS.01.02E, Rev. 1.02).

It answers command 54 (PC connection mode; until then it is silent), 10 and 11 (long replies with
the illuminance of the world's meter), 28 (short reply) and 55 to head 99 (hold/run, no reply).
The meter measures every ``measure_interval_s`` (500 ms); a reply carries the latest measurement.
Framing, modes and faults are the family's (:mod:`sim.konica`). As the specification has it:

- **measurement conditions** (CCF and range, the parameters of command 10): a command 10 that
  changes them (the first one after power-up always does) is answered with data measured under the
  previous conditions, and so is every read until 3 s (auto range) or 1 s (a fixed range) have
  passed (p. 7); until then the meter's saved data are not updated;
- **an auto-range change**: the measurement in which the range changes is taken partly in the old
  range (clipped at its full scale going up, at its resolution going down) and carries the new
  range's digit; the specification says to discard it (p. 27);
- **status digits** (p. 27): error ``' '`` or ``'7'`` (both normal operation; ``'7'`` is sent in a
  seeded share ``seven_share`` of the replies), ``'5'`` over range, ``'1'`` head power off; battery
  ``'0'``/``'2'`` normal, ``'1'``/``'3'`` low (which of each pair is drawn from the same stream);
- **a zero reading** is sent with the sign ``=`` (pp. 21–22): a dark head in range 1.

Ranges (the decade boundaries are UNVERIFIED against the specification): range k = 1…5 shows up to
29.99·10^(k−1) lx with 4 digits. Auto range goes up when a value exceeds the range in use and down
when it falls below :data:`AUTO_DOWN` of the lower range's full scale (a hysteresis, UNVERIFIED; a
meter without one would switch at every window of a value on a boundary).
"""

from __future__ import annotations

import math

import numpy as np

from goniorig.drivers.t10a_codec import encode_value, frame, long_frame
from goniorig.sim.konica import KonicaEmulator, KonicaFaults
from goniorig.sim.world import World

RANGE_MAX = {k: 29.99 * 10 ** (k - 1) for k in range(1, 6)}
#: rig seconds after a change of the measurement conditions before readings are taken under them
#: (KMSE A58U-CS.01.02E p. 7): 3 s in auto range, 1 s in a fixed range
CONDITIONS_WAIT_S = {"auto": 3.0, "fixed": 1.0}
#: auto range steps down when a value falls below this fraction of the lower range's full scale
AUTO_DOWN = 0.9

#: the T-10A's faults are the family's
T10AFaults = KonicaFaults


class T10AEmulator(KonicaEmulator):
    """One T-10A (heads given by ``heads``) on a pty or a virtual line; a context manager."""

    name = "t10a-emulator"

    def __init__(
        self,
        world: World,
        measure_interval_s: float = 0.5,
        free_running: bool = True,
        seven_share: float = 0.25,
        **family,
    ):
        """``family``: heads, faults, wire_time, check_baud, transport (:class:`sim.konica.KonicaEmulator`).

        ``free_running``: the meter measures back to back in windows [φ + kT, φ + (k+1)T) of
        T = ``measure_interval_s`` (φ random), each the mean of the illuminance over the window
        along the arm's real path, and a reply carries the last completed window (its bounds are
        kept in ``windows``). Otherwise (False) a measurement is taken at the request, when the last
        one is T old (an older model, kept for the driver's own tests).
        ``seven_share``: the share of normal replies whose error digit is ``'7'`` instead of a space.
        """
        super().__init__(world, **family)
        self.measure_interval_s = measure_interval_s
        self.free_running = free_running
        self.seven_share = seven_share
        self.phase_s = float(self.rng.uniform(0.0, measure_interval_s))
        # the status digits' own stream, so that they change no fault's draw
        self.status_rng = np.random.default_rng([self.faults.seed, 7])
        self.windows: list[tuple[float, float, float]] = []  # (t_start, t_end, lux) of each measurement
        self.conditions: dict[int, tuple[str, int]] = {}  # head → (CCF, range asked: 0 auto)
        self.ready_at: dict[int, float] = {}  # head → rig time from which readings are under them
        self.shown: dict[int, tuple[float, int, bool]] = {}  # head → (lux, range, over): the saved data
        self._last_t: dict[int, float] = {}  # head → the end (or time) of its last measurement

    def command(self, f, now: float) -> None:
        if f.head not in self.heads:
            return
        if f.cmd == "28":
            self.reply(frame(f.head, "28", "    "))
        elif f.cmd in ("10", "11"):
            self.reply(self._measurement(f.head, f.cmd, f.payload, now))

    # ------------------------------------------------------------------ measuring
    def _measurement(self, head: int, cmd: str, params: str, now: float) -> bytes:
        asked = int(params[2]) if params[2].isdigit() else 0
        wanted = (params[1], asked)
        if self.conditions.get(head) != wanted:  # new conditions: this reply is of the old ones
            self._update(head, now)
            self.conditions[head] = wanted
            self.ready_at[head] = now + CONDITIONS_WAIT_S["fixed" if asked else "auto"]
        elif now >= self.ready_at.get(head, -math.inf) and not self.hold:
            self._update(head, now)
        lux, rng, over = self.shown[head]
        err, battery = self.status_digits(over)
        if err == " " and self.status_rng.random() < self.seven_share:
            err = "7"  # normal operation too (p. 27)
        if battery in "01" and self.status_rng.random() < 0.5:
            battery = "2" if battery == "0" else "3"  # the spec's other normal / low digit (p. 27)
        status = f"{1 if self.hold else 0}{err}{rng}{battery}"
        value = None if err in ("1", "5") else lux
        data = encode_value(value) + " " * 12
        return long_frame(head, cmd, status, data)

    def _update(self, head: int, now: float) -> None:
        """Take the measurements completed since the last one into the saved data (the latest
        window, free-running; or one taken now, when the last is a period old)."""
        ccf_rng = self.conditions.get(head, ("2", 0))
        asked = ccf_rng[1]
        if self.free_running:
            period = self.measure_interval_s
            k = math.floor((now - self.phase_s) / period) - 1  # the last completed window
            t1 = self.phase_s + (k + 1) * period
            if t1 == self._last_t.get(head):
                return
            sample = self.world.read_window(t1 - period, t1)
            self.windows.append((t1 - period, t1, sample.lux))
        else:
            period, t1 = self.measure_interval_s, now
            if head in self._last_t and now - self._last_t[head] < period:
                return
            sample = self.world.read_meter()
        prev_t, self._last_t[head] = self._last_t.get(head), t1
        lux = sample.lux
        prev = self.shown.get(head)
        # the window after the one shown, under the same conditions, is where a change of range shows
        # (a meter not read meanwhile, or waiting for new conditions, changed range unseen)
        next_window = (
            prev_t is not None and prev_t >= self.ready_at.get(head, -math.inf) and t1 - prev_t <= period * 1.5
        )
        if asked:
            rng = asked
        else:  # auto range, with its hysteresis, from the range of the last measurement
            rng = prev[1] if prev is not None else 1
            while rng < 5 and abs(lux) > RANGE_MAX[rng]:
                rng += 1
            while rng > 1 and abs(lux) < AUTO_DOWN * RANGE_MAX[rng - 1]:
                rng -= 1
            if prev is not None and rng != prev[1] and next_window:  # the window in which the range changed
                old = prev[1]
                lux = min(abs(lux), RANGE_MAX[old], RANGE_MAX[rng])
                lux = min(_quantise(lux, old), RANGE_MAX[rng])
        over = sample.over_range or abs(lux) > RANGE_MAX[rng]
        lux *= 1.0 + self.world.config.meter.range_errors.get(rng, 0.0)  # the range's own error, if any
        self.shown[head] = (_quantise(lux, rng), rng, over)


def _quantise(lux: float, rng: int) -> float:
    step = 10.0 ** (rng - 3)  # range 1: 0.01 lx … range 5: 100 lx
    return round(round(lux / step) * step, 6)
