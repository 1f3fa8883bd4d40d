"""The ``rig`` command line. Machine-readable output (--json) goes to stdout, messages to stderr.

Exit codes: 0 done, 1 failed (device or data fault), 2 bad usage, config or input file,
130 interrupted.
"""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from drivers.base import DeviceError
from rig import __version__
from rig.errors import DataError, RigError, UsageError

app = typer.Typer(
    name="rig",
    help="goniorig: photometric rig controller, photometry and file formats.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


def _reports_errors(fn):
    """Turn the project's errors into one line on stderr and the documented exit code."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except (RigError, DeviceError) as exc:
            Console(stderr=True, highlight=False, soft_wrap=True).print(f"rig: {exc}", markup=False)
            raise typer.Exit(exc.exit_code) from None

    return wrapper


def _version(value: bool):
    if value:
        typer.echo(f"rig {__version__}")
        raise typer.Exit(0)


@app.callback()
def _main(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version.")
    ] = False,
):
    """goniorig: photometric rig controller, photometry and file formats."""
    import logging

    # pymodbus logs every failed exchange (with frame dumps) through Python's last-resort handler;
    # our drivers report those failures themselves, as one line.
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)


@app.command()
@_reports_errors
def units(
    value: Annotated[float, typer.Argument(help="The number to convert.")],
    src: Annotated[str, typer.Argument(metavar="FROM", help="Unit to convert from, e.g. footlambert.")],
    dst: Annotated[str, typer.Argument(metavar="TO", help="Unit to convert to, e.g. nit.")],
    digits: Annotated[int, typer.Option(min=1, max=17, help="Significant figures printed.")] = 4,
):
    """Convert a photometric quantity between units, e.g. `rig units 1 footlambert nit` → 3.426."""
    from rig.units import convert

    if not math.isfinite(value):
        raise UsageError(f"VALUE must be a finite number, got {value}")
    typer.echo(f"{convert(value, src, dst):.{digits}g}")


DbOpt = Annotated[str | None, typer.Option("--db", help="Run database (default: $RIG_DB or ./rig-runs.sqlite).")]


def _db(path: str | None) -> str:
    from rig.store import default_db

    return path or default_db()


def _store(path: str | None, create: bool = True):
    """The run store. GONIORIG_DEBUG_COMMIT_DELAY_S (tests only) sleeps inside each point's transaction."""
    import os

    from rig.store import Store

    return Store(_db(path), create=create, commit_delay_s=float(os.environ.get("GONIORIG_DEBUG_COMMIT_DELAY_S", "0")))


@app.command()
@_reports_errors
def integrate(
    source: Annotated[str, typer.Argument(help="An .ies or .ldt file, or a run id.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object to stdout.")] = False,
    db: DbOpt = None,
):
    """Total flux, zonal lumens, beam/field angles, CIE flux code and efficacy of a file or a run."""
    from rig.formats import read_distribution
    from rig.photometry import summary

    path = Path(source)
    if path.suffix.lower() in (".ies", ".ldt", ".eul") or path.exists():
        dist = read_distribution(path)
        result = {"source": str(path), **summary(dist)}
    else:
        result = _run_summary(source, db)
    if as_json:
        typer.echo(json.dumps(_jsonable(result)))
    else:
        _print_summary(result)


def _run_summary(run_id: str, db: str | None) -> dict:
    from rig.analysis import run_flux
    from rig.errors import DataError
    from rig.photometry import summary
    from rig.store import Store

    with Store(_db(db), create=False) as store:
        run = store.run(run_id)
        rf = run_flux(run, store.points(run_id))
    if rf.distribution is None:
        raise DataError(
            f"run {run_id}: not every grid point is good, so only the total flux is known "
            f"({rf.flux_lm:.1f} lm from scattered directions)"
        )
    dist = rf.distribution
    if rf.power_w:
        from dataclasses import replace

        dist = replace(dist, input_watts=rf.power_w)
    out = {"source": f"run {run_id}", **summary(dist)}
    out["flux_u_lm"] = rf.flux_u_lm
    out["flux_u_total_lm"] = rf.flux_u_total_lm
    out["flux_is_lower_bound"] = rf.lower_bound
    out["stabilised"] = rf.stabilised
    out["warnings"] = rf.warnings
    _print_warnings(rf.warnings)
    return out


def _jsonable(obj):
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    return obj


def _deg(v) -> str:
    return "—" if v is None else f"{v:.1f}°"


def _print_summary(r: dict) -> None:
    out = Console(highlight=False)
    u = r["flux_u_lm"]
    flux_text = f"{r['flux_lm']:.1f} lm" + (f" ± {u:.2g} lm (discretisation)" if u is not None else "")
    head = Table(title=f"{r['source']}", show_header=False, box=None)
    head.add_row("total flux", flux_text)
    head.add_row("  down / up", f"{r['flux_down_lm']:.1f} lm / {r['flux_up_lm']:.1f} lm")
    head.add_row("max intensity", f"{r['max_cd']:.1f} cd")
    head.add_row("symmetry", f"{r['symmetry']} ({r['n_c']} C × {r['n_gamma']} γ, {r['interpolation']} cubic)")
    head.add_row("CIE flux code", " ".join(str(n) for n in r["cie_flux_code"]))
    eff = r["efficacy_lm_per_w"]
    head.add_row("efficacy", "— (no input watts in the file)" if eff is None else f"{eff:.1f} lm/W")
    out.print(head)
    beams = Table(title="beam and field angles")
    for col in ("plane", "beam (IES)", "field (IES)", "beam (CIE)", "field (CIE)"):
        beams.add_column(col, justify="right")
    for plane in ("C0-C180", "C90-C270"):
        beams.add_row(
            plane,
            _deg(r["beam_angle_deg"][plane]),
            _deg(r["field_angle_deg"][plane]),
            _deg(r["beam_angle_cie_deg"][plane]),
            _deg(r["field_angle_cie_deg"][plane]),
        )
    out.print(beams)
    zones = Table(title="zonal lumens")
    zones.add_column("zone", justify="right")
    zones.add_column("lm", justify="right")
    zones.add_column("% of total", justify="right")
    for zone, lm in r["zonal_lm"].items():
        zones.add_row(f"{zone}°", f"{lm:.1f}", f"{100 * lm / r['flux_lm']:.1f}")
    out.print(zones)


# ------------------------------------------------------------------------------ hardware: servos

PortOpt = Annotated[str, typer.Option("--port", help="Serial port, e.g. /dev/ttyUSB0.")]
GantryPortOpt = Annotated[
    str | None, typer.Option("--port", help="Serial port of the Dynamixel bus (default: from --config).")
]
BaudOpt = Annotated[int | None, typer.Option("--baud", help="Bus baud rate (default: from --config, or 1000000).")]
AzIdOpt = Annotated[int | None, typer.Option("--az-id", help="Servo ID of the azimuth (C) axis.")]
ElIdOpt = Annotated[int | None, typer.Option("--el-id", help="Servo ID of the elevation (γ) axis.")]
ConfigOpt = Annotated[str | None, typer.Option("--config", help="rig.toml: axes, port and baud.")]


def _axes(config: str | None, port: str | None, baud: int | None, az_id: int | None, el_id: int | None):
    """(port, baud, azimuth AxisConfig, elevation AxisConfig) from the config (or the defaults) and overrides."""
    from dataclasses import replace

    from drivers.dynamixel import AxisConfig, _check_id
    from rig import config as rc

    cfg = rc.load(config)[0] if config else rc.RigConfig()
    port = port or (cfg.axes.azimuth.port if config else None)
    if port is None:
        raise UsageError("give --port, or --config with the axes' port")
    az, el = (
        AxisConfig.from_section("azimuth", cfg.axes.azimuth),
        AxisConfig.from_section("elevation", cfg.axes.elevation),
    )
    if az_id is not None:
        _check_id(az_id)
        az = replace(az, servo_id=az_id)
    if el_id is not None:
        _check_id(el_id)
        el = replace(el, servo_id=el_id)
    return port, baud or cfg.axes.azimuth.baud, az, el


def _gantry(port: str, baud: int, az, el):
    from drivers.dynamixel import DynamixelBus, open_gantry

    bus = DynamixelBus(port, baud=baud)
    return bus, open_gantry(bus, az, el)


@app.command()
@_reports_errors
def ping(
    port: GantryPortOpt = None,
    baud: BaudOpt = None,
    config: ConfigOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON list.")] = False,
):
    """List the servos on a Dynamixel bus (broadcast ping), with their IDs and models."""
    from drivers.dynamixel import DynamixelBus, model_name

    port, baud, _, _ = _axes(config, port, baud, None, None)
    with DynamixelBus(port, baud=baud) as bus:
        found = bus.scan()
    if not found:
        raise DeviceError(f"no servo answered on {port} at {baud} baud")
    rows = [{"id": i, "model": m, "model_name": model_name(m), "firmware": fw} for i, (m, fw) in found.items()]
    if as_json:
        typer.echo(json.dumps(rows))
        return
    table = Table(title=f"servos on {port} at {baud} baud")
    for col in ("ID", "model", "number", "firmware"):
        table.add_column(col, justify="right")
    for r in rows:
        table.add_row(str(r["id"]), r["model_name"], str(r["model"]), str(r["firmware"]))
    Console(highlight=False).print(table)


@app.command()
@_reports_errors
def home(
    port: GantryPortOpt = None,
    baud: BaudOpt = None,
    az_id: AzIdOpt = None,
    el_id: ElIdOpt = None,
    config: ConfigOpt = None,
):
    """Move both axes to their home positions (by default C = 0°, γ = 0°: nadir) and report where they settled."""
    port, baud, az, el = _axes(config, port, baud, az_id, el_id)
    bus, g = _gantry(port, baud, az, el)
    with bus:
        got = g.home()
    typer.echo(f"azimuth {got['azimuth']:.2f}°  elevation {got['elevation']:.2f}°")


@app.command()
@_reports_errors
def jog(
    axis: Annotated[str, typer.Option("--axis", help="az (C) or el (γ).")],
    deg: Annotated[float, typer.Option("--deg", help="Target angle of that axis, degrees.")],
    port: GantryPortOpt = None,
    baud: BaudOpt = None,
    az_id: AzIdOpt = None,
    el_id: ElIdOpt = None,
    config: ConfigOpt = None,
):
    """Move one axis to an angle (checked against its soft limits first) and report the read-back."""
    names = {"az": "azimuth", "azimuth": "azimuth", "el": "elevation", "elevation": "elevation"}
    if axis.lower() not in names:
        raise UsageError(f"--axis must be az or el, got '{axis}'")
    name = names[axis.lower()]
    port, baud, az, el = _axes(config, port, baud, az_id, el_id)
    (az if name == "azimuth" else el).check(deg)  # before any byte is sent
    bus, g = _gantry(port, baud, az, el)
    with bus:
        got = g.move_axes({name: deg})
    typer.echo(f"{name} {got[name]:.2f}°")


# ------------------------------------------------------------------------------ meters


@app.command()
@_reports_errors
def read(
    port: PortOpt,
    photometer: Annotated[str | None, typer.Option("--photometer", help="t10a or modbus-lux.")] = None,
    power: Annotated[str | None, typer.Option("--power", help="sdm120 or sdm230.")] = None,
    count: Annotated[int, typer.Option("--count", min=1, max=100000, help="Number of readings.")] = 1,
    as_json: Annotated[bool, typer.Option("--json", help="One JSON object per line per reading.")] = False,
    baud: Annotated[int | None, typer.Option("--baud", help="Line speed (default: the device's).")] = None,
    parity: Annotated[str | None, typer.Option("--parity", help="N, E or O (Modbus; default: the device's).")] = None,
    unit: Annotated[int | None, typer.Option("--unit", help="Modbus unit ID (default: the map's, or 1).")] = None,
    lux_map: Annotated[
        str, typer.Option("--map", help="Lux register map: s-light-01, sen0644, rs-gz-n01.")
    ] = "s-light-01",
    head: Annotated[int, typer.Option("--head", help="T-10A receptor head 0–29.")] = 0,
):
    """Read a photometer (illuminance, lx) or a power meter (V, A, W, PF, Hz, kWh) once or --count times.

    A Modbus --port may be a serial device or HOST:PORT for Modbus TCP.
    """
    if (photometer is None) == (power is None):
        raise UsageError("give exactly one of --photometer t10a|modbus-lux and --power sdm120|sdm230")
    if photometer is not None and photometer not in ("t10a", "modbus-lux"):
        raise UsageError(f"--photometer must be t10a or modbus-lux, got '{photometer}'")
    if power is not None and power not in ("sdm120", "sdm230"):
        raise UsageError(f"--power must be sdm120 or sdm230, got '{power}'")
    out = Console(highlight=False)
    with _meter(photometer, power, port, baud, parity, unit, lux_map, head) as take:
        for _ in range(count):
            row = take()
            if as_json:
                typer.echo(json.dumps(_jsonable(row)))
            else:
                out.print(_reading_line(row), markup=False)


def _reading_line(row: dict) -> str:
    if "lux" in row:
        flags = f" ({', '.join(row['flags'])})" if row["flags"] else ""
        return f"{row['lux']:.4g} lx{flags}" if row["ok"] else f"no valid reading{flags}"
    return (
        f"{row['voltage_v']:.1f} V  {row['current_a']:.4f} A  {row['power_w']:.2f} W  PF {row['power_factor']:.3f}  "
        f"{row['frequency_hz']:.2f} Hz  {row['energy_kwh']:.4f} kWh"
    )


def _meter(photometer, power, port, baud, parity, unit, lux_map, head):
    """The meter `rig read` asks for, built through the device registry from a config section."""
    from contextlib import contextmanager

    from drivers.base import Clock, OpenContext
    from rig import config as rc
    from rig.devices import PHOTOMETER, POWER, open_device

    if photometer == "t10a":
        from drivers.t10a import BAUD

        if baud not in (None, BAUD):
            raise UsageError(f"the T-10A talks at {BAUD} baud only")
    if photometer == "modbus-lux":
        from drivers.modbus_lux import PRESETS

        if lux_map not in PRESETS:
            raise UsageError(f"unknown lux register map '{lux_map}'; use one of {', '.join(PRESETS)}")
    role = PHOTOMETER if photometer else POWER
    section = {"driver": photometer or power, "port": port, "baud": baud, "parity": parity}
    if photometer:
        section.update({"unit": unit, "map": lux_map, "head": head})
    else:
        section["unit"] = 1 if unit is None else unit
    cfg = rc.from_dict({role: {k: v for k, v in section.items() if v is not None}}, "rig read")

    @contextmanager
    def opened():
        dev = open_device(cfg, role, OpenContext(Clock(1.0)))
        try:
            yield (lambda: _reading_row(dev.read())) if photometer else dev.read_power
        finally:
            dev.close()

    return opened()


def _reading_row(r) -> dict:
    return {"lux": r.value if r.ok else None, "ok": r.ok, "flags": list(r.flags), "range": r.range}


# ------------------------------------------------------------------------------ scans


@app.command()
@_reports_errors
def scan(
    sim: Annotated[bool, typer.Option("--sim", help="Run against the simulated rig (emulators in-process).")] = False,
    config: Annotated[str | None, typer.Option("--config", help="rig.toml (default: built-in defaults).")] = None,
    luminaire: Annotated[str | None, typer.Option("--luminaire", help="Simulated luminaire SPEC.")] = None,
    grid: Annotated[str | None, typer.Option("--grid", help="ΔC x Δγ in degrees, e.g. 15x5.")] = None,
    seed: Annotated[int | None, typer.Option("--seed", help="Seed of the simulation.")] = None,
    out: Annotated[str | None, typer.Option("--out", help="Write the run's report, IES and LDT files here.")] = None,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="Print the plan and its estimate; move nothing.")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the result as JSON on stdout.")] = False,
    db: DbOpt = None,
):
    """Scan the luminaire: move, settle, read and store every planned point, then report the flux."""
    from rig import config as rc
    from rig.scan import plan_or_refuse

    raw: dict = {}
    if config:
        _, raw = rc.load(config)
    overrides = {}
    if luminaire is not None:
        from rig.simrig import parse_luminaire

        parse_luminaire(luminaire)  # refuse a bad spec before anything else
        overrides["sim.luminaire"] = luminaire
    if grid is not None:
        overrides["scan.grid"] = grid
    if seed is not None:
        overrides["sim.seed"] = seed
    cfg = rc.from_dict(rc.merge(raw, overrides), config or "--grid/--luminaire/--seed")
    if sim:
        from rig.simrig import parse_luminaire

        parse_luminaire(cfg.sim.luminaire)
    plan = plan_or_refuse(cfg, sim=sim) if not dry_run else None
    if dry_run:
        _print_dry_run(cfg, as_json)
        return
    del plan  # checked above; execute() makes the run once the devices are open
    with _store(db) as store:
        _execute(store, None, cfg, sim, as_json, out, source={"file": config, "overrides": overrides, "sim": sim})


