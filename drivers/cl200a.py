"""Konica Minolta CL-200A chroma meter over RS-232/USB: the T-10A's sibling ("CL-200A Communication
Specifications", KMSE A32T-CS.01.01E, as public implementations such as MasashiSode/cl200a_controller
use it).

Same line (9600 baud 7E1), framing and BCC as the T-10A (:mod:`drivers.konica`), same 6-character
value fields (±MMMM × 10^(E−4)). Sequence, from the public implementations:

1. command 54 ``"1   "`` (PC connection mode), wait 500 ms;
2. command 55 to head 99 ``"1  0"`` (hold; no reply), wait 500 ms;
3. command 40 ``"10  "`` to head 00 (EXT mode; a short reply; error digit '4' means the hold did
   not take: hold again and repeat);
4. per reading: command 40 ``"21  "`` to head 99 (take one measurement; no reply), wait for it
   (``measure_s``, 500 ms), then read the held measurement as Ev·x·y (02), Ev·u′·v′ (03) and
   Ev·T_cp·Δuv (08), each a long reply with three values; XYZ (01) is read on request.

Status digits of a reply: [0] hold, [1] error (' ' normal; '1' receptor head power off, '2'/'3'
EEPROM errors: a hardware fault; '4' EXT mode error; '5' over range; '6' low luminance: the
chromaticity is unreliable; '7' T_cp/Δuv out of range), [2] range, [3] battery ('1' low).

What is returned: ``Reading(Ev, ok, flags, extra=...)`` where ``extra`` holds the colour of the
same measurement: ``x``, ``y``, ``u_prime``, ``v_prime``, ``cct_k``, ``duv``. Over range gives
``ok=False`` (never a number); low luminance keeps Ev good and leaves the colour out (flag
``low_luminance``); T_cp/Δuv out of range leaves those two out (flag ``cct_out_of_range``).

Sources: MasashiSode/cl200a_controller (``cl200a_utils.py``, ``cl200a.py``) and the
maslyankov/luxmeters-py code it derives from; they are one lineage, not independent.
UNVERIFIED (the Konica document KMSE A32T-CS.01.01E was not available): the meaning of the
read parameters ``"1200"`` (sent as they send them), whether command 40 "21" to head 99 never
replies, the time a measurement takes, how T_cp and Δuv fields are normalised, and the XYZ
command's parameters.
"""

from __future__ import annotations

from dataclasses import dataclass

from goniorig.drivers.base import Clock, ConfigError, HardwareFault, ProtocolError, Reading
from goniorig.drivers.konica import KonicaLink
from goniorig.drivers.t10a_codec import FrameError, decode_value, frame

READ_PARAMS = "1200"  # as the public implementations send them (UNVERIFIED meaning)
HARDWARE = {
    "1": "receptor head power off (switch the meter off and on again)",
    "2": "EEPROM error 1",
    "3": "EEPROM error 2",
}


class MeterError(HardwareFault):
    """The chroma meter reports a fault it cannot measure through."""


@dataclass
class CL200AConfig:
    port: str
    head: int = 0
    low_battery: str = "flag"  # or "error"
    timeout_s: float = 1.0
    retries: int = 3
    measure_s: float = 0.5  # rig seconds between "take a measurement" and reading it (UNVERIFIED)

    def __post_init__(self) -> None:
        if not 0 <= self.head <= 29:
            raise ConfigError("CL-200A head must be 0–29")
        if self.low_battery not in ("flag", "error"):
            raise ConfigError("low_battery is 'flag' or 'error'")


