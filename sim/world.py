"""The simulated scene and its clock: the arm, the servos' motion, the meter's optics, the luminaire.

Everything is computed on demand from the rig clock (``drivers.base.Clock``, which may run faster
than real time), so no simulation thread is needed and a seed gives the same readings.

Geometry (docs/reference.md, Conventions): the world has z up; the luminaire's photometric centre sits at the rig centre
plus the luminaire's ``offset_m``. The meter rides an arm of radius ``distance_m`` about the rig
centre: at arm angles (C, γ) it is at ``distance_m · (sinγ cosC, sinγ sinC, −cosγ)`` and faces the
rig centre. The meter sees E = I(û)·cos θᵢ / |p − centre|² (the luminaire computes it; a disk does
its near field exactly), plus ambient light, with relative and absolute noise, a first-order
response time, range and display resolution.

Servos: each has a trapezoidal profile from its Profile Velocity and Acceleration registers, a
damped settling oscillation after the profile, encoder noise on read-back, and gear backlash
between the shaft (what the encoder sees) and the arm (where the meter really is).

Axis mechanics map shaft ticks to arm degrees:
    angle = zero_offset_deg + direction · (ticks − 2048) · 360 / (4096 · gear_ratio).
"""

from __future__ import annotations

import copy
import math
import threading
from dataclasses import dataclass, field

import numpy as np

from goniorig.drivers.base import Clock
from goniorig.drivers.dxl_units import (  # noqa: F401  (re-exported for the emulator)
    CENTRE_TICK,
    RPM2_PER_UNIT,
    RPM_PER_UNIT,
    TICKS_PER_REV,
    angle_to_ticks,
    ticks_to_angle,
)
from goniorig.sim.luminaires import Luminaire, WarnSpot, direction


def velocity_ticks_per_s(units: int) -> float:
    """Profile Velocity register → ticks/s (0.229 rev/min per unit)."""
    return units * RPM_PER_UNIT / 60.0 * TICKS_PER_REV


def acceleration_ticks_per_s2(units: int) -> float:
    """Profile Acceleration register → ticks/s² (214.577 rev/min² per unit)."""
    return units * RPM2_PER_UNIT / 3600.0 * TICKS_PER_REV


@dataclass
class AxisMechanics:
    """The physical link between one servo and one arm axis."""

    servo_id: int
    zero_offset_deg: float = 0.0
    gear_ratio: float = 1.0
    direction: int = 1
    backlash_deg: float = 0.0
    start_deg: float | None = None

    def to_deg(self, ticks: float) -> float:
        return ticks_to_angle(ticks, self.zero_offset_deg, self.direction, self.gear_ratio)

    def to_ticks(self, deg: float) -> float:
        return angle_to_ticks(deg, self.zero_offset_deg, self.direction, self.gear_ratio)


@dataclass
class ServoDynamics:
    """How a servo moves and settles (its own physics, not the registers)."""

    max_velocity_units: int = 200  # used when Profile Velocity is 0 ("infinite"), ≈ 46 rpm
    max_acceleration_ticks_s2: float = 2.0e5  # used when Profile Acceleration is 0
    settle_amplitude_ticks: float = 3.0  # overshoot at the end of a profile
    settle_tau_s: float = 0.02
    settle_freq_hz: float = 25.0
    encoder_noise_ticks: float = 0.3


