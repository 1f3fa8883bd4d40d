"""Config validation, plans, and the run store."""

import os
import signal
import sqlite3
import tomllib

import pytest
from typer.testing import CliRunner

from goniorig.cli import app
from goniorig.config import EXAMPLE, RigConfig, from_dict, load, parse_grid
from goniorig.errors import UsageError
from goniorig.scanning.plan import DARK, MEASURE, REFERENCE, build, grid_directions, summarize
from goniorig.store import SCHEMA_VERSION, PointRecord, Sample, Store, content_hash, signals_held

runner = CliRunner()


def test_example_is_the_defaults():
    # the template writes the servos' port once, in [bus]: the same effective config as the defaults
    example = from_dict(tomllib.loads(EXAMPLE))
    assert example.as_dict() == RigConfig().as_dict() and example.hash() == RigConfig().hash()
    assert example.bus is not None and example.bus.port == RigConfig().axes.azimuth.port


def test_config_example_and_check_commands(tmp_path):
    r = runner.invoke(app, ["config", "example"])
    assert r.exit_code == 0 and "[axes.elevation]" in r.stdout
    p = tmp_path / "rig.toml"
    p.write_text(r.stdout)
    r = runner.invoke(app, ["config", "check", str(p)])
    assert r.exit_code == 0 and f"hash {RigConfig().hash()}" in r.stdout


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"axes": {"elevation": {"limits_deg": [0, 200]}}}, "axes.elevation.limits_deg: upper limit 200 exceeds 180"),
        ({"axes": {"azimuth": {"mode": 3, "limits_deg": [0, 360]}}}, "azimuth.limits_deg: upper limit 360 is beyond"),
        ({"axes": {"elevation": {"speed": 3}}}, "axes.elevation.speed: unknown key"),
        ({"bogus": {}}, "bogus: unknown key"),
        ({"scan": {"grid": "7x5"}}, "scan.grid: ΔC = 7° must divide 360°"),
        ({"scan": {"grid": "15x7"}}, "scan.grid: Δγ = 7° must divide 90°"),
        ({"scan": {"grid": "fine"}}, "scan.grid: grid 'fine' must read CxG"),
        ({"photometer": {"driver": "lx-1"}}, "photometer.driver: must be one of t10a, modbus-lux, cl200a, got 'lx-1'"),
        ({"photometer": {"samples": 0}}, "photometer.samples: must be greater than or equal to 1"),
        ({"arm": {"distance_m": 0}}, "arm.distance_m: must be greater than or equal to 0.05"),
        ({"axes": {"elevation": {"id": 1}}}, "both axes use servo ID 1"),
        ({"axes": {"elevation": {"port": "/dev/ttyUSB9"}}}, "both axes must share one Dynamixel bus"),
    ],
)
def test_validation_names_the_key(data, message):
    with pytest.raises(UsageError) as exc:
        from_dict(data, "rig.toml")
    assert str(exc.value).startswith("rig.toml: ")
    assert message in str(exc.value)


