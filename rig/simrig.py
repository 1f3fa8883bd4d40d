"""Composition of the simulated rig: luminaire specs, and the emulators that ``rig sim serve`` runs.

This is the one place (with the CLI) where ``rig`` reaches into ``sim``.

Luminaire SPEC (DESIGN §5): ``spot:flux=1000,s=8``, ``lambert:flux=500``, ``iso:flux=1000``,
``disk:flux=800,radius=0.05``, ``file:PATH.ies`` (or .ldt); each may add ``tilt=DEG`` (and
``tilt_azimuth=DEG``) and ``offset=X/Y/Z`` (metres).
"""

from __future__ import annotations

from contextlib import ExitStack
from dataclasses import dataclass

from drivers.base import Clock
from rig.errors import UsageError
from sim.dynamixel import DynamixelBusEmulator
from sim.luminaires import Disk, Isotropic, Lambertian, Luminaire, Tabulated, WarnSpot
from sim.modbus import ModbusFaults, ModbusSim
from sim.t10a import T10AEmulator, T10AFaults
from sim.world import World, WorldConfig

_KINDS = {
    "spot": (WarnSpot, {"flux", "s"}),
    "lambert": (Lambertian, {"flux"}),
    "iso": (Isotropic, {"flux"}),
    "disk": (Disk, {"flux", "radius"}),
}
_COMMON = {"tilt", "tilt_azimuth", "offset"}


def parse_luminaire(spec: str) -> Luminaire:
    """A simulated luminaire from a SPEC string; UsageError names what is wrong and what would work."""
    kind, _, rest = spec.strip().partition(":")
    kind = kind.lower()
    if kind == "file":
        return _from_file(rest)
    if kind not in _KINDS:
        raise UsageError(f"unknown luminaire '{kind}' in '{spec}'; use one of spot, lambert, iso, disk, file")
    cls, keys = _KINDS[kind]
    args: dict[str, str] = {}
    for part in filter(None, (p.strip() for p in rest.split(","))):
        key, eq, value = part.partition("=")
        if not eq:
            raise UsageError(f"luminaire '{spec}': '{part}' is not KEY=VALUE")
        args[key.strip().lower()] = value.strip()
    unknown = set(args) - keys - _COMMON
    if unknown:
        raise UsageError(
            f"luminaire '{spec}': unknown key(s) {', '.join(sorted(unknown))}; "
            f"{kind} takes {', '.join(sorted(keys | _COMMON))}"
        )
    kw = _common(spec, args)
    try:
        kw["flux_lm"] = float(args.get("flux", "1000"))
        if "s" in args:
            kw["s"] = float(args["s"])
        if "radius" in args:
            kw["radius_m"] = float(args["radius"])
    except ValueError as exc:
        raise UsageError(f"luminaire '{spec}': {exc}") from None
    try:
        return cls(**kw)
    except ValueError as exc:
        raise UsageError(f"luminaire '{spec}': {exc}") from None


def _common(spec: str, args: dict[str, str]) -> dict:
    kw: dict = {}
    try:
        if "tilt" in args:
            kw["tilt_deg"] = float(args["tilt"])
        if "tilt_azimuth" in args:
            kw["tilt_azimuth_deg"] = float(args["tilt_azimuth"])
        if "offset" in args:
            parts = [float(x) for x in args["offset"].split("/")]
            if len(parts) != 3:
                raise ValueError("offset takes X/Y/Z in metres")
            kw["offset_m"] = tuple(parts)
    except ValueError as exc:
        raise UsageError(f"luminaire '{spec}': {exc}") from None
    return kw


def _from_file(rest: str) -> Luminaire:
    from rig.formats import read_distribution

    path, _, opts = rest.partition(",")
    args = dict(p.split("=", 1) for p in opts.split(",") if "=" in p)
    dist = read_distribution(path)
    c, cd = dist.expanded()
    return Tabulated(c_deg=c, gamma_deg=dist.gamma_deg, cd=cd, **_common(rest, args))


@dataclass
class SimServices:
    """The running emulators of a simulated rig, and their port map."""

    world: World
    dynamixel: DynamixelBusEmulator
    t10a: T10AEmulator
    modbus: ModbusSim

    def port_map(self) -> dict[str, str]:
        """{"dynamixel", "t10a", "lux_rtu", "sdm_rtu": pty paths; "modbus_tcp": "127.0.0.1:PORT"}."""
        return {"dynamixel": self.dynamixel.port, "t10a": self.t10a.port, **self.modbus.ports}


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
) -> SimServices:
    """Start the world and every emulator; ``stack`` closes them all. ``start``: the clock's first rig time.

    ``skip_idle``: the clock jumps over idle waits (``Clock.idle``); only for a rig whose drivers run
    in this process on the same clock (``rig scan --sim``), never for ``rig sim serve``.
    """
    world = World(luminaire=luminaire, config=config, clock=Clock(speedup, start=start, skip_idle=skip_idle), seed=seed)
    dxl = stack.enter_context(DynamixelBusEmulator(world, ids=(1, 2), faults=bus_faults))
    t10a = stack.enter_context(T10AEmulator(world, faults=t10a_faults, wire_time=wire_time))
    modbus = stack.enter_context(ModbusSim(world, faults=modbus_faults, wire_time=wire_time))
    return SimServices(world=world, dynamixel=dxl, t10a=t10a, modbus=modbus)


def sim_truth_flux(cfg, t: float) -> float:
    """The simulated luminaire's flux (lm) at rig time t, from the world's physics: its intensity
    integrated over the sphere, times its warm-up factor then (what a `--sim` run should measure)."""
    from drivers.base import ManualClock
    from rig.scan import world_config

    world = World(luminaire=parse_luminaire(cfg.sim.luminaire), config=world_config(cfg), clock=ManualClock(t))
    return world.emitted_flux(t)