def _execute(store, run_id, cfg, sim, as_json, out, source=None):
    import signal

    from rig.engine import ScanFailed
    from rig.scan import display_for_stderr, execute

    # The engine handles Ctrl-C while it runs; before and after it (opening devices, printing the
    # result) a press that comes late, e.g. the second of a double press, must not cut the output.
    quiet = {s: signal.signal(s, lambda *_: None) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        try:
            result = execute(store, run_id, cfg, sim, display=display_for_stderr(), source=source)
        except ScanFailed as exc:
            failed = getattr(exc, "run_id", None) or run_id
            if failed:
                _print_result(store, failed, as_json, out=None)
            raise
        run_id = result.run_id
        _print_result(store, run_id, as_json, out)
    finally:
        for s, h in quiet.items():
            signal.signal(s, h)
    if result.outcome.status == "interrupted":
        raise typer.Exit(130)


def _flux_fields(run, rf) -> dict:
    """The flux keys of `scan --json` and `show --json`: the number, its uncertainty, what it means."""
    row = {
        "flux_lm": rf.flux_lm if rf else None,
        "flux_u_lm": rf.flux_u_lm if rf else None,
        "flux_u_total_lm": rf.flux_u_total_lm if rf else None,
        "flux_is_lower_bound": rf.lower_bound if rf else None,
        "stabilised": rf.stabilised if rf else None,
        "epoch_s": rf.epoch_s if rf else None,
        "epoch_source": rf.epoch_source if rf else None,
        "warnings": rf.warnings if rf else [],
    }
    if run.config_source.get("sim") and rf is not None and rf.epoch_s is not None:
        from rig.analysis import run_config
        from rig.simrig import sim_truth_flux

        row["sim_truth_flux_lm"] = sim_truth_flux(run_config(run), rf.epoch_s)
    return row


def _print_warnings(warnings: list[dict]) -> None:
    err = Console(stderr=True, highlight=False, soft_wrap=True)
    for w in warnings:
        err.print(f"rig: warning: {w['message']} [{w['code']}]", markup=False)


def _flux_text(row: dict) -> str:
    if row["flux_lm"] is None:
        return "flux —"
    bound = " (a lower bound)" if row["flux_is_lower_bound"] else ""
    text = f"{row['flux_lm']:.1f} ± {row['flux_u_lm']:.1f} lm{bound}"
    if "sim_truth_flux_lm" in row:
        return f"measured {text}, simulated truth {row['sim_truth_flux_lm']:.1f} lm"
    return f"flux {text}"


def _print_result(store, run_id: str, as_json: bool, out: str | None) -> None:
    from rig.scan import flux_or_none

    run = store.run(run_id)
    rf = flux_or_none(store, run_id)
    row = {**run.summary(), **_flux_fields(run, rf), "rig_time_s": run.rig_time_s}
    if out and rf is not None and rf.distribution is not None and run.status == "complete":
        row["files"] = _write_run_files(store, run_id, out)
    _print_warnings(row["warnings"])
    if as_json:
        typer.echo(json.dumps(_jsonable(row)))
        return
    typer.echo(f"run {run_id}: {run.status}, {run.points_done}/{run.points_planned} points, {_flux_text(row)}")
    if run.status == "interrupted":
        typer.echo(f"resume with: rig resume {run_id}")


def _write_run_files(store, run_id: str, out: str) -> list[str]:
    """The run's IES and LDT files (measured grid) and its HTML report, into DIR."""
    from rig import report
    from rig.exports import export_run

    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    files = []
    for fmt, name in (("ies", f"{run_id}.ies"), ("ldt", f"{run_id}.ldt")):
        export_run(store, run_id, fmt, d / name, grid=None)
        files.append(str(d / name))
    files.append(str(report.build(store, run_id, d)))
    return files


def _print_dry_run(cfg, as_json: bool) -> None:
    from rig.plan import build, summarize

    plan = build(cfg)
    s = summarize(plan, cfg)
    row = {
        "points": s.points,
        "measure": s.measure,
        "reference": s.reference,
        "dark": s.dark,
        "travel_deg": s.travel_deg,
        "duration_s": s.duration_s,
        "lower_bound_s": s.lower_bound_s,
        "violations": s.violations,
        "grid": cfg.scan.grid,
        "coverage": cfg.scan.coverage,
    }
    if as_json:
        typer.echo(json.dumps(row))
    else:
        typer.echo(
            f"{s.points} points ({s.measure} measurement, {s.reference} reference, {s.dark} dark) on a "
            f"{cfg.scan.grid} grid over the {cfg.scan.coverage}"
        )
        typer.echo(
            f"estimated duration {s.duration_s / 60:.1f} min (lower bound {s.lower_bound_s / 60:.1f} min); "
            f"travel azimuth {s.travel_deg['azimuth']:.0f}°, elevation {s.travel_deg['elevation']:.0f}°"
        )
        if s.violations:
            typer.echo(f"{len(s.violations)} soft-limit violations; nothing would move:")
            for v in s.violations[:20]:
                typer.echo(f"  {v}")
        else:
            typer.echo("every point is within the soft limits")
    if s.violations:
        raise typer.Exit(2)


@app.command()
@_reports_errors
def resume(
    run_id: Annotated[str, typer.Argument(help="The run to continue.")],
    config: Annotated[str | None, typer.Option("--config", help="The run's config file, if it moved.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the result as JSON on stdout.")] = False,
    db: DbOpt = None,
):
    """Measure the points an interrupted or failed run is missing (its config must not have changed)."""
    from rig.scan import resume_config

    with _store(db, create=False) as store:
        cfg, sim = resume_config(store, run_id, config)
        _execute(store, run_id, cfg, sim, as_json, None)


@app.command()
@_reports_errors
def runs(
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON list.")] = False,
    db: DbOpt = None,
):
    """List the runs in the database."""
    from rig.store import Store

    with Store(_db(db), create=False) as store:
        rows = [r.summary() for r in store.runs()]
    if as_json:
        typer.echo(json.dumps(rows))
        return
    table = Table(title="runs")
    for col in ("run", "status", "points", "created", "luminaire"):
        table.add_column(col)
    for r in rows:
        table.add_row(
            r["run_id"], r["status"], f"{r['points_done']}/{r['points_planned']}", r["created"][:19], r["luminaire"]
        )
    Console(highlight=False).print(table)


@app.command()
@_reports_errors
def show(
    run_id: Annotated[str, typer.Argument(help="The run.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    db: DbOpt = None,
):
    """Status, counts, duration, flux and the event log of one run."""
    from collections import Counter
    from dataclasses import asdict

    from rig.scan import flux_or_none
    from rig.store import Store

    with Store(_db(db), create=False) as store:
        run = store.run(run_id)
        events = store.events(run_id)
        points = store.points(run_id)
        rf = flux_or_none(store, run_id)
    flagged = sum(1 for p in points if p.flags)
    row = {
        **run.summary(),
        "updated": run.updated,
        "rig_time_s": run.rig_time_s,
        "config_hash": run.config_hash,
        "software": run.software,
        "points_flagged": flagged,
        **_flux_fields(run, rf),
        "budget_lm": rf.budget_lm if rf else None,
        "stabilisation": [asdict(g) for g in run.gate],
        "event_counts": dict(Counter(e["kind"] for e in events)),
        "events": events,
    }
    if as_json:
        typer.echo(json.dumps(_jsonable(row)))
        return
    out = Console(highlight=False)
    out.print(
        f"run {run.run_id}: {run.status}, {run.points_done}/{run.points_planned} points "
        f"({flagged} flagged), {run.rig_time_s / 60:.1f} min of rig time",
        markup=False,
    )
    if rf:
        out.print(
            f"{_flux_text(row)} (measurement), ± {rf.flux_u_total_lm:.1f} lm with distance and meter class",
            markup=False,
        )
        state = "stabilised" if rf.stabilised else "UNSTABILISED"
        epoch = f" at {rf.epoch_s:.0f} s" if rf.epoch_s is not None else ""
        out.print(f"{state}; the drift correction refers to the {rf.epoch_source}{epoch}", markup=False)
        for w in rf.warnings:
            out.print(f"warning: {w['message']} [{w['code']}]", markup=False)
    table = Table(title="events")
    for col in ("rig time", "kind", "message"):
        table.add_column(col)
    for e in events[-200:]:
        table.add_row(f"{e['t']:.1f} s" if e["t"] is not None else "", e["kind"], e["message"])
    out.print(table)


@app.command("fit")
@_reports_errors
def fit_cmd(
    source: Annotated[str, typer.Argument(help="A run id, or an .ies/.ldt file.")],
    model: Annotated[str, typer.Option("--model", help="spot, lambert, iso, or auto (the preferred one).")] = "auto",
    tilt: Annotated[bool, typer.Option("--tilt", help="Fit a tilt of the optical axis (2 angles).")] = False,
    offset: Annotated[bool, typer.Option("--offset", help="Fit a stray-light/ambient offset.")] = False,
    gain: Annotated[bool, typer.Option("--gain", help="Fit a meter gain (prior 1 ± 3 %).")] = False,
    fixed_noise: Annotated[
        bool, typer.Option("--fixed-noise", help="One σ for every point, not (f·E)² + σ₀².")
    ] = False,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the sampler.")] = 0,
    max_steps: Annotated[int, typer.Option("--max-steps", min=200, help="Step budget per model.")] = 20_000,
    save: Annotated[
        bool, typer.Option("--save", help="Keep the chain with the run; a saved chain is extended.")
    ] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    db: DbOpt = None,
):
    """Fit Warn-spot, Lambertian and isotropic models with emcee; flux, s and beam angle with intervals."""
    from rig.fit import MODELS, PRIORS_TEXT, FitData, adequacy, candidate_specs, compare, fit, result_dict, screen

    if model not in (*MODELS, "auto"):
        raise UsageError(f"--model must be spot, lambert, iso or auto, got '{model}'")
    path = Path(source)
    store = None
    if path.suffix.lower() in (".ies", ".ldt", ".eul") or path.exists():
        from rig.formats import read_distribution
        from rig.photometry import flux

        if save:
            raise UsageError("--save keeps a chain with a run; it does not apply to a file")
        dist = read_distribution(path)
        data = FitData.from_distribution(dist, str(path))
        q = flux(dist)
        quad = {"flux_lm": q.flux_lm, "flux_u_lm": q.u_lm or 0.0, "down_lm": q.down_lm}
    else:
        from rig.analysis import run_flux

        store = _store(db, create=False)
        run = store.run(source)
        points = store.points(source)
        data = FitData.from_run(run, points)
        rf = run_flux(run, points)
        dist = rf.distribution
        down = rf.grid_result.down_lm if rf.grid_result is not None else rf.flux_lm
        quad = {"flux_lm": rf.flux_lm, "flux_u_lm": rf.flux_u_lm, "down_lm": down}
    try:
        results = {}
        # auto with no nuisance flags searches every family with every nuisance variant
        specs = candidate_specs(
            search=model == "auto" and not (tilt or offset or gain),
            tilt=tilt,
            offset=offset,
            gain=gain,
            noise=not fixed_noise,
        )
        if model != "auto":
            specs = {model: specs[model]} | {k: v for k, v in specs.items() if k != model}
        specs, dropped, modes = screen(data, specs)
        if model != "auto" and model not in specs:
            raise DataError(
                f"{source}: the {model} model is far from these data (its best log-likelihood is "
                f"{dropped[model]['below_best']:.0f} below the best model's); fit --model auto"
            )
        for name, spec in specs.items():
            key = {
                "model": spec.model,
                "tilt": spec.tilt,
                "offset": spec.offset,
                "gain": spec.gain,
                "noise": spec.noise,
                "seed": seed,
            }
            previous = None
            if store is not None and save:
                from rig.store import load_chain

                previous = load_chain(store, source, key)
            results[name] = fit(data, spec, seed=seed, max_steps=max_steps, previous=previous, mode=modes.get(name))
            if store is not None and save:
                from rig.store import save_chain

                save_chain(store, source, key, results[name].chain.full, results[name].chain.full_log_prob)
    finally:
        if store is not None:
            store.close()
    preferred, table = compare(results)
    table.update({n: {"screened": True, **v} for n, v in dropped.items()})
    chosen = preferred if model == "auto" else model
    out = {
        "source": str(source),
        **result_dict(results[chosen]),
        "variant": chosen,
        "preferred": preferred,
        "comparison": table,
        "quadrature": quad,
        "priors": PRIORS_TEXT,
    }
    ad = adequacy(results[chosen], quad, dist)
    out["adequate"] = out["model_adequate"] = ad["adequate"]
    out["adequacy_reasons"] = ad["reasons"]
    out["adequacy_checks"] = ad["checks"]
    fl = ad["checks"]["flux"]
    out["adequacy"] = (
        f"fitted flux in the measured range {fl['fitted_lm']:.1f} lm vs quadrature {fl['quadrature_lm']:.1f}"
        f" lm: difference {fl['difference_lm']:+.1f} lm against a combined 1σ of {fl['combined_u_lm']:.1f} lm"
        + ("" if ad["adequate"] else "; the model does not describe these data: " + "; ".join(ad["reasons"]))
    )
    out["warnings"] = []
    if not ad["adequate"]:
        from rig.checks import warning

        out["warnings"].append(
            warning("fit_inadequate", f"the {chosen} fit does not describe the data: " + "; ".join(ad["reasons"]))
        )
    _print_warnings(out["warnings"])
    if not results[chosen].converged:
        _print_warnings(
            [
                {
                    "code": "not_converged",
                    "message": f"the {chosen} chain did not converge within {max_steps} steps; "
                    "its intervals are not to be trusted",
                }
            ]
        )
    if as_json:
        typer.echo(json.dumps(_jsonable(out)))
        return
    _print_fit(out)


def _print_fit(out: dict) -> None:
    c = Console(highlight=False)
    shown = out["variant"]
    why = "preferred" if shown == out["preferred"] else f"as asked; the preferred model is {out['preferred']}"
    c.print(
        f"{out['source']}: {shown} model ({why}), "
        f"{'converged' if out['converged'] else 'NOT converged'} after {out['n_steps']} steps, "
        f"acceptance {out['acceptance']:.2f}",
        markup=False,
    )
    t = Table(title=f"posterior of the {shown} model")
    for col in ("parameter", "median", "68 %", "95 %"):
        t.add_column(col, justify="right")
    for name, v in out["params"].items():
        t.add_row(
            name, f"{v['median']:.4g}", f"{v['lo68']:.4g} – {v['hi68']:.4g}", f"{v['lo95']:.4g} – {v['hi95']:.4g}"
        )
    c.print(t)
    m = Table(title="model comparison (PSIS-LOO; WAIC beside it)")
    for col in ("model", "elpd_loo", "Δ", "± SE", "k̂ bad", "elpd_waic", "params"):
        m.add_column(col, justify="right")
    for name, v in out["comparison"].items():
        if v.get("screened"):
            m.add_row(name, "screened", f"{-v['below_best']:.0f}*", "", "", "", "")
            continue
        m.add_row(
            name,
            f"{v['elpd_loo']:.1f}",
            f"{v['loo_delta']:.1f}",
            f"{v['loo_delta_se']:.1f}",
            str(v["pareto_k_bad"]),
            f"{v['elpd_waic']:.1f}",
            str(v["n_params"]),
        )
    c.print(m)
    if any(v.get("screened") for v in out["comparison"].values()):
        c.print("* screened out, not sampled: its best log-likelihood lies this far below the best", markup=False)
    c.print(out["adequacy"], markup=False)
    r = out["residuals"]
    c.print(
        f"{r['n_beyond_3sigma']} of {r['n_points']} points beyond 3σ of the posterior-predictive median", markup=False
    )


@app.command()
@_reports_errors
def export(
    run_id: Annotated[str, typer.Argument(help="The run.")],
    fmt: Annotated[str, typer.Option("--format", help="ies (LM-63-2019), ies2002, ldt, csv or json.")],
    out: Annotated[str, typer.Option("--out", help="The file to write.")],
    grid: Annotated[str, typer.Option("--grid", help="Standard grid ΔC x Δγ to resample onto (IES/LDT).")] = "15x5",
    symmetry: Annotated[str | None, typer.Option("--symmetrise", help="axial, bilateral or quadrant.")] = None,
    db: DbOpt = None,
):
    """Export a run: IES or LDT (absolute photometry, the rig's metadata), or CSV/JSON of every raw point."""
    from rig.config import parse_grid
    from rig.exports import export_run

    try:
        g = parse_grid(grid)
    except ValueError as exc:
        raise UsageError(f"--grid: {exc}") from None
    with _store(db, create=False) as store:
        info = export_run(store, run_id, fmt, out, grid=g, symmetry=symmetry)
    note = (
        f", symmetrised ({info['symmetry']}): RMS residual {100 * info['symmetry_residual']:.2f} % of max"
        if "symmetry" in info
        else ""
    )
    resampled = " (resampled onto the standard grid)" if info.get("resampled") else ""
    typer.echo(f"wrote {info['file']}{resampled}{note}")


@app.command()
@_reports_errors
def plot(
    source: Annotated[str, typer.Argument(help="A run id, or an .ies/.ldt file.")],
    kind: Annotated[str, typer.Option("--kind", help="polar, cartesian, isocandela, isolux, fit or corner.")],
    out: Annotated[str, typer.Option("--out", help="F.png or F.svg")],
    height: Annotated[float, typer.Option("--height", help="Mounting height for isolux (m).")] = 3.0,
    units: Annotated[str, typer.Option("--units", help="cd/klm or cd (polar, cartesian).")] = "",
    seed: Annotated[int, typer.Option("--seed", help="Seed of the fit (fit, corner).")] = 0,
    db: DbOpt = None,
):
    """Draw a diagram of a run or a photometric file."""
    from rig import diagrams

    if kind not in diagrams.KINDS:
        raise UsageError(f"--kind must be one of {', '.join(diagrams.KINDS)}, got '{kind}'")
    if units not in ("", "cd", "cd/klm"):
        raise UsageError(f"--units must be cd or cd/klm, got '{units}'")
    diagrams.check_out(out)
    path = Path(source)
    if path.suffix.lower() in (".ies", ".ldt", ".eul") or path.exists():
        from rig.formats import read_distribution

        dist = read_distribution(path)
        title = dist.keywords.get("LUMINAIRE") or path.name
        data = None
        if kind in ("fit", "corner"):
            from rig.fit import FitData

            data = FitData.from_distribution(dist, str(path))
    else:
        from rig.analysis import run_flux
        from rig.fit import FitData

        with _store(db, create=False) as store:
            run = store.run(source)
            points = store.points(source)
        rf = run_flux(run, points)
        if rf.distribution is None:
            from rig.errors import DataError

            raise DataError(f"run {source}: not every grid point is good; it cannot be drawn on its grid")
        dist = rf.distribution
        title = f"run {source}"
        data = FitData.from_run(run, points) if kind in ("fit", "corner") else None
    if kind == "polar":
        diagrams.polar(dist, out, units=units or "cd/klm", title=title)
    elif kind == "cartesian":
        diagrams.cartesian(dist, out, units=units or "cd", title=title)
    elif kind == "isocandela":
        diagrams.isocandela(dist, out, title=title)
    elif kind == "isolux":
        diagrams.isolux(dist, out, height_m=height, title=title)
    else:
        from rig.fit import fit_preferred

        preferred, results, _ = fit_preferred(data, seed=seed)
        best = results[preferred]
        if kind == "fit":
            diagrams.fit_plot(best, data, out)
        else:
            diagrams.corner_plot(best, out)
    typer.echo(f"wrote {out}")


@app.command()
@_reports_errors
def report(
    run_id: Annotated[str, typer.Argument(help="The run.")],
    out: Annotated[str, typer.Option("--out", help="Directory for the HTML report.")],
    height: Annotated[float, typer.Option("--height", help="Mounting height of the isolux diagram (m).")] = 3.0,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the fit.")] = 0,
    db: DbOpt = None,
):
    """One self-contained HTML report of a run (images inlined; opens with no network)."""
    from rig import report as rep

    with _store(db, create=False) as store:
        path = rep.build(store, run_id, out, seed=seed, height_m=height)
    typer.echo(f"wrote {path}")


config_app = typer.Typer(help="The rig configuration file.", no_args_is_help=True)
app.add_typer(config_app, name="config")


@config_app.command("check")
@_reports_errors
def config_check(file: Annotated[str, typer.Argument(help="rig.toml")]):
    """Validate a config file; print its hash and the plan it gives."""
    from rig import config as rc
    from rig.plan import build, summarize

    cfg, _ = rc.load(file)
    s = summarize(build(cfg), cfg)
    typer.echo(f"{file}: valid (hash {cfg.hash()}); {s.points} points, {len(s.violations)} soft-limit violations")
    if s.violations:
        raise UsageError(f"{file}: {s.violations[0]}")


@config_app.command("example")
def config_example():
    """Print a commented template with every key and its default."""
    from rig.config import EXAMPLE

    typer.echo(EXAMPLE, nl=False)


# ------------------------------------------------------------------------------ simulator

sim_app = typer.Typer(help="The simulated rig.", no_args_is_help=True)
app.add_typer(sim_app, name="sim")


@sim_app.command("serve")
@_reports_errors
def sim_serve(
    luminaire: Annotated[
        str | None, typer.Option("--luminaire", help="Simulated luminaire SPEC (default: the config's).")
    ] = None,
    speedup: Annotated[float, typer.Option("--speedup", help="Rig time per wall second.", min=0.01)] = 1.0,
    seed: Annotated[int | None, typer.Option("--seed", help="Seed of the simulation's noise.")] = None,
    config: ConfigOpt = None,
):
    """Start the emulated devices, print their port map as JSON on the first line, run until Ctrl-C.

    With --config the simulated world follows the rig described there (distance, axes, meter noise,
    luminaire); the clock runs at --speedup (1 by default, for drivers that use wall time).
    """
    import signal
    import sys
    import threading
    from contextlib import ExitStack

    from rig import config as rc
    from rig.scan import world_config
    from rig.simrig import parse_luminaire, start_sim

    cfg = rc.load(config)[0] if config else rc.RigConfig()
    lum = parse_luminaire(luminaire or cfg.sim.luminaire)
    seed = cfg.sim.seed if seed is None else seed
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        with ExitStack() as stack:
            services = start_sim(lum, stack, speedup=speedup, seed=seed, config=world_config(cfg))
            sys.stdout.write(json.dumps(services.port_map()) + "\n")
            sys.stdout.flush()
            Console(stderr=True).print("simulated rig running; Ctrl-C or SIGTERM stops it", markup=False)
            while not stop.wait(0.2):
                pass
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def main() -> None:
    """Console-script entry point."""
    app()
