"""The command line's conventions (issue 27): -h, -V and -o; one meaning of --out per command (a
file for export and plot, a folder for scan and report) with a one-line error for the other; the
export format from --out's extension; simulator options refused without --sim."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from goniorig import __version__
from goniorig.cli import app

runner = CliRunner()


def test_short_help_and_version():
    assert runner.invoke(app, ["-V"]).stdout == f"rig {__version__}\n"
    top = runner.invoke(app, ["-h"])
    assert top.exit_code == 0 and "convert" in top.stdout and "scan" in top.stdout
    sub = runner.invoke(app, ["export", "-h"])
    assert sub.exit_code == 0 and "--out" in sub.stdout and "-o" in sub.stdout


@pytest.mark.parametrize("suffix,fmt", [(".ies", "ies"), (".ldt", "ldt"), (".csv", "csv"), (".json", "json")])
def test_the_export_format_follows_the_extension(sim_run_copy, tmp_path, suffix, fmt):
    db, run_id = sim_run_copy
    out = tmp_path / f"x{suffix}"
    r = runner.invoke(app, ["export", run_id, "-o", str(out), "--db", str(db)])
    assert r.exit_code == 0, r.output
    text = out.read_text()
    first = {"ies": "IES:LM-63-2019", "csv": "index,", "json": "{"}.get(fmt)
    if first:
        assert text.startswith(first)
    if fmt == "json":
        assert json.loads(text)["run"]["run_id"] == run_id


def test_an_export_to_an_unknown_extension_asks_for_the_format(sim_run_copy, tmp_path):
    db, run_id = sim_run_copy
    r = runner.invoke(app, ["export", run_id, "-o", str(tmp_path / "x.dat"), "--db", str(db)])
    assert r.exit_code == 2 and "give --format" in r.stderr and r.stderr.count("\n") == 1


@pytest.mark.parametrize("command", [["report", "{run}"], ["scan", "--sim"]], ids=["report", "scan"])
def test_a_folder_out_given_a_file_name_is_refused_before_any_work(sim_run_copy, tmp_path, command):
    db, run_id = sim_run_copy
    args = [a.replace("{run}", run_id) for a in command]
    before = db.read_bytes()
    r = runner.invoke(app, [*args, "-o", str(tmp_path / "report.html"), "--db", str(db)])
    assert r.exit_code == 2, r.output
    assert "writes its files into a folder" in r.stderr and f"--out {tmp_path / 'report'}" in r.stderr
    assert not (tmp_path / "report.html").exists()
    assert db.read_bytes() == before  # nothing scanned, nothing stored


@pytest.mark.parametrize("flag,value", [("--luminaire", "spot:flux=10"), ("--seed", "3")])
def test_simulator_options_without_sim_are_refused(tmp_path, flag, value):
    db = tmp_path / "runs.sqlite"
    r = runner.invoke(app, ["scan", flag, value, "--db", str(db)])
    assert r.exit_code == 2
    assert f"{flag} sets the simulated rig; it needs --sim" in r.stderr
    assert not db.exists()


def test_the_dry_run_counts_the_warm_up(tmp_path):
    # IES LM-79's gate: readings spanning 30 min before the first point (scan.stabilisation.window_s)
    out = json.loads(runner.invoke(app, ["scan", "--dry-run", "--json"]).stdout)
    assert out["warmup_min_s"] == 1800.0 and out["warmup_max_s"] == 7200.0 and out["warmup_on_timeout"] == "fail"
    text = runner.invoke(app, ["scan", "--dry-run"]).stdout
    total = (out["warmup_min_s"] + out["duration_s"]) / 60
    assert f"at least 30.0 min (up to 120 min, then the run fails); in all at least {total:.1f} min" in text
    off = tmp_path / "off.toml"
    off.write_text("[scan.stabilisation]\nenabled = false\n")
    r = runner.invoke(app, ["scan", "--dry-run", "--config", str(off)])
    assert "the warm-up gate is off: the run will be marked unstabilised" in r.stdout


def test_the_help_is_whole_at_80_columns_and_names_its_values(monkeypatch):
    monkeypatch.setenv("COLUMNS", "80")
    top = runner.invoke(app, ["-h"]).stdout
    commands = top.split("Commands:", 1)[1]
    assert "..." not in commands and "e.g." not in commands  # no sentence cut at "e.g."
    for name in ("scan", "export", "convert", "report", "integrate"):
        assert any(line.split()[:1] == [name] for line in commands.splitlines())
    export = runner.invoke(app, ["export", "-h"]).stdout
    options = export.split("Options:", 1)[1]
    assert "<str>" not in options and "--out FILE" in options and "--db FILE" in options
    assert "RUN_ID" in export
    assert "--out DIR" in runner.invoke(app, ["report", "-h"]).stdout


def _every_command() -> list[list[str]]:
    """Every command's argv to its help: the top level's commands and those of its groups."""
    import typer

    root = typer.main.get_command(app)
    out = []
    for name, cmd in root.commands.items():  # type: ignore[attr-defined]
        if hasattr(cmd, "commands"):  # a group (rig config, rig sim)
            out += [[name, sub] for sub in cmd.commands]
        else:
            out.append([name])
    return out


def test_no_help_shows_a_python_type_or_typers_braces(monkeypatch):
    """Every command's help at 80 columns: a required argument is written as its name (RUN_ID,
    SOURCE, FILE), not typer 0.29's ``{RUN_ID}``, and nothing shows a Python type (``<str>``,
    ``<int>``, ``<float>``, ``<path>``)."""
    import re

    monkeypatch.setenv("COLUMNS", "80")
    commands = _every_command()
    assert len(commands) >= 20
    for argv in commands:
        text = runner.invoke(app, [*argv, "-h"]).stdout
        assert text.startswith("Usage: rig " + " ".join(argv)), argv
        assert not re.search(r"\{[A-Z_]+\}", text), (argv, text.splitlines()[0])
        assert not re.search(r"<(str|int|float|path|bool|list\[.*?\])>", text), (argv, text)
        assert max(len(line) for line in text.splitlines()) <= 80, argv
    show = runner.invoke(app, ["show", "-h"]).stdout
    assert show.splitlines()[0] == "Usage: rig show [OPTIONS] RUN_ID"
    assert "  RUN_ID  The run.  [required]" in show
