"""CL-200A chroma meter: the bytes it is sent, the driver against its emulator on a pty, and colour over
angle recovered end to end from a simulated luminaire that is bluer on its axis."""

import functools
import json
import math
import operator
from contextlib import contextmanager

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from typer.testing import CliRunner

from goniorig.analysis.colour import xy_to_uv_prime
from goniorig.cli import app
from goniorig.config import from_dict
from goniorig.drivers.base import Clock, HardwareFault
from goniorig.drivers.cl200a import CL200A, CL200AConfig
from goniorig.errors import UsageError
from goniorig.geometry import direction
from goniorig.scanning.devices import PHOTOMETER, drivers_for, kind_of
from goniorig.scanning.simrig import parse_luminaire
from goniorig.sim.cl200a import CL200AEmulator, cct_duv, uv_prime_to_xy
from goniorig.sim.konica import KonicaFaults
from goniorig.sim.world import World

runner = CliRunner()
LUMINAIRE = "spot:flux=1000,s=8,cct=5000,cct_edge=4000,duv=0.002"


def wire(head: str, cmd: str, params: str) -> bytes:
    """A request frame built here, independently of the codec: BCC = XOR of the bytes after STX to ETX."""
    body = (head + cmd + params).encode() + b"\x03"
    return b"\x02" + body + f"{functools.reduce(operator.xor, body):02X}".encode() + b"\r\n"


@contextmanager
def meter(faults=None, lum=LUMINAIRE, **cfg):
    world = World(luminaire=parse_luminaire(lum), clock=Clock(200.0), seed=5)
    with CL200AEmulator(world, faults=faults, seed=1) as emu:
        with CL200A(CL200AConfig(emu.port, timeout_s=0.3, **cfg), clock=world.clock) as m:
            yield world, emu, m


def test_the_driver_sends_the_documented_sequence(no_leaks):
    with meter() as (world, emu, m):
        opened = bytes(emu.received)
        emu.received.clear()
        m.read()
        sent = bytes(emu.received)
    # PC mode, hold (head 99, no reply), EXT mode; per reading: measure (head 99), then the reads
    assert opened == wire("00", "54", "1   ") + wire("99", "55", "1  0") + wire("00", "40", "10  ")
    assert (
        opened.startswith(b"\x0200541   \x0313\r\n") and b"\x0299551  0\x0302\r\n" in opened
    )  # the public implementations' frames
    assert sent == wire("99", "40", "21  ") + wire("00", "02", "1200") + wire("00", "03", "1200") + wire(
        "00", "08", "1200"
    )


def test_a_reading_is_the_worlds_light_and_colour(no_leaks):
    with meter() as (world, emu, m):
        readings = [m.read() for _ in range(4)]
        truth_lux = world.true_illuminance()
        for r, t in zip(readings, emu.truth[-4:], strict=True):
            assert r.ok and r.flags == ()
            assert r.value == pytest.approx(truth_lux, rel=0.04)
            e = r.extra
            assert abs(e["u_prime"] - t["u_prime"]) < 0.0005 and abs(e["v_prime"] - t["v_prime"]) < 0.0005
            u, v = xy_to_uv_prime(e["x"], e["y"])  # the meter's x, y and u′v′ agree to their 4 digits
            assert abs(u - e["u_prime"]) < 2e-4 and abs(v - e["v_prime"]) < 2e-4
            cct, duv = cct_duv(e["u_prime"], e["v_prime"])
            assert e["cct_k"] == pytest.approx(cct, abs=15) and e["duv"] == pytest.approx(duv, abs=2e-4)
        assert readings[0].extra["cct_k"] == pytest.approx(5000, abs=30)  # on the axis: the axis colour


def test_low_light_gives_illuminance_without_colour_and_faults_are_never_numbers(no_leaks):
    with meter() as (world, emu, m):
        world.light_on = False  # only the room's 0.05 lx: below the low-luminance limit
        r = m.read()
        assert r.ok and "low_luminance" in r.flags and r.extra is None
        world.light_on = True
        emu.faults.over_range = True
        r = m.read()
        assert not r.ok and "over_range" in r.flags and r.value != r.value
        emu.faults.over_range = False
        emu.faults.low_battery = True
        assert "low_battery" in m.read().flags
        emu.faults.low_battery = False
        emu.faults.head_power_off = True
        with pytest.raises(HardwareFault, match="receptor head power off"):
            m.read()


