"""The registries the rig is extended through: device kinds (a driver for a role) and point strategies.

Data only, at the bottom of the house: every entry names its code by a ``"module:name"`` string,
imported when first used, so the config can validate a ``driver`` or a ``mode`` without importing
a driver, an emulator, pymodbus or a strategy (and without an import cycle). Adding a photometer is
its driver, its emulator and one :func:`register` here (or from outside, at run time, as the tests
do with a fake meter); a strategy is one :func:`register_strategy`.

Roles: ``positioner`` (the gantry), ``photometer``, ``power`` (a power meter), ``relay`` (the
luminaire's supply).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from goniorig.errors import UsageError

POSITIONER, PHOTOMETER, POWER, RELAY = "positioner", "photometer", "power", "relay"
ROLES = (POSITIONER, PHOTOMETER, POWER, RELAY)


def resolve(ref: Any) -> Any:
    """The object a ``"module:name"`` string names (imported now), or ``ref`` itself."""
    if not isinstance(ref, str):
        return ref
    module, _, name = ref.partition(":")
    return getattr(importlib.import_module(module), name)


@dataclass(frozen=True)
class DeviceKind:
    """One driver for one role: how to open it from its config section, and where its emulator is.

    ``opener`` is a callable ``(section, ctx) -> device``, or "module:function" imported when first
    used (so that a rig without Modbus devices never imports pymodbus). ``sim_port`` is the key of
    the simulated rig's port map (``rig sim serve``) that serves this driver's protocol. ``section``:
    the config section's class (a photometer's: a :class:`goniorig.config.PhotometerSection`), or
    its "module:Class".
    """

    role: str
    driver: str
    opener: Callable[..., Any] | str
    sim_port: str | None = None
    section: type | str | None = None

    def open(self, section: Any, ctx: Any) -> Any:
        return resolve(self.opener)(section, ctx)

    def section_class(self) -> type | None:
        cls: type | None = resolve(self.section)
        return cls


_DEVICES: dict[tuple[str, str], DeviceKind] = {}


def register(kind: DeviceKind) -> DeviceKind:
    """Add (or replace) a driver for a role; returns it."""
    if kind.role not in ROLES:
        raise ValueError(f"role must be one of {', '.join(ROLES)}")
    _DEVICES[(kind.role, kind.driver)] = kind
    return kind


def unregister(role: str, driver: str) -> None:
    _DEVICES.pop((role, driver), None)


def kind_of(role: str, driver: str) -> DeviceKind:
    try:
        return _DEVICES[(role, driver)]
    except KeyError:
        known = ", ".join(sorted(d for r, d in _DEVICES if r == role))
        raise UsageError(f"no {role} driver '{driver}' is registered; known: {known}") from None


def drivers_for(role: str) -> list[str]:
    """The drivers registered for ``role``, in the order they were registered."""
    return [d for r, d in _DEVICES if r == role]


def section_class(role: str, driver: str) -> type | None:
    """The config section class of a registered driver (None if it is not registered)."""
    kind = _DEVICES.get((role, driver))
    return kind.section_class() if kind is not None else None


register(DeviceKind(POSITIONER, "dynamixel", "goniorig.drivers.dynamixel:open_from_config", "dynamixel"))
register(
    DeviceKind(PHOTOMETER, "t10a", "goniorig.drivers.t10a:open_from_config", "t10a", "goniorig.config:T10ASection")
)
register(
    DeviceKind(
        PHOTOMETER,
        "modbus-lux",
        "goniorig.drivers.modbus_lux:open_from_config",
        "lux_rtu",
        "goniorig.config:ModbusLuxSection",
    )
)
register(
    DeviceKind(
        PHOTOMETER, "cl200a", "goniorig.drivers.cl200a:open_from_config", "cl200a", "goniorig.config:CL200ASection"
    )
)
register(DeviceKind(POWER, "sdm120", "goniorig.drivers.sdm:open_from_config", "sdm_rtu"))
register(DeviceKind(POWER, "sdm230", "goniorig.drivers.sdm:open_from_config", "sdm_rtu"))
register(DeviceKind(RELAY, "modbus-relay", "goniorig.drivers.modbus_relay:open_from_config", "relay_rtu"))


#: point strategies: name → "module:Class" (imported when first used); the name is stored with a
#: run as ``scan.mode``, so ``rig resume`` measures the rest of it the same way
STRATEGIES: dict[str, str | type] = {
    "step": "goniorig.scanning.strategies.step:StepStrategy",
    "fly": "goniorig.scanning.strategies.fly:FlyStrategy",
}


def strategy_names() -> list[str]:
    return sorted(STRATEGIES)


def register_strategy(name: str, cls: str | type) -> None:
    """Add (or replace) a strategy."""
    STRATEGIES[name] = cls