def test_load_errors(tmp_path):
    with pytest.raises(UsageError, match="config file not found"):
        load(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[arm\ndistance_m = 1\n")
    with pytest.raises(UsageError, match=r"bad\.toml:1: TOML syntax error: "):
        load(bad)


def test_hash_changes_with_any_value():
    assert RigConfig().hash() != from_dict({"scan": {"grid": "30x10"}}).hash()
    assert RigConfig().hash() == from_dict({}).hash()


def test_parse_grid():
    assert parse_grid("15x5") == (15.0, 5.0) and parse_grid("22.5 × 2.5") == (22.5, 2.5)
    with pytest.raises(ValueError):
        parse_grid("0x5")


# ------------------------------------------------------------------ plans


def test_grid_visits_each_direction_once_and_each_pole_once():
    dirs = grid_directions(15, 5, "hemisphere")
    assert len(dirs) == 1 + 24 * 18
    assert dirs.count((0.0, 0.0)) == 1 and len(set(dirs)) == len(dirs)
    sphere = grid_directions(30, 10, "sphere")
    assert len(sphere) == 2 + 12 * 17 and sum(1 for _, g in sphere if g == 180) == 1


def test_serpentine_travel_is_shorter_than_raster():
    cfg_s, cfg_r = RigConfig(), from_dict({"scan": {"order": "raster"}})
    s, r = summarize(build(cfg_s), cfg_s), summarize(build(cfg_r), cfg_r)
    assert s.travel_deg["elevation"] < 0.7 * r.travel_deg["elevation"]  # the references to nadir cost the rest
    assert s.duration_s < r.duration_s


def test_plan_indices_references_and_darks():
    cfg = from_dict({"scan": {"grid": "45x15", "reference_every": 10, "dark_points": 2}})
    plan = build(cfg)
    assert [p.index for p in plan.points] == list(range(len(plan.points)))
    kinds = [p.kind for p in plan.points]
    assert kinds[:2] == [DARK, DARK] and kinds[-2:] == [DARK, DARK]
    assert kinds[2] == REFERENCE and kinds[-3] == REFERENCE
    assert sum(k == MEASURE for k in kinds) == 1 + 8 * 6
    assert build(cfg) == plan  # the same config gives the same plan


def test_poles_keep_the_azimuth_where_it_was():
    plan = build(from_dict({"scan": {"grid": "45x15", "reference_every": 5}}))
    for prev, p in zip(plan.points, plan.points[1:], strict=False):
        if p.gamma == 0.0:
            assert p.c == prev.c


def test_limit_violations_are_listed():
    cfg = from_dict({"axes": {"elevation": {"limits_deg": [0, 60]}}})
    s = summarize(build(cfg), cfg)
    assert s.violations and "elevation 65° outside the soft limits 0° to 60°" in s.violations[0]


def test_duration_estimate_is_bounded_below():
    cfg = RigConfig()
    s = summarize(build(cfg), cfg)
    assert s.lower_bound_s < s.duration_s < 1.5 * s.lower_bound_s


# ------------------------------------------------------------------ store


def _rec(i, kind="measure"):
    return PointRecord(
        i, kind, 0.0, float(i), 0.0, float(i), 1.0, 2.0, 100.0, 1.0, 3, [Sample(100.0, True, (), 1.0)] * 3
    )


def test_store_round_trip_and_exactly_once(tmp_path):
    with Store(tmp_path / "r.sqlite") as st:
        rid = st.create_run(
            {"a": 1}, content_hash({"a": 1}), {"file": None}, [{"index": 0}, {"index": 1}], "lum", "op", "v"
        )
        st.record_point(rid, _rec(0))
        with pytest.raises(sqlite3.IntegrityError):
            st.record_point(rid, _rec(0))
        assert st.done_indices(rid) == {0}
        assert len(st.points(rid)[0].samples) == 3
        st.event(rid, "retry", "x", t=1.0, data={"k": 1})
        assert st.events(rid)[0]["data"] == {"k": 1}
        st.set_status(rid, "interrupted", 12.5)
        row = st.run(rid)
        assert (row.status, row.points_done, row.points_planned, row.rig_time_s) == ("interrupted", 1, 2, 12.5)
    db = sqlite3.connect(tmp_path / "r.sqlite")
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert db.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()[0] == str(SCHEMA_VERSION)


def test_store_refuses_foreign_and_newer_files(tmp_path):
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"this is not a database at all, just text\n" * 10)
    with pytest.raises(UsageError, match="not a goniorig run database"):
        Store(junk)
    assert junk.read_bytes().startswith(b"this is not")
    other = tmp_path / "other.sqlite"
    sqlite3.connect(other).execute("CREATE TABLE x (y)").connection.commit()
    with pytest.raises(UsageError, match="not a goniorig run database"):
        Store(other)
    newer = tmp_path / "newer.sqlite"
    Store(newer).close()
    c = sqlite3.connect(newer)
    c.execute("UPDATE meta SET value='99' WHERE key='schema_version'")
    c.commit()
    c.close()
    with pytest.raises(UsageError, match="schema version 99 is newer"):
        Store(newer)
    with pytest.raises(UsageError, match="no such run database"):
        Store(tmp_path / "absent.sqlite", create=False)


@pytest.mark.wire
def test_signals_are_held_during_a_commit():
    got = []
    old = signal.signal(signal.SIGINT, lambda *a: got.append("int"))
    try:
        with signals_held():
            os.kill(os.getpid(), signal.SIGINT)
            assert got == []  # not delivered inside
        assert got == ["int"]  # delivered right after
    finally:
        signal.signal(signal.SIGINT, old)


def test_gamma_range_for_an_uplight():
    cfg = from_dict({"scan": {"grid": "30x10", "gamma_range_deg": [90, 180]}})
    dirs = grid_directions(30, 10, cfg.scan.gamma_span())
    assert min(g for _, g in dirs) == 90 and dirs.count((0.0, 180.0)) + sum(1 for _, g in dirs if g == 180) >= 1
    assert sum(1 for _, g in dirs if g == 180) == 1
    with pytest.raises(UsageError, match="scan.gamma_range_deg"):
        from_dict({"scan": {"gamma_range_deg": [100, 90]}})
    with pytest.raises(UsageError, match="Δγ = 5° must divide the γ range 92–180°"):
        from_dict({"scan": {"gamma_range_deg": [92, 180]}})


def test_a_version_1_database_is_migrated(tmp_path):
    path = tmp_path / "old.sqlite"
    Store(path).close()
    c = sqlite3.connect(path)
    c.execute("DROP TABLE fits")
    c.execute("UPDATE meta SET value='1' WHERE key='schema_version'")
    c.execute(
        "INSERT INTO runs (run_id, created, updated, status, config, config_hash, config_source, plan, "
        "points_planned, software) VALUES ('r-old', 'x', 'x', 'complete', '{}', '44136fa355b3678a', '{}', '[]', 0, 'v')"
    )
    c.commit()
    c.close()
    with Store(path) as st:
        assert st.run("r-old").status == "complete"  # data kept
        tables = {r[0] for r in st.db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        assert "fits" in tables
        assert st.db.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()[0] == str(SCHEMA_VERSION)


def test_the_fast_listing_says_what_the_full_reading_says(tmp_path):
    """`rig runs` lists from :meth:`Store.listing`, which hashes a plan's stored text instead of
    parsing it (issue 29: 50 runs of 13,000 points took 7–9 s). It must find every problem the full
    reading finds: an edited plan, an edited config, and a plan stored in the older, spaced JSON."""
    import json

    plan = [{"index": i, "kind": "measure", "c": 0.0, "gamma": float(i)} for i in range(20)]
    cfg = {"arm": {"distance_m": 1.0}}
    db = tmp_path / "r.sqlite"
    with Store(db) as st:
        ids = [st.create_run(cfg, content_hash(cfg), {"file": None}, plan, "lum", "op", "v") for _ in range(5)]
        for i in range(3):
            st.record_point(ids[1], _rec(i))
    c = sqlite3.connect(db)
    with c:
        c.execute("UPDATE runs SET plan=json_set(plan, '$[3].gamma', 45.5) WHERE run_id=?", (ids[2],))
        c.execute("UPDATE runs SET config=json_set(config, '$.arm.distance_m', 2.0) WHERE run_id=?", (ids[3],))
        c.execute("UPDATE runs SET plan=? WHERE run_id=?", (json.dumps(plan), ids[4]))  # spaced, as before
    c.close()
    with Store(db) as st:
        fast, full = st.listing(), [r.summary() for r in st.runs()]
    assert fast == full
    by_id = {r["run_id"]: r for r in fast}  # listed newest first: runs of one second in any order
    assert [by_id[i]["problem"] is None for i in ids] == [True, True, False, False, True]
    assert "plan does not match" in by_id[ids[2]]["problem"] and "arm.distance_m" in by_id[ids[3]]["problem"]
    assert by_id[ids[1]]["points_done"] == 3 and by_id[ids[0]]["points_done"] == 0


def test_a_new_run_database_appears_whole_or_not_at_all(tmp_path):
    """A scan killed while it created its database left a table-less SQLite file that every reader
    refused ("an empty SQLite file", seen beside two busy loops). Now the schema is written in a
    temporary file beside it and linked into place: the folder never holds a database without its
    tables, and a temporary file a killed creator left is removed by the next one."""
    import subprocess
    import sys

    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead = int(gone.stdout)  # a process that has ended: its pid is free
    orphan = tmp_path / f".runs.sqlite.{dead}.abcd.tmp"
    orphan.write_bytes(b"SQLite format 3\x00" + bytes(4080))  # what a kill mid-creation leaves
    db = tmp_path / "runs.sqlite"
    with Store(db) as st:
        assert st.runs() == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["runs.sqlite"]  # no temporary file, no orphan
    with Store(db, create=False) as st:  # a reader opens it: tables and schema version are there
        assert st.runs() == []