def test_a_meter_that_left_ext_mode_is_put_back(no_leaks):
    with meter() as (world, emu, m):
        emu.hold = emu.ext_mode = False  # e.g. switched off and on again
        r = m.read()
        assert r.ok and r.extra and m.retry_count >= 1 and emu.ext_mode


def test_dropped_replies_are_retried(no_leaks):
    with meter(KonicaFaults(drop=0.3, garbage=0.2, seed=3)) as (world, emu, m):
        assert all(m.read().ok for _ in range(5))
        assert m.retry_count > 0 and emu.faults.injected["drop"] > 0


@given(st.floats(0.15, 0.3), st.floats(0.42, 0.54))
def test_chromaticity_conversions_round_trip(u, v):
    x, y = uv_prime_to_xy(u, v)  # the emulator's formula, inverted by the analysis's (separate code)
    u2, v2 = xy_to_uv_prime(x, y)
    assert u2 == pytest.approx(u, abs=1e-12) and v2 == pytest.approx(v, abs=1e-12)


def test_the_cl200a_is_registered_and_its_section_validated():
    assert "cl200a" in drivers_for(PHOTOMETER) and kind_of(PHOTOMETER, "cl200a").sim_port == "cl200a"
    cfg = from_dict({"photometer": {"driver": "cl200a", "head": 3}}, "test")
    assert cfg.photometer.head == 3 and cfg.photometer.driver == "cl200a"
    with pytest.raises(UsageError, match="photometer.map: unknown key for this driver"):
        from_dict({"photometer": {"driver": "cl200a", "map": "sen0644"}}, "test")


@pytest.fixture(scope="module")
def colour_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("colour")
    cfg = tmp / "rig.toml"
    cfg.write_text(
        f'[photometer]\ndriver = "cl200a"\nsamples = 2\n[scan]\ngrid = "30x10"\n'
        f'[sim]\nluminaire = "{LUMINAIRE}"\nwarmup_flux_rel = 0.0\n'
    )
    db = tmp / "runs.sqlite"
    r = runner.invoke(app, ["scan", "--sim", "--config", str(cfg), "--db", str(db), "--json"])
    assert r.exit_code == 0, r.output
    return tmp, db, json.loads(r.stdout)


