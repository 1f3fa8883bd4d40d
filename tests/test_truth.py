"""The truth of the number (issue 10): the stabilised flux, the simulator's own truth, honest
uncertainty, warnings for what the rig cannot see, read-back angles, beam angles that are never
nonsense, and fits that say when their model is wrong."""

import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from goniorig.analysis.reduction import run_flux
from goniorig.cli import app
from goniorig.config import RigConfig, dict_hash, from_dict
from goniorig.design.figures import summary
from goniorig.photometry.distribution import Distribution, Symmetry
from goniorig.photometry.quantities import beam_angles, flux
from goniorig.scanning.engine import Display, Interrupts
from goniorig.scanning.runner import execute
from goniorig.scanning.simrig import sim_truth_flux
from goniorig.scanning.stability import GateReading, judge, readings_needed
from goniorig.store import Store

runner = CliRunner()


def sim_cfg(**over) -> RigConfig:
    """A quick simulated rig: a coarse grid, fast clock; ``over`` as dotted keys."""
    data: dict = {"scan": {"grid": "45x15", "reference_every": 10}, "sim": {"speedup": 200}}
    for dotted, v in over.items():
        node = data
        *head, last = dotted.split(".")
        for k in head:
            node = node.setdefault(k, {})
        node[last] = v
    return from_dict(data)


def scan(tmp_path, cfg, name="runs.sqlite", **kw):
    with Store(tmp_path / name) as st:
        result = execute(st, None, cfg, sim=True, **kw)
        run = st.run(result.run_id)
    return result, run


# ------------------------------------------------------------------------------ the gate, as logic


def _readings(values, spacing=900.0, se=0.0005):
    return [GateReading(k * spacing, v, se * v, 30) for k, v in enumerate(values)]


def test_the_gate_needs_a_full_window_of_readings():
    v = judge(_readings([100.0, 100.0]), 1800.0, 0.5, 900.0)
    assert not v.stable and "15 of 30 min" in v.reason


def test_the_gate_passes_a_flat_lamp_and_refuses_one_drifting_by_more_than_the_limit():
    assert judge(_readings([100.0, 100.02, 99.99]), 1800.0, 0.5, 900.0).stable
    drifting = judge(_readings([100.0, 99.7, 99.4]), 1800.0, 0.5, 900.0)
    assert not drifting.stable and drifting.light.change_pct == pytest.approx(-0.6, abs=0.01)


def test_the_gate_does_not_pass_a_change_below_the_limit_only_by_luck_of_the_noise():
    # a 0.45 % change with 0.05 % noise per reading: below the limit, but not with confidence
    v = judge(_readings([100.0, 99.775, 99.55], se=0.0008), 1800.0, 0.5, 900.0)
    assert v.light.spread_pct < 0.5 and not v.stable


def test_the_gate_judges_power_too():
    rs = [GateReading(k * 900.0, 100.0, 0.05, 30, power_w=12.0 * (1 - 0.004 * k), power_se=0.001) for k in range(3)]
    v = judge(rs, 1800.0, 0.5, 900.0)
    assert v.light.passes(0.5) and not v.stable and "power" in v.reason


def test_each_gate_reading_averages_enough_meter_readings():
    assert readings_needed(0.005, 0.5, 0.1, 10, 200) == 100  # (0.5 % / 0.05 %)²
    assert readings_needed(0.0001, 0.5, 0.1, 10, 200) == 10
    assert readings_needed(0.05, 0.5, 0.1, 10, 200) == 200


# ------------------------------------------------------------------------------ the gate, on the rig


@pytest.mark.parametrize("seed", range(10))
def test_the_gate_passes_a_stable_lamp(tmp_path, seed, no_leaks):
    cfg = sim_cfg(**{"sim.warmup_flux_rel": 0.0, "sim.seed": seed, "scan.grid": "90x45"})
    result, run = scan(tmp_path, cfg)
    assert result.outcome.status == "complete"
    stable = [g for g in run.gate if g.verdict == "stable"]
    judged = [g for g in run.gate if g.change_pct is not None]
    # stable at the first full window: readings at 0, 15 and 30 min, and the third passes (on the rig's
    # own clock every reading takes its own time, whatever the host's load; on ptys at 200× a loaded
    # machine had needed a reading or two more: 5 seen while CI ran beside a benchmark)
    assert len(stable) == 1 and judged[0] is stable[0] and run.gate[-1] is stable[0] and len(run.gate) == 3
    # a 45° γ step cannot resolve this cos⁸ beam, and the run says so; nothing else is warned about
    assert result.flux.stabilised and {w["code"] for w in result.flux.warnings} == {"beam_unresolved"}


