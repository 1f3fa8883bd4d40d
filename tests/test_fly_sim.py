"""Groundwork of on-the-fly scanning (issue 12): the simulated world remembers the arm's path, and a
free-running meter reports the mean illuminance over its measurement window along that path, not
the value at the instant of the reply."""

import json
import math
import re

import pytest
from typer.testing import CliRunner

from goniorig.drivers.t10a import T10A, T10AConfig
from goniorig.sim.luminaires import WarnSpot
from goniorig.sim.t10a import T10AEmulator
from goniorig.sim.world import ServoDynamics, ServoMotion, World

pytestmark = pytest.mark.usefixtures("no_leaks")


def test_a_past_position_is_the_one_the_shaft_had_then():
    m = ServoMotion(2048, ServoDynamics())
    m.start(3048, 0.0, 100, 50)
    before = [m.position(t) for t in (0.2, 0.5, 0.9)]
    m.start(2048, 1.0, 100, 50)  # a new move: the first segment's path is kept
    assert [m.position(t) for t in (0.2, 0.5, 0.9)] == before
    assert 2048 < before[0] < before[1] < before[2] <= 3048.5
    assert m.position(10.0) == pytest.approx(2048, abs=0.01)


def test_a_free_running_meter_reports_the_window_mean_along_a_sweep():
    from goniorig.sim.virtual import VirtualClock

    world = World(luminaire=WarnSpot(1000.0, s=30.0), clock=VirtualClock(0.0), seed=2)
    el = world.config.axes["elevation"]
    with T10AEmulator(world, free_running=True, transport="virtual") as emu:
        with T10A(T10AConfig(emu.port, timeout_s=0.3), clock=world.clock, transport=emu.line()) as m:
            t0 = world.clock.now()
            with world.lock:  # sweep γ from −40° to +40° through the beam, at about 20°/s
                world.motion[el.servo_id].start(el.to_ticks(40.0), t0, 15, 0)
                world.motion[el.servo_id].p0 = el.to_ticks(-40.0)
            readings = []
            while world.clock.now() < t0 + 4.0:
                readings.append(m.read())
    windows = [w for w in emu.windows if w[0] >= t0 - 1.0]  # the sweep's (not the conditions' at open)
    assert len(windows) >= 6
    for (a0, a1, _), (b0, _, _) in zip(windows, windows[1:], strict=False):
        # back to back, 500 ms each: every window on the grid φ + k·T (one the driver did not ask for,
        # while it waited after a discarded reading, is a whole number of periods)
        gap = (b0 - a1) / 0.5
        assert a1 - a0 == pytest.approx(0.5) and gap == pytest.approx(round(gap)) and gap >= 0
    blurred = 0
    for w0, w1, lux in windows:
        mean = world.window_illuminance(w0, w1)
        assert lux == pytest.approx(mean, rel=0.03, abs=0.05)  # the window's mean (0.5 % noise, 4 digits)
        at_end = world.illuminance_at(*world.meter_angles(w1), w1)
        if abs(at_end - mean) > 0.2 * max(mean, 1.0):
            blurred += 1
    assert blurred >= 2  # in the beam's flanks the instant and the window differ by far more than noise
    # every reply is one completed window, as the display shows it (range resolution), or a reading
    # the meter says to discard (auto range changed in its window: KMSE A58U-CS.01.02E p. 27), never a number
    good = [r for r in readings if r.ok]
    assert all(not r.ok and r.flags == ("range_changed",) and r.value != r.value for r in readings if not r.ok)
    assert len(good) >= 3
    for r in good:
        assert any(abs(r.value - lux) <= max(0.006, 2e-3 * lux) for _, _, lux in windows), r.value


