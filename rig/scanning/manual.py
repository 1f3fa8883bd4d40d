"""Manual operation of the rig's devices, outside a scan: list the servos, home, jog, read a meter.

Devices are built through the same drivers and registry as a scan (:mod:`rig.devices`), from a
config file or from the defaults with the given overrides; soft limits are checked before any byte
is sent.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import replace

from goniorig.drivers.base import Clock, DeviceError, OpenContext, PortError
from goniorig.errors import UsageError

AXIS_NAMES = {"az": "azimuth", "azimuth": "azimuth", "el": "elevation", "elevation": "elevation"}


def axes(config=None, port=None, baud=None, az_id=None, el_id=None):
    """(port, baud, azimuth AxisConfig, elevation AxisConfig) from the config (or the defaults) and overrides."""
    from goniorig import config as rc  # deferred: would load colour, dynamixel_sdk, …
    from goniorig.drivers.dynamixel import AxisConfig  # deferred: would load dynamixel_sdk, serial
    from goniorig.drivers.dynamixel import _check_id as check_id  # deferred: would load dynamixel_sdk, serial

    cfg = rc.load(config)[0] if config else rc.RigConfig()
    if port is None and config:
        from goniorig.scanning.devices import POSITIONER, port_key  # deferred: would load colour, dynamixel_sdk, …

        where = f"{port_key(cfg, POSITIONER)} of {config}"
    else:
        where = "--port"
    port = port or (cfg.axes.azimuth.port if config else None)
    if port is None:
        raise UsageError("give --port, or --config with the axes' port")
    az = AxisConfig.from_section("azimuth", cfg.axes.azimuth)
    el = AxisConfig.from_section("elevation", cfg.axes.elevation)
    if az_id is not None:
        check_id(az_id)
        az = replace(az, servo_id=az_id)
    if el_id is not None:
        check_id(el_id)
        el = replace(el, servo_id=el_id)
    return port, baud or cfg.axes.azimuth.baud, az, el, where


@contextmanager
def _bus(port: str, baud: int, where: str):
    """The Dynamixel bus on ``port``, closed on exit; a port that cannot be opened is named with
    where it came from (``--port``, or the config key)."""
    from goniorig.drivers.dynamixel import DynamixelBus  # deferred: would load dynamixel_sdk, serial

    try:
        bus = DynamixelBus(port, baud=baud).__enter__()
    except PortError as exc:
        raise PortError(f"the servo bus ({where}): {exc}") from None
    try:
        yield bus
    finally:
        bus.__exit__(None, None, None)


@contextmanager
def gantry(port: str, baud: int, az, el, where: str = "--port"):
    """The two-axis gantry on a Dynamixel bus, closed on exit."""
    from goniorig.drivers.dynamixel import open_gantry  # deferred: would load dynamixel_sdk, serial

    with _bus(port, baud, where) as bus:
        yield open_gantry(bus, az, el)


def ping(port: str, baud: int, where: str = "--port") -> list[dict]:
    """The servos that answer a broadcast ping: id, model number and name, firmware."""
    from goniorig.drivers.dynamixel import model_name  # deferred: would load dynamixel_sdk, serial

    with _bus(port, baud, where) as bus:
        found = bus.scan()
    if not found:
        raise DeviceError(f"no servo answered on {port} at {baud} baud")
    return [{"id": i, "model": m, "model_name": model_name(m), "firmware": fw} for i, (m, fw) in found.items()]


def home(config=None, port=None, baud=None, az_id=None, el_id=None) -> dict[str, float]:
    """Move both axes home; the settled read-back angles (deg) by axis."""
    port, baud, az, el, where = axes(config, port, baud, az_id, el_id)
    with gantry(port, baud, az, el, where) as g:
        return g.home()


def jog(axis: str, deg: float, config=None, port=None, baud=None, az_id=None, el_id=None) -> tuple[str, float]:
    """Move one axis ("az" or "el") to ``deg``, checked against its soft limits first; (axis, read-back)."""
    if axis.lower() not in AXIS_NAMES:
        raise UsageError(f"--axis must be az or el, got '{axis}'")
    name = AXIS_NAMES[axis.lower()]
    port, baud, az, el, where = axes(config, port, baud, az_id, el_id)
    (az if name == "azimuth" else el).check(deg)  # before any byte is sent
    with gantry(port, baud, az, el, where) as g:
        return name, g.move_axes({name: deg})[name]


def meter_config(photometer=None, power=None, port=None, baud=None, parity=None, unit=None, lux_map=None, head=0):
    """(role, RigConfig) of the one meter ``rig read`` asks for, checked before any byte is sent."""
    from goniorig import config as rc  # deferred: would load colour, dynamixel_sdk, …
    from goniorig.scanning.devices import (  # deferred: would load colour, dynamixel_sdk, …
        PHOTOMETER,
        POWER,
        drivers_for,
        section_class,
    )

    if (photometer is None) == (power is None):
        raise UsageError(
            f"give exactly one of --photometer {'|'.join(drivers_for(PHOTOMETER))} "
            f"and --power {'|'.join(drivers_for(POWER))}"
        )
    role, driver = (PHOTOMETER, photometer) if photometer else (POWER, power)
    if driver not in drivers_for(role):
        option = "--photometer" if photometer else "--power"
        raise UsageError(f"{option} must be {' or '.join(drivers_for(role))}, got '{driver}'")
    if driver == "t10a":
        from goniorig.drivers.t10a import BAUD  # deferred: would load serial

        if baud not in (None, BAUD):
            raise UsageError(f"the T-10A talks at {BAUD} baud only")
    if driver == "modbus-lux":
        from goniorig.drivers.modbus_lux import PRESETS  # deferred: would load pymodbus

        if lux_map not in PRESETS:
            raise UsageError(f"unknown lux register map '{lux_map}'; use one of {', '.join(PRESETS)}")
    section = {"driver": driver, "port": port, "baud": baud, "parity": parity}
    if photometer:
        section.update({"unit": unit, "map": lux_map, "head": head})
        keys = section_class(role, driver).model_fields  # the options this driver's section has
        given = {"baud": baud, "parity": parity, "unit": unit}
        for k in [k for k in section if k not in keys]:
            if given.get(k) is not None:
                raise UsageError(f"--{k} does not apply to the {driver} photometer")
            section.pop(k)
    else:
        section["unit"] = 1 if unit is None else unit
    return role, rc.from_dict({role: {k: v for k, v in section.items() if v is not None}}, "rig read")


@contextmanager
def meter(role: str, cfg):
    """The open meter of ``role``: yields a function giving one reading as a dict; closed on exit.

    A photometer's dict: lux (None unless ok), ok, flags, range; a power meter's: voltage_v,
    current_a, power_w, power_factor, frequency_hz, energy_kwh.
    """
    from goniorig.scanning.devices import PHOTOMETER, open_device  # deferred: would load colour, dynamixel_sdk, …

    dev = open_device(cfg, role, OpenContext(Clock(1.0)), where="--port")
    try:
        yield (lambda: reading_row(dev.read())) if role == PHOTOMETER else dev.read_power
    finally:
        dev.close()


def reading_row(r) -> dict:
    """A photometer reading as plain data (the value only when it is good; a chroma meter's colour too)."""
    row = {"lux": r.value if r.ok else None, "ok": r.ok, "flags": list(r.flags), "range": r.range}
    if r.extra:
        row["colour"] = dict(r.extra)
    return row
