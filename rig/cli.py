"""The ``rig`` command line: presentation over :mod:`rig.api`. Machine-readable output (--json)
goes to stdout, messages to stderr.

Exit codes: 0 done, 1 failed (device or data fault), 2 bad usage, config or input file,
130 interrupted.

Size (over 600 lines): one function per command, each with its options, and each short: parse, call
the library, print.
"""

import contextlib
import functools
import json
import logging
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console

from goniorig import __version__, api, present
from goniorig import units as unit_conversion
from goniorig.drivers.base import DeviceError
from goniorig.errors import ParameterError, RigError, UsageError
from goniorig.files import check_destination
from goniorig.helptext import App
from goniorig.scanning import manual

app = App(
    name="rig",
    help="goniorig: photometric rig controller, photometry and file formats.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},
)


#: the option that gives each parameter of the library (a ParameterError names the parameter)
OPTIONS = {
    "model": "--model",
    "kind": "--kind",
    "units": "--units",
    "save": "--save",
    "grid": "--grid",
    "paper": "--paper",
    "system": "--system",
    "system_step_deg": "--system-step",
    "to": "--to",
}


def _store_options() -> api.StoreOptions:
    """How the command holds the run database. The tests shorten or slow it through the
    environment, read here (the library takes them as arguments): GONIORIG_DEBUG_COMMIT_DELAY_S
    pauses inside each point's transaction, GONIORIG_DEBUG_WRITE_RETRIES_S (e.g. "0.1,0.2")
    replaces the pauses between a failed write's retries, GONIORIG_DEBUG_BUSY_TIMEOUT_S SQLite's wait
    for another process's lock (all in seconds)."""

    retries = os.environ.get("GONIORIG_DEBUG_WRITE_RETRIES_S")
    busy = os.environ.get("GONIORIG_DEBUG_BUSY_TIMEOUT_S")
    return api.StoreOptions(
        commit_delay_s=float(os.environ.get("GONIORIG_DEBUG_COMMIT_DELAY_S", "0")),
        write_retries_s=tuple(float(x) for x in retries.split(",")) if retries else None,
        busy_timeout_s=float(busy) if busy else None,
    )


def _reports_errors(fn):
    """Turn the project's errors into one line on stderr and the documented exit code; a bad
    parameter is named by its option."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except (RigError, DeviceError) as exc:
            text = exc.named(OPTIONS.get(exc.parameter, exc.parameter)) if isinstance(exc, ParameterError) else exc
            _err().print(f"rig: {text}", markup=False)
            raise typer.Exit(exc.exit_code) from None

    return wrapper


def _out(*items) -> None:
    """Print text lines and rich tables to stdout (no markup, no highlighting)."""
    console = Console(highlight=False)
    for item in items:
        if isinstance(item, str):
            console.print(present.printable(item), markup=False)
        else:
            console.print(item)


def _err() -> Console:
    return Console(stderr=True, highlight=False, soft_wrap=True)


def _echo_json(obj) -> None:
    typer.echo(json.dumps(_jsonable(obj)))


def _jsonable(obj):
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Mapping):  # a dict, or a typed result (goniorig.results)
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    return obj


def _print_warnings(warnings: list[dict]) -> None:
    for w in warnings:
        _err().print(f"rig: warning: {w['message']} [{w['code']}]", markup=False)


class _FitProgress:
    """One line on a terminal's stderr, rewritten after each chunk: model, steps, τ and ETA."""

    def __init__(self) -> None:
        self.console = _err()
        self.width = 0

    def __call__(self, name: str, steps: int, max_steps: int, tau: float, eta_s: float) -> None:
        t = f"τ {tau:.0f}" if tau == tau else "τ —"
        text = f"fit {name}: step {steps}/{max_steps}, {t}, ETA {eta_s:.0f} s"
        self.width = max(self.width, len(text))
        self.console.file.write("\r" + text.ljust(self.width))
        self.console.file.flush()

    def done(self) -> None:
        if self.width:
            self.console.file.write("\r" + " " * self.width + "\r")
            self.console.file.flush()


def _fit_progress() -> _FitProgress | None:
    """Progress for ``rig fit`` when stderr is a terminal (never in a pipe or a log)."""

    return _FitProgress() if sys.stderr.isatty() else None


def _version(value: bool):
    if value:
        typer.echo(f"rig {__version__}")
        raise typer.Exit(0)