def test_a_non_blocking_sweep_is_followed_by_a_position_stream():
    from goniorig.drivers.base import SoftLimitError
    from goniorig.drivers.dynamixel import DynamixelBus, Gantry, default_azimuth, default_elevation
    from goniorig.sim.dynamixel import DynamixelBusEmulator
    from goniorig.sim.virtual import VirtualClock

    # on the rig's own clock (the virtual line): on a pty at 20× the samples' time stamps followed the
    # host's load, and beside two busy loops the measured speed came out 28.3 °/s for the 30 set
    clock = VirtualClock(0.0)
    world = World(clock=clock, seed=3)
    with (
        DynamixelBusEmulator(world, transport="virtual") as emu,
        DynamixelBus(emu.port, clock=clock, port_handler=emu.port_handler()) as bus,
    ):
        g = Gantry.two_axis(bus, default_azimuth(), default_elevation())
        g.configure()
        g.move_to(0.0, 30.0)
        with pytest.raises(SoftLimitError):
            g.start_move({"azimuth": 0.0, "elevation": 200.0})  # refused before any byte is sent
        g.axes["azimuth"].set_velocity(5.0)  # 30°/s
        g.start_move({"azimuth": 90.0})
        stream = []
        while True:
            t, angles, moving = g.sample()
            stream.append((t, angles["azimuth"]))
            if not moving and abs(angles["azimuth"] - 90.0) < 0.5:
                break
            assert t - stream[0][0] < 10.0
            clock.sleep(0.05)  # a stream at 20 Hz, as the fly strategy samples (the arm moves 1.5° between)
        g.axes["azimuth"].restore_velocity()
    times = [t for t, _ in stream]
    c = [a for _, a in stream]
    assert times == sorted(times) and len(stream) > 20  # a stream, time-stamped on the rig's clock
    sweep = [a for a in c if a < 89.0]  # (at the goal the servo rings by a few ticks as it settles)
    assert all(b >= a - 0.05 for a, b in zip(sweep, sweep[1:], strict=False))  # the sweep only goes forward
    mid = [(t, a) for t, a in stream if 20.0 < a < 70.0]
    speed = (mid[-1][1] - mid[0][1]) / (mid[-1][0] - mid[0][0])
    assert speed == pytest.approx(30.0, rel=0.05)  # constant angular velocity, as set


def test_a_fly_scan_measures_the_rings_on_the_move_in_about_half_the_time(tmp_path, no_leaks):
    """First step of issue 12: the fly strategy against the free-running meter, beside a step scan."""
    from goniorig import api
    from goniorig.config import from_dict

    data = {
        "scan": {"grid": "30x10", "reference_every": 50, "stabilisation": {"enabled": False}},
        "sim": {"speedup": 10, "warmup_flux_rel": 0.0},
    }
    runs = {}
    for mode in ("step", "fly"):
        cfg = from_dict({**data, "scan": {**data["scan"], "mode": mode}}, "test")
        runs[mode] = api.scan(cfg=cfg, sim=True, db=tmp_path / f"{mode}.sqlite")
    step, fly = runs["step"].result(), runs["fly"].result()
    assert step["status"] == fly["status"] == "complete" and fly["points_done"] == step["points_done"]
    assert fly["rig_time_s"] < 0.5 * step["rig_time_s"]  # a loose check: benchmarks/fly_scan.py measures it
    truth = fly["sim_truth_flux_lm"]
    assert abs(fly["flux_lm"] - truth) <= 3 * fly["flux_u_lm"] and abs(step["flux_lm"] - truth) <= 3 * step["flux_u_lm"]
    # the stated u covers the difference between the modes (the 0.3 % figure, on the default grid with its
    # many references, is benchmarks/fly_scan.py's: here two or three single-window references set the epoch)
    assert abs(fly["flux_lm"] - step["flux_lm"]) <= math.hypot(fly["flux_u_lm"], step["flux_u_lm"])
    points = runs["fly"].points()
    windows = [p for p in points if "fly" in p.flags]  # one window each, on the move or at rest
    ring_points = [p for p in points if p.kind == "measure" and p.target_gamma not in (0.0, 180.0)]
    moving = [p for p in windows if p.extra["fly_arc_deg"]]
    assert len(moving) >= 0.8 * len(ring_points)  # the rest (C0 at the soft limit, holes) at rest
    assert len(windows) >= 0.95 * len(points)  # every reading one window (stop-and-go only as a fallback)
    for p in windows:
        assert p.t_end - p.t_start == pytest.approx(0.5) and p.n_ok == 1  # one window, its bounds stored
        # each window is the one nearest its point (within half a step); its real mean angles are stored
        pole = p.target_gamma in (0.0, 180.0)  # where every C is the same direction
        assert pole or abs((p.c - p.target_c + 180.0) % 360.0 - 180.0) <= 15.0
        assert abs(p.gamma - p.target_gamma) < 0.5
    assert any(e["kind"] == "fly" and "windows locked" in e["message"] for e in runs["fly"].events())


