"""A meter over range never gives a confident wrong flux (issue 29).

The T-10A's five ranges reach 29.99 lx … 299,900 lx (Konica Minolta's T-10A specification: measuring
range 0.01 to 299,900 lx). In a fixed range a value over it is read again in the next range up (the
communication specification, KMSE A58U-CS.01.02E p. 7: after command 10 changes the conditions, its
reply carries data of the previous ones and readings wait ≥ 1 s in a manual range); beyond range 5
the reading is flagged ``over_range``, and a run with such a point or reference has no total flux,
says why, and names the points.
"""

from __future__ import annotations

import csv
import json
import math

import pytest
from typer.testing import CliRunner

from goniorig.cli import app
from goniorig.drivers.t10a import RANGE_CHANGE_WAIT_S, T10A, OverRange, T10AConfig
from goniorig.drivers.t10a_codec import take_frame
from goniorig.sim.luminaires import Isotropic
from goniorig.sim.t10a import T10AEmulator
from goniorig.sim.virtual import VirtualClock
from goniorig.sim.world import World

pytestmark = pytest.mark.usefixtures("no_leaks")


def _world(lux: float) -> World:
    """An isotropic source giving ``lux`` at the meter 1 m away (E = Φ / 4π d²), without noise."""
    w = World(luminaire=Isotropic(flux_lm=lux * 4 * math.pi), clock=VirtualClock(0.0), seed=5)
    w.config.meter.noise_rel = 0.0
    w.config.meter.noise_abs_lx = 0.0
    w.config.meter.ambient_lx = 0.0
    w.config.electrical.warmup_flux_rel = 0.0
    return w


def _requests(emu) -> list[str]:
    """The range digit of every command 10 the meter received, in order."""
    buf, out = bytearray(emu.received), []
    while (f := take_frame(buf)) is not None:
        if f.cmd == "10":
            out.append(f.payload[2])
    return out


@pytest.mark.parametrize(("lux", "fixed", "served"), [(5000.0, 3, "4"), (5000.0, 1, "4"), (80_000.0, 2, "5")])
def test_a_fixed_range_over_its_top_is_read_again_in_the_next_range_up(lux, fixed, served):
    world = _world(lux)
    with T10AEmulator(world, free_running=False, transport="virtual") as emu:
        with T10A(T10AConfig(emu.port, range=fixed), clock=world.clock, transport=emu.line()) as m:
            t0 = world.clock.now()
            r = m.read()
            took = world.clock.now() - t0
    assert r.ok and r.range == served
    assert r.value == pytest.approx(lux, rel=2e-3)
    asked = _requests(emu)
    assert asked[0] == str(fixed) and asked[-1] == served  # from the configured range up to the one that holds it
    assert [int(a) for a in asked] == sorted(int(a) for a in asked)
    changes = int(served) - fixed
    assert took >= changes * RANGE_CHANGE_WAIT_S  # the specification's wait after each change


def test_a_head_near_the_top_of_its_range_starts_where_its_last_value_fitted():
    world = _world(5000.0)
    with T10AEmulator(world, free_running=False, transport="virtual") as emu:
        with T10A(T10AConfig(emu.port, range=3), clock=world.clock, transport=emu.line()) as m:
            m.read()
            emu.received.clear()
            world.clock.sleep(0.6)
            r = m.read()  # still 5000 lx: asked in range 4 at once, not range 3 first
    assert r.ok and r.range == "4" and _requests(emu) == ["4"]


@pytest.mark.parametrize("fixed", [0, 4])
def test_beyond_the_top_range_a_reading_is_flagged_never_a_number(fixed):
    world = _world(320_000.0)
    with T10AEmulator(world, free_running=False, transport="virtual") as emu:
        with T10A(T10AConfig(emu.port, range=fixed), clock=world.clock, transport=emu.line()) as m:
            r = m.read()
        with T10A(T10AConfig(emu.port, range=fixed, over_range="error"), clock=world.clock, transport=emu.line()) as m:
            with pytest.raises(OverRange, match="range 5"):
                m.read()
    assert not r.ok and "over_range" in r.flags and math.isnan(r.value) and r.range == "5"