@app.callback()
def _main(
    version: Annotated[
        bool, typer.Option("--version", "-V", callback=_version, is_eager=True, help="Print the version.")
    ] = False,
):
    """goniorig: photometric rig controller, photometry and file formats."""

    # pymodbus logs every failed exchange (with frame dumps) through Python's last-resort handler;
    # our drivers report those failures themselves, as one line.
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)


@app.command(short_help="Convert a photometric quantity between units.")
@_reports_errors
def units(
    value: Annotated[float, typer.Argument(help="The number to convert.", metavar="VALUE")],
    src: Annotated[str, typer.Argument(metavar="FROM", help="Unit to convert from, e.g. footlambert.")],
    dst: Annotated[str, typer.Argument(metavar="TO", help="Unit to convert to, e.g. nit.")],
    digits: Annotated[int, typer.Option(min=1, max=17, help="Significant figures printed.")] = 4,
):
    """Convert a photometric quantity between units, e.g. `rig units 1 footlambert nit` → 3.426."""

    if not math.isfinite(value):
        raise UsageError(f"VALUE must be a finite number, got {value}")
    typer.echo(f"{unit_conversion.convert(value, src, dst):.{digits}g}")


DbOpt = Annotated[
    str | None, typer.Option("--db", metavar="FILE", help="Run database (default: $RIG_DB or ./rig-runs.sqlite).")
]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object.")]

#: a photometer calibration to compute a stored run with (integrate, export, report)
CalibrationOpt = Annotated[
    str | None,
    typer.Option(
        "--calibration",
        metavar="FILE",
        help="A photometer calibration (TOML: [photometer.calibration] or its keys) to compute a run with; "
        "the stored run is not changed.",
    ),
]


#: the photometric system of a written IES file, and the step of a resampled Type B/A grid
SystemOpt = Annotated[
    str, typer.Option("--system", metavar="SYSTEM", help="C, or B / A: a Type B or A IES file (floodlights).")
]
SystemStepOpt = Annotated[
    float, typer.Option("--system-step", metavar="DEG", help="Step of a resampled Type B/A grid (deg).")
]


def _source(source: str, db: str | None):
    """A photometric file, or a stored run."""
    return api.read_file(source) if api.is_file(source) else api.open_run(source, db, store_options=_store_options())


@app.command(short_help="Total flux, zones, beam angles of a file or a run.")
@_reports_errors
def integrate(
    source: Annotated[str, typer.Argument(help="An .ies or .ldt file, or a run id.", metavar="SOURCE")],
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object to stdout.")] = False,
    db: DbOpt = None,
    calibration: CalibrationOpt = None,
):
    """Total flux, zonal lumens, beam/field angles, CIE flux code and efficacy of a file or a run."""
    if calibration is not None and api.is_file(source):
        raise UsageError(f"--calibration {calibration}: applies to a run, not to the file {source}")
    src = api.open_run(source, db, calibration, _store_options()) if calibration is not None else _source(source, db)
    result = src.summary()
    _print_warnings(result.get("warnings", []))
    if as_json:
        return _echo_json(result)
    _out(*present.summary(result))


# ------------------------------------------------------------------------------ hardware

PortOpt = Annotated[str, typer.Option("--port", metavar="PORT", help="Serial port, e.g. /dev/ttyUSB0.")]
GantryPortOpt = Annotated[
    str | None,
    typer.Option("--port", metavar="PORT", help="Serial port of the Dynamixel bus (default: from --config)."),
]
BaudOpt = Annotated[
    int | None, typer.Option("--baud", metavar="BAUD", help="Bus baud rate (default: from --config, or 1000000).")
]
AzIdOpt = Annotated[int | None, typer.Option("--az-id", metavar="ID", help="Servo ID of the azimuth (C) axis.")]
ElIdOpt = Annotated[int | None, typer.Option("--el-id", metavar="ID", help="Servo ID of the elevation (γ) axis.")]
ConfigOpt = Annotated[str | None, typer.Option("--config", metavar="FILE", help="rig.toml: axes, port and baud.")]


@app.command(short_help="List the servos on a Dynamixel bus.")
@_reports_errors
def ping(
    port: GantryPortOpt = None,
    baud: BaudOpt = None,
    config: ConfigOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON list.")] = False,
):
    """List the servos on a Dynamixel bus (broadcast ping), with their IDs and models."""
    port, baud, _, _, where = manual.axes(config, port, baud)
    rows = manual.ping(port, baud, where)
    if as_json:
        return _echo_json(rows)
    _out(present.servos(rows, port, baud))


