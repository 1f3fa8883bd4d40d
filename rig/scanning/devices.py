"""The device registry: which driver builds which device of the rig, and the open devices of one rig.

A device has a role — ``positioner`` (the gantry), ``photometer``, ``power`` — and a driver, named by
its config section's ``driver`` key. Each driver module provides ``open_from_config(section, ctx)``
(:class:`drivers.base.OpenContext`: the clock, a port override, the retry logger); registering a
:class:`DeviceKind` is all the rig needs to know of it. The scan, the CLI and the simulated rig
build devices the same way; a simulator registers the port-map key its emulator listens on.

Every error a device raises carries its role (``DeviceError.role``), so the engine reconnects the
device that failed, not the one an error message happens to name.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from goniorig.config import RigConfig
from goniorig.drivers.base import (
    Clock,
    DeviceError,
    OpenContext,
    Photometer,
    PortError,
    Positioner,
    PowerMeter,
    Reading,
)
from goniorig.errors import UsageError
from goniorig.portlock import PortLock
from goniorig.registry import (  # noqa: F401  (re-exported: the registry is extended through here too)
    PHOTOMETER,
    POSITIONER,
    POWER,
    RELAY,
    ROLES,
    DeviceKind,
    drivers_for,
    kind_of,
    register,
    section_class,
    unregister,
)


def section_of(cfg: RigConfig, role: str):
    """The config section of a role (None when the rig has no such device)."""
    return {POSITIONER: cfg.axes, PHOTOMETER: cfg.photometer, POWER: cfg.power, RELAY: cfg.relay}[role]


def driver_of(section) -> str:
    return section.azimuth.driver if hasattr(section, "azimuth") else section.driver


class Guarded:
    """A device whose every DeviceError carries the device's role; other attributes pass through."""

    def __init__(self, role: str, device):
        self._role = role
        self._device = device

    @property
    def device(self):
        return self._device

    def __getattr__(self, name):
        attr = getattr(self._device, name)
        if not callable(attr):
            return attr
        role = self._role

        def call(*args, **kwargs):
            try:
                return attr(*args, **kwargs)
            except DeviceError as exc:
                if exc.role is None:
                    exc.role = role
                raise

        return call


def port_key(cfg: RigConfig, role: str) -> str:
    """The config key a role's port is set by: ``bus.port`` for the servo bus when ``[bus]`` is
    given (else both axes' ``port``), else the role's section's ``port``."""
    if role == POSITIONER:
        return "bus.port" if cfg.bus is not None else "axes.azimuth.port and axes.elevation.port"
    return f"{role}.port"


def open_device(cfg: RigConfig, role: str, ctx: OpenContext, where: str | None = None) -> Guarded:
    """Open the device of ``role`` that ``cfg`` describes, through its registered driver. A port that
    cannot be opened is named with the device and the config key it comes from (or ``where``, a
    command's option)."""
    section = section_of(cfg, role)
    if section is None:
        raise UsageError(f"the config has no {role} section")
    try:
        return Guarded(role, kind_of(role, driver_of(section)).open(section, ctx))
    except PortError as exc:
        if ctx.port is not None or ctx.transport is not None:  # the simulated rig's own line
            raise
        named = PortError(f"the {role} ({driver_of(section)}, {where or port_key(cfg, role)}): {exc}")
        named.role = role
        raise named from None
    except DeviceError as exc:
        if exc.role is None:
            exc.role = role
        raise


def sim_ports(cfg: RigConfig, port_map: dict[str, str]) -> dict[str, str]:
    """{role: port} pointing each configured device at the emulator of its driver."""
    out = {}
    for role in ROLES:
        section = section_of(cfg, role)
        if section is None:
            continue
        key = kind_of(role, driver_of(section)).sim_port
        if key is None or key not in port_map:
            raise UsageError(f"the simulated rig has no emulator for the {role} driver '{driver_of(section)}'")
        out[role] = port_map[key]
    return out


@dataclass
class Devices:
    """The open devices of one rig, with what it takes to re-open each.

    ``ports`` overrides the configured port of a role ("positioner", "photometer", "power"); the
    simulated rig uses it to point the same drivers at its emulators without changing the stored
    configuration. Each device can be closed and re-opened, which the engine does when one is lost.
    A serial port is locked while its device is open (:mod:`rig.portlock`): a port another scan
    holds is refused at open, naming it.
    """

    cfg: RigConfig
    clock: Clock
    ports: dict[str, str] = field(default_factory=dict)
    on_retry: Callable[[str], None] | None = None
    on_note: Callable[[str], None] | None = None  # a device's normal re-reads (a meter's range change)
    transports: dict[str, object] = field(default_factory=dict)  # role → an open line (sim on its own clock)
    gantry: Positioner | None = None  # each a Guarded driver: its errors carry its role
    photometer: Photometer | None = None
    power: PowerMeter | None = None
    relay: object | None = None  # a luminaire switch (drivers.modbus_relay.ModbusRelay)
    _locks: dict = field(default_factory=dict, repr=False)  # role → [PortLock]: one process per serial port

    def open(self) -> Devices:
        try:
            for role in ROLES:
                if section_of(self.cfg, role) is not None:
                    self._open(role)
        except BaseException:
            self.close()
            raise
        return self

    def _open(self, role: str) -> None:
        locks = [PortLock(port, role).acquire() for port in self._port_names(role)]
        try:
            ctx = OpenContext(self.clock, self.ports.get(role), self.on_retry, self.transports.get(role), self.on_note)
            dev = open_device(self.cfg, role, ctx)
        except BaseException:
            for lock in locks:
                lock.release()
            raise
        self._locks[role] = locks
        setattr(self, "gantry" if role == POSITIONER else role, dev)

    def _port_names(self, role: str) -> list[str]:
        """The serial ports a role's device opens (both axes' for the positioner, usually one bus)."""
        if role in self.ports:
            return [self.ports[role]]
        section = section_of(self.cfg, role)
        parts = (section.azimuth, section.elevation) if hasattr(section, "azimuth") else (section,)
        return sorted({str(p.port) for p in parts if getattr(p, "port", None)})

    def _device(self, role: str):
        return getattr(self, "gantry" if role == POSITIONER else role)

    def close(self) -> None:
        for role in ROLES:
            self._close(role)

    def __enter__(self) -> Devices:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def _close(self, role: str) -> None:
        dev = self._device(role)
        locks = self._locks.pop(role, [])
        if dev is not None:
            setattr(self, "gantry" if role == POSITIONER else role, None)
            try:
                dev.close()
            except Exception:  # noqa: BLE001 - closing must not hide the real error
                pass
        for lock in locks:
            lock.release()

    def reopen(self, role: str) -> None:
        """Close and open one device again, by role ("gantry" is the positioner's old name)."""
        role = POSITIONER if role == "gantry" else role
        self._close(role)
        self._open(role)

    @property
    def bus(self):
        """The gantry's bus, when it has one (its retry count is reported)."""
        return getattr(self.gantry, "bus", None) if self.gantry is not None else None

    def roles(self) -> list[str]:
        """The roles this rig has a device for."""
        return [r for r in ROLES if section_of(self.cfg, r) is not None]

    def read_light(self) -> Reading:
        if self.photometer is None:
            raise PortError("the photometer is not open")
        return self.photometer.read()

    def describe(self) -> dict:
        return {role: dev.describe() for role in ROLES if (dev := self._device(role)) is not None}
