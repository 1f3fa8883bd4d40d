"""Composition of a scan: config → plan → devices (real, or the simulated rig) → engine → store.

This module (with the CLI) is where ``rig`` reaches into ``sim``: for ``--sim`` it starts the
emulators in-process and points the same drivers at them.
"""

from __future__ import annotations

import sys
from contextlib import ExitStack
from dataclasses import dataclass

from rig import __version__
from rig.analysis import RunFlux, run_flux
from rig.config import RigConfig, dict_hash, from_dict
from rig.devices import Devices, sim_ports
from rig.engine import Display, Engine, Interrupts, Outcome
from rig.errors import DataError, UsageError
from rig.plan import Plan, build, summarize
from rig.store import PointRecord, Store


@dataclass
class ScanResult:
    run_id: str
    outcome: Outcome
    flux: RunFlux | None
    driver_retries: int = 0  # retries the drivers made (each one is logged as an event)
    injected: dict | None = None  # faults the simulator injected, by kind


def plan_or_refuse(cfg: RigConfig, sim: bool = True) -> Plan:
    """The plan, or UsageError naming the first soft-limit violation (nothing has moved).

    Dark points need the luminaire switched off; only the simulated rig has a switch, so on real
    hardware they are refused rather than measured with the light on.
    """
    if cfg.scan.dark_points and not sim:
        raise UsageError(
            "scan.dark_points: dark readings need a luminaire switch, which only the simulated rig "
            "has; set dark_points = 0 (use scan.reference_every and the offset fit instead)"
        )
    plan = build(cfg)
    bad = summarize(plan, cfg).violations
    if bad:
        more = f" (and {len(bad) - 1} more)" if len(bad) > 1 else ""
        raise UsageError(f"plan refused before any motion: {bad[0]}{more}")
    return plan


def world_config(cfg: RigConfig):
    """The simulated world matching the configured rig (its mechanics, distance and meter noise)."""
    from sim.world import AxisMechanics, Electrical, MeterOptics, WorldConfig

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
        meter=MeterOptics(noise_rel=s.noise_rel, noise_abs_lx=s.noise_abs_lx, ambient_lx=s.ambient_lx),
        electrical=Electrical(power_w=s.power_w, warmup_flux_rel=s.warmup_flux_rel, warmup_tau_s=s.warmup_tau_s),
    )


def _sim_devices(cfg: RigConfig, stack: ExitStack, start: float):
    from rig.simrig import parse_luminaire, start_sim
    from sim.faults import BusFaultConfig, BusFaults
    from sim.modbus import ModbusFaults
    from sim.t10a import T10AFaults

    f = cfg.sim.faults
    services = start_sim(
        parse_luminaire(cfg.sim.luminaire),
        stack,
        speedup=cfg.sim.speedup,
        skip_idle=True,
        start=start,
        seed=cfg.sim.seed,
        config=world_config(cfg),
        bus_faults=BusFaults(
            BusFaultConfig(
                corrupt_reply=f.dynamixel / 3, drop_reply=f.dynamixel / 3, late_reply=f.dynamixel / 3, seed=cfg.sim.seed
            )
        )
        if f.dynamixel
        else None,
        t10a_faults=T10AFaults(garbage=f.t10a / 2, drop=f.t10a / 2, seed=cfg.sim.seed),
        modbus_faults=ModbusFaults(exception=f.modbus / 3, drop=f.modbus / 3, garbage=f.modbus / 3, seed=cfg.sim.seed),
    )
    return services, sim_ports(cfg, services.port_map())


def execute(
    store: Store,
    run_id: str | None,
    cfg: RigConfig,
    sim: bool,
    display: Display | None = None,
    interrupts: Interrupts | None = None,
    source: dict | None = None,
) -> ScanResult:
    """Run (or resume) ``run_id`` to the end of its plan, or until it is stopped.

    With ``run_id`` None a new run is made from ``cfg`` and ``source`` — only once every device has
    opened, so an absent or wrong device leaves nothing in the store.
    """
    if run_id is None:
        plan, start = plan_or_refuse(cfg, sim=sim), 0.0
    else:
        run = store.run(run_id)
        plan, start = Plan.from_json(run.plan, cfg.scan.steps(), cfg.scan.coverage), run.rig_time_s
    with ExitStack() as stack:
        light = None
        if sim:
            services, ports = _sim_devices(cfg, stack, start=start)
            clock = services.world.clock
            world = services.world

            def light(on: bool) -> None:
                world.light_on = on
        else:
            from drivers.base import Clock

            clock, ports = Clock(1.0, start=start), {}
        early: list[str] = []  # retries while the devices open, before the run exists
        engine: Engine | None = None

        def on_retry(message: str) -> None:
            if engine is None:
                early.append(message)
            else:
                engine.retry_logged(message)

        devices = Devices(cfg, clock, ports=ports, on_retry=on_retry)
        stack.enter_context(devices)
        if run_id is None:
            run_id = new_run(store, cfg, source or {"file": None, "overrides": {}, "sim": sim}, plan)
        engine = Engine(cfg, plan, store, run_id, devices, interrupts=interrupts, display=display, light_switch=light)
        for message in early:
            engine.retry_logged(message)
        outcome = engine.run()
        retries = _retry_count(devices)
        injected = _injected(services) if sim else None
    return ScanResult(run_id, outcome, flux_or_none(store, run_id), retries, injected)