@app.command(short_help="Move both axes home.")
@_reports_errors
def home(
    port: GantryPortOpt = None,
    baud: BaudOpt = None,
    az_id: AzIdOpt = None,
    el_id: ElIdOpt = None,
    config: ConfigOpt = None,
):
    """Move both axes to their home positions (by default C = 0°, γ = 0°: nadir) and report where they settled."""
    got = manual.home(config, port, baud, az_id, el_id)
    typer.echo(f"azimuth {got['azimuth']:.2f}°  elevation {got['elevation']:.2f}°")


@app.command(short_help="Move one axis, within its soft limits.")
@_reports_errors
def jog(
    axis: Annotated[str, typer.Option("--axis", metavar="AXIS", help="az (C) or el (γ).")],
    deg: Annotated[float, typer.Option("--deg", metavar="DEG", help="Target angle of that axis, degrees.")],
    port: GantryPortOpt = None,
    baud: BaudOpt = None,
    az_id: AzIdOpt = None,
    el_id: ElIdOpt = None,
    config: ConfigOpt = None,
):
    """Move one axis to an angle (checked against its soft limits first) and report the read-back."""
    name, got = manual.jog(axis, deg, config, port, baud, az_id, el_id)
    typer.echo(f"{name} {got:.2f}°")


@app.command(short_help="Read a photometer or a power meter.")
@_reports_errors
def read(
    port: PortOpt,
    photometer: Annotated[
        str | None, typer.Option("--photometer", metavar="PHOTOMETER", help="t10a, modbus-lux or cl200a.")
    ] = None,
    power: Annotated[str | None, typer.Option("--power", metavar="POWER", help="sdm120 or sdm230.")] = None,
    count: Annotated[int, typer.Option("--count", metavar="N", min=1, max=100000, help="Number of readings.")] = 1,
    as_json: Annotated[bool, typer.Option("--json", help="One JSON object per line per reading.")] = False,
    baud: Annotated[
        int | None, typer.Option("--baud", metavar="BAUD", help="Line speed (default: the device's).")
    ] = None,
    parity: Annotated[
        str | None, typer.Option("--parity", metavar="PARITY", help="N, E or O (Modbus; default: the device's).")
    ] = None,
    unit: Annotated[
        int | None, typer.Option("--unit", metavar="ID", help="Modbus unit ID (default: the map's, or 1).")
    ] = None,
    lux_map: Annotated[
        str, typer.Option("--map", metavar="MAP", help="Lux register map: s-light-01, sen0644, rs-gz-n01.")
    ] = "s-light-01",
    head: Annotated[int, typer.Option("--head", metavar="N", help="T-10A receptor head 0–29.")] = 0,
):
    """Read a photometer (illuminance, lx) or a power meter (V, A, W, PF, Hz, kWh) once or --count times.

    A Modbus --port may be a serial device or HOST:PORT for Modbus TCP.
    """
    role, cfg = manual.meter_config(photometer, power, port, baud, parity, unit, lux_map, head)
    with manual.meter(role, cfg) as take:
        for _ in range(count):
            row = take()
            _echo_json(row) if as_json else _out(present.reading(row))


# ------------------------------------------------------------------------------ scans


@app.command(short_help="Scan the luminaire and report its flux.")
@_reports_errors
def scan(
    sim: Annotated[bool, typer.Option("--sim", help="Run against the simulated rig (emulators in-process).")] = False,
    config: Annotated[
        str | None, typer.Option("--config", metavar="FILE", help="rig.toml (default: built-in defaults).")
    ] = None,
    luminaire: Annotated[
        str | None, typer.Option("--luminaire", metavar="SPEC", help="Simulated luminaire SPEC.")
    ] = None,
    grid: Annotated[str | None, typer.Option("--grid", metavar="CxG", help="ΔC x Δγ in degrees, e.g. 15x5.")] = None,
    seed: Annotated[int | None, typer.Option("--seed", metavar="N", help="Seed of the simulation.")] = None,
    mode: Annotated[
        str | None, typer.Option("--mode", metavar="MODE", help="step (default) or fly: sweep the rings.")
    ] = None,
    out: Annotated[
        str | None,
        typer.Option("--out", "-o", metavar="DIR", help="A folder: the run's report, IES and LDT files go into it."),
    ] = None,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="Print the plan and its estimate; move nothing.")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the result as JSON on stdout.")] = False,
    live: Annotated[
        bool, typer.Option("--live", help="Serve a live view of the scan on 127.0.0.1 (its address on stderr).")
    ] = False,
    live_port: Annotated[
        int, typer.Option("--live-port", metavar="N", min=0, max=65535, help="Its port (0: any free).")
    ] = 0,
    db: DbOpt = None,
):
    """Scan the luminaire: move, settle, read and store every planned point, then report the flux."""
    if not sim:
        for flag, value in (("--luminaire", luminaire), ("--seed", seed)):
            if value is not None:
                raise UsageError(
                    f"{flag} sets the simulated rig; it needs --sim (a real scan measures the luminaire on the rig)"
                )
    if out:
        _folder_out(out, "rig scan")

    cfg, source = api.scan_config(config, luminaire=luminaire, grid=grid, seed=seed, sim=sim, mode=mode)
    if dry_run:
        return _print_dry_run(cfg, as_json, sim)
    if out:
        check_destination(out, folder=True)  # before the first move, not after the scan
    with contextlib.ExitStack() as stack:
        if live:
            stack.enter_context(_live_view(db, "latest", live_port))
        _scan_quietly(
            lambda display: api.scan(
                sim=sim, cfg=cfg, source=source, db=db, display=display, store_options=_store_options()
            ),
            db,
            None,
            as_json,
            out,
        )