class ServoMotion:
    """One servo shaft's position in ticks as a function of rig time.

    The segments before the present one are kept (the last ``HISTORY``), so that the position at a
    past time is the one the shaft really had then: a meter that integrates over a window which
    began before the latest move sees the path the arm took.
    """

    HISTORY = 64

    def __init__(self, ticks: float, dyn: ServoDynamics):
        self.past: list[ServoMotion] = []  # earlier segments, oldest first
        self.dyn = dyn
        self.p0 = float(ticks)
        self.goal = float(ticks)
        self.t0 = 0.0
        self.v = 1.0
        self.a = 1.0
        self.t_acc = 0.0
        self.t_total = 0.0
        self.sign = 1.0
        self.last_dir = 1.0
        self.frozen_at: float | None = None
        self.profile_type = 0x00

    def start(self, goal: float, t: float, v_units: int, a_units: int) -> None:
        """Begin a trapezoidal profile from the present position to ``goal`` at rig time t."""
        here = self.position(t)
        self._keep()
        self.frozen_at = None
        self.p0, self.goal, self.t0 = here, float(goal), t
        dist = abs(self.goal - here)
        self.sign = 1.0 if self.goal >= here else -1.0
        if dist > 0:
            self.last_dir = self.sign
        v = velocity_ticks_per_s(v_units or self.dyn.max_velocity_units)
        a = acceleration_ticks_per_s2(a_units) if a_units else self.dyn.max_acceleration_ticks_s2
        self.v, self.a = v, a
        t_acc = v / a
        if dist <= v * t_acc:  # triangular
            self.t_acc = math.sqrt(dist / a)
            self.t_total = 2 * self.t_acc
            self.profile_type = 0x20
        else:
            self.t_acc = t_acc
            self.t_total = 2 * t_acc + (dist - v * t_acc) / v
            self.profile_type = 0x30 if a_units else 0x10
        if v_units == 0:
            self.profile_type = 0x00

    def freeze(self, t: float) -> None:
        """Stop where it is (torque off or a shutdown)."""
        here = self.position(t)
        self._keep()
        self.p0 = self.goal = here
        self.t0, self.t_total, self.t_acc = t, 0.0, 0.0
        self.frozen_at = t

    def _keep(self) -> None:
        """Remember the segment that is ending (its own history is not copied)."""
        seg = copy.copy(self)
        seg.past = []
        self.past.append(seg)
        del self.past[: -self.HISTORY]

    def _profile(self, tau: float) -> tuple[float, float]:
        """(distance along the move, speed) at time tau into the profile."""
        a, ta, tt = self.a, self.t_acc, self.t_total
        vp = a * ta
        if tau <= 0:
            return 0.0, 0.0
        if tau < ta:
            return 0.5 * a * tau * tau, a * tau
        if tau < tt - ta:
            return 0.5 * a * ta * ta + vp * (tau - ta), vp
        if tau < tt:
            r = tt - tau
            total = a * ta * ta + vp * (tt - 2 * ta)
            return total - 0.5 * a * r * r, a * r
        total = a * ta * ta + vp * (tt - 2 * ta)
        return total, 0.0

    def position(self, t: float) -> float:
        """Shaft position (ticks, unquantised) at rig time t."""
        return self.state(t)[0]

    def positions(self, times) -> np.ndarray:
        """Shaft positions (ticks, unquantised) at many rig times at once: :meth:`position` of each,
        vectorised (a meter window's path is hundreds of times). Each time takes the segment that
        was under way then, as :meth:`state` does."""
        t = np.asarray(times, dtype=float)
        if not self.past or (t.size and t.min() >= self.t0):  # all in the present segment (the usual)
            return self._own_positions(t)
        segs = [*self.past, self]
        starts = np.array([s.t0 for s in segs])
        which = np.maximum(np.searchsorted(starts, t, side="right") - 1, 0)
        out = np.empty(t.shape)
        for k in np.unique(which):
            sel = which == k
            out[sel] = segs[k]._own_positions(t[sel])
        return out

    def _own_positions(self, t: np.ndarray) -> np.ndarray:
        """This segment's positions at ``t`` (its own formula, however early t is)."""
        tau = t - self.t0
        if self.frozen_at is not None:
            return np.full(tau.shape, self.goal)
        a, ta, tt = self.a, self.t_acc, self.t_total
        dt = tau - tt
        dyn = self.dyn
        if abs(self.goal - self.p0) > 0.5:
            w = 2 * math.pi * dyn.settle_freq_hz
            env = dyn.settle_amplitude_ticks * np.exp(-np.maximum(dt, 0.0) / dyn.settle_tau_s)
            settled = self.goal + self.sign * env * np.cos(w * dt)
        else:
            settled = np.full(tau.shape, self.goal)
        if tau.size and tau.min() >= tt and tau.min() >= 0:  # all after the profile (a window at rest)
            return settled
        vp = a * ta
        total = a * ta * ta + vp * (tt - 2 * ta)
        r = tt - tau
        d = np.select(
            [tau <= 0, tau < ta, tau < tt - ta, tau < tt],
            [0.0, 0.5 * a * tau * tau, 0.5 * a * ta * ta + vp * (tau - ta), total - 0.5 * a * r * r],
            total,
        )
        out = self.p0 + self.sign * d
        out = np.where(tau < tt, out, settled)
        if tt == 0 and self.goal == self.p0:
            out = np.where(tau >= 0, self.goal, out)
        return out

    def state(self, t: float) -> tuple[float, float, bool]:
        """(position ticks, velocity ticks/s, profile ongoing) at rig time t (an earlier segment's, for a past t)."""
        if t < self.t0 and self.past:
            for seg in reversed(self.past):
                if seg.t0 <= t:
                    return seg.state(t)
            return self.past[0].state(t)
        tau = t - self.t0
        if self.frozen_at is not None or self.t_total == 0 and tau >= 0 and self.goal == self.p0:
            return self.goal, 0.0, False
        if tau < self.t_total:
            d, v = self._profile(tau)
            return self.p0 + self.sign * d, self.sign * v, True
        dt = tau - self.t_total
        dyn = self.dyn
        w = 2 * math.pi * dyn.settle_freq_hz
        env = dyn.settle_amplitude_ticks * math.exp(-dt / dyn.settle_tau_s) if abs(self.goal - self.p0) > 0.5 else 0.0
        e = env * math.cos(w * dt)
        de = -env * (math.cos(w * dt) / dyn.settle_tau_s + w * math.sin(w * dt))
        return self.goal + self.sign * e, self.sign * de, False


