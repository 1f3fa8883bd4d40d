"""Stray light and the zero level (issue 25, part 2): dark points (the luminaire off) and shadowed
points (a baffle between the luminaire and the head) measure what every reading holds besides the
luminaire's direct light; the flux subtracts it and its budget carries its uncertainty. Without
them the run warns and states how large the offset could be.

The simulated world has a known room: ``sim.ambient_lx`` of its own light (a dark reading sees it)
and ``sim.stray_fraction`` of the luminaire's flux reflected evenly, Φ_s / (4π d²) at the head (a
shadowed reading sees it too, a dark one does not). The truth is the luminaire's own flux.
"""

import io
import json
import math

import pytest
from typer.testing import CliRunner

from goniorig.cli import app
from goniorig.config import from_dict
from goniorig.errors import UsageError
from goniorig.scanning.darkroom import LightControl, NoOperator, control_for, terminal_ask
from goniorig.scanning.plan import DARK, MEASURE, REFERENCE, SHADOW, build
from goniorig.scanning.runner import plan_or_refuse

runner = CliRunner()

AMBIENT, STRAY = 0.5, 0.01  # lx of room light; the fraction of Φ reflected evenly
ROOM = f"[sim]\nambient_lx = {AMBIENT}\nstray_fraction = {STRAY}\n"


def _scan(tmp_path, distance: float, scan: str, name: str, stdin: str | None = None):
    cfg = tmp_path / f"{name}.toml"
    cfg.write_text(f'[arm]\ndistance_m = {distance}\n[scan]\ngrid = "30x10"\n{scan}' + ROOM)
    db = tmp_path / "runs.sqlite"
    return runner.invoke(app, ["scan", "--sim", "--config", str(cfg), "--db", str(db), "--json"], input=stdin)


def _budget(out: dict) -> dict:
    return {c["name"]: c for c in out["uncertainty_budget"]}


def _u_without_meter(out: dict) -> float:
    """The flux's standard uncertainty without the meter's own class (the simulated meter is exact)."""
    return math.sqrt(sum(c["u_lm"] ** 2 for c in out["uncertainty_budget"] if c["name"] != "meter_class"))


@pytest.mark.parametrize("distance", [1.0, 3.0])
def test_the_zero_level_is_subtracted_and_the_flux_is_within_its_u_of_the_truth(tmp_path, distance):
    r = _scan(tmp_path, distance, "dark_points = 2\nshadow_points = 1\n", f"d{distance:g}")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    z = out["zero_level"]
    stray_truth = STRAY * 1000.0 / (4 * math.pi * distance**2)  # the luminaire's 1000 lm
    assert z["measured"] and z["dark_lx"] == pytest.approx(AMBIENT, abs=0.02)
    assert z["stray_lx"] == pytest.approx(stray_truth, abs=0.02)
    assert z["offset_lx"] == pytest.approx(AMBIENT + stray_truth, abs=0.02)
    assert "stray_light_uncorrected" not in {w["code"] for w in out["warnings"]}
    err = out["flux_lm"] - out["sim_truth_flux_lm"]
    assert abs(err) <= 2 * _u_without_meter(out), (err, _u_without_meter(out))
    stray = _budget(out)["stray_light"]
    assert stray["type"] == "A" and stray["unit"] == "lx" and stray["u"] == pytest.approx(z["u_lx"])
    # the sensitivity is the flux per lux of offset: the hemisphere's 2π d² (the meter faces the centre)
    assert stray["sensitivity"] == pytest.approx(2 * math.pi * distance**2, rel=0.02)


@pytest.mark.parametrize("distance", [1.0, 3.0])
def test_without_a_dark_reading_the_run_warns_and_its_bound_covers_the_bias(tmp_path, distance):
    r = _scan(tmp_path, distance, "dark_points = 0\n", f"u{distance:g}")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    (w,) = [w for w in out["warnings"] if w["code"] == "stray_light_uncorrected"]
    assert "not subtracted" in w["message"] and "scan.dark_points" in w["message"]
    stray_truth = STRAY * 1000.0 / (4 * math.pi * distance**2)
    bias = 2 * math.pi * distance**2 * (AMBIENT + stray_truth)  # what the offset adds over the hemisphere
    err = out["flux_lm"] - out["sim_truth_flux_lm"]
    assert err == pytest.approx(bias, rel=0.1)  # the offset is in the flux, as the warning says
    said = float(w["message"].split("could raise the flux by up to ")[1].split(" lm")[0])
    assert said >= 0.9 * err  # the stated bound covers it (the dimmest ring's mean, noise aside)
    stray = _budget(out)["stray_light"]
    assert stray["type"] == "B" and stray["distribution"] == "rectangular"
    assert math.sqrt(3) * stray["u_lm"] == pytest.approx(said, rel=0.01)
    assert not out["zero_level"]["measured"]


def test_the_operator_prompt_is_answered_at_the_cli(tmp_path):
    """On hardware the operator switches the luminaire and places the baffle; here ``light_switch =
    "operator"`` asks the same questions on the simulator, and the answers switch its luminaire."""
    r = _scan(tmp_path, 1.0, 'dark_points = 1\nshadow_points = 1\nlight_switch = "operator"\n', "op", "\n" * 4)
    assert r.exit_code == 0, r.output
    asked = [x for x in r.stderr.splitlines() if "operator:" in x]
    assert len(asked) == 4, asked  # off; on for the scan; baffle in; baffle out and off
    assert "switch the luminaire OFF" in asked[0] and "switch the luminaire ON" in asked[1]
    assert "place the baffle" in asked[2] and "remove the baffle" in asked[3]
    out = json.loads(r.stdout)
    assert out["status"] == "complete" and out["zero_level"]["dark_lx"] == pytest.approx(AMBIENT, abs=0.02)