def test_the_gate_waits_out_the_warm_up_and_the_flux_is_the_stabilised_lamps(tmp_path):
    cfg = sim_cfg()  # the default lamp: 3 % bright at switch-on, τ = 600 s
    result, run = scan(tmp_path, cfg)
    rf = result.flux
    assert rf.stabilised and rf.epoch_source == "stabilisation gate"
    assert rf.epoch_s > 1800 and [g.verdict for g in run.gate][-1] == "stable"
    assert all(g.verdict == "waiting" for g in run.gate[:-1]) and len(run.gate) >= 4
    truth = sim_truth_flux(cfg, rf.epoch_s)
    assert truth == pytest.approx(1000.0, rel=0.003)  # stabilised: the nominal flux
    assert abs(rf.flux_lm - truth) <= 2 * rf.flux_u_lm


def test_a_lamp_that_keeps_drifting_times_out(tmp_path, no_leaks):
    # (on ptys this needed a slower clock: a loaded machine's delays at 200× could outlast the gate's
    # spacing; on the rig's own clock each gate reading takes its own time)
    cfg = sim_cfg(**{"sim.warmup_flux_rel": 0.5, "sim.warmup_tau_s": 1e5, "scan.stabilisation.timeout_s": 5400})
    from goniorig.scanning.engine import ScanFailed

    with Store(tmp_path / "runs.sqlite") as st:
        with pytest.raises(ScanFailed, match="not stable within 5400 s"):
            execute(st, None, cfg, sim=True)
        run = st.runs()[0]
        # nothing measured but the dark point read before the warm-up
        assert run.status == "failed" and [p.kind for p in st.points(run.run_id)] == ["dark"]
        judged = [g for g in run.gate if g.change_pct is not None]
        assert run.gate[-1].verdict == "timeout" and judged and judged[-1].change_pct < -0.5


def test_a_timed_out_gate_may_continue_and_then_the_run_says_it_is_unstabilised(tmp_path):
    cfg = sim_cfg(
        **{
            "sim.warmup_flux_rel": 0.5,
            "sim.warmup_tau_s": 1e5,
            "scan.stabilisation.timeout_s": 3600,
            "scan.stabilisation.on_timeout": "continue",
        }
    )
    result, run = scan(tmp_path, cfg)
    assert result.outcome.status == "complete" and not result.flux.stabilised
    (w,) = [w for w in result.flux.warnings if w["code"] == "unstabilised"]
    assert "did not stabilise within 3600 s" in w["message"]


class _StopDuringGate(Display):
    def __init__(self, interrupts, after):
        self.interrupts, self.after, self.seen = interrupts, after, 0

    def gate(self, text):
        self.seen += 1
        if self.seen == self.after:
            self.interrupts.stop_requested = True


def test_a_stop_during_the_gate_leaves_the_run_interrupted_and_it_resumes(tmp_path, no_leaks):
    cfg = sim_cfg()
    ints = Interrupts()
    result, run = scan(tmp_path, cfg, interrupts=ints, display=_StopDuringGate(ints, 2))
    assert result.outcome.status == "interrupted" and run.status == "interrupted"
    with Store(tmp_path / "runs.sqlite") as st:  # nothing measured but the dark point before the warm-up
        assert [p.kind for p in st.points(result.run_id)] == ["dark"]
    with Store(tmp_path / "runs.sqlite") as st:
        again = execute(st, result.run_id, cfg, sim=True)
        assert again.outcome.status == "complete" and again.flux.stabilised
        assert len({g.session for g in st.run(result.run_id).gate}) == 2


@pytest.mark.wire
def test_ctrl_c_during_the_gate_exits_130_without_a_traceback(tmp_path):
    db = tmp_path / "runs.sqlite"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "goniorig", "scan", "--sim", "--grid", "45x15", "--db", str(db), "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        lines = []
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            line = proc.stderr.readline()
            lines.append(line)
            if "stabilising:" in line:
                break
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    err = "".join(lines) + err
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert json.loads(out)["status"] == "interrupted"


