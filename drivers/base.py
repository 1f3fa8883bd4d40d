"""What every driver shares: the error hierarchy, the rig clock, readings, and device protocols.

Drivers know nothing of ``rig`` or ``sim``. Errors carry ``exit_code`` for the CLI:
2 for a usage mistake (bad port, bad ID, target outside the soft limits), 1 for a device fault.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable


class DeviceError(Exception):
    """A device did not do what was asked (exit 1).

    ``role`` names the device's part in the rig ("positioner", "photometer", "power"); the rig's
    device registry sets it on every error a device raises, and reconnection goes by it.
    """

    exit_code = 1
    role: str | None = None


class PortError(DeviceError):
    """The port cannot be opened: it does not exist or is not a serial device (exit 2)."""

    exit_code = 2


class ConfigError(DeviceError):
    """A driver setting that cannot work, e.g. an ID outside 0–252 (exit 2)."""

    exit_code = 2


class DeviceTimeout(DeviceError, TimeoutError):
    """No answer within the protocol's window, after the allowed retries."""


class ProtocolError(DeviceError):
    """A corrupt or unexpected reply, or a status error from the device, after the allowed retries."""


class SoftLimitError(DeviceError):
    """A target outside the configured soft limits; refused before any byte is sent (exit 2)."""

    exit_code = 2


class SettleTimeout(DeviceError):
    """The axis did not come to rest within tolerance of its target in time."""


class HardwareFault(DeviceError):
    """The device reports a hardware error (e.g. a servo's overload); it is in a safe, stopped state."""

    def __init__(self, message: str, device: str = "", bits: tuple[str, ...] = ()):
        super().__init__(message)
        self.device = device
        self.bits = bits


class Clock:
    """Rig time: wall time scaled by ``speedup`` (1 for real hardware; e.g. 100 for a fast simulation).

    Durations the engine reports are in rig time, so they do not depend on how busy the machine is.
    """

    def __init__(self, speedup: float = 1.0, start: float = 0.0, skip_idle: bool = False):
        if not speedup > 0:
            raise ValueError("speedup must be positive")
        self.speedup = float(speedup)
        self.start = float(start)
        self.skip_idle = skip_idle
        self._wall0 = time.monotonic()

    def now(self) -> float:
        """Rig seconds: ``start`` plus the scaled wall time since the clock was made."""
        return self.start + (time.monotonic() - self._wall0) * self.speedup

    def sleep(self, rig_seconds: float) -> None:
        """Sleep for ``rig_seconds`` of rig time."""
        if rig_seconds > 0:
            time.sleep(rig_seconds / self.speedup)

    def wall(self) -> float:
        """The time (s) a driver's reply timeouts are counted on: the host's monotonic clock here (a
        reply is waited for in wall seconds); a simulated rig on its own clock counts them in rig time."""
        return time.monotonic()

    def wait_wall(self, seconds: float) -> None:
        """Wait ``seconds`` on :meth:`wall` (e.g. for late bytes to arrive before a flush)."""
        if seconds > 0:
            time.sleep(seconds)

    def idle(self, rig_seconds: float) -> None:
        """Wait ``rig_seconds`` while nothing moves and nothing is in flight (e.g. a warm-up wait).

        A simulated clock made with ``skip_idle=True`` jumps forward at once: every part of the
        simulated world computes its state from ``now()``, so the jump is physically consistent.
        A real clock sleeps.
        """
        if rig_seconds <= 0:
            return
        if self.skip_idle:
            self.start += rig_seconds
        else:
            self.sleep(rig_seconds)


class ManualClock(Clock):
    """A clock that moves only when slept on or advanced: for deterministic simulations and tests."""

    def __init__(self, t: float = 0.0):
        self.speedup = float("inf")
        self.t = float(t)

    def now(self) -> float:
        return self.t

    def sleep(self, rig_seconds: float) -> None:
        if rig_seconds > 0:
            self.t += rig_seconds

    def advance(self, rig_seconds: float) -> None:
        self.sleep(rig_seconds)

    def idle(self, rig_seconds: float) -> None:
        self.sleep(rig_seconds)