@contextlib.contextmanager
def _live_view(db: str | None, ref: str, port: int, flag: str = "--live-port"):
    """The live view's server (:mod:`rig.live`) while the block runs; its address on stderr."""
    from goniorig.outputs.live import LiveServer  # deferred: would load colour, corner, …
    from goniorig.store import default_db  # deferred: would load numpy

    try:
        server = LiveServer(db or default_db(), ref, port=port)
    except OSError as exc:
        raise UsageError(f"{flag} {port}: cannot serve the live view there ({exc.strerror or exc})") from None
    with server:
        _err().print(f"rig: live view at {server.url}", markup=False)
        yield server


def _scan_quietly(start, db, run_id, as_json: bool, out: str | None) -> None:
    """Run ``start(display)`` and print the run's result, also when it failed.

    The executor handles Ctrl-C while it runs; before and after it (opening devices, printing the
    result) a press that comes late, e.g. the second of a double press, must not cut the output.
    """

    from goniorig.scanning.display import display_for_stderr  # deferred: would load numpy
    from goniorig.scanning.engine import STOP_SIGNALS, ScanFailed  # deferred: would load colour, corner, …

    quiet = {s: signal.signal(s, lambda *_: None) for s in STOP_SIGNALS}
    try:
        try:
            run = start(display_for_stderr())
        except ScanFailed as exc:
            failed = exc.run_id or run_id
            if failed:
                with contextlib.suppress(RigError):  # a store that cannot be read is named by the error itself
                    _print_result(api.open_run(failed, db, store_options=_store_options()), as_json, out=None)
            raise
        _print_result(run, as_json, out)
    finally:
        for s, h in quiet.items():
            signal.signal(s, h)
    if run.outcome.parked is False:
        _err().print(f"rig: run {run.run_id}: the arm could not be parked: {run.outcome.park_error}", markup=False)
        raise typer.Exit(1)
    if run.outcome.status == "interrupted":
        raise typer.Exit(130)


def _print_result(run: api.Run, as_json: bool, out: str | None) -> None:
    row = run.result().as_dict()
    if out and row["status"] == "complete" and (rf := run.flux_or_none()) and rf.distribution is not None:
        row["files"] = run.write_files(out)
    _print_warnings(row["warnings"])
    if as_json:
        return _echo_json(row)
    for line in present.result(row):
        typer.echo(line)


def _print_dry_run(cfg, as_json: bool, sim: bool = False) -> None:
    row = api.dry_run(cfg, sim)
    for line in [json.dumps(row.as_dict())] if as_json else present.dry_run(row):
        typer.echo(line)
    if row["violations"]:
        raise typer.Exit(2)


@app.command(short_help="Follow a run in the browser as its points arrive.")
@_reports_errors
def live(
    run_id: Annotated[str, typer.Argument(help="The run (an id, a prefix, or latest).", metavar="RUN_ID")] = "latest",
    port: Annotated[int, typer.Option("--port", metavar="N", min=0, max=65535, help="The port (0: any free).")] = 0,
    db: DbOpt = None,
):
    """Serve a live view of a run on 127.0.0.1: the goniometric diagram and an isocandela map drawn so
    far, the progress and the rig time left, the warm-up gate, the warnings. It reads the store, so it
    follows a scan run by another process; Ctrl-C stops it."""

    api.check_run_id(run_id)
    with _live_view(db, run_id, port, "--port"):
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            pass


