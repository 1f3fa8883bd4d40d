"""A Konica Minolta CL-200A chroma meter emulator on a pseudo-terminal, backed by ``sim.world``.

The family's framing, modes and faults (:mod:`sim.konica`); the CL-200A's own commands (from
public implementations such as MasashiSode/cl200a_controller, UNVERIFIED against KMSE
A32T-CS.01.01E): 40 ``"10  "`` (EXT mode; a short reply,
error '4' unless the meter is held), 40 ``"21  "`` to head 99 (take one measurement; no reply), and
the reads of the held measurement: 01 X·Y·Z, 02 Ev·x·y, 03 Ev·u′·v′, 08 Ev·T_cp·Δuv.

A measurement: Ev as the world's meter shows it (noise, lag, resolution), and the chromaticity the
luminaire sends towards the meter (``World.true_chromaticity``) with the meter's colour noise —
σ(u′v′) = ``uv_noise`` in each coordinate at ≥ ``uv_noise_ref_lx``, growing as √(ref/Ev) below
it (a model) — shown to 4 digits. Below ``low_luminance_lx`` the chromaticity is not given
(error '6'); a T_cp outside 1563–100 000 K or |Δuv| > 0.05 gives error '7' (a model).
"""

from __future__ import annotations

import math

import numpy as np

from goniorig.drivers.t10a_codec import encode_value, frame, long_frame
from goniorig.sim.konica import KonicaEmulator
from goniorig.sim.world import World


def uv_prime_to_xy(u: float, v: float) -> tuple[float, float]:
    """CIE 1931 (x, y) of CIE 1976 (u′, v′): x = 9u′/(6u′ − 16v′ + 12), y = 4v′/(6u′ − 16v′ + 12)."""
    d = 6 * u - 16 * v + 12
    return 9 * u / d, 4 * v / d


def cct_duv(u: float, v: float) -> tuple[float, float]:
    """(T_cp in K, Δuv) of a CIE 1976 (u′, v′) chromaticity (Ohno 2013 on CIE 1960 uv = (u′, 2v′/3))."""
    import colour  # deferred: would load colour

    t, d = colour.uv_to_CCT(np.array([u, v / 1.5]), method="Ohno 2013")
    return float(t), float(d)


class CL200AEmulator(KonicaEmulator):
    """One CL-200A (head 00 by default) on a pty; a context manager."""

    name = "cl200a-emulator"

    def __init__(
        self,
        world: World,
        uv_noise: float = 0.0001,
        uv_noise_ref_lx: float = 50.0,
        low_luminance_lx: float = 5.0,
        seed: int = 0,
        **family,
    ):
        """``family``: heads, faults, wire_time, check_baud (:class:`sim.konica.KonicaEmulator`)."""
        super().__init__(world, **family)
        self.uv_noise = uv_noise
        self.uv_noise_ref_lx = uv_noise_ref_lx
        self.low_luminance_lx = low_luminance_lx
        self.colour_rng = np.random.default_rng(np.random.SeedSequence([seed, 200]))
        self.ext_mode = False
        self.held: dict | None = None  # the last measurement: ev, over, u, v (None: no colour)
        self.measurements = 0
        self.truth: list[dict] = []  # the true chromaticity of every measurement (for tests)

    def start(self) -> CL200AEmulator:
        # colour-science is imported and its Planckian tables built before the first request, so
        # that a reply never waits for them
        cct_duv(*self.world.luminaire.chromaticity(np.array([0.0, 0.0, -1.0])))
        return super().start()

    def command(self, f, now: float) -> None:
        if f.cmd == "40" and f.head == 99 and f.payload[:2] == "21":
            if self.ext_mode:
                self._measure(now)
            return
        if f.head not in self.heads:
            return
        if f.cmd == "40" and f.payload[:2] == "10":
            self.ext_mode = self.hold
            err, battery = self.status_digits(False)
            if err == " " and not self.hold:
                err = "4"  # EXT mode needs the hold first
            self.reply(frame(f.head, "40", f"{1 if self.hold else 0}{err} {battery}"))
        elif f.cmd in ("01", "02", "03", "08"):
            self.reply(self._values(f.head, f.cmd))

    def _measure(self, now: float) -> None:
        sample = self.world.read_meter()
        ev = sample.lux
        u = v = None
        true_uv = self.world.true_chromaticity(now)
        if ev >= self.low_luminance_lx:
            sigma = self.uv_noise * math.sqrt(max(1.0, self.uv_noise_ref_lx / ev))
            du, dv = self.colour_rng.normal(0.0, sigma, 2)
            u, v = true_uv[0] + du, true_uv[1] + dv
        self.held = {"ev": ev, "over": sample.over_range, "u": u, "v": v}
        self.measurements += 1
        self.truth.append({"t": now, "u_prime": true_uv[0], "v_prime": true_uv[1], "lux": sample.true_lux})

    def _values(self, head: int, cmd: str) -> bytes:
        m = self.held
        over = m is not None and m["over"]
        err, battery = self.status_digits(over)
        if err == " " and not self.ext_mode:
            err = "4"
        values: list[float | None] = [None, None, None]
        if m is not None and err == " ":
            ev, u, v = m["ev"], m["u"], m["v"]
            if u is None:
                err = "6"  # low luminance: no chromaticity
                values = [ev, None, None]
            else:
                x, y = uv_prime_to_xy(u, v)
                if cmd == "02":
                    values = [ev, x, y]
                elif cmd == "03":
                    values = [ev, u, v]
                elif cmd == "01":
                    values = [x * ev / y, ev, (1 - x - y) * ev / y]
                else:
                    t, d = cct_duv(u, v)
                    if not (1563.0 <= t <= 100_000.0 and abs(d) <= 0.05):
                        err, values = "7", [ev, None, None]
                    else:
                        values = [ev, t, d]
        status = f"{1 if self.hold else 0}{err}{'1' if m else '0'}{battery}"
        data = "".join(encode_value(x) for x in values)  # 4 significant digits, as the meter shows them
        return long_frame(head, cmd, status, data)