def test_no_answer_fails_the_run_parked_with_one_line_and_nothing_lost(tmp_path):
    r = _scan(tmp_path, 1.0, 'dark_points = 1\nlight_switch = "operator"\n', "none", "")
    assert r.exit_code != 0
    lines = [x for x in r.stderr.splitlines() if x.startswith("rig:")]
    assert lines and "operator prompt got no answer" in lines[-1] and "Traceback" not in r.output
    runs = json.loads(runner.invoke(app, ["runs", "--db", str(tmp_path / "runs.sqlite"), "--json"]).stdout)
    assert [x["status"] for x in runs] == ["failed"]  # stated, and resumable once someone is there


def test_light_control_acts_only_on_a_change_of_state():
    asked: list[str] = []

    class World:
        light_on, baffle = True, False

    world = World()
    lc = LightControl(world, asked.append)
    for kind in (DARK, DARK, MEASURE, REFERENCE, SHADOW, SHADOW, DARK, DARK):
        lc(kind)
        assert world.light_on == (kind != DARK) and world.baffle == (kind == SHADOW)
    assert len(asked) == 4 and lc.prompts == 4


def test_a_simulator_switch_on_hardware_is_refused_and_auto_asks_the_operator():
    cfg = from_dict({"scan": {"dark_points": 1, "light_switch": "simulator"}})
    with pytest.raises(UsageError, match="scan.light_switch"):
        plan_or_refuse(cfg, sim=False)
    auto = from_dict({"scan": {"dark_points": 1}})
    assert control_for(auto, sim=False).ask is not None  # the operator, on real hardware
    assert control_for(auto, sim=True, world=object()).ask is None  # the simulator's switch
    assert control_for(from_dict({}), sim=False) is None  # nothing to switch


def test_terminal_ask_waits_for_a_line_and_an_empty_input_is_no_operator():
    shown: list[str] = []
    terminal_ask("switch it off", shown.append, io.StringIO("\n"))
    assert shown == ["operator: switch it off"]
    with pytest.raises(NoOperator, match="no answer"):
        terminal_ask("again", shown.append, io.StringIO(""))


def test_the_plan_reads_darks_first_and_last_and_shadows_before_the_last_darks():
    plan = build(from_dict({"scan": {"grid": "90x45", "dark_points": 2, "shadow_points": 1}}))
    kinds = [p.kind for p in plan.points]
    assert kinds[:2] == [DARK, DARK] and kinds[-3:] == [SHADOW, DARK, DARK]
    assert kinds[-4] == REFERENCE


def test_a_fit_that_models_the_offset_and_the_quadrature_no_longer_contradict(tmp_path):
    """Part 4: the issue's case, at 3 m with room light and no dark reading. The quadrature holds the
    offset (and warns); the fit models it; the adequacy check counts the fitted offset as the
    quadrature does, so the fit is adequate and its flux is the luminaire's."""
    from goniorig import api

    cfg = tmp_path / "far.toml"
    cfg.write_text('[arm]\ndistance_m = 3.0\n[scan]\ngrid = "30x10"\ndark_points = 0\n[sim]\nambient_lx = 0.2\n')
    db = tmp_path / "runs.sqlite"
    r = runner.invoke(app, ["scan", "--sim", "--config", str(cfg), "--db", str(db), "--json"])
    out = json.loads(r.stdout)
    bias = out["flux_lm"] - out["sim_truth_flux_lm"]
    assert bias == pytest.approx(2 * math.pi * 9 * 0.2, rel=0.2)  # the offset (and the 30x10 grid's 0.2 %)
    fitted = api.open_run(out["run_id"], db=db).fit(model="spot", offset=True)
    s = fitted.summary
    assert s["adequate"], s["adequacy_reasons"]
    check = s["adequacy_checks"]["flux"]
    assert check["offset_lm"] == pytest.approx(bias, rel=0.15)
    assert abs(check["difference_lm"]) <= 2 * check["combined_u_lm"]
    assert check["fitted_lm"] == pytest.approx(out["sim_truth_flux_lm"], rel=0.005)  # the luminaire's own


def test_a_relay_switches_the_luminaire_for_the_dark_points(tmp_path):
    """With a ``[relay]`` the rig switches the light itself (here the simulated relay board, whose
    first channel supplies the simulated luminaire), over its Modbus line; every switch is logged."""
    cfg = tmp_path / "relay.toml"
    cfg.write_text(
        '[arm]\ndistance_m = 3.0\n[scan]\ngrid = "30x10"\ndark_points = 2\n[relay]\nport = "/dev/ttyUSB3"\n' + ROOM
    )
    r = runner.invoke(app, ["scan", "--sim", "--config", str(cfg), "--db", str(tmp_path / "r.sqlite"), "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert "operator:" not in r.stderr  # nobody was asked
    assert out["zero_level"]["dark_lx"] == pytest.approx(AMBIENT, abs=0.02)  # the light was off
    assert abs(out["flux_lm"] - out["sim_truth_flux_lm"]) <= 2 * _u_without_meter(out)
    show = json.loads(runner.invoke(app, ["show", out["run_id"], "--db", str(tmp_path / "r.sqlite"), "--json"]).stdout)
    light = [e["message"] for e in show["events"] if e["kind"] == "light"]
    assert light[0] == "dark point: luminaire off (the relay)" and "luminaire on (the relay)" in light[1]
    assert light[-1] == "dark point: luminaire off (the relay)" and len(light) == 3


def test_a_relay_setting_without_a_relay_is_refused():
    with pytest.raises(UsageError, match=r"no \[relay\] section"):
        plan_or_refuse(from_dict({"scan": {"dark_points": 1, "light_switch": "relay"}}), sim=True)
