"""Composition of the simulated rig: the emulators that ``rig sim serve`` and ``--sim`` run.

With :mod:`goniorig.scanning.luminaire_spec` (the luminaire SPECs), the one module of the controller that
imports the emulators of ``sim``: for ``--sim`` it starts them in-process and points the same
drivers at them.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from goniorig.drivers.base import Clock, ManualClock
from goniorig.scanning.devices import ROLES, driver_of, kind_of, section_of, sim_ports
from goniorig.scanning.luminaire_spec import parse_luminaire  # noqa: F401  (re-exported: the simulated rig's SPECs)
from goniorig.sim.cl200a import CL200AEmulator
from goniorig.sim.dynamixel import DynamixelBusEmulator
from goniorig.sim.faults import BusFaultConfig, BusFaults
from goniorig.sim.luminaires import Luminaire
from goniorig.sim.modbus import ModbusFaults, ModbusSim, VirtualModbusSim, modbus_sim
from goniorig.sim.t10a import T10AEmulator, T10AFaults
from goniorig.sim.virtual import VirtualClock
from goniorig.sim.world import AxisMechanics, Electrical, MeterOptics, ServoDynamics, World, WorldConfig

#: further emulators of the simulated rig, by port-map key: (world, seed, wire_time) → a started-on-enter
#: service with a ``port``. A new simulated device registers here; its driver's DeviceKind names the key.
EMULATORS: dict[str, Callable[..., Any]] = {
    "cl200a": lambda world, seed, wire_time, transport="pty": CL200AEmulator(
        world, seed=seed, wire_time=wire_time, transport=transport
    ),
}


@dataclass
class SimServices:
    """The running emulators of a simulated rig, and their port map."""

    world: World
    dynamixel: DynamixelBusEmulator
    t10a: T10AEmulator
    modbus: ModbusSim | VirtualModbusSim
    more: dict = field(default_factory=dict)  # the EMULATORS, by key

    def transports(self, baud: int, latency_s: float) -> dict[str, object]:
        """{port-map key: the driver's line} of the emulators on a virtual transport (none on ptys):
        the servo bus's SDK PortHandler at ``baud``, the serial meters' lines, the Modbus buses'."""
        if not isinstance(self.world.clock, VirtualClock):
            return {}
        out = {"dynamixel": self.dynamixel.port_handler(baud, latency_s), "t10a": self.t10a.line(latency_s)}
        if isinstance(self.modbus, VirtualModbusSim):  # on the virtual clock it always is
            out |= self.modbus.lines(latency_s)
        return out | {k: e.line(latency_s) for k, e in self.more.items() if hasattr(e, "line")}

    def port_map(self) -> dict[str, str]:
        """{"dynamixel", "t10a", "lux_rtu", "sdm_rtu", and each of EMULATORS: pty paths;
        "modbus_tcp": "127.0.0.1:PORT"} (on the virtual transport the lines' names, no "modbus_tcp")."""
        more = {k: e.port for k, e in self.more.items()}
        return {"dynamixel": self.dynamixel.port, "t10a": self.t10a.port, **self.modbus.ports, **more}


def start_sim(
    luminaire: Luminaire,
    stack: ExitStack,
    speedup: float = 1.0,
    seed: int = 0,
    config: WorldConfig | None = None,
    bus_faults=None,
    t10a_faults: T10AFaults | None = None,
    modbus_faults: ModbusFaults | None = None,
    wire_time: bool = False,
    start: float = 0.0,
    skip_idle: bool = False,
    more: tuple[str, ...] | None = None,
    free_running: bool = True,
    transport: str = "pty",
) -> SimServices:
    """Start the world and every emulator; ``stack`` closes them all. ``start``: the clock's first rig time.

    ``skip_idle``: the clock jumps over idle waits (``Clock.idle``); only for a rig whose drivers run
    in this process on the same clock (``rig scan --sim``), never for ``rig sim serve``. ``more``: the
    keys of :data:`EMULATORS` to start (None: all of them). ``free_running``: the T-10A measures in
    back-to-back windows, as the real one does (False: on request, an older model kept for tests).
    ``transport``: "pty", or "virtual" (:mod:`sim.virtual`: the serial emulators in-process on a
    VirtualClock from ``start``, ``speedup`` and ``skip_idle`` unused; the Modbus RTU buses too,
    with no TCP endpoint).
    """
    clock = VirtualClock(start) if transport == "virtual" else Clock(speedup, start=start, skip_idle=skip_idle)
    world = World(luminaire=luminaire, config=config, clock=clock, seed=seed)
    dxl = stack.enter_context(DynamixelBusEmulator(world, ids=(1, 2), faults=bus_faults, transport=transport))
    t10a = stack.enter_context(
        T10AEmulator(world, faults=t10a_faults, wire_time=wire_time, free_running=free_running, transport=transport)
    )
    modbus = stack.enter_context(modbus_sim(world, transport, faults=modbus_faults, wire_time=wire_time))
    extra = {
        key: stack.enter_context(make(world, seed, wire_time, transport))
        for key, make in EMULATORS.items()
        if more is None or key in more
    }
    return SimServices(world=world, dynamixel=dxl, t10a=t10a, modbus=modbus, more=extra)


def sim_truth_flux(cfg, t: float | None) -> float:
    """The simulated luminaire's flux (lm) at rig time t, from the world's physics: its intensity
    integrated over the sphere, times its warm-up factor then (what a `--sim` run should measure);
    t None: the stabilised luminaire's, its warm-up over (what an extrapolated run claims)."""

    if t is None:
        return float(parse_luminaire(cfg.sim.luminaire).integrated_flux())
    world = World(luminaire=parse_luminaire(cfg.sim.luminaire), config=world_config(cfg), clock=ManualClock(t))
    return world.emitted_flux(t)


def world_config(cfg):
    """The simulated world matching the configured rig (its mechanics, distance and meter noise)."""
    axes = {}
    for name in ("azimuth", "elevation"):
        a = getattr(cfg.axes, name)
        axes[name] = AxisMechanics(
            servo_id=a.id,
            zero_offset_deg=a.zero_offset_deg,
            gear_ratio=a.gear_ratio,
            direction=a.direction,
            backlash_deg=cfg.sim.backlash_deg,
            start_deg=a.home_deg,
        )
    s = cfg.sim
    return WorldConfig(
        distance_m=cfg.arm.distance_m,
        axes=axes,
        meter=MeterOptics(
            noise_rel=s.noise_rel,
            noise_abs_lx=s.noise_abs_lx,
            ambient_lx=s.ambient_lx,
            stray_fraction=s.stray_fraction,
            range_errors={int(k): v for k, v in s.meter_range_errors_rel.items()},
            gain=(1.0 + s.meter_calibration_error_rel) * (1.0 + s.meter_spectral_error_rel),
        ),
        electrical=Electrical(power_w=s.power_w, warmup_flux_rel=s.warmup_flux_rel, warmup_tau_s=s.warmup_tau_s),
        servo=ServoDynamics(encoder_noise_ticks=s.encoder_noise_ticks),
    )


def session_seed(seed: int, session: int) -> int:
    """The world's seed for a run's ``session`` (0 for a new run; k for its k-th resume): the
    configured seed for a new run, and for a resumed one a stream of its own drawn from (seed,
    session), so that a resumed run's meter noise is new noise, as a real meter's is, and not the
    first session's again; the same session of the same run gets the same stream."""
    if session <= 0:
        return seed
    return int(np.random.SeedSequence([seed, session]).generate_state(1)[0])


def sim_devices(cfg, stack: ExitStack, start: float, session: int = 0):
    """Start the simulated rig for ``cfg``: (its services, {role: port} for the drivers).

    Of the further emulators (:data:`EMULATORS`) only those of the configured drivers are started.
    ``session``: how many sessions the run had before (0 for a new run), for :func:`session_seed`.
    """
    ports = (
        kind_of(role, driver_of(section)).sim_port for role in ROLES if (section := section_of(cfg, role)) is not None
    )
    needed = tuple(p for p in ports if p is not None)
    services = start_sim(
        parse_luminaire(cfg.sim.luminaire),
        stack,
        speedup=cfg.sim.speedup,
        skip_idle=True,
        transport=cfg.sim.transport,
        start=start,
        seed=session_seed(cfg.sim.seed, session),
        config=world_config(cfg),
        more=needed,
        **sim_faults(cfg),
    )
    return services, sim_ports(cfg, services.port_map())


def sim_faults(cfg) -> dict:
    """The emulators' injected faults from ``[sim.faults]`` (probability per exchange, seeded by
    ``[sim] seed``), as :func:`start_sim`'s keyword arguments: for ``rig scan --sim`` and ``rig sim serve``."""
    f, seed = cfg.sim.faults, cfg.sim.seed
    bus = BusFaultConfig(
        corrupt_reply=f.dynamixel / 3, drop_reply=f.dynamixel / 3, late_reply=f.dynamixel / 3, seed=seed
    )
    return {
        "bus_faults": BusFaults(bus) if f.dynamixel else None,
        "t10a_faults": T10AFaults(garbage=f.t10a / 2, drop=f.t10a / 2, seed=seed),
        "modbus_faults": ModbusFaults(exception=f.modbus / 3, drop=f.modbus / 3, garbage=f.modbus / 3, seed=seed),
    }


def sim_transports(cfg, services: SimServices) -> dict[str, object]:
    """{role: the open line} for the roles whose emulator is on the virtual transport (none on ptys)."""
    lines = services.transports(cfg.axes.azimuth.baud, cfg.sim.latency_s)
    out = {}
    for role in ROLES:
        section = section_of(cfg, role)
        if section is not None and (key := kind_of(role, driver_of(section)).sim_port) in lines:
            out[role] = lines[key]
    return out


def injected(services) -> dict:
    """The faults the simulator injected, by device and kind."""
    out = {}
    if services.dynamixel.faults is not None:
        out.update({f"dynamixel_{k}": v for k, v in services.dynamixel.faults.injected.items()})
    out.update({f"t10a_{k}": v for k, v in services.t10a.faults.injected.items()})
    out.update({f"modbus_{k}": v for k, v in services.modbus.faults.injected.items()})
    return out


def serve(cfg, luminaire: str | None, speedup: float, seed: int | None, started, stop) -> None:
    """``rig sim serve``: start the emulators of the rig ``cfg`` describes, call ``started(port_map)``,
    and run until the ``stop`` event is set; everything is closed on return."""
    lum = parse_luminaire(luminaire if luminaire is not None else cfg.sim.luminaire)
    with ExitStack() as stack:
        services = start_sim(
            lum,
            stack,
            speedup=speedup,
            seed=cfg.sim.seed if seed is None else seed,
            config=world_config(cfg),
            **sim_faults(cfg),
        )
        started(services.port_map())
        while not stop.wait(0.2):
            pass
