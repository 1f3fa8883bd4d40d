"""``rig doctor``: does every device the config names answer? Nothing moves.

Each configured device (:data:`rig.devices.ROLES`: the positioner, the photometer, the power meter,
the relay) is opened in turn through its registered driver, exactly as a scan opens it (the port
lock too), and asked one harmless question: the positioner its axes' present angles, a photometer
one reading, a power meter one set of readings, a relay its coil's state (it is not switched). A
device that does not answer is reported with its error and the config key its port comes from, and
the others are still tried. With ``sim`` the same is done against the simulated rig's emulators.
"""

from __future__ import annotations

from contextlib import ExitStack

from goniorig.drivers.base import Clock, DeviceError, OpenContext
from goniorig.errors import RigError
from goniorig.portlock import PortLock
from goniorig.scanning.devices import POSITIONER, ROLES, driver_of, open_device, port_key, section_of


def check_devices(cfg, sim: bool = False) -> list[dict]:
    """[{role, driver, port, port_key, ok, answer, error}] for each configured device, in
    :data:`ROLES` order: ``answer`` what it said (a dict), ``error`` the one-line reason it did not."""
    rows = []
    with ExitStack() as stack:
        if sim:
            from goniorig.scanning.simrig import (  # deferred: would load colour, dynamixel_sdk, …
                sim_devices,
                sim_transports,
            )

            services, ports = sim_devices(cfg, stack, start=0.0)
            clock, transports = services.world.clock, sim_transports(cfg, services)
        else:
            clock, ports, transports = Clock(1.0), {}, {}
        for role in ROLES:
            section = section_of(cfg, role)
            if section is None:
                continue
            port = ports.get(role) or _configured_port(section)
            row = {
                "role": role,
                "driver": driver_of(section),
                "port": port,
                "port_key": None if sim else port_key(cfg, role),
                "ok": False,
                "answer": None,
                "error": None,
            }
            lock = None
            try:
                lock = PortLock(port, role).acquire()
                dev = open_device(cfg, role, OpenContext(clock, ports.get(role), None, transports.get(role)))
                try:
                    row["answer"] = _ask(role, dev)
                    row["ok"] = True
                finally:
                    dev.close()
            except (DeviceError, RigError, OSError) as exc:
                row["error"] = str(exc) or type(exc).__name__
            finally:
                if lock is not None:
                    lock.release()
            rows.append(row)
    return rows


def _configured_port(section) -> str:
    part = section.azimuth if hasattr(section, "azimuth") else section
    return str(getattr(part, "port", ""))


def _ask(role: str, dev) -> dict:
    """One harmless question to a device of ``role``; what it answered."""
    if role == POSITIONER:
        c, g = dev.positions()
        return {**dev.describe(), "c_deg": c, "gamma_deg": g}
    if role == "photometer":
        r = dev.read()
        return {**dev.describe(), "lux": r.value if r.ok else None, "flags": sorted(r.flags)}
    if role == "power":
        return {**dev.describe(), **dev.read_power()}
    if role == "relay":
        return {**dev.describe(), "light_on": dev.light_is_on()}
    return dev.describe()
