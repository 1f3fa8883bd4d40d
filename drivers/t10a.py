"""Konica Minolta T-10A illuminance meter over RS-232/USB (pyserial): 9600 baud, 7E1.

Sequence: open the port, send command 54 ``"1   "`` (PC connection mode) and wait 500 ms; then
command 10 reads illuminance from one receptor head (00–29) or several in turn. Command 10's
parameters are HOLD (0 run / 1 hold), CCF (2 off), RANGE (0 auto, 1–5 fixed) and '0'.

The primary source is Konica Minolta's "Illuminance Meter T-10A Communication Specifications",
KMSE A58U-CS.01.02E, Rev. 1.02 (2013), cited by page below.

Status digits of a reply (p. 27): [0] hold (odd = HOLD), [1] error (' ' and '7' normal operation,
'1' receptor head power off, '2'/'3' EEPROM errors, '5' measurement value over), [2] range in use,
[3] battery ('0'/'2' normal, '1'/'3' low). A value's sign '=' means a zero reading (pp. 21–22).

Measurement conditions (p. 7): :meth:`T10A.open` sends the first command 10 with the configured
CCF and range to every head, discards its reply (it carries data measured under the previous
conditions), and waits 3 s (auto range) or 1 s (a fixed range) before any reading is taken.

What is returned:
- a good value: ``Reading(value, ok=True)``; with a low battery, ``flags=("low_battery",)`` too
  (or :class:`MeterError`, by ``low_battery`` policy);
- a reading whose range differs from that of the previous reading is discarded (p. 27), and so is
  the same reply again within a measuring period (the meter had not measured anew): the meter's
  own auto-range change, read again after one measuring period (:meth:`T10A.read`; after ``retries``
  such changes in a row, or at once by :meth:`T10A.read_window`, ``ok=False,
  flags=("range_changed",)``). A change of fixed range the driver commands is governed by p. 7's
  wait instead, and a reply still in the old range is re-asked as stale;
- over range: in a fixed range (1–4) the value is read again in the next range up, until one holds
  it; beyond range 5 (or the meter's own auto range) ``Reading(ok=False, flags=("over_range",))`` or
  :class:`OverRange`, by ``over_range`` policy: never a plain number;
- after a fixed-range change the meter can repeat its previous value; a reply whose range digit is
  not the one asked for is re-asked, and after ``retries`` it is returned ``ok=False, flags=("stale",)``;
- head power off and EEPROM errors raise :class:`MeterError`; no reply raises DeviceTimeout; a bad
  BCC or garbage is resynchronised on the next STX and retried.

UNVERIFIED: the meter's response delay, flow control (none is used), and what tells the battery
digits 0 from 2 (and 1 from 3) apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from goniorig.drivers.base import Clock, ConfigError, HardwareFault, ProtocolError, Reading
from goniorig.drivers.konica import BAUD, BYTESIZE, PARITY, STOPBITS, KonicaLink  # noqa: F401  (the line settings)
from goniorig.drivers.t10a_codec import FrameError, decode_value, frame

#: error digits that are faults (KMSE A58U-CS.01.02E p. 27)
ERRORS = {
    "1": "receptor head power off (switch the meter off and on again)",
    "2": "EEPROM error 1",
    "3": "EEPROM error 2",
}
#: error digits of normal operation (p. 27); '5' is "measurement value over" (over range)
NORMAL = (" ", "7")
#: battery digits of a low battery (p. 27); '0' and '2' are normal
LOW_BATTERY = ("1", "3")
#: rig seconds between a change of the measurement conditions (the first command 10) and the first
#: reading under them (p. 7): 3 s in auto range, 1 s in a manual range
CONDITIONS_WAIT_AUTO_S = 3.0


#: … and 1 s after a change to a fixed range (p. 7)
RANGE_CHANGE_WAIT_S = 1.0
#: rig seconds between measurements (pp. 6, 26): a discarded reading is asked again after one
MEASURE_PERIOD_S = 0.5
#: the top of each fixed range (lx): four digits, range 1 to 29.99 lx … range 5 to 299,900 lx. The
#: meter's measuring range, 0.01 to 299,900 lx in five ranges, is Konica Minolta's T-10A specification;
#: the decade boundaries between them are UNVERIFIED against the communication specification
FULL_SCALE_LX = {k: 29.99 * 10 ** (k - 1) for k in range(1, 6)}
#: a head whose last value exceeded this fraction of a range's full scale starts in the next one
START_MARGIN = 0.9


class MeterError(HardwareFault):
    """The meter reports a fault it cannot measure through."""


class OverRange(MeterError):
    """The value is beyond the range in use (only raised with ``over_range="error"``)."""


@dataclass
class T10AConfig:
    """Settings of the meter and of how its answers are treated."""

    port: str
    heads: tuple[int, ...] = (0,)
    range: int = 0  # 0 auto, 1–5 fixed
    over_range: str = "flag"  # or "error"
    low_battery: str = "flag"  # or "error"
    timeout_s: float = 1.0  # wall seconds per reply
    retries: int = 3
    settle_after_mode_s: float = 0.5  # rig seconds after command 54 / 55

    def __post_init__(self) -> None:
        if not self.heads or any(not 0 <= h <= 29 for h in self.heads):
            raise ConfigError("T-10A heads must be 0–29")
        if self.range not in range(6):
            raise ConfigError("T-10A range must be 0 (auto) or 1–5")
        if self.over_range not in ("flag", "error") or self.low_battery not in ("flag", "error"):
            raise ConfigError("policies are 'flag' or 'error'")


class T10A:
    """One T-10A with one or more receptor heads."""

    #: the meter measures back to back (about every 500 ms) and a read returns the last completed
    #: measurement (KMSE A58U-CS.01.02E pp. 6, 26; back-to-back windows UNVERIFIED)
    free_running = True

    def __init__(self, config: T10AConfig, clock: Clock | None = None, transport=None):
        """``transport``: an open serial-like object instead of the port (:class:`drivers.konica.KonicaLink`)."""
        self.cfg = config
        self.clock = clock or Clock(1.0)
        self.link = KonicaLink(
            config.port, "T-10A", self.clock, config.timeout_s, config.retries, config.settle_after_mode_s, transport
        )
        self.hold = False
        self._last_value: dict[int, float | None] = {}  # head → its last value (inf: over range)
        self._range_in_use: dict[int, int] = {}  # head → the fixed range last asked of it
        self._last_range: dict[int, str] = {}  # head → the range digit of its last reply
        self._discarded: dict[int, tuple[float, str, str]] = {}  # head → (rig time, range, value) discarded

    @property
    def ser(self):
        return self.link.ser

    @property
    def retry_count(self) -> int:
        return self.link.retry_count

    @property
    def on_retry(self):
        return self.link.on_retry

    @on_retry.setter
    def on_retry(self, fn) -> None:
        self.link.on_retry = fn

    def open(self) -> T10A:
        """PC connection mode (command 54), then the measurement conditions set on every head (the
        first command 10, its reply discarded) and the specification's wait before readings."""
        self.link.open()
        try:
            self._last_range.clear()
            self._range_in_use.clear()
            for head in self.cfg.heads:
                self._set_conditions(head, self.cfg.range)
            self.clock.sleep(RANGE_CHANGE_WAIT_S if self.cfg.range else CONDITIONS_WAIT_AUTO_S)
        except BaseException:
            self.link.close()
            raise
        return self

    def close(self) -> None:
        self.link.close()

    def describe(self) -> dict:
        return {"driver": "t10a", "model": "Konica Minolta T-10A", "port": self.cfg.port, "heads": list(self.cfg.heads)}

    def __enter__(self) -> T10A:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def set_hold(self, hold: bool) -> None:
        """Hold or run every head (command 55 to head 99; no reply), then wait 500 ms."""
        self.link.set_hold(hold)
        self.hold = hold

    def read(self) -> Reading:
        """One illuminance reading from the first head."""
        return self.read_heads()[0]

    def read_window(self) -> Reading:
        """The first head's last completed measurement as the reply carries it, for a reader that
        places each reply in the meter's windows: a reading whose range changed is not read again (that
        would be a later window) but returned ``ok=False, flags=("range_changed",)``."""
        return self._read_head(self.cfg.heads[0], reread=False)

    def read_heads(self) -> list[Reading]:
        """A reading from every configured head, in turn."""
        return [self._read_head(h) for h in self.cfg.heads]

    def _read_head(self, head: int, reread: bool = True) -> Reading:
        """A reading of one head in the configured range; in a fixed range, a value over it is read
        again in the next range up (each change waits :data:`RANGE_CHANGE_WAIT_S` and discards the
        reply to the changed conditions), so that only a value beyond range 5 (or beyond the meter's
        own auto range) stays over range. A head whose last value was near the top of the configured
        range starts in the range that held it, so a bright region is not asked twice a point.
        ``reread``: a reading whose range changed is read again one period on (else returned flagged)."""
        asked = self._start_range(head)
        r = self._read_in(head, asked, reread)
        while "over_range" in r.flags and 0 < asked < 5:
            asked += 1
            self.link.note(f"T-10A head {head:02d}: over range in range {asked - 1}; re-reading in range {asked}")
            r = self._read_in(head, asked, reread)
        finer = self._finest_range(r.value) if r.ok and asked > self.cfg.range > 0 else asked
        if finer < asked:  # started high after a bright point: read again where the resolution is finest
            self.link.note(f"T-10A head {head:02d}: {r.value:g} lx fits range {finer}; re-reading there")
            r = self._read_in(head, finer, reread)
        self._last_value[head] = r.value if r.ok else (math.inf if "over_range" in r.flags else None)
        if "over_range" in r.flags and self.cfg.over_range == "error":
            raise OverRange(
                f"T-10A head {head:02d}: over range (range {r.range}, the meter's top)",
                device=f"T-10A head {head:02d}",
                bits=("over range",),
            )
        return r

    def _start_range(self, head: int) -> int:
        """The configured range, or a higher fixed one whose full scale holds the head's last value
        with a margin (:data:`START_MARGIN`); 0 for the meter's own auto range."""
        rng, last = self.cfg.range, self._last_value.get(head)
        while rng and last is not None and rng < 5 and last > START_MARGIN * FULL_SCALE_LX[rng]:
            rng += 1
        return rng

    def _finest_range(self, value: float) -> int:
        """The lowest range, at or above the configured one, whose full scale holds ``value`` with the
        margin (:data:`START_MARGIN`)."""
        return next((k for k in range(self.cfg.range, 5) if value <= START_MARGIN * FULL_SCALE_LX[k]), 5)

    def _set_conditions(self, head: int, rng: int) -> None:
        """Command 10 with CCF off and range ``rng`` (0 auto): its reply, measured under the previous
        conditions, is discarded (p. 7). The previous reading's range becomes the one commanded (a
        fixed range: the first reading in it is taken after the wait, and one still in the old range
        is re-asked as stale) or, in auto range, the reply's."""
        params = f"{1 if self.hold else 0}2{rng}0"
        f = self.link.exchange(
            frame(head, "10", params), f"head {head:02d}: set range {rng or 'auto'}", expect_long=True
        )
        self._last_range[head] = str(rng) if rng else f.payload[2]
        if rng:
            self._range_in_use[head] = rng

    def _change_range(self, head: int, rng: int) -> None:
        """New conditions (:meth:`_set_conditions`), then the specification's wait before readings
        under the new range."""
        self._set_conditions(head, rng)
        self.clock.sleep(RANGE_CHANGE_WAIT_S)

    def _read_in(self, head: int, asked: int, reread: bool = True) -> Reading:  # noqa: C901 (the T-10A's reply states, in the order of Konica's specification (ERR, battery, range, over-range, reread))
        """One reading of ``head`` with command 10 in range ``asked`` (0: auto); a fixed range other
        than the one in use is set first (:meth:`_change_range`). A reading whose range differs from
        the previous reading's is discarded (p. 27): read again one period on (``reread``, up to
        ``retries`` times) or returned flagged ``range_changed``."""
        if asked and self._range_in_use.get(head) not in (None, asked):
            self._change_range(head, asked)
        params = f"{1 if self.hold else 0}2{asked}0"
        for attempt in range(self.cfg.retries + 1):
            f = self.link.exchange(frame(head, "10", params), f"head {head:02d}: read (command 10)", expect_long=True)
            status, data = f.payload[:4], f.payload[4:]
            err, rng, battery = status[1], status[2], status[3]
            if err in ERRORS:
                raise MeterError(
                    f"T-10A head {head:02d}: {ERRORS[err]}", device=f"T-10A head {head:02d}", bits=(ERRORS[err],)
                )
            if err not in NORMAL and err != "5":
                raise ProtocolError(f"T-10A head {head:02d}: unknown error digit '{err}'")
            previous, self._last_range[head] = self._last_range.get(head), rng
            gone = self._discarded.get(head)
            if gone is not None and (self.clock.now() - gone[0] >= MEASURE_PERIOD_S or gone[1:] != (rng, data[:6])):
                del self._discarded[head]  # a new measurement since
                gone = None
            if asked and rng != str(asked):
                if attempt < self.cfg.retries:
                    self.link.retried(f"T-10A head {head:02d}: range {rng} in the reply, {asked} asked; re-asking")
                    self.clock.sleep(MEASURE_PERIOD_S)
                    continue
                return Reading(float("nan"), ok=False, flags=("stale",), t=self.clock.now(), range=rng)
            if (previous is not None and rng != previous) or gone is not None:
                # the range changed: discard (p. 27); or the same reply again within a measuring
                # period of one discarded, before the meter measured anew
                if gone is None:
                    self._discarded[head] = (self.clock.now(), rng, data[:6])
                if reread and attempt < self.cfg.retries:
                    why = "the discarded reading again" if gone is not None else f"range {previous} -> {rng}"
                    self.link.note(f"T-10A head {head:02d}: {why}; reading discarded, read again")
                    self.clock.sleep(MEASURE_PERIOD_S)
                    continue
                return Reading(float("nan"), ok=False, flags=("range_changed",), t=self.clock.now(), range=rng)
            flags = ("low_battery",) if battery in LOW_BATTERY else ()
            if flags and self.cfg.low_battery == "error":
                raise MeterError(
                    f"T-10A head {head:02d}: battery low", device=f"T-10A head {head:02d}", bits=("low battery",)
                )
            if asked:
                self._range_in_use[head] = asked
            if err == "5":
                return Reading(float("nan"), ok=False, flags=("over_range", *flags), t=self.clock.now(), range=rng)
            try:
                value = decode_value(data[:6])
            except FrameError as exc:
                raise ProtocolError(f"T-10A head {head:02d}: {exc}") from None
            if value is None:
                return Reading(float("nan"), ok=False, flags=("no_value", *flags), t=self.clock.now(), range=rng)
            return Reading(float(value), ok=True, flags=flags, t=self.clock.now(), range=rng)
        raise AssertionError("unreachable")


def open_from_config(section, ctx) -> T10A:
    """A T-10A from a rig's ``[photometer]`` section (driver "t10a"), opened in PC mode."""
    rng = 0 if section.range == "auto" else int(section.range)
    meter = T10A(
        T10AConfig(
            ctx.port or section.port,
            heads=(section.head,),
            range=rng,
            over_range=section.range_policy,
            low_battery=section.low_battery,
            timeout_s=section.timeout_s,
            retries=section.retries,
        ),
        clock=ctx.clock,
        transport=ctx.transport,
    )
    meter.on_retry = ctx.on_retry
    meter.link.on_note = ctx.on_note
    return meter.open()