def _retry_count(devices: Devices) -> int:
    n = devices.bus.retry_count if devices.bus else 0
    for dev in (devices.photometer, devices.power):
        if dev is None:
            continue
        n += getattr(dev, "retry_count", 0) + getattr(getattr(dev, "link", None), "retry_count", 0)
    return n


def _injected(services) -> dict:
    out = {}
    if services.dynamixel.faults is not None:
        out.update({f"dynamixel_{k}": v for k, v in services.dynamixel.faults.injected.items()})
    out.update({f"t10a_{k}": v for k, v in services.t10a.faults.injected.items()})
    out.update({f"modbus_{k}": v for k, v in services.modbus.faults.injected.items()})
    return out


def flux_or_none(store: Store, run_id: str) -> RunFlux | None:
    try:
        return run_flux(store.run(run_id), store.points(run_id))
    except DataError:
        return None


def new_run(store: Store, cfg: RigConfig, source: dict, plan: Plan) -> str:
    return store.create_run(
        cfg.as_dict(),
        cfg.hash(),
        source,
        plan.to_json(),
        cfg.run.luminaire or cfg.sim.luminaire,
        cfg.run.operator,
        f"goniorig {__version__}",
    )


def resume_config(store: Store, run_id: str, config_path: str | None) -> tuple[RigConfig, bool]:
    """The config to resume with, refusing a run whose config has changed; and whether it ran simulated."""
    run = store.run(run_id)
    if run.status == "complete":
        raise UsageError(f"run {run_id} is complete; nothing to resume")
    src = run.config_source
    path = config_path or src.get("file")
    if path:
        from rig.config import load, merge

        _, raw = load(path)
        cfg = from_dict(merge(raw, src.get("overrides", {})), path)
        if not cfg.hash_matches(run.config_hash, run.config):
            raise UsageError(
                f"run {run_id}: config hash no longer matches ({path} now {cfg.hash()}, "
                f"the run was started with {run.config_hash}); restore the file or start a new scan"
            )
    else:
        cfg = from_dict(run.config, f"run {run_id}")
        if dict_hash(run.config) != run.config_hash:
            raise UsageError(f"run {run_id}: stored config does not match its hash; the database was edited")
    return cfg, bool(src.get("sim"))


class PlainDisplay(Display):
    """Progress as plain lines on stderr (when it is not a terminal)."""

    def __init__(self, stream=None, every: int = 25):
        self.stream = stream or sys.stderr
        self.every = every

    def start(self, total: int, done: int) -> None:
        print(f"scan: {done}/{total} points done at start", file=self.stream, flush=True)

    def point(self, rec: PointRecord, done: int, total: int, faults: int) -> None:
        if done % self.every == 0 or done == total:
            lux = f"{rec.lux_mean:.4g} lx" if rec.lux_mean is not None else "no reading"
            print(
                f"scan: {done}/{total} points, C{rec.target_c:g} γ{rec.target_gamma:g}: {lux}, faults {faults}",
                file=self.stream,
                flush=True,
            )

    def message(self, text: str) -> None:
        print(f"scan: {text}", file=self.stream, flush=True)

    def gate(self, text: str) -> None:
        print(f"scan: {text}", file=self.stream, flush=True)


class RichDisplay(Display):
    """A rich progress bar: points done of total, ETA, current angles, last lux, faults so far."""

    def __init__(self):
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        self.console = Console(stderr=True)
        self.progress = Progress(
            TextColumn("scan"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeRemainingColumn(),
            TextColumn("{task.fields[status]}"),
            console=self.console,
            transient=False,
        )
        self.task = None

    def start(self, total: int, done: int) -> None:
        self.progress.start()
        self.task = self.progress.add_task("scan", total=total, completed=done, status="")

    def point(self, rec: PointRecord, done: int, total: int, faults: int) -> None:
        lux = f"{rec.lux_mean:.4g} lx" if rec.lux_mean is not None else "—"
        self.progress.update(
            self.task, completed=done, status=f"C{rec.target_c:5.1f}° γ{rec.target_gamma:5.1f}°  {lux}  faults {faults}"
        )

    def message(self, text: str) -> None:
        self.progress.console.print(text, markup=False, highlight=False)

    def gate(self, text: str) -> None:
        self.progress.update(self.task, status=text)

    def stop(self) -> None:
        self.progress.stop()


def display_for_stderr() -> Display:
    return RichDisplay() if sys.stderr.isatty() else PlainDisplay()