@app.command(short_help="Measure what an interrupted run is missing.")
@_reports_errors
def resume(
    run_id: Annotated[str, typer.Argument(help="The run to continue.", metavar="RUN_ID")],
    config: Annotated[
        str | None, typer.Option("--config", metavar="FILE", help="The run's config file, if it moved.")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the result as JSON on stdout.")] = False,
    db: DbOpt = None,
):
    """Measure the points an interrupted or failed run is missing (its config must not have changed)."""
    options = _store_options()
    _scan_quietly(
        lambda display: api.resume(run_id, config=config, db=db, display=display, store_options=options),
        db,
        run_id,
        as_json,
        None,
    )


@app.command(short_help="List the runs in the database.")
@_reports_errors
def runs(
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON list.")] = False,
    db: DbOpt = None,
):
    """List the runs in the database."""

    rows = api.runs(db, _store_options())
    if as_json:
        return typer.echo(json.dumps([r.as_dict() for r in rows]))
    if not sys.stdout.isatty():  # a pipe or a file: plain lines, ids whole, no table to cut them
        for line in present.runs(rows, plain=True):
            typer.echo(line)
        return
    _out(present.runs(rows))


@app.command(short_help="One run: status, flux, budget, events.")
@_reports_errors
def show(
    run_id: Annotated[str, typer.Argument(help="The run.", metavar="RUN_ID")],
    as_json: JsonOpt = False,
    db: DbOpt = None,
):
    """Status, counts, duration, flux and the event log of one run."""
    row = api.open_run(run_id, db, store_options=_store_options()).info()
    if as_json:
        return _echo_json(row.as_dict())
    _out(*present.show(row))


@app.command("fit", short_help="Fit spot, Lambertian, isotropic models.")
@_reports_errors
def fit_cmd(
    source: Annotated[str, typer.Argument(help="A run id, or an .ies/.ldt file.", metavar="SOURCE")],
    model: Annotated[
        str, typer.Option("--model", metavar="MODEL", help="spot, lambert, iso, or auto (the preferred one).")
    ] = "auto",
    tilt: Annotated[bool, typer.Option("--tilt", help="Fit a tilt of the optical axis (2 angles).")] = False,
    offset: Annotated[bool, typer.Option("--offset", help="Fit a stray-light/ambient offset.")] = False,
    gain: Annotated[bool, typer.Option("--gain", help="Fit a meter gain (prior 1 ± 3 %).")] = False,
    fixed_noise: Annotated[
        bool, typer.Option("--fixed-noise", help="One σ for every point, not (f·E)² + σ₀².")
    ] = False,
    seed: Annotated[int, typer.Option("--seed", metavar="N", help="Seed of the sampler.")] = 0,
    max_steps: Annotated[
        int, typer.Option("--max-steps", metavar="N", min=200, help="Step budget per model.")
    ] = 20_000,
    save: Annotated[
        bool, typer.Option("--save", help="Keep the chain with the run; a saved chain is extended.")
    ] = False,
    as_json: JsonOpt = False,
    db: DbOpt = None,
):
    """Fit Warn-spot, Lambertian and isotropic models with emcee; flux, s and beam angle with intervals."""
    api.check_model(model)  # before the source is read
    src = _source(source, db)
    progress = _fit_progress()
    try:
        out = src.fit(
            model,
            tilt=tilt,
            offset=offset,
            gain=gain,
            fixed_noise=fixed_noise,
            seed=seed,
            max_steps=max_steps,
            save=save,
            progress=progress,
        ).summary
    finally:
        if progress is not None:
            progress.done()
    _print_warnings(out["warnings"])
    if as_json:
        return _echo_json(out)
    _out(*present.fit(out))


@app.command(short_help="Export a run: IES, LDT, CSV or JSON.")
@_reports_errors
def export(
    run_id: Annotated[str, typer.Argument(help="The run.", metavar="RUN_ID")],
    out: Annotated[str, typer.Option("--out", "-o", metavar="FILE", help="The file to write.")],
    fmt: Annotated[
        str | None,
        typer.Option(
            "--format",
            metavar="FORMAT",
            help="ies (LM-63-2019), ies2002, ldt, csv or json (default: from --out's extension).",
        ),
    ] = None,
    grid: Annotated[
        str, typer.Option("--grid", metavar="CxG", help="Standard grid ΔC x Δγ to resample onto (IES/LDT).")
    ] = "15x5",
    symmetry: Annotated[
        str | None, typer.Option("--symmetrise", metavar="SYMMETRISE", help="axial, bilateral or quadrant.")
    ] = None,
    system: SystemOpt = "C",
    system_step: SystemStepOpt = 2.5,
    calibration: CalibrationOpt = None,
    db: DbOpt = None,
):
    """Export a run: IES or LDT (absolute photometry, the rig's metadata), or CSV/JSON of every raw point."""
    from goniorig.config import parse_grid  # deferred: would load colour, dynamixel_sdk, …

    if fmt is None:
        fmt = _format_from(out)
    if api.is_file(run_id):
        to = "ldt" if fmt == "ldt" else ("ies2002" if fmt == "ies2002" else "ies")
        raise UsageError(
            f"{run_id} is a photometric file, not a run; convert it with: rig convert {run_id} --to {to} --out FILE"
        )
    try:
        parse_grid(grid)  # a bad --grid is refused before the run is opened
    except ValueError as exc:
        raise UsageError(f"--grid: {exc}") from None
    info = api.open_run(run_id, db, calibration, _store_options()).export(
        fmt, out, grid=grid, symmetry=symmetry, system=system, system_step_deg=system_step
    )
    note = (
        f", symmetrised ({info['symmetry']}): RMS residual {100 * info['symmetry_residual']:.2f} % of max"
        if "symmetry" in info
        else ""
    )
    resampled = " (resampled onto the standard grid)" if info.get("resampled") else ""
    if info.get("system"):
        resampled = f" (Type {info['system']}, resampled; its flux {info['system_flux_lm']:.1f} lm)"
    typer.echo(f"wrote {info['file']}{resampled}{note}")


#: suffixes of the files ``rig`` writes: an --out that ends in one names a file, not a folder
_FILE_SUFFIXES = {".html", ".pdf", ".ies", ".ldt", ".csv", ".json", ".png", ".svg", ".txt"}
#: an export's --out suffix → its format
_FORMAT_BY_SUFFIX = {".ies": "ies", ".ldt": "ldt", ".csv": "csv", ".json": "json"}


def _format_from(out: str) -> str:
    """The export format an --out's extension names (UsageError when it names none)."""

    fmt = _FORMAT_BY_SUFFIX.get(Path(out).suffix.lower())
    if fmt is None:
        raise UsageError(
            f"{out}: give --format (ies, ies2002, ldt, csv, json), or an --out ending in .ies, .ldt, .csv or .json"
        )
    return fmt


def _folder_out(out: str, command: str) -> None:
    """UsageError when the --out of a command that writes into a folder names a file instead."""

    p = Path(out)
    if p.suffix.lower() in _FILE_SUFFIXES and not p.is_dir():
        raise UsageError(
            f"--out {out}: {command} writes its files into a folder; give a folder (e.g. --out {p.parent / p.stem})"
        )


@app.command(short_help="Convert a photometric file (IES, LDT; C, B, A).")
@_reports_errors
def convert(
    source: Annotated[str, typer.Argument(help="An .ies or .ldt file.", metavar="SOURCE")],
    out: Annotated[str, typer.Option("--out", "-o", metavar="FILE", help="The file to write (.ies or .ldt).")],
    to: Annotated[
        str | None,
        typer.Option(
            "--to",
            metavar="TO",
            help="ies (LM-63-2019), ies2002 or ldt (default: from --out's extension; .ies is 2019).",
        ),
    ] = None,
    system: SystemOpt = "C",
    system_step: SystemStepOpt = 2.5,
    as_json: JsonOpt = False,
):
    """Convert a photometric file: IES LM-63-2019 / 2002 and EULUMDAT, Type C, B or A; flux before and after."""

    from goniorig.outputs.conversion import TARGETS  # deferred: would load colour, corner, …

    if not api.is_file(source) or not Path(source).is_file():
        raise UsageError(f"{source}: no such photometric file (rig convert takes an .ies or .ldt file)")
    if to is None:
        by_suffix = {".ies": "ies", ".ldt": "ldt"}
        to = by_suffix.get(Path(out).suffix.lower())
        if to is None:
            raise UsageError(f"{out}: give --to ({', '.join(TARGETS)}), or an --out ending in .ies or .ldt")
    info = api.convert(source, to, out, system=system, system_step_deg=system_step)
    if as_json:
        return _echo_json(info.as_dict())
    how = "resampled" if info["resampled"] else "values as read"
    change = info["flux_change_rel"]
    typer.echo(
        f"wrote {info['file']} ({info['format']}, Type {info['system']}, {how}): flux {info['source_flux_lm']:.1f} lm "
        f"(Type {info['source_system']}) before, {info['flux_lm']:.1f} lm after"
        + (f" ({100 * change:+.3f} %)" if change is not None else "")
    )


@app.command(short_help="Draw a diagram of a run or a file.")
@_reports_errors
def plot(
    source: Annotated[str, typer.Argument(help="A run id, or an .ies/.ldt file.", metavar="SOURCE")],
    kind: Annotated[
        str,
        typer.Option(
            "--kind", metavar="KIND", help="polar, cartesian, isocandela, isolux, cone, fit, corner or cct (colour)."
        ),
    ],
    out: Annotated[str, typer.Option("--out", "-o", metavar="FILE", help="The file to write: F.png, F.svg or F.pdf.")],
    height: Annotated[
        float, typer.Option("--height", metavar="M", help="Mounting height for isolux (m).", min=0.01, max=1000)
    ] = 3.0,
    units: Annotated[str, typer.Option("--units", metavar="UNITS", help="cd/klm or cd (polar, cartesian).")] = "",
    seed: Annotated[int, typer.Option("--seed", metavar="N", help="Seed of the fit (fit, corner).")] = 0,
    db: DbOpt = None,
):
    """Draw a diagram of a run or a photometric file."""
    api.check_plot(kind, units, out)  # before the source is read
    path = _source(source, db).plot(kind, out, height_m=height, units=units, seed=seed)
    typer.echo(f"wrote {path}")


@app.command(short_help="An HTML (and PDF) report of a run.")
@_reports_errors
def report(
    run_id: Annotated[str, typer.Argument(help="The run.", metavar="RUN_ID")],
    out: Annotated[
        str, typer.Option("--out", "-o", metavar="DIR", help="A folder: the HTML report (and PDF) are written into it.")
    ],
    height: Annotated[
        float,
        typer.Option("--height", metavar="M", help="Mounting height of the isolux diagram (m).", min=0.01, max=1000),
    ] = 3.0,
    seed: Annotated[int, typer.Option("--seed", metavar="N", help="Seed of the fit.")] = 0,
    pdf: Annotated[bool, typer.Option("--pdf", help="Also write the report as a paginated PDF.")] = False,
    paper: Annotated[str, typer.Option("--paper", metavar="PAPER", help="The PDF's paper: a4 or letter.")] = "a4",
    calibration: CalibrationOpt = None,
    db: DbOpt = None,
):
    """One self-contained HTML report of a run (images inlined; opens with no network), and with --pdf
    the same as a PDF a lab can send."""
    _folder_out(out, "rig report")
    run = api.open_run(run_id, db, calibration, _store_options())
    path = run.report(out, seed=seed, height_m=height, pdf=pdf, paper=paper)
    if pdf and run.pdf_engine == "matplotlib":
        _print_warnings(
            [
                {
                    "code": "pdf_plain",
                    "message": "no Chromium is installed, so the PDF was laid out by matplotlib (plain tables, "
                    "no summary layout); install chromium for the typeset PDF",
                }
            ]
        )
    typer.echo(f"wrote {path}" + (f" and {path.with_suffix('.pdf')}" if pdf else ""))


config_app = App(help="The rig configuration file.", no_args_is_help=True)
app.add_typer(config_app, name="config")


@config_app.command("check")
@_reports_errors
def config_check(
    file: Annotated[str, typer.Argument(help="rig.toml", metavar="FILE")],
    strict: Annotated[bool, typer.Option("--strict", help="Exit 2 on a warning too (near field).")] = False,
):
    """Validate a config file; print its hash and the plan it gives; warn of what a run would warn
    of from the config alone (the near field, against [luminaire]'s dimensions)."""
    from goniorig import config as rc  # deferred: would load colour, dynamixel_sdk, …
    from goniorig.analysis import checks  # deferred: would load colour, numpy, …

    cfg, _ = rc.load(file)
    row = api.dry_run(cfg)
    typer.echo(
        f"{file}: valid (hash {cfg.hash()}); {row['points']} points, {len(row['violations'])} soft-limit violations"
    )
    if row["violations"]:
        raise UsageError(f"{file}: {row['violations'][0]}")
    near = checks.near_field_warning(cfg)
    if near is not None:
        _print_warnings([near])
        if strict:
            raise typer.Exit(2)
    elif cfg.luminaire.largest_dimension_m() <= 0:
        _err().print(
            "rig: note: [luminaire] gives no luminous dimensions, so the near field cannot be judged",
            markup=False,
        )


@app.command(short_help="Ask every configured device whether it answers.")
@_reports_errors
def doctor(
    config: ConfigOpt = None,
    sim: Annotated[bool, typer.Option("--sim", help="Ask the simulated rig's emulators instead.")] = False,
    as_json: JsonOpt = False,
):
    """Open every device the config names (servo bus, photometer, power meter, relay) as a scan would,
    ask each one harmless question (the axes' angles, one reading, the relay's state), and say what
    answered. Nothing moves and nothing is switched. Exit 0 when all answer, 1 when one does not."""
    from goniorig import config as rc  # deferred: would load colour, dynamixel_sdk, …
    from goniorig.scanning.doctor import check_devices  # deferred: would load colour, dynamixel_sdk, …

    cfg = rc.load(config)[0] if config else rc.RigConfig()
    rows = check_devices(cfg, sim=sim)
    if as_json:
        _echo_json(rows)
    else:
        for r in rows:
            if r["ok"]:
                where = f"{r['port']}" + (f" ({r['port_key']})" if r["port_key"] else "")
                typer.echo(f"ok   {r['role']} ({r['driver']}) on {where}: {present.doctor_answer(r)}")
            else:
                typer.echo(f"FAIL {r['role']} ({r['driver']}): {r['error']}")
    if not all(r["ok"] for r in rows):
        raise typer.Exit(1)


@config_app.command("example")
def config_example():
    """Print a commented template with every key and its default."""
    from goniorig.config import EXAMPLE  # deferred: would load colour, dynamixel_sdk, …

    typer.echo(EXAMPLE, nl=False)


# ------------------------------------------------------------------------------ simulator

sim_app = App(help="The simulated rig.", no_args_is_help=True)
app.add_typer(sim_app, name="sim")


@sim_app.command("serve")
@_reports_errors
def sim_serve(
    luminaire: Annotated[
        str | None,
        typer.Option("--luminaire", metavar="SPEC", help="Simulated luminaire SPEC (default: the config's)."),
    ] = None,
    speedup: Annotated[
        float, typer.Option("--speedup", metavar="X", help="Rig time per wall second.", min=0.01, max=10_000)
    ] = 1.0,
    seed: Annotated[int | None, typer.Option("--seed", metavar="N", help="Seed of the simulation's noise.")] = None,
    config: ConfigOpt = None,
):
    """Start the emulated devices, print their port map as JSON on the first line, run until Ctrl-C.

    With --config the simulated world follows the rig described there (distance, axes, meter noise,
    luminaire); the clock runs at --speedup (1 by default, for drivers that use wall time).
    """

    from goniorig import config as rc  # deferred: would load colour, dynamixel_sdk, …
    from goniorig.scanning.simrig import serve  # deferred: would load colour, dynamixel_sdk, …

    cfg, raw = rc.load(config) if config else (rc.RigConfig(), {})
    if luminaire is not None:  # a bad SPEC (or one outside the arm's sphere) is refused before anything starts
        cfg = rc.from_dict(rc.merge(raw, {"sim.luminaire": luminaire}), "--luminaire")
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}

    def started(port_map: dict) -> None:
        sys.stdout.write(json.dumps(port_map) + "\n")
        sys.stdout.flush()
        _err().print("simulated rig running; Ctrl-C or SIGTERM stops it", markup=False)

    try:
        serve(cfg, luminaire, speedup, seed, started, stop)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


@functools.cache
def command() -> Any:
    """The CLI as the CLI library's command, built once per process from :data:`app` (building it
    reads every command's signature, about 8 ms; the console script and the tests' in-process
    commands run many). The annotations of this module are evaluated where they are defined (no
    ``from __future__ import annotations``), which makes the build several times cheaper."""
    return typer.main.get_command(app)


def main() -> None:
    """Console-script entry point. A usage error (unknown option, missing value, bad choice) is one
    line on stderr, ``rig: …``, and exit 2; every other exit code is the command's."""

    try:
        code = command()(standalone_mode=False, prog_name="rig")
    except typer.Abort:
        _err().print("rig: aborted", markup=False)
        sys.exit(1)
    except Exception as exc:  # the CLI library's own errors carry exit_code and format_message()
        if not isinstance(getattr(exc, "exit_code", None), int) or not hasattr(exc, "format_message"):
            raise
        ctx = getattr(exc, "ctx", None)
        where = f"{ctx.command_path} --help" if ctx is not None else "rig --help"
        message = " ".join(exc.format_message().split())
        _err().print(f"rig: {message} (see '{where}')", markup=False)
        sys.exit(exc.exit_code)
    sys.exit(code if isinstance(code, int) else 0)