@dataclass
class MeterOptics:
    """The illuminance meter as the world sees it."""

    response_s: float = 0.05  # first-order time constant
    noise_rel: float = 0.005  # relative standard deviation
    noise_abs_lx: float = 0.01
    max_lx: float = 99_990.0  # over range above this
    significant_digits: int = 4  # display resolution
    ambient_lx: float = 0.05  # room light reaching the meter
    stray_fraction: float = 0.0  # uniform reflected light: fraction of Φ/(4π d²)
    #: what the meter reads per lux at its head: its calibration and spectral mismatch errors
    #: for this luminaire ((1 + e_cal)(1 + e_spectral); 1 for an exact meter)
    gain: float = 1.0
    #: a T-10A's error per range (its amplifier's): a reading in range k is (1 + error[k]) times
    #: what it would be (sim.t10a); none by default
    range_errors: dict[int, float] = field(default_factory=dict)


@dataclass
class Electrical:
    """The luminaire's supply: stable input power, and how it warms up."""

    power_w: float = 12.0
    voltage_v: float = 230.0
    power_factor: float = 0.95
    frequency_hz: float = 50.0
    warmup_power_rel: float = 0.02  # power starts 2 % high
    warmup_flux_rel: float = 0.03  # light starts 3 % high (LEDs dim as they warm)
    warmup_tau_s: float = 600.0


@dataclass
class WorldConfig:
    """Everything the simulated scene needs; the defaults are the default simulated rig."""

    distance_m: float = 1.0
    axes: dict[str, AxisMechanics] = field(
        default_factory=lambda: {
            "azimuth": AxisMechanics(servo_id=1, zero_offset_deg=0.0, start_deg=0.0),  # extended mode (4)
            "elevation": AxisMechanics(servo_id=2, zero_offset_deg=90.0, start_deg=0.0),
        }
    )
    servo: ServoDynamics = field(default_factory=ServoDynamics)
    meter: MeterOptics = field(default_factory=MeterOptics)
    electrical: Electrical = field(default_factory=Electrical)


@dataclass(frozen=True)
class MeterSample:
    """What the meter shows (lagged, noisy, rounded), whether it is over range, and the true E at the meter now."""

    lux: float
    over_range: bool
    true_lux: float
    t: float