def _scan(tmp_path, toml: str, luminaire: str, grid: str = "30x10"):
    cfg = tmp_path / "rig.toml"
    cfg.write_text(toml + f'[sim]\nspeedup = 200\nwarmup_flux_rel = 0.0\n[scan]\ngrid = "{grid}"\n')
    db = tmp_path / "runs.sqlite"
    r = CliRunner().invoke(
        app, ["scan", "--sim", "--config", str(cfg), "--luminaire", luminaire, "--db", str(db), "--json"]
    )
    return r, db


def test_a_run_over_range_has_no_total_flux_and_names_the_points(tmp_path):
    """The issue's case: 2000 lm in a cos¹⁰⁰⁰ beam peaks at 318,630 lx at 1 m, beyond the T-10A's
    299,900 lx; with the gate off the run ended complete with 377.8 lm and no word of it."""
    r, db = _scan(tmp_path, "[scan.stabilisation]\nenabled = false\n", "spot:flux=2000,s=1000")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["status"] == "complete" and out["flux_lm"] is None and out["flux_u_lm"] is None
    assert "over the meter's range" in out["flux_null_reason"]
    over = next(w for w in out["warnings"] if w["code"] == "over_range")
    # the nadir, by index (after the dark point before the scan) and direction
    assert "measurement point 2 (C0 γ0)" in over["message"]
    assert "drift reference" in over["message"] and "refused" in over["message"]
    assert not any(w["code"] == "uplight_not_measured" for w in out["warnings"])  # judged against no maximum
    shown = CliRunner().invoke(app, ["show", out["run_id"], "--db", str(db), "--json"])
    again = json.loads(shown.stdout)
    assert again["flux_lm"] is None and any(w["code"] == "over_range" for w in again["warnings"])
    line = CliRunner().invoke(app, ["show", out["run_id"], "--db", str(db)]).stdout
    assert "no total flux: readings over the meter's range" in line
    integ = CliRunner().invoke(app, ["integrate", out["run_id"], "--db", str(db), "--json"])
    assert json.loads(integ.stdout)["flux_lm"] is None


def test_the_gate_refuses_a_reference_over_range_at_once(tmp_path):
    r, _ = _scan(tmp_path, "", "spot:flux=2000,s=1000")
    assert r.exit_code == 1
    assert "reference direction (C0 γ0) reads over the meter's range" in r.stderr
    assert "Traceback" not in r.output


def test_a_fixed_range_run_over_its_top_is_measured_within_its_u(tmp_path):
    """The same kind of lamp within the meter's reach: a 2000 lm cos³⁰ spot peaks at 9868 lx, over
    range 3 (2999 lx): the bright points are read again in range 4, and the flux holds the truth."""
    r, db = _scan(tmp_path, "[scan.stabilisation]\nenabled = false\n[photometer]\nrange = 3\n", "spot:flux=2000,s=30")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert not any(w["code"] == "over_range" for w in out["warnings"])
    truth = out["sim_truth_flux_lm"]
    assert abs(out["flux_lm"] - truth) <= 2 * out["flux_u_lm"]
    assert abs(out["flux_lm"] - truth) / truth < 0.02
    table = tmp_path / "points.csv"
    CliRunner().invoke(app, ["export", out["run_id"], "--format", "csv", "--out", str(table), "--db", str(db)])
    rows = list(csv.DictReader(table.open()))
    ranges = {row["range"] for row in rows if row["kind"] == "measure"}
    assert "4" in ranges and "3" in ranges  # the bright points read in range 4, the rest in range 3


def test_after_a_bright_point_a_dim_one_is_read_back_in_the_finest_range():
    """A head that started high after a bright point (range 4) reads a dim value again in the
    configured range (3), where the display resolves 1 lx rather than 10 lx."""
    world = _world(5000.0)
    with T10AEmulator(world, free_running=False, transport="virtual") as emu:
        with T10A(T10AConfig(emu.port, range=3), clock=world.clock, transport=emu.line()) as m:
            assert m.read().range == "4"
            world.luminaire = Isotropic(flux_lm=1234.5 * 4 * math.pi)
            world.clock.sleep(0.6)
            r = m.read()
    assert r.ok and r.range == "3" and r.value == pytest.approx(1234.5, abs=1.0)