class CL200A:
    """One CL-200A receptor head: illuminance and chromaticity of one held measurement per reading."""

    def __init__(self, config: CL200AConfig, clock: Clock | None = None, transport=None):
        """``transport``: an open serial-like object instead of the port (:class:`drivers.konica.KonicaLink`)."""
        self.cfg = config
        self.clock = clock or Clock(1.0)
        self.link = KonicaLink(
            config.port, "CL-200A", self.clock, config.timeout_s, config.retries, transport=transport
        )

    @property
    def retry_count(self) -> int:
        return self.link.retry_count

    def open(self) -> CL200A:
        self.link.open()
        try:
            self._ext_mode()
        except BaseException:
            self.link.close()
            raise
        return self

    def close(self) -> None:
        self.link.close()

    def describe(self) -> dict:
        return {"driver": "cl200a", "model": "Konica Minolta CL-200A", "port": self.cfg.port, "head": self.cfg.head}

    def __enter__(self) -> CL200A:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def _ext_mode(self) -> None:
        """Hold, then EXT mode (command 40 "10"); an EXT-mode error ('4') holds again, once."""
        for attempt in range(2):
            self.link.set_hold(True)
            f = self.link.exchange(frame(self.cfg.head, "40", "10  "), "EXT mode (command 40)", expect_long=False)
            err = f.payload[1] if len(f.payload) > 1 else " "
            if err in HARDWARE:
                raise self._fault(HARDWARE[err])
            if err != "4":
                return
            if attempt == 0:
                self.link.retried("CL-200A EXT mode: error 4 (hold not set); holding again")
        raise ProtocolError("CL-200A refused EXT mode twice (error 4: the hold did not take)")

    def _fault(self, what: str) -> MeterError:
        return MeterError(f"CL-200A head {self.cfg.head:02d}: {what}", device="CL-200A", bits=(what,))

    def _read(self, cmd: str, what: str) -> tuple[str, list]:
        """(status, [three values]) of a read command on the held measurement."""
        f = self.link.exchange(frame(self.cfg.head, cmd, READ_PARAMS), f"{what} (command {cmd})", expect_long=True)
        status, data = f.payload[:4], f.payload[4:]
        err = status[1]
        if err in HARDWARE:
            raise self._fault(HARDWARE[err])
        if err not in " 4567":
            raise ProtocolError(f"CL-200A: unknown error digit '{err}' in the reply to command {cmd}")
        try:
            values = [decode_value(data[k : k + 6]) for k in (0, 6, 12)]
        except FrameError as exc:
            raise ProtocolError(f"CL-200A command {cmd}: {exc}") from None
        return status, values

    def measure(self) -> None:
        """Take one measurement (command 40 "21" to head 99; no reply) and wait for it."""
        self.link.send(frame(99, "40", "21  "))
        self.clock.sleep(self.cfg.measure_s)

    def read(self) -> Reading:
        """Measure once; Ev (lx) with the measurement's chromaticity, CCT and Δuv in ``extra``."""
        self.measure()
        status, (ev, x, y) = self._read("02", "read Ev, x, y")
        err, rng, battery = status[1], status[2], status[3]
        if err == "4":  # the meter left EXT mode (e.g. power cycled): enter it again, measure again
            self.link.retried("CL-200A: EXT mode lost (error 4); entering it again")
            self._ext_mode()
            self.measure()
            status, (ev, x, y) = self._read("02", "read Ev, x, y")
            err, rng, battery = status[1], status[2], status[3]
        flags: list[str] = []
        if battery == "1":
            if self.cfg.low_battery == "error":
                raise self._fault("battery low")
            flags.append("low_battery")
        t = self.clock.now()
        if err == "5" or ev is None:
            return Reading(float("nan"), ok=False, flags=("over_range" if err == "5" else "no_value", *flags), t=t)
        extra: dict[str, float] = {}
        if err == "6" or x is None or y is None:
            flags.append("low_luminance")  # Ev is good; its chromaticity is not to be used
        else:
            _, (_, u, v) = self._read("03", "read Ev, u', v'")
            cstatus, (_, cct, duv) = self._read("08", "read Ev, Tcp, duv")
            extra = {"x": float(x), "y": float(y)}
            if u is not None and v is not None:
                extra |= {"u_prime": float(u), "v_prime": float(v)}
            if cstatus[1] == "7" or cct is None or duv is None:
                flags.append("cct_out_of_range")
            else:
                extra |= {"cct_k": float(cct), "duv": float(duv)}
        return Reading(float(ev), ok=True, flags=tuple(flags), t=t, range=rng, extra=extra or None)

    def read_xyz(self) -> tuple[float, float, float] | None:
        """Tristimulus X, Y, Z of a new measurement (command 01); None if the meter gives none."""
        self.measure()
        status, (x, y, z) = self._read("01", "read X, Y, Z")
        if status[1] == "5" or None in (x, y, z):
            return None
        return float(x), float(y), float(z)


def open_from_config(section, ctx) -> CL200A:
    """A CL-200A from a rig's ``[photometer]`` section (driver "cl200a"), opened in EXT mode."""
    meter = CL200A(
        CL200AConfig(
            ctx.port or section.port,
            head=section.head,
            low_battery=section.low_battery,
            timeout_s=section.timeout_s,
            retries=section.retries,
        ),
        clock=ctx.clock,
        transport=ctx.transport,
    )
    meter.link.on_retry = ctx.on_retry
    meter.link.on_note = ctx.on_note
    return meter.open()