class World:
    """The scene: holds the servos' motion and answers what the meter sees, at the clock's time."""

    def __init__(
        self,
        luminaire: Luminaire | None = None,
        config: WorldConfig | None = None,
        clock: Clock | None = None,
        seed: int = 0,
    ):
        self.luminaire = luminaire or WarnSpot(flux_lm=1000.0, s=8.0)
        self.config = config or WorldConfig()
        self.clock = clock or Clock(1.0)
        # separate streams: the meter's noise must not depend on how often the encoders were polled
        # (which depends on the machine's timing), so that a seed gives the same readings
        enc, met = np.random.SeedSequence(seed).spawn(2)
        self.rng = np.random.default_rng(enc)
        self.meter_rng = np.random.default_rng(met)
        self.lock = threading.RLock()
        self.motion: dict[int, ServoMotion] = {}
        self.mech_by_id: dict[int, AxisMechanics] = {}
        for mech in self.config.axes.values():
            start = mech.to_ticks(mech.start_deg) if mech.start_deg is not None else CENTRE_TICK
            self.motion[mech.servo_id] = ServoMotion(start, self.config.servo)
            self.mech_by_id[mech.servo_id] = mech
        self._meter_value: float | None = None
        self._meter_t = 0.0
        self.light_on = True  # the luminaire's switch (dark readings)
        self.baffle = False  # a baffle between luminaire and head: the direct light shadowed (stray stays)

    # ------------------------------------------------------------------ servos
    def servo_state(self, servo_id: int, t: float | None = None) -> tuple[float, float, bool]:
        """(position ticks, velocity ticks/s, profile ongoing) of a servo."""
        with self.lock:
            return self.motion[servo_id].state(self.clock.now() if t is None else t)

    def encoder_ticks(self, servo_id: int) -> int:
        """What the servo's encoder reads now: the shaft position with encoder noise, quantised."""
        with self.lock:
            pos = self.motion[servo_id].position(self.clock.now())
            return int(round(pos + self.rng.normal(0.0, self.config.servo.encoder_noise_ticks)))

    def arm_deg(self, servo_id: int, t: float | None = None) -> float:
        """Where the arm really is on this servo's axis (deg), backlash included."""
        with self.lock:
            m = self.motion[servo_id]
            return self._arm_of_ticks(servo_id, m.position(self.clock.now() if t is None else t))

    def arm_path_deg(self, servo_id: int, times) -> np.ndarray:
        """Where the arm really was on this servo's axis (deg) at each of ``times``: :meth:`arm_deg`
        vectorised (the backlash side is the servo's latest direction, as there)."""
        with self.lock:
            return self._arm_of_ticks(servo_id, self.motion[servo_id].positions(times))

    def _arm_of_ticks(self, servo_id: int, ticks):
        """The arm's angle (deg) for shaft positions ``ticks`` (a number or an array): the axis
        mapping, and the backlash on the side of the servo's latest direction."""
        m, mech = self.motion[servo_id], self.mech_by_id.get(servo_id)
        if mech is None:
            return ticks * 360.0 / TICKS_PER_REV
        return mech.to_deg(ticks) - mech.direction * m.last_dir * 0.5 * mech.backlash_deg

    # ------------------------------------------------------------------ optics
    def meter_angles(self, t: float | None = None) -> tuple[float, float]:
        """The meter's true arm angles (C, γ) in degrees."""
        ax = self.config.axes
        return self.arm_deg(ax["azimuth"].servo_id, t), self.arm_deg(ax["elevation"].servo_id, t)

    def flux_factor(self, t: float | None = None) -> float:
        """Warm-up drift of the light output: 1 + a·exp(−t/τ) (an array of times gives an array)."""
        e = self.config.electrical
        tt = self.clock.now() if t is None else t
        exp = np.exp if isinstance(tt, np.ndarray) else math.exp
        return 1.0 + e.warmup_flux_rel * exp(-tt / e.warmup_tau_s)

    def emitted_flux(self, t: float | None = None) -> float:
        """The luminaire's total flux (lm) at rig time t: its intensity integrated over the sphere, with warm-up."""
        return self.luminaire.integrated_flux() * self.flux_factor(t)

    def illuminance_at(self, c_deg: float, gamma_deg: float, t: float | None = None) -> float:
        """True illuminance (lx) at a meter placed at arm angles (C, γ), facing the rig centre."""
        d = self.config.distance_m
        u = direction(c_deg, gamma_deg)
        mo = self.config.meter
        if not self.light_on:
            return mo.ambient_lx
        factor = self.flux_factor(t)
        e = 0.0 if self.baffle else float(self.luminaire.illuminance(u * d, -u)) * factor
        return e + mo.ambient_lx + self.stray_lx() * factor

    def stray_lx(self) -> float:
        """The luminaire's own light reflected to the meter by the room (lx, the stabilised lamp's):
        ``stray_fraction`` · Φ / (4π d²), the same in every direction; none with the light off."""
        d = self.config.distance_m
        return self.config.meter.stray_fraction * self.luminaire.flux_lm / (4 * math.pi * d * d)

    def chromaticity_at(self, c_deg: float, gamma_deg: float) -> tuple[float, float]:
        """True (u′, v′) of the light reaching a meter at arm angles (C, γ) (from the luminaire's centre)."""
        u = direction(c_deg, gamma_deg)
        v = u * self.config.distance_m - self.luminaire.centre
        uv = self.luminaire.chromaticity(v / np.linalg.norm(v))
        return float(uv[0]), float(uv[1])

    def true_chromaticity(self, t: float | None = None) -> tuple[float, float]:
        """True (u′, v′) at the meter where the arm really is now."""
        return self.chromaticity_at(*self.meter_angles(t))

    def true_illuminance(self, t: float | None = None) -> float:
        """True illuminance (lx) at the meter where the arm really is now."""
        c, g = self.meter_angles(t)
        return self.illuminance_at(c, g, t)

    def read_meter(self) -> MeterSample:
        """A meter reading now: the response-lagged truth, with noise, range and display resolution.

        The first-order response is integrated over the last 15 time constants only (older history
        has decayed below 1e-6), in steps of τ/4, with the truth evaluated for all steps at once.
        """
        with self.lock:
            t = self.clock.now()
            mo = self.config.meter
            tau = mo.response_s
            if self._meter_value is None or tau <= 0:
                self._meter_value = self.true_illuminance(t)
            else:
                t0, v = self._meter_t, self._meter_value
                if t - t0 > 15 * tau:  # forgotten: start from the truth 15 τ ago
                    t0 = t - 15 * tau
                    v = self.true_illuminance(t0)
                n = max(1, int(math.ceil((t - t0) / (tau / 4))))
                times = t0 + (t - t0) * np.arange(1, n + 1) / n
                truth = self.illuminance_series(times)
                alpha = 1.0 - math.exp(-((t - t0) / n) / tau)
                for e in truth:
                    v += alpha * (e - v)
                self._meter_value = v
            self._meter_t = t
            seen = self._meter_value * mo.gain
            noisy = seen * (1 + self.meter_rng.normal(0, mo.noise_rel)) + self.meter_rng.normal(0, mo.noise_abs_lx)
            shown = _round_sig(noisy, mo.significant_digits)
            return MeterSample(lux=shown, over_range=noisy > mo.max_lx, true_lux=self.true_illuminance(t), t=t)

    def window_illuminance(self, t0: float, t1: float, step_s: float = 0.005) -> float:
        """The mean true illuminance (lx) at the meter over [t0, t1] (rig s), along the arm's real path:
        what a meter that integrates over its measurement window sees (midpoint rule, ≤ ``step_s``)."""
        n = max(4, int(math.ceil((t1 - t0) / step_s)))
        times = t0 + (t1 - t0) * (np.arange(n) + 0.5) / n
        with self.lock:
            return float(np.mean(self.illuminance_series(times)))

    def read_window(self, t0: float, t1: float) -> MeterSample:
        """A reading of a meter that integrates over [t0, t1]: the window's mean, noise, display resolution."""
        mo = self.config.meter
        with self.lock:
            mean = self.window_illuminance(t0, t1)
            seen = mean * mo.gain
            noisy = seen * (1 + self.meter_rng.normal(0, mo.noise_rel)) + self.meter_rng.normal(0, mo.noise_abs_lx)
        return MeterSample(_round_sig(noisy, mo.significant_digits), noisy > mo.max_lx, mean, t1)

    def illuminance_series(self, times) -> np.ndarray:
        """True illuminance (lx) at the meter at each of ``times`` (vectorised over the arm's path)."""
        ax = self.config.axes
        times = np.asarray(times, dtype=float)
        c = self.arm_path_deg(ax["azimuth"].servo_id, times)
        g = self.arm_path_deg(ax["elevation"].servo_id, times)
        d = self.config.distance_m
        mo = self.config.meter
        if not self.light_on:
            return np.full(len(times), mo.ambient_lx)
        factor = self.flux_factor(times)
        if self.baffle:
            return mo.ambient_lx + self.stray_lx() * factor
        # a meter held still (a gate reading, a settled point) sees one direction many times: the
        # luminaire (a disk integrates over its face) is evaluated once per distinct direction
        if c.size and c.min() == c.max() and g.min() == g.max():  # at rest: one direction
            ud = direction(c[:1], g[:1])
            e = np.repeat(np.asarray(self.luminaire.illuminance(ud * d, -ud), dtype=float), c.size)
        else:
            distinct, back = np.unique(np.column_stack([c, g]), axis=0, return_inverse=True)
            ud = direction(distinct[:, 0], distinct[:, 1])
            e = np.asarray(self.luminaire.illuminance(ud * d, -ud), dtype=float)[np.ravel(back)]
        return (e + self.stray_lx()) * factor + mo.ambient_lx

    # ------------------------------------------------------------------ electrical
    def power_w(self, t: float | None = None) -> float:
        """Input power (W) with warm-up: P·(1 + a·exp(−t/τ))."""
        e = self.config.electrical
        tt = self.clock.now() if t is None else t
        return e.power_w * (1.0 + e.warmup_power_rel * math.exp(-tt / e.warmup_tau_s))

    def energy_kwh(self, t: float | None = None) -> float:
        """Energy used since switch-on (kWh): ∫P dt = P·(t + aτ(1 − e^(−t/τ)))."""
        e = self.config.electrical
        tt = self.clock.now() if t is None else t
        joules = e.power_w * (tt + e.warmup_power_rel * e.warmup_tau_s * (1 - math.exp(-tt / e.warmup_tau_s)))
        return joules / 3.6e6


def _round_sig(x: float, digits: int) -> float:
    if x == 0 or not math.isfinite(x):
        return x
    return round(x, digits - 1 - int(math.floor(math.log10(abs(x)))))