def test_the_blur_correction_brings_a_c_asymmetric_fly_scan_to_the_step_scan(tmp_path, no_leaks):
    """A spot tilted 25° (s = 12): its rings vary steeply along C, so readings averaged over a 30°
    window are blurred. Deconvolved along C (rig.blur), the fly intensities come to the step scan's:
    where I ≥ 5 % of the maximum the RMS difference falls by half and the largest to a third (on the
    rig's own clock, the same run every time: 4.3 % → 1.7 %, 13.9 % → 3.2 %; on ptys the windows'
    timing followed the host's load, and CI29 under two workers saw only 4.3 % → 2.9 %, 14.5 % →
    13.4 %, so this test had been widened to "a fifth"); the flux stays within its stated u of the
    truth, with the blur term in the budget."""
    import numpy as np

    from goniorig import api
    from goniorig.analysis.reduction import _readback_grid, good_points, intensities, run_flux
    from goniorig.config import from_dict
    from goniorig.store import Store

    data = {  # in a fixed range, as a lab sets a fly scan: no window is lost to an auto-range change
        "scan": {"grid": "30x10", "reference_every": 50, "stabilisation": {"enabled": False}},
        "photometer": {"range": 3},
        "sim": {"speedup": 20, "warmup_flux_rel": 0.0, "luminaire": "spot:flux=1000,s=12,tilt=25"},
    }
    got = {}
    for mode in ("step", "fly"):
        cfg = from_dict({**data, "scan": {**data["scan"], "mode": mode}}, "test")
        run_id = api.scan(cfg=cfg, sim=True, db=tmp_path / f"{mode}.sqlite").run_id
        with Store(tmp_path / f"{mode}.sqlite") as st:
            run, points = st.run(run_id), st.points(run_id)
        got[mode] = (run, points, run_flux(run, points))
    step = got["step"][2].distribution.cd
    run, points, fly_rf = got["fly"]
    dc, dg = from_dict(run.config).scan.steps()
    raw = intensities(run, points, deblurred=False)[1]
    before = _readback_grid(good_points(points), raw, dc, dg, (0.0, 90.0)).cd
    after = fly_rf.distribution.cd
    bright = step >= 0.05 * step.max()

    def rms_max(cd):
        d = (cd - step)[bright] / step[bright]
        return float(np.sqrt(np.mean(d**2))), float(np.max(np.abs(d)))

    (rms_b, max_b), (rms_a, max_a) = rms_max(before), rms_max(after)
    assert rms_a < 0.5 * rms_b and max_a < 0.33 * max_b, (rms_b, rms_a, max_b, max_a)
    assert fly_rf.budget_lm["blur"] > 0
    from goniorig.scanning.simrig import sim_truth_flux

    truth = sim_truth_flux(from_dict(run.config), 0.0)  # the lamp does not drift here (warmup_flux_rel 0)
    assert abs(fly_rf.flux_lm - truth) <= 2 * fly_rf.flux_u_lm


def test_a_fly_scan_with_faults_at_1_percent_completes_with_known_windows(tmp_path, no_leaks):
    """Faults at 1 % per exchange (servo bus and meter): the fly scan completes; a reading whose
    window the position stream does not cover (a dropped or late SYNC READ) is not used on the fly
    but measured again at rest, so every fly reading has its window's positions."""
    from procs import assert_windows_known

    from goniorig import api
    from goniorig.config import from_dict

    cfg = from_dict(
        {
            # references every 30 points: at least three, whose scatter shows their noise (the
            # unstabilised run's drift term needs it)
            "scan": {"grid": "30x10", "mode": "fly", "reference_every": 30, "stabilisation": {"enabled": False}},
            "sim": {"speedup": 20, "warmup_flux_rel": 0.0, "faults": {"dynamixel": 0.01, "t10a": 0.01}},
        },
        "test",
    )
    run = api.scan(cfg=cfg, sim=True, db=tmp_path / "fly.sqlite")
    out = run.result()
    assert out["status"] == "complete" and sum(run.injected.values()) > 0
    flown = [p for p in run.points() if "fly" in p.flags]
    assert flown
    assert_windows_known(flown)
    assert abs(out["flux_lm"] - out["sim_truth_flux_lm"]) <= 2 * out["flux_u_lm"]


def test_the_progress_line_shows_the_ring_its_speed_and_the_blur():
    from goniorig.scanning.display import fly_text
    from goniorig.store import PointRecord

    rec = PointRecord(7, "measure", 90.0, 30.0, 89.9, 30.0, 10.0, 10.5, 12.0, 0.0, 1,
                      flags=("fly",), extra={"fly_arc_deg": -15.0})  # fmt: skip
    assert fly_text(rec) == ", on the fly: ring γ30 at 30°/s, blur 15°"
    at_rest = PointRecord(8, "measure", 0.0, 30.0, 0.0, 30.0, 11.0, 12.0, 12.0, 0.0, 3)
    assert fly_text(at_rest) == ""


