"""A run is read once and its flux computed once per answer (issue 26): the store hands over a
:class:`goniorig.records.RunData`, and the report, the exports and the fit are computed from it.

Counted by wrapping the store's reads and :func:`goniorig.analysis.reduction.run_flux` with counters that
call through (nothing is replaced)."""

from __future__ import annotations

import collections
import functools

import pytest
from typer.testing import CliRunner

from goniorig import config as config_mod
from goniorig.analysis import reduction as analysis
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
    counting(config_mod, "_stored")  # a stored run's config validated (goniorig.config.run_config)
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
    r = runner.invoke(app, ["report", run_id[:-1], "--db", str(db), "--out", str(tmp_path / "rep")])  # a prefix
    assert r.exit_code == 0, r.output
    assert counted["load"] == 1 and counted["points"] == 1 and counted["events"] == 1
    assert counted["run_flux"] == 1
    # the run row: the load's, and the existence and integrity check when the id is resolved
    assert counted["run"] == 2
    # its config validated once: the flux, the fit, the colour and the report read that one
    assert counted["_stored"] == 1


def test_show_and_an_export_read_the_run_once_each(sim_run_copy, tmp_path, counted):
    db, run_id = sim_run_copy
    assert runner.invoke(app, ["show", run_id, "--db", str(db), "--json"]).exit_code == 0
    assert counted["points"] == 1 and counted["run_flux"] == 1 and counted["_stored"] == 1
    counted.clear()
    r = runner.invoke(app, ["export", run_id, "--db", str(db), "-o", str(tmp_path / "r.ies")])
    assert r.exit_code == 0, r.output
    assert counted["points"] == 1 and counted["run_flux"] == 1
    assert counted["_stored"] == 1  # the flux and the export's keywords and dimensions read one config


def test_the_exports_drift_column_is_the_correction_applied_to_its_intensity(sim_run, tmp_path):
    """Issue 26: a raw export's ``drift`` is the factor the point's reading (less the dark level) was
    divided by, so I·drift / (E − dark) is the same geometry factor d²/cos θ for every good point at
    the rig's centre; ``reference_ratio`` keeps the executor's ratio of the references."""
    import json

    from goniorig.analysis.reduction import drift_model

    _, db, run_id, _ = sim_run
    out = tmp_path / "raw.json"
    assert runner.invoke(app, ["export", run_id, "--db", str(db), "-o", str(out)]).exit_code == 0
    rows = [r for r in json.loads(out.read_text())["points"] if r["kind"] == "measure" and r["intensity_cd"]]
    with Store(db) as st:
        dark = drift_model(st.run(run_id), st.points(run_id)).dark
    geometry = [r["intensity_cd"] * r["drift"] / (r["lux_mean"] - dark) for r in rows]
    assert len(rows) > 50 and max(geometry) == pytest.approx(min(geometry), rel=1e-9)
    assert any(r["drift"] != 1.0 for r in rows) and all("reference_ratio" in r for r in rows)


def test_a_scan_validates_its_config_once_and_plans_once(tmp_path, monkeypatch):
    """``rig scan``: the config is validated once (its source record kept with the run) and the
    plan built once, by the library, before the store is touched."""
    from goniorig import config
    from goniorig.scanning import runner as runner_mod

    calls: collections.Counter = collections.Counter()
    for owner, name in ((config, "from_dict"), (runner_mod, "plan_or_refuse")):
        original = getattr(owner, name)

        def counted(*args, _original=original, _name=name, **kwargs):
            # (a stored run's config read back for the result line is not the scan's: stored=True)
            calls[_name + (" stored" if kwargs.get("stored") else "")] += 1
            return _original(*args, **kwargs)

        monkeypatch.setattr(owner, name, counted)
    db = tmp_path / "runs.sqlite"
    r = runner.invoke(app, ["scan", "--sim", "--grid", "90x45", "--db", str(db), "--json"])
    assert r.exit_code == 0, r.output
    assert calls["from_dict"] == 1 and calls["plan_or_refuse"] == 1, calls
    with Store(db) as st:
        (run,) = st.runs()
    assert run.config_source == {"file": None, "overrides": {"scan.grid": "90x45"}, "sim": True}


def test_a_damaged_read_leaves_the_database_closed(sim_run_copy):
    """A read that meets damage half-way through a table (bad JSON in one event) raised an error
    that held the half-read cursor, and SQLite kept the 'closed' connection open while the error
    lived: a notebook that caught it, or a test that ran the command in-process, had the store's
    WAL and shared-memory files left beside it. The error now holds no cursor."""
    import gc

    from damaged_stores import DAMAGES

    from goniorig import api
    from goniorig.store import DamagedStore

    db, run_id = sim_run_copy
    DAMAGES["event-data-bad-json"](db, run_id)
    gc.disable()  # a collection would close the connection and hide the defect
    try:
        with pytest.raises(DamagedStore) as caught:
            api.open_run(run_id, db).summary()
        assert sorted(p.name for p in db.parent.iterdir() if p.name.startswith(db.name)) == [db.name]
        assert caught.value.__context__ is None
    finally:
        gc.enable()
