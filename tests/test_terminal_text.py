"""Stored text shown at a terminal is sanitised (issue 29): a run's ``[run] luminaire`` and notes
with terminal escapes (a window-title OSC, colours, a bell) print as visible ``\\xNN``, never as the
control characters themselves."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from goniorig.cli import app
from goniorig.present import printable

ESCAPES = "\x1b]0;owned\x07\x1b[31mred\x1b[0m\x9b2J"


def _control(ch: str) -> bool:
    return ord(ch) < 32 or 0x7F <= ord(ch) <= 0x9F


@pytest.mark.parametrize("text", [ESCAPES, "\x00\x08\x7f", "plain ü ☃ text"])
def test_printable_shows_control_characters_and_keeps_the_rest(text):
    out = printable(text)
    assert not any(_control(ch) for ch in out)
    assert out == "".join(f"\\x{ord(ch):02x}" if _control(ch) else ch for ch in text)


def test_runs_and_show_print_stored_escapes_visibly(tmp_path):
    cfg = tmp_path / "rig.toml"
    cfg.write_text(
        '[scan]\ngrid = "90x45"\n[scan.stabilisation]\nenabled = false\n'
        '[run]\nluminaire = "DL-1 \\u001b]0;owned\\u0007 \\u001b[31mred"\n'
    )
    db = tmp_path / "runs.sqlite"
    runner = CliRunner()
    r = runner.invoke(app, ["scan", "--sim", "--config", str(cfg), "--db", str(db), "--json"])
    assert r.exit_code == 0, r.output
    run_id = json.loads(r.stdout)["run_id"]
    for args in (["runs"], ["show", run_id]):
        out = runner.invoke(app, [*args, "--db", str(db)]).stdout
        assert "\x1b" not in out and "\x07" not in out, args
    listed = runner.invoke(app, ["runs", "--db", str(db)]).stdout
    assert "\\x1b" in listed  # shown, visibly
    # --json keeps the stored text exactly (JSON escapes it)
    rows = json.loads(runner.invoke(app, ["runs", "--json", "--db", str(db)]).stdout)
    assert rows[0]["luminaire"].startswith("DL-1 \x1b]0;owned\x07")
