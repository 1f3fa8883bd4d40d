"""``rig fit --save`` at the edges (issue 29): a damaged saved chain and a store another process
holds were tracebacks. A damaged chain is said in a warning and replaced by the new fit's; a store
that stays locked is one line and exit 1, the store untouched."""

from __future__ import annotations

import json
import sqlite3
import threading

import pytest
from typer.testing import CliRunner

from goniorig.cli import app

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
    monkeypatch.setenv("GONIORIG_DEBUG_BUSY_TIMEOUT_S", "0.2")  # SQLite's wait for the lock, 5 s in use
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


def test_a_chain_saved_before_the_gain_was_sampled_in_log_is_carried_over(small_run):
    """Chains saved by an older goniorig sampled the gain g itself (their key has no
    ``parametrisation``) and the noise as (ln f, ln σ₀). Such a chain is extended, its draws the same."""
    import io

    import numpy as np

    from goniorig.analysis.fit import ModelSpec, Posterior, _with_scale
    from goniorig.api import Run

    db, run_id = small_run
    first = CliRunner().invoke(app, ["fit", run_id, "--db", str(db), *FIT])
    assert first.exit_code == 0, first.output
    con = sqlite3.connect(db)
    ((spec, blob),) = con.execute("SELECT spec, chain FROM fits").fetchall()
    key = json.loads(spec)
    assert key.pop("parametrisation") == 2
    z = np.load(io.BytesIO(blob))
    chain, lp = z["chain"].copy(), z["log_prob"]
    data = Run(run_id, str(db)).fit_data()
    post = Posterior(_with_scale(ModelSpec("spot"), data), data)
    assert post.names == ["log_i0", "log_s", "log_gain", "log_noise", "noise_mix"]
    now = chain.copy()
    # as an older version stored it: g, ln f and ln σ₀, with their density
    chain[:, :, 2] = np.exp(now[:, :, 2])
    lf, ls0 = post.noise_terms(now.reshape(-1, 5))
    chain[:, :, 3], chain[:, :, 4] = lf.reshape(chain.shape[:2]), ls0.reshape(chain.shape[:2])
    buf = io.BytesIO()
    np.savez_compressed(buf, chain=chain, log_prob=lp - now[:, :, 2] - np.log(0.5))
    with con:
        con.execute("UPDATE fits SET spec = ?, chain = ?", (json.dumps(key, sort_keys=True), buf.getvalue()))
    con.close()
    again = CliRunner().invoke(app, ["fit", run_id, "--db", str(db), *FIT])
    assert again.exit_code == 0, again.output
    out = json.loads(again.stdout)
    assert not any(w["code"] == "saved_chain_damaged" for w in out["warnings"])
    assert out["n_steps"] == 2 * json.loads(first.stdout)["n_steps"]  # continued, not restarted
    con = sqlite3.connect(db)
    rows = con.execute("SELECT spec, chain FROM fits").fetchall()
    con.close()
    (new,) = [np.load(io.BytesIO(b)) for s, b in rows if json.loads(s).get("parametrisation") == 2]
    n = chain.shape[0]
    assert np.allclose(new["chain"][:n], now, rtol=1e-9, atol=1e-9)  # the same draws, in today's terms
    assert np.allclose(new["log_prob"][:n], lp, rtol=1e-9, atol=1e-6)  # and the same density
