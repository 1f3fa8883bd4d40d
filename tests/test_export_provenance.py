"""What an export says of where its data came from (issue 27): [TEST], [TESTLAB] and [ISSUEDATE]
from the config's ``[run]``; a simulated run marked simulated in the LM-63-2019 file generation type
(1.00010, "computer simulation", LM-63-2019 §5.13 Table 2 as eulumdat-rs reproduces it), in
``[_SIMULATED]``, and as a ``simulated`` note that ``rig integrate`` and an EULUMDAT file carry."""

from __future__ import annotations

import json
import sqlite3

import pytest
from typer.testing import CliRunner

from goniorig.cli import app
from goniorig.design.figures import summary
from goniorig.outputs.formats import read_distribution

runner = CliRunner()


def _second_record(text: str) -> list[str]:
    lines = text.splitlines()
    k = lines.index("TILT=NONE")
    return lines[k + 2].split()


def test_a_simulated_runs_ies_says_it_is_a_simulation(sim_run_copy, tmp_path):
    db, run_id = sim_run_copy
    out = tmp_path / "sim.ies"
    assert runner.invoke(app, ["export", run_id, "-o", str(out), "--db", str(db)]).exit_code == 0
    text = out.read_text()
    assert _second_record(text)[1] == "1.00010"  # not 1.01000 (interpolated test) nor 1.00000 (a test)
    d = read_distribution(out)
    assert d.keywords["TESTLAB"] == "none: goniorig's simulated rig"
    assert d.keywords["_SIMULATED"].startswith("yes: a computer simulation by goniorig's simulated rig")
    notes = summary(d)["notes"]
    assert notes[0]["code"] == "simulated" and "not a measurement" in notes[0]["message"]
    ldt = tmp_path / "sim.ldt"
    assert runner.invoke(app, ["export", run_id, "-o", str(ldt), "--db", str(db)]).exit_code == 0
    report_number = ldt.read_text().splitlines()[7]
    assert report_number.startswith(f"{run_id}") and " NOTE simulated" in report_number


def test_a_measured_runs_keywords_come_from_the_config(sim_run_copy, tmp_path):
    # the same run as if measured on the rig, its [run] filled in: no simulation mark, the lab's words
    db, run_id = sim_run_copy
    with sqlite3.connect(db) as c:
        cfg, src = (json.loads(x) for x in c.execute("SELECT config, config_source FROM runs").fetchone())
    cfg["run"].update(test_lab="Example Photometry Lab", test="TR-2026-117", issue_date="2026-12-20")
    src["sim"] = False
    from goniorig.config import dict_hash

    with sqlite3.connect(db) as c:
        c.execute(
            "UPDATE runs SET config=?, config_hash=?, config_source=?, config_digest=NULL",
            (json.dumps(cfg), dict_hash(cfg), json.dumps(src)),
        )
    out = tmp_path / "lab.ies"
    r = runner.invoke(app, ["export", run_id, "-o", str(out), "--db", str(db)])
    assert r.exit_code == 0, r.output
    text = out.read_text()
    d = read_distribution(out)
    assert (d.keywords["TEST"], d.keywords["TESTLAB"], d.keywords["ISSUEDATE"]) == (
        "TR-2026-117",
        "Example Photometry Lab",
        "2026-12-20",
    )
    assert "_SIMULATED" not in d.keywords
    assert _second_record(text)[1] == "1.00000"  # a test (unaccredited) on its measured 15° × 5° grid
    assert all(n["code"] != "simulated" for n in summary(d)["notes"])


@pytest.mark.parametrize("bad", ["20-12-2026", "soon"])
def test_a_bad_issue_date_is_refused_naming_the_key(tmp_path, bad):
    p = tmp_path / "rig.toml"
    p.write_text(f'[run]\nissue_date = "{bad}"\n')
    r = runner.invoke(app, ["config", "check", str(p)])
    assert r.exit_code == 2 and "run.issue_date" in r.stderr
