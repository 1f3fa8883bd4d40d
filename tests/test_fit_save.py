"""``rig fit --save`` at the edges (issue 29): a damaged saved chain and a store another process
holds were tracebacks. A damaged chain is said in a warning and replaced by the new fit's; a store
that stays locked is one line and exit 1, the store untouched."""

from __future__ import annotations

import json
import sqlite3
import threading

import pytest
from typer.testing import CliRunner

from rig.cli import app

FIT = ["--save", "--max-steps", "200", "--model", "spot", "--json"]


@pytest.fixture
def small_run(tmp_path):
    db = tmp_path / "runs.sqlite"
    args = ["scan", "--sim", "--grid", "45x15", "--db", str(db), "--json", "--luminaire", "spot:flux=1000,s=6"]
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    return db, json.loads(r.stdout)["run_id"]


def test_a_damaged_saved_chain_is_said_and_replaced(small_run):
    db, run_id = small_run
    first = CliRunner().invoke(app, ["fit", run_id, "--db", str(db), *FIT])
    assert first.exit_code == 0, first.output
    con = sqlite3.connect(db)
    with con:
        con.execute("UPDATE fits SET chain = x'00ff'")
    con.close()
    r = CliRunner().invoke(app, ["fit", run_id, "--db", str(db), *FIT])
    assert r.exit_code == 0, r.output
    warned = [w for w in json.loads(r.stdout)["warnings"] if w["code"] == "saved_chain_damaged"]
    assert warned and "cannot be read" in warned[0]["message"]
    again = CliRunner().invoke(app, ["fit", run_id, "--db", str(db), *FIT])  # the new chains read back
    assert not any(w["code"] == "saved_chain_damaged" for w in json.loads(again.stdout)["warnings"])


def test_a_store_held_by_another_process_is_one_line_and_untouched(small_run, monkeypatch):
    db, run_id = small_run
    monkeypatch.setenv("GONIORIG_DEBUG_WRITE_RETRIES_S", "0.05,0.1")
    holding, done = threading.Event(), threading.Event()

    def hold():
        con = sqlite3.connect(db, isolation_level=None, check_same_thread=False)
        con.execute("BEGIN EXCLUSIVE")
        holding.set()
        done.wait(120)
        con.execute("ROLLBACK")
        con.close()

    t = threading.Thread(target=hold)
    t.start()
    try:
        holding.wait(10)
        r = CliRunner().invoke(app, ["fit", run_id, "--db", str(db), *FIT])
    finally:
        done.set()
        t.join()
    assert r.exit_code == 1, r.output
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("rig: ") and "Traceback" not in r.output, lines
    con = sqlite3.connect(db)
    assert con.execute("SELECT COUNT(*) FROM fits").fetchone()[0] == 0
    con.close()