@pytest.mark.slow
def test_a_fly_scan_gives_the_beam_angle_and_fit_intervals_that_hold_the_truth(tmp_path, no_leaks):
    """Issue 12's intensity acceptance on fly data alone (spot s = 30 at 15° × 5°, the blur corrected):
    the beam angle in both principal planes within 0.3° of the simulator's truth 2·acos(0.5^(1/30)),
    and the emcee fit's intervals hold the true flux, s and beam angle."""
    import math

    from goniorig import api
    from goniorig.analysis.fit import FitData, fit_preferred
    from goniorig.config import from_dict
    from goniorig.scanning.simrig import sim_truth_flux
    from goniorig.store import Store

    cfg = from_dict(
        {
            "scan": {"grid": "15x5", "mode": "fly", "stabilisation": {"enabled": False}},
            "sim": {"speedup": 20, "warmup_flux_rel": 0.0, "luminaire": "spot:flux=1000,s=30", "seed": 3},
        },
        "test",
    )
    run = api.scan(cfg=cfg, sim=True, db=tmp_path / "fly.sqlite")
    out = run.summary()  # what rig integrate reports of the run
    beam = 2 * math.degrees(math.acos(0.5 ** (1 / 30)))
    for plane in ("C0-C180", "C90-C270"):
        assert abs(out["beam_angle_deg"][plane] - beam) <= 0.3, (plane, out["beam_angle_deg"], beam)
    with Store(tmp_path / "fly.sqlite") as st:
        stored = st.run(run.run_id)
        data = FitData.from_run(stored, st.points(run.run_id))
    preferred, results, _ = fit_preferred(data, seed=3, max_steps=12000)
    p = results[preferred].params
    truth = sim_truth_flux(cfg, 0.0)

    def holds(q, value):  # within the 95 % interval, widened by half for the chain's own noise
        m = q["median"]
        return m - 1.5 * (m - q["lo95"]) <= value <= m + 1.5 * (q["hi95"] - m)

    assert preferred.startswith("spot"), preferred
    assert holds(p["flux_lm"], truth), (p["flux_lm"], truth)
    assert holds(p["s"], 30.0), p["s"]
    assert holds(p["beam_angle_deg"], beam), (p["beam_angle_deg"], beam)


def test_a_step_point_reads_windows_back_to_back(tmp_path, no_leaks):
    """A stop-and-go point on the free-running T-10A: after settling it waits for the next window
    boundary, then reads ``photometer.samples`` windows one after the other (not every other one)."""
    from goniorig import api
    from goniorig.config import from_dict

    cfg = from_dict({"scan": {"grid": "90x45", "stabilisation": {"enabled": False}}, "sim": {"speedup": 20}}, "test")
    run = api.scan(cfg=cfg, sim=True, db=tmp_path / "s.sqlite")
    assert run.result()["status"] == "complete"
    period, n = cfg.photometer.sample_interval_s, cfg.photometer.samples
    # (the dark points aside: a dark head's flat readings cannot show the windows' phase, so they are
    # read unlocked, a window's wait apart: rig.strategies.step)
    lit = [p for p in run.points() if p.kind != "dark"]
    first, *rest = sorted(lit, key=lambda p: p.t_start)  # the first also locks the window phase
    # on the rig's own clock (the virtual transport) every point is judged, as the physics allows:
    # its samples one window apart (a reply's exchange aside), not every other window
    for p in [first, *rest]:
        times = [s.t for s in p.samples]
        assert len(times) == n, p.index
        gaps = [b - a for a, b in zip(times, times[1:], strict=False)]
        assert all(abs(d - period) < 0.05 * period for d in gaps), (p.index, gaps)
        # move, settle, the wait for a boundary, the windows: at most the move, two waits and n windows
        assert p is first or p.t_end - p.t_start < (n + 2) * period + 1.0, p.index


def test_a_fly_scan_that_falls_back_to_rest_says_so(tmp_path, no_leaks):
    """Issue 24: at a host latency of 0.2 s per exchange no reply can be placed in the meter's 0.5 s
    windows while the arm sweeps, so the fly scan reads its points at rest; it says so in
    ``fly_fell_back`` (with the share) and ``points_at_rest``, in --json and on stderr. The same scan
    at the default latency stays on the fly and does not warn."""
    from goniorig.cli import app

    outs = {}
    for latency in (0.001, 0.2):
        cfg = tmp_path / f"fly{latency}.toml"
        cfg.write_text(
            '[scan]\ngrid = "30x15"\nmode = "fly"\n[scan.stabilisation]\nenabled = false\n'
            f"[sim]\nwarmup_flux_rel = 0.0\nlatency_s = {latency}\n"
        )
        db = tmp_path / f"fly{latency}.sqlite"
        r = CliRunner().invoke(app, ["scan", "--sim", "--config", str(cfg), "--db", str(db), "--json"])
        assert r.exit_code == 0, r.output
        outs[latency] = (json.loads(r.stdout), r.stderr)
    good, _ = outs[0.001]
    bad, stderr = outs[0.2]
    fell = next((w for w in bad["warnings"] if w["code"] == "fly_fell_back"), None)
    assert fell is not None and "fly_fell_back" in stderr
    rest, measured = (int(v) for v in re.match(r"(\d+) of (\d+) points", fell["message"]).groups())
    assert rest == bad["points_at_rest"] and rest > 0.5 * measured
    assert "fly_fell_back" not in {w["code"] for w in good["warnings"]}
    assert good["points_at_rest"] <= 0.1 * measured
