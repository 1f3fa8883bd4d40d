"""A run is read once and its flux computed once per answer (issue 26): the store hands over a
:class:`goniorig.records.RunData`, and the report, the exports and the fit are computed from it.

Counted by wrapping the store's reads and :func:`goniorig.analysis.run_flux` with counters that
call through (nothing is replaced)."""

from __future__ import annotations

import collections
import functools

import pytest
from typer.testing import CliRunner

from goniorig import analysis
from goniorig.cli import app
from goniorig.records import RunData
from goniorig.store import Store

runner = CliRunner()


@pytest.fixture
def counted(monkeypatch):
    """How often each store read and the flux computation ran."""
    calls: collections.Counter = collections.Counter()

    def counting(owner, name):
        original = getattr(owner, name)

        @functools.wraps(original)
        def wrapper(*args, **kwargs):
            calls[name] += 1
            return original(*args, **kwargs)

        monkeypatch.setattr(owner, name, wrapper)

    for name in ("load", "run", "points", "events"):
        counting(Store, name)
    counting(analysis, "run_flux")
    return calls


def test_the_store_loads_a_run_whole(sim_run):
    _, db, run_id, _ = sim_run
    with Store(db) as st:
        data = st.load(run_id)
        assert isinstance(data, RunData) and data.run_id == run_id
        assert data.points == st.points(run_id) and data.events == st.events(run_id)
        assert data.run.plan == st.run(run_id).plan


@pytest.mark.slow
def test_one_report_reads_the_run_once_and_computes_its_flux_once(sim_run_copy, tmp_path, counted):
    db, run_id = sim_run_copy
    r = runner.invoke(app, ["report", run_id, "--db", str(db), "--out", str(tmp_path / "rep")])
    assert r.exit_code == 0, r.output
    assert counted["load"] == 1 and counted["points"] == 1 and counted["events"] == 1
    assert counted["run_flux"] == 1
    # the run row: the load's, and the existence and integrity check when the id is resolved
    assert counted["run"] == 2


def test_show_and_an_export_read_the_run_once_each(sim_run_copy, tmp_path, counted):
    db, run_id = sim_run_copy
    assert runner.invoke(app, ["show", run_id, "--db", str(db), "--json"]).exit_code == 0
    assert counted["points"] == 1 and counted["run_flux"] == 1
    counted.clear()
    r = runner.invoke(app, ["export", run_id, "--db", str(db), "-o", str(tmp_path / "r.ies")])
    assert r.exit_code == 0, r.output
    assert counted["points"] == 1 and counted["run_flux"] == 1