@dataclass(frozen=True)
class Reading:
    """One photometer reading.

    Attributes:
        value: illuminance (lx); never to be used when ``ok`` is False.
        ok: False when the value is over range, stale or otherwise not a good measurement.
        flags: why not ok, or notes (e.g. "over_range", "low_battery").
        t: rig time of the reading (s).
        range: the meter's range in use, when it reports one.
        extra: further quantities of the same measurement, by name (a chroma meter's ``x``, ``y``,
            ``u_prime``, ``v_prime``, ``cct_k``, ``duv``); None when the meter gives none.
    """

    value: float
    ok: bool = True
    flags: tuple[str, ...] = field(default_factory=tuple)
    t: float = 0.0
    range: str | None = None
    extra: dict[str, float] | None = field(default=None, compare=False, hash=False)


@dataclass(frozen=True)
class OpenContext:
    """What a driver's constructor-from-config needs besides its own section.

    ``port`` overrides the section's port (the simulated rig points the same drivers at its
    emulators); ``transport``, when given, is the open line itself (a serial-like object, or for a
    servo bus a ``dynamixel_sdk.PortHandler``: the simulated rig on its own clock); ``on_retry`` is
    called with a message for every retry the driver makes; ``on_note`` with a message for a re-read
    that is the device's normal working, not a fault (a meter's range change).
    """

    clock: Clock
    port: str | None = None
    on_retry: object = None
    transport: object = None
    on_note: object = None


@runtime_checkable
class Device(Protocol):
    """Every device: it says what it is, and it can be closed (idempotent)."""

    def describe(self) -> dict: ...

    def close(self) -> None: ...


@runtime_checkable
class Positioner(Device, Protocol):
    """What carries the meter: two axes, azimuth C and elevation γ, in degrees."""

    def home(self) -> dict[str, float]: ...

    def move_to(self, c_deg: float, gamma_deg: float) -> tuple[float, float]: ...

    def positions(self) -> tuple[float, float]: ...

    def stop(self) -> None: ...


@runtime_checkable
class Photometer(Device, Protocol):
    """An illuminance meter: ``read()`` never passes a flagged value as a number (see Reading)."""

    def read(self) -> Reading: ...


@runtime_checkable
class PowerMeter(Device, Protocol):
    """An electrical meter on the luminaire's supply: V, A, W, PF, Hz, kWh."""

    def read_power(self) -> dict[str, float]: ...


@runtime_checkable
class MovingPositioner(Positioner, Protocol):
    """A positioner that moves without blocking and says where it is as it goes: the step strategy
    sends it on to the next point while the meter's last window is read; the fly strategy follows
    its position stream. Axes are named ``"azimuth"`` (C) and ``"elevation"`` (γ), angles in degrees."""

    def start_move(self, targets: dict[str, float]) -> None:
        """Send the goals of the named axes (checked against the soft limits before any byte) and
        return at once."""
        ...

    def sample(self) -> tuple[float, dict[str, float], bool]:
        """(rig time s, {axis: angle deg}, whether any axis is moving), from one exchange."""
        ...


@runtime_checkable
class SweepingPositioner(MovingPositioner, Protocol):
    """A positioner that can hold one axis at a constant velocity for a sweep (the fly strategy).
    Velocities in deg/s and accelerations in deg/s² of the axis itself (a gear already applied)."""

    def velocity_range(self, axis: str) -> tuple[float, float]:
        """(the slowest velocity it can sweep at, the fastest) of ``axis``."""
        ...

    def achievable_velocity(self, axis: str, deg_s: float) -> float:
        """The velocity :meth:`set_velocity` would set for ``deg_s`` (its resolution applied)."""
        ...

    def acceleration(self, axis: str) -> float:
        """How fast ``axis`` reaches a velocity it is set to (deg/s²)."""
        ...

    def set_velocity(self, axis: str, deg_s: float) -> float:
        """Move ``axis`` at ``deg_s`` from its next goal on; returns the velocity set."""
        ...

    def restore_velocity(self, axis: str) -> None:
        """``axis``'s configured velocity again."""
        ...


@runtime_checkable
class FreeRunningPhotometer(Photometer, Protocol):
    """A meter that measures back to back in windows of a fixed period and answers with the last
    completed one (the T-10A): its readings are placed in their windows, which the strategies lock
    onto. ``read_window()`` never returns a later window in place of the one asked (a reading it
    must discard, such as one across a range change, comes back flagged ``range_changed``)."""

    free_running: bool

    def read_window(self) -> Reading: ...


#: the name the first protocols used
Gantry = Positioner
