"""Composition of a scan: config → plan → devices (real, or the simulated rig) → executor → store.

For ``--sim`` the devices are the same drivers, pointed at the emulators :mod:`rig.simrig` starts.
"""

from __future__ import annotations

import contextlib
from contextlib import ExitStack
from dataclasses import dataclass

from goniorig import __version__
from goniorig.analysis.reduction import RunFlux, run_flux
from goniorig.config import RigConfig, dict_hash, from_dict
from goniorig.drivers.base import Clock
from goniorig.errors import DataError, UsageError
from goniorig.scanning.devices import Devices
from goniorig.scanning.display import Display
from goniorig.scanning.engine import Engine, Interrupts, Outcome, ScanFailed
from goniorig.scanning.plan import Plan, build, summarize
from goniorig.store import Store


@dataclass
class ScanResult:
    run_id: str
    outcome: Outcome
    flux: RunFlux | None
    driver_retries: int = 0  # retries the drivers made (each one is logged as an event)
    injected: dict | None = None  # faults the simulator injected, by kind


def plan_or_refuse(cfg: RigConfig, sim: bool = True) -> Plan:
    """The plan, or UsageError naming the first soft-limit violation (nothing has moved).

    Dark and shadowed points need someone to switch the luminaire and place the baffle
    (:mod:`rig.darkroom`): the simulator's switch, or the operator; a switch real hardware does not
    have is refused here.
    """
    from goniorig.scanning.darkroom import control_for  # deferred: would load colour, dynamixel_sdk, …

    control_for(cfg, sim)
    plan = build(cfg, sim)
    bad = summarize(plan, cfg).violations
    if bad:
        more = f" (and {len(bad) - 1} more)" if len(bad) > 1 else ""
        raise UsageError(f"plan refused before any motion: {bad[0]}{more}")
    return plan


def execute(
    store: Store,
    run_id: str | None,
    cfg: RigConfig,
    sim: bool,
    display: Display | None = None,
    interrupts: Interrupts | None = None,
    source: dict | None = None,
    ask=None,
    plan: Plan | None = None,
) -> ScanResult:
    """Run (or resume) ``run_id`` to the end of its plan, or until it is stopped.

    With ``run_id`` None a new run is made from ``cfg`` and ``source`` — only once every device has
    opened, so an absent or wrong device leaves nothing in the store. ``ask``: how the operator is
    asked to switch the luminaire or place the baffle (:mod:`rig.darkroom`; default: a prompt on
    the terminal, answered with Enter). ``plan``: a new run's plan where the caller has built it
    (:func:`plan_or_refuse`), so that it is built once.
    """
    if run_id is None:
        plan, start = (plan if plan is not None else plan_or_refuse(cfg, sim=sim)), 0.0
    else:
        run = store.run(run_id)
        plan = Plan.from_json(run.plan, cfg.scan.steps(), cfg.scan.coverage)
        store.acquire(run_id)  # one process measures a run: a live holder is named and refused
        start = store.last_time(run_id)  # the clock continues: a run's times never go backwards
    try:
        return _execute(store, run_id, cfg, sim, plan, start, display, interrupts, source, ask)
    finally:
        if run_id is not None:
            store.release(run_id)


def _execute(store, run_id, cfg, sim, plan, start, display, interrupts, source, ask) -> ScanResult:
    from goniorig.scanning.darkroom import control_for  # deferred: would load colour, dynamixel_sdk, …

    made = run_id is None
    with ExitStack() as stack:
        world = None
        if sim:
            from goniorig.scanning.simrig import (  # deferred: would load colour, dynamixel_sdk, …
                sim_devices,
                sim_transports,
            )

            before = store.sessions(run_id) if run_id is not None else 0
            services, ports = sim_devices(cfg, stack, start=start, session=before)
            transports = sim_transports(cfg, services)
            clock = services.world.clock
            world = services.world
        else:
            clock, ports, transports = Clock(1.0, start=start), {}, {}
        early: list[str] = []  # retries while the devices open, before the run exists
        engine: Engine | None = None

        def on_retry(message: str) -> None:
            if engine is None:
                early.append(message)
            else:
                engine.retry_logged(message)

        def on_note(message: str) -> None:  # logged, not counted as a fault (before the run: dropped)
            if engine is not None:
                engine.note_logged(message)

        show = display.message if display is not None else None
        light = control_for(cfg, sim, world, ask, show, relay=lambda: devices.relay)
        devices = Devices(cfg, clock, ports=ports, on_retry=on_retry, transports=transports, on_note=on_note)
        stack.enter_context(devices)
        if run_id is None:
            run_id = new_run(store, cfg, source or {"file": None, "overrides": {}, "sim": sim}, plan)
            stack.callback(store.release, run_id)
        try:
            engine = Engine(
                cfg, plan, store, run_id, devices, interrupts=interrupts, display=display, light_switch=light
            )
            if light is not None:
                light.log = lambda message: engine.event("light", message)
            for message in early:
                engine.retry_logged(message)
            outcome = engine.run()
        except (ScanFailed, KeyboardInterrupt):
            raise
        except Exception as exc:  # before the executor's own handling: the run still ends stated
            _mark_failed(store, run_id, exc)
            failed = ScanFailed(f"run {run_id} failed ({'scan' if made else 'resume'}): {type(exc).__name__}: {exc}")
            failed.run_id = run_id
            raise failed from None
        retries = _retry_count(devices)
        injected = None
        if sim:
            from goniorig.scanning.simrig import (
                injected as injected_counts,  # deferred: would load colour, dynamixel_sdk, …
            )

            injected = injected_counts(services)
    return ScanResult(run_id, outcome, flux_or_none(store, run_id), retries, injected)


def _mark_failed(store: Store, run_id: str, exc: Exception) -> None:

    with contextlib.suppress(Exception):
        store.event(run_id, "fault", f"{type(exc).__name__}: {exc}")
        store.set_status(run_id, "failed")


def _retry_count(devices: Devices) -> int:
    n = devices.bus.retry_count if devices.bus else 0
    for dev in (devices.photometer, devices.power):
        if dev is None:
            continue
        own = getattr(dev, "retry_count", None)  # a driver that counts its link's retries itself
        n += own if own is not None else getattr(getattr(dev, "link", None), "retry_count", 0)
    return n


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
        from goniorig.config import load, merge  # deferred: would load colour, dynamixel_sdk, …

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