def test_colour_over_angle_is_recovered_from_a_simulated_scan(colour_run):
    tmp, db, out = colour_run
    show = json.loads(runner.invoke(app, ["show", out["run_id"], "--db", str(db), "--json"]).stdout)
    c = show["colour"]
    assert out["colour"]["average"] == c["average"] and "points" not in out["colour"]
    lum = parse_luminaire(LUMINAIRE)
    pts = c["points"]
    assert len(pts) > 60
    dirs = direction([p["c_deg"] for p in pts], [p["gamma_deg"] for p in pts])
    true_uv = lum.chromaticity(dirs)
    err = np.hypot([p["u_prime"] for p in pts] - true_uv[:, 0], [p["v_prime"] for p in pts] - true_uv[:, 1])
    assert err.max() < 0.0005, err.max()  # at each point, with the meter's noise
    # the truth of the average and of the uniformity, with the luminaire's true intensity over the same directions
    i_true = lum.intensity(dirs)
    measured_i = np.array([p["intensity_cd"] for p in pts])
    assert np.allclose(measured_i, i_true, rtol=0.03)
    peak = max(p["intensity_cd"] for p in pts)
    inside = measured_i >= 0.1 * peak
    omega = np.array([p["solid_angle_sr"] for p in pts])  # the rig's weights: a property of the grid, not the light
    assert omega.sum() < 2 * np.pi  # the cells of the directions without a colour (γ ≥ 70°) are not among them
    x, y = uv_prime_to_xy(true_uv[:, 0], true_uv[:, 1])
    yy = i_true * omega
    xs, zs = (x / y * yy).sum(), ((1 - x - y) / y * yy).sum()
    ua, va = xy_to_uv_prime(xs / (xs + yy.sum() + zs), yy.sum() / (xs + yy.sum() + zs))
    assert math.hypot(c["average"]["u_prime"] - ua, c["average"]["v_prime"] - va) < 0.0001
    true_wide = np.hypot(true_uv[inside, 0] - ua, true_uv[inside, 1] - va).max()
    assert abs(c["uniformity_duv_10pct"] - true_wide) < 0.0005, (c["uniformity_duv_10pct"], true_wide)
    assert 0.002 < true_wide < 0.006  # the luminaire is bluer on axis
    # a cos⁸ spot is directional (99.8 % of its flux within 60° of the axis), so ENERGY STAR
    # Luminaires V2.0 judges it within its beam (I ≥ 50 % of the centre beam: γ ≤ 23.6°), at the
    # points of the 0° and 90° planes only
    assert c["uniformity_category"] == "directional" and c["flux_share_within_60_deg"] > 0.99
    assert "within the beam" in c["uniformity_domain"]
    centre = np.mean([p["intensity_cd"] for p in pts if p["target_gamma_deg"] == 0.0])
    on_plane = np.array(
        [
            p["target_gamma_deg"] == 0.0
            or min(abs((p["c_deg"] - q + 180) % 360 - 180) for q in (0, 90, 180, 270)) < 1.0
            for p in pts
        ]
    )
    beam = on_plane & (measured_i >= 0.5 * centre)
    assert 4 <= beam.sum() < inside.sum()
    true_uniformity = np.hypot(true_uv[beam, 0] - ua, true_uv[beam, 1] - va).max()
    assert abs(c["uniformity_duv"] - true_uniformity) < 0.0005, (c["uniformity_duv"], true_uniformity)
    assert true_uniformity < true_wide and c["uniformity_passes"]
    rings = {r["gamma_deg"]: r["cct_k_mean"] for r in c["by_gamma"]}
    assert rings[0.0] == pytest.approx(5000, abs=30) and rings[0.0] > rings[30.0] > rings[60.0]
    assert c["flux_fraction_with_colour"] > 0.99 and not c["warnings"]


@pytest.mark.slow
def test_the_report_and_the_cct_plot_carry_the_colour(colour_run, tmp_path):
    _, db, out = colour_run
    r = runner.invoke(
        app, ["plot", out["run_id"], "--kind", "cct", "--out", str(tmp_path / "cct.png"), "--db", str(db)]
    )
    assert r.exit_code == 0, r.output
    assert (tmp_path / "cct.png").read_bytes()[:4] == b"\x89PNG"
    r = runner.invoke(app, ["report", out["run_id"], "--out", str(tmp_path), "--db", str(db), "--seed", "1"])
    assert r.exit_code == 0, r.output
    html = next(tmp_path.glob("report-*.html")).read_text()
    assert "id='colour'" in html and "id='uniformity'" in html and "Correlated colour temperature" in html
    r = runner.invoke(app, ["plot", "examples/downlight.ies", "--kind", "cct", "--out", str(tmp_path / "x.png")])
    assert r.exit_code == 2 and "no colour was measured" in r.stderr


def test_the_colour_stopping_rule_is_the_chroma_meters():
    """More readings while the colour is noisy (the CL-200A's section: the SE of the mean u′ or v′
    above colour_se, judged from three readings on), up to max_samples; a T-10A never asks."""
    from goniorig.config import CL200ASection, T10ASection
    from goniorig.records import Sample

    def readings(us):
        return [Sample(100.0, True, (), float(i), {"u_prime": u, "v_prime": 0.47}) for i, u in enumerate(us)]

    cl = CL200ASection(samples=3, colour_se=1e-4, max_samples=6)
    assert not cl.fixed_count and T10ASection().fixed_count
    assert cl.more_readings(readings([0.2, 0.2]))  # two cannot judge the scatter
    assert not cl.more_readings(readings([0.2, 0.2, 0.2]))  # steady: the three suffice
    noisy = readings([0.2, 0.21, 0.19, 0.205, 0.195])
    assert cl.more_readings(noisy) and not cl.more_readings(noisy + readings([0.2]))  # up to six
    assert not T10ASection().more_readings(noisy)
    assert not cl.more_readings([Sample(100.0, True, (), 0.0)] * 3)  # no colour: nothing to judge