# ------------------------------------------------------------------------------ stored truth, honest u


def test_a_scan_with_the_gate_off_is_unstabilised_and_its_u_covers_its_error(tmp_path):
    db = tmp_path / "runs.sqlite"
    p = tmp_path / "rig.toml"
    p.write_text('[scan]\ngrid = "45x15"\nreference_every = 10\n[scan.stabilisation]\nenabled = false\n')
    r = runner.invoke(app, ["scan", "--sim", "--config", str(p), "--db", str(db), "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["stabilised"] is False and "unstabilised" in [w["code"] for w in out["warnings"]]
    assert "rig: warning:" in r.stderr and "[unstabilised]" in r.stderr
    # the lamp was still 2–3 % bright: the flux is extrapolated to the stabilised luminaire's by a
    # warm-up model of the references (rig.warmup), and its truth is the stabilised 1000 lm
    assert out["epoch_extrapolated"] is True and "extrapolated" in out["epoch_source"]
    assert out["sim_truth_flux_lm"] == pytest.approx(1000.0, rel=1e-6)
    assert abs(out["flux_lm"] - 1000.0) <= 2 * out["flux_u_lm"]
    (w,) = [w for w in out["warnings"] if w["code"] == "unstabilised"]
    assert "warm-up model" in w["message"] and "tau about" in w["message"]
    show = json.loads(runner.invoke(app, ["show", out["run_id"], "--db", str(db), "--json"]).stdout)
    assert show["stabilised"] is False and show["warnings"] == out["warnings"]
    assert show["budget_lm"]["stabilisation"] > 0.002 * 1000  # the extrapolation is not free
    assert show["sim_truth_flux_lm"] == pytest.approx(out["sim_truth_flux_lm"])


def test_the_simulator_states_its_truth_from_its_physics():
    cfg = sim_cfg(**{"sim.luminaire": "spot:flux=800,s=30,tilt=7"})
    assert sim_truth_flux(cfg, 1e6) == pytest.approx(800.0, rel=1e-9)
    assert sim_truth_flux(cfg, 0.0) == pytest.approx(800.0 * 1.03, rel=1e-9)  # 3 % bright at switch-on


def _uplight_file(tmp_path):
    """A luminaire with 40 % of its light going up: cos² down, a broad lobe up."""
    from goniorig.outputs.formats import write_ies

    c = np.arange(0.0, 360.0, 15.0)
    g = np.arange(0.0, 180.01, 5.0)
    gr = np.radians(g)
    row = np.where(gr <= np.pi / 2, 600 * np.cos(gr) ** 2, 0.0) + np.where(
        gr >= np.pi / 2, 300 * np.sin(np.clip(gr - np.pi / 2, 0, None)) ** 0.5, 0.0
    )
    row = row + 40 * np.sin(gr) ** 2  # light at the horizon too
    cd = np.repeat(row[None, :], c.size, axis=0) * (1 + 0.2 * np.cos(np.radians(c))[:, None] * np.sin(gr) ** 2)
    p = tmp_path / "updown.ies"
    write_ies(Distribution(c, g, cd, Symmetry.NONE), p)
    return p


def test_uplight_a_hemisphere_scan_cannot_see_is_a_warned_lower_bound(tmp_path):
    f = _uplight_file(tmp_path)
    db = tmp_path / "runs.sqlite"
    r = runner.invoke(app, ["scan", "--sim", "--luminaire", f"file:{f}", "--grid", "30x10", "--db", str(db), "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    (w,) = [w for w in out["warnings"] if w["code"] == "uplight_not_measured"]
    assert "γ = 90°" in w["message"] and 'coverage = "sphere"' in w["message"] and "%" in w["message"]
    assert out["flux_is_lower_bound"] is True and out["flux_lm"] < 0.8 * out["sim_truth_flux_lm"]
    cfg = tmp_path / "sphere.toml"
    cfg.write_text('[scan]\ncoverage = "sphere"\ngrid = "30x5"\n')
    r = runner.invoke(
        app, ["scan", "--sim", "--config", str(cfg), "--luminaire", f"file:{f}", "--db", str(db), "--json"]
    )
    out = json.loads(r.stdout)
    assert not out["warnings"] and out["flux_is_lower_bound"] is False
    assert out["flux_lm"] == pytest.approx(out["sim_truth_flux_lm"], rel=0.01)


@pytest.mark.slow
def test_a_near_field_measurement_is_flagged_with_its_expected_bias(tmp_path):
    # a uniform disk of 0.2 m diameter at 0.3 m: d/D = 1.5, the point approximation errs by −10 % on axis
    cfg = sim_cfg(
        **{
            "sim.luminaire": "disk:flux=800,radius=0.1",
            "arm.distance_m": 0.3,
            "luminaire.luminous_diameter_m": 0.2,
            "scan.grid": "90x15",
        }
    )
    result, run = scan(tmp_path, cfg)
    (w,) = [w for w in result.flux.warnings if w["code"] == "near_field"]
    assert "1.5 ×" in w["message"] and "-10.0 %" in w["message"]
    with Store(tmp_path / "runs.sqlite") as st:
        from goniorig.analysis.reduction import intensities

        dirs, i_cd, *_ = intensities(run, st.points(run.run_id))
    nadir = i_cd[np.argmin(dirs[:, 2])]
    assert nadir / (800.0 / math.pi) - 1 == pytest.approx(-0.10, abs=0.01)  # what the warning said
    # and the beam angle it said: a Lambertian disk at d/D = 1.5 reads 130.4° for its far field's 120°
    assert "130.4° for its far field's 120°" in w["message"] and "10.4° wider" in w["message"]
    measured = summary(result.flux.distribution)["beam_angle_deg"]
    assert all(abs(v - 130.4) < 1.0 for v in measured.values() if v is not None), measured
    far = sim_cfg(**{"luminaire.luminous_diameter_m": 0.2})
    from goniorig.analysis.checks import near_field_warning

    assert near_field_warning(far) is None  # 1 m is 5 × 0.2 m


# ------------------------------------------------------------------------------ read-back angles


def _synthetic_run(tmp_path, lum, gamma_error_deg, readback=True):
    """A stored run whose points were measured with every γ goal off by a systematic error."""
    from goniorig.scanning.plan import MEASURE, build
    from goniorig.scanning.runner import new_run
    from goniorig.sim.luminaires import direction
    from goniorig.store import PointRecord

    cfg = from_dict({"scan": {"grid": "15x5", "reference_every": 0, "stabilisation": {"enabled": False}}})
    plan = build(cfg)
    st = Store(tmp_path / f"synthetic-{readback}.sqlite")
    run_id = new_run(st, cfg, {"file": None, "overrides": {}, "sim": False}, plan)
    for p in plan.points:
        if p.kind != MEASURE:
            continue
        g_true = p.gamma + gamma_error_deg
        u = direction(p.c, g_true)
        e = float(lum.illuminance(u * 1.0, -u))
        st.record_point(
            run_id,
            PointRecord(
                p.index,
                p.kind,
                p.c,
                p.gamma,
                p.c,
                g_true if readback else p.gamma,
                0.0,
                1.0,
                e,
                0.0,
                3,
            ),
        )
    run, points = st.run(run_id), st.points(run_id)
    st.close()
    return run, points


def test_the_flux_uses_the_read_back_angles(tmp_path):
    from goniorig.sim.luminaires import WarnSpot

    lum = WarnSpot(1000.0, s=30.0)
    with_rb = run_flux(*_synthetic_run(tmp_path, lum, 0.044, readback=True))
    targets_only = run_flux(*_synthetic_run(tmp_path, lum, 0.044, readback=False))
    err_rb = abs(with_rb.flux_lm - 1000.0)
    err_t = abs(targets_only.flux_lm - 1000.0)
    assert err_t > 0.002 * 1000.0  # half a tick (0.044°) in γ moves an s = 30 spot's flux by > 0.2 %
    assert err_rb < 0.1 * err_t and err_rb < 0.0002 * 1000.0


# ------------------------------------------------------------------------------ beam angles


def test_beam_angles_of_an_up_down_luminaire_are_in_range_or_null_with_a_reason():
    g = np.arange(0.0, 180.01, 5.0)
    gr = np.radians(g)
    row = 200 + 800 * np.exp(-(((gr - 2.6) / 0.3) ** 2)) + 100 * np.exp(-(((gr - 0.2) / 0.2) ** 2))
    d = Distribution(np.array([0.0]), g, row[None, :], Symmetry.AXIAL)
    out = summary(d)
    for key in ("beam_angle_deg", "field_angle_deg", "beam_angle_cie_deg", "field_angle_cie_deg"):
        for plane, v in out[key].items():
            assert v is None or 0.0 <= v <= 360.0, (key, plane, v)
    assert out["angle_notes"]  # the nulls say why


@settings(max_examples=150, deadline=None)
@given(
    st.lists(st.floats(0.0, 1e4, allow_nan=False), min_size=37, max_size=37),
    st.sampled_from([1, 4]),
    st.integers(0, 3),
)
def test_beam_and_field_angles_are_always_in_range_or_null(values, n_c, shift):
    g = np.arange(0.0, 180.01, 5.0)
    base = np.array(values)
    if not np.any(base > 0):
        base[shift] = 1.0
    cd = np.array([np.roll(base, k * shift) for k in range(n_c)])
    c = np.array([0.0]) if n_c == 1 else np.arange(0.0, 360.0, 360.0 / n_c)
    d = Distribution(c, g, cd, Symmetry.AXIAL if n_c == 1 else Symmetry.NONE)
    for definition in ("IES", "CIE"):
        b = beam_angles(d, definition)
        for kind in ("beam", "field"):
            for plane, v in getattr(b, kind).items():
                assert v is None or 0.0 <= v <= 360.0
                if v is None:
                    assert f"{kind} {plane}" in b.reasons


# ------------------------------------------------------------------------------ integrate's u


def test_integrates_u_covers_a_coarse_c_plane_file():
    """An elliptical beam on 45° C planes: I = I₀ cos⁸γ · exp(b cos 2C); Φ = 2π I₀ I₀(b) / 9 exactly."""
    from scipy.special import i0 as bessel_i0

    c = np.arange(0.0, 360.0, 45.0)
    g = np.arange(0.0, 90.01, 5.0)
    i = 1000 * np.cos(np.radians(g))[None, :] ** 8 * np.exp(np.cos(2 * np.radians(c))[:, None])
    fr = flux(Distribution(c, g, i, Symmetry.NONE))
    truth = 2 * math.pi * 1000 * bessel_i0(1.0) / 9
    assert abs(fr.flux_lm - truth) > 0.001 * truth  # the C spacing matters here …
    assert abs(fr.flux_lm - truth) <= 2 * fr.u_lm  # … and the stated u covers it
    # cautious: halving 8 C planes to 4 cannot resolve a 2C variation, and that term dominates
    assert fr.u_lm < 0.1 * truth


# ------------------------------------------------------------------------------ stored configs


def test_a_config_stored_before_the_new_keys_still_matches_its_hash():
    cfg = RigConfig()
    old = cfg.as_dict()
    del old["luminaire"]
    del old["arm"]["min_distance_ratio"]
    for k in ("window_s", "se_fraction", "max_average"):
        del old["scan"]["stabilisation"][k]
    old["scan"]["stabilisation"]["enabled"] = False
    # before the sections were split, every photometer section carried every driver's keys
    old["photometer"].update({"baud": None, "parity": None, "unit": None, "map": "s-light-01"})
    again = from_dict(old)
    assert again.hash_matches(dict_hash(old), old)
    changed = from_dict({**old, "luminaire": {"manufacturer": "ACME"}})
    assert not changed.hash_matches(dict_hash(old), old)


# ------------------------------------------------------------------------------ fits: shape and family


@pytest.mark.slow
def test_a_lambertian_source_in_ambient_light_is_reported_as_lambertian_with_an_offset():
    from test_fit import synthetic

    from goniorig.analysis.fit import fit_preferred
    from goniorig.sim.luminaires import Lambertian

    # (a 95 % interval misses one time in 20: the seed is fixed, and benchmarks/fit_calibration.py
    # checks the coverage itself over many scans)
    data = synthetic(Lambertian(1000.0), noise=0.005, dc=15.0, dg=5.0, seed=8, ambient=0.05)
    preferred, results, table = fit_preferred(data, seed=1, max_steps=8000)
    assert preferred == "lambert+offset", {k: v.get("loo_delta") for k, v in table.items()}
    p = results[preferred].params
    assert p["flux_lm"]["lo95"] <= 1000.0 <= p["flux_lm"]["hi95"]
    assert p["offset_lx"]["lo95"] <= 0.05 <= p["offset_lx"]["hi95"]
    assert all("pareto_k_bad" in t for t in table.values() if not t.get("screened"))


@pytest.mark.slow
def test_a_beam_that_is_not_a_cosine_power_is_flagged_inadequate(tmp_path):
    from goniorig.outputs.formats import write_ies

    c = np.arange(0.0, 360.0, 15.0)
    g = np.arange(0.0, 90.01, 2.5)
    row = 2000.0 * np.exp(-((g / 40.0) ** 4))  # a flat-topped beam: no cosˢ has its shoulders
    row[-1] = 0.0
    p = tmp_path / "flat.ies"
    write_ies(Distribution(c, g, np.repeat(row[None, :], c.size, axis=0), Symmetry.NONE), p)
    r = runner.invoke(app, ["fit", str(p), "--json", "--max-steps", "8000"])
    assert r.exit_code == 0, r.output  # an inadequate fit is still a result …
    out = json.loads(r.stdout)
    assert out["adequate"] is False and out["model_adequate"] is False
    assert any("beam angle" in why for why in out["adequacy_reasons"])
    assert [w["code"] for w in out["warnings"]] == ["fit_inadequate"]
    assert "[fit_inadequate]" in r.stderr  # … that says so
    b = out["adequacy_checks"]["beam"]["C0-C180"]
    assert abs(b["model_deg"] - b["measured_deg"]) > 1.0


def _fit_scan(tmp_path, spec, grid, coverage="hemisphere"):
    from goniorig.analysis.fit import FitData, adequacy, fit_preferred

    cfg = sim_cfg(
        **{
            "sim.luminaire": spec,
            "sim.seed": 1,  # fixed: see test_a_lambertian_source_in_ambient_light…
            "scan.grid": grid,
            "scan.coverage": coverage,
            "scan.reference_every": 25,
        }
    )
    result, run = scan(tmp_path, cfg, name=f"{spec}.sqlite")
    with Store(tmp_path / f"{spec}.sqlite") as st:
        points = st.points(run.run_id)
    data = FitData.from_run(run, points)
    preferred, results, _ = fit_preferred(data, seed=3, max_steps=12000)
    rf = result.flux
    quad = {"flux_lm": rf.flux_lm, "flux_u_lm": rf.flux_u_lm, "down_lm": rf.grid_result.down_lm}
    return (
        preferred,
        results[preferred],
        sim_truth_flux(cfg, rf.epoch_s),
        adequacy(results[preferred], quad, rf.distribution),
    )


def _holds(p, truth):
    """The truth within the 95 % interval widened to about 3σ (1.5 × each half-width).

    One run decides here, and a 95 % interval misses one time in twenty by design: with a dozen
    intervals in this test that would fail often without any bias. Whether the 95 % intervals
    hold the truth 95 % of the time is what ``benchmarks/fit_calibration.py`` measures.
    """
    m = p["median"]
    return m - 1.5 * (m - p["lo95"]) <= truth <= m + 1.5 * (p["hi95"] - m)


@pytest.mark.slow
def test_a_fit_of_a_tilted_spots_scan_holds_the_truth_and_names_the_family(tmp_path):
    # a tilted narrow spot: read-back angles matter here (half a tick in γ is a bias beyond the interval)
    preferred, r, truth, ad = _fit_scan(tmp_path, "spot:flux=1000,s=30,tilt=4,tilt_azimuth=30", "15x5")
    assert preferred.startswith("spot+tilt") and r.converged, preferred
    p = r.params
    assert _holds(p["flux_lm"], truth), (p["flux_lm"], truth)
    assert _holds(p["s"], 30.0), p["s"]
    assert _holds(p["beam_angle_deg"], 2 * math.degrees(math.acos(0.5 ** (1 / 30)))), p["beam_angle_deg"]
    assert _holds(p["tilt_deg"], 4.0), p["tilt_deg"]
    assert _holds(p["tilt_azimuth_deg"], 30.0), p["tilt_azimuth_deg"]
    assert ad["adequate"], ad["reasons"]


def test_a_fit_of_a_lambertian_scan_holds_the_truth_and_names_the_family(tmp_path):
    preferred, r, truth, ad = _fit_scan(tmp_path, "lambert:flux=600", "30x10")
    assert preferred.split("+")[0] == "lambert" and _holds(r.params["flux_lm"], truth), (preferred, r.params)
    assert ad["adequate"], ad["reasons"]


def test_a_fit_of_an_isotropic_sphere_scan_converges_holds_the_truth_and_names_the_family(tmp_path):
    preferred, r, truth, ad = _fit_scan(tmp_path, "iso:flux=900", "30x10", coverage="sphere")
    assert preferred.split("+")[0] == "iso" and _holds(r.params["flux_lm"], truth), (preferred, r.params)
    # constant illuminance on a sphere: the reparametrised noise (rig.fit.Posterior.noise_terms) lets
    # the chain converge, and its verdict is earned (issue 24)
    assert r.converged and ad["adequate"], (r.chain.n_steps, ad["reasons"])


def test_exports_carry_the_luminaire_identification_and_dimensions(tmp_path, sim_run):
    from goniorig.outputs.exports import export_run
    from goniorig.outputs.formats import read_distribution

    _, db, run_id, _ = sim_run  # its config names the luminaire (conftest)
    with Store(db) as st:
        data = st.load(run_id)
    export_run(data, "ies", tmp_path / "x.ies", grid=None)
    export_run(data, "ldt", tmp_path / "x.ldt", grid=None)
    ies = read_distribution(tmp_path / "x.ies")
    assert ies.keywords["MANUFAC"] == "ACME Lighting" and ies.keywords["LUMCAT"] == "DL-100"
    assert ies.keywords["_STABILISED"].startswith("yes")
    assert ies.extra["width"] == pytest.approx(-0.08) and ies.extra["length"] == pytest.approx(-0.08)
    ldt = read_distribution(tmp_path / "x.ldt")
    assert ldt.keywords["MANUFAC"] == "ACME Lighting" and ldt.keywords["LUMCAT"] == "DL-100"
    assert ldt.extra["header"][16] == pytest.approx(80.0)


@pytest.mark.slow
def test_the_report_and_show_carry_the_warnings(tmp_path):
    db = tmp_path / "runs.sqlite"
    p = tmp_path / "rig.toml"
    p.write_text(
        '[scan]\ngrid = "45x15"\n[scan.stabilisation]\nenabled = false\n[luminaire]\nluminous_diameter_m = 0.3\n'
        "[sim]\nspeedup = 200\n"
    )
    out = json.loads(runner.invoke(app, ["scan", "--sim", "--config", str(p), "--db", str(db), "--json"]).stdout)
    codes = {w["code"] for w in out["warnings"]}
    assert codes == {"unstabilised", "near_field"}
    show = json.loads(runner.invoke(app, ["show", out["run_id"], "--db", str(db), "--json"]).stdout)
    assert {w["code"] for w in show["warnings"]} == codes
    r = runner.invoke(app, ["report", out["run_id"], "--out", str(tmp_path / "rep"), "--db", str(db)])
    assert r.exit_code == 0, r.output
    html = (tmp_path / "rep" / f"report-{out['run_id']}.html").read_text()
    for code in codes:
        assert f"data-code='{code}'" in html
    assert "unstabilised" in html and "stabilisation" in html


def test_a_version_2_store_is_migrated_and_its_runs_open(tmp_path):
    import sqlite3

    from goniorig.store import SCHEMA_VERSION

    db = tmp_path / "v2.sqlite"
    cfg = sim_cfg(**{"scan.grid": "90x45"})
    scan(tmp_path, cfg, name="v2.sqlite")
    c = sqlite3.connect(db)
    c.execute("DROP TABLE stability")
    c.execute("ALTER TABLE points DROP COLUMN extra")  # (version 4)
    c.execute("ALTER TABLE samples DROP COLUMN extra")
    c.execute("UPDATE meta SET value='2' WHERE key='schema_version'")
    c.commit()
    c.close()
    with Store(db, create=False) as st:
        (run,) = st.runs()
        assert run.gate == [] and run.points_done > 0
        assert all(p.extra is None for p in st.points(run.run_id))
        assert st.db.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()[0] == str(SCHEMA_VERSION)
        rf = run_flux(run, st.points(run.run_id))
    assert not rf.stabilised and "unstabilised" in [w["code"] for w in rf.warnings]  # honest about old runs
