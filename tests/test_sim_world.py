"""The simulated world: luminaires with exactly known flux, optics, kinematics, and reproducibility."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from goniorig.drivers.base import Clock, ManualClock
from goniorig.photometry.distribution import Distribution, Symmetry
from goniorig.photometry.quantities import flux
from goniorig.sim.luminaires import Disk, Isotropic, Lambertian, Tabulated, WarnSpot, angles, direction
from goniorig.sim.world import AxisMechanics, MeterOptics, ServoDynamics, ServoMotion, World, WorldConfig


def numeric_flux(lum, dc=5.0, dg=0.5):
    c = np.arange(0.0, 360.0, dc)
    g = np.arange(0.0, 180.0 + 1e-9, dg)
    cd = lum.intensity_cg(c[:, None], g[None, :])
    return flux(Distribution(c, g, cd, Symmetry.NONE)).flux_lm


@pytest.mark.parametrize(
    "lum",
    [
        Isotropic(1000.0),
        Lambertian(500.0),
        WarnSpot(1000.0, s=8.0),
        WarnSpot(1000.0, s=30.0, tilt_deg=20.0, tilt_azimuth_deg=60.0),
        Disk(800.0, radius_m=0.05),
        Lambertian(500.0, tilt_deg=45.0),
    ],
)
def test_stated_flux_is_the_integral_of_the_intensity(lum):
    assert numeric_flux(lum) == pytest.approx(lum.flux_lm, rel=2e-4)


def test_tabulated_flux_is_exact_for_its_interpolant():
    g = np.arange(0, 181, 10.0)
    c = np.arange(0, 360, 45.0)
    cd = np.outer(1 + 0.3 * np.cos(np.radians(c)), np.where(g < 90, 100 * np.cos(np.radians(np.minimum(g, 90))), 0.0))
    tab = Tabulated(c_deg=c, gamma_deg=g, cd=cd)
    assert numeric_flux(tab, dc=1.0, dg=0.25) == pytest.approx(tab.flux_lm, rel=2e-4)
    assert tab.intensity_cg(45.0, 30.0) == pytest.approx(
        100 * (1 + 0.3 * math.cos(math.radians(45))) * math.cos(math.radians(30))
    )
    # between planes and between γ samples the interpolation is linear
    mid = 0.5 * (tab.intensity_cg(0.0, 35.0) + tab.intensity_cg(45.0, 35.0))
    assert tab.intensity_cg(22.5, 35.0) == pytest.approx(mid)


def test_warn_spot_axis_and_tilt():
    s = WarnSpot(1000.0, s=8.0, tilt_deg=10.0, tilt_azimuth_deg=90.0)
    assert s.i0 == pytest.approx(1000 * 9 / (2 * math.pi))
    assert s.intensity_cg(90.0, 10.0) == pytest.approx(s.i0)  # the axis now points at C90, γ10
    assert s.intensity_cg(270.0, 10.0) == pytest.approx(s.i0 * math.cos(math.radians(20)) ** 8)


def test_direction_and_angles_are_inverse():
    c, g = np.array([0.0, 45.0, 200.0, 330.0]), np.array([0.0, 30.0, 95.0, 180.0])
    c2, g2 = angles(direction(c, g))
    np.testing.assert_allclose(g2, g, atol=1e-9)
    np.testing.assert_allclose(c2[1:3], c[1:3], atol=1e-9)
    assert direction(0.0, 0.0) == pytest.approx([0, 0, -1])  # nadir is −z


@pytest.mark.parametrize("r_over_radius", [1.0, 2.0, 5.0, 10.0, 20.0])
def test_disk_near_field_is_exact_on_axis(r_over_radius):
    d = Disk(800.0, radius_m=0.05)
    big_r = r_over_radius * 0.05
    exact = math.pi * d.radiance * 0.05**2 / (0.05**2 + big_r**2)
    assert d.illuminance([0, 0, -big_r], [0, 0, 1]) == pytest.approx(exact, rel=1e-9)
    point = d.intensity_cg(0, 0) / big_r**2
    assert (point - exact) / exact == pytest.approx(0.05**2 / big_r**2, rel=1e-9)  # the "5× rule" error


def test_meter_sees_inverse_square_and_cosine():
    cfg = WorldConfig(distance_m=2.0, meter=MeterOptics(ambient_lx=0.0))
    w = World(luminaire=WarnSpot(1000.0, s=4.0), config=cfg)
    lum = w.luminaire
    for c, g in [(0, 0), (30, 40), (200, 80)]:
        expect = lum.intensity_cg(c, g) / 4.0 * w.flux_factor(10.0)
        assert w.illuminance_at(c, g, t=10.0) == pytest.approx(expect, rel=1e-12)


def test_offset_centre_changes_distance_and_incidence():
    cfg = WorldConfig(distance_m=1.0, meter=MeterOptics(ambient_lx=0.0))
    lum = Isotropic(1000.0, offset_m=(0.0, 0.0, 0.1))  # photometric centre 10 cm above the rig centre
    w = World(luminaire=lum, config=cfg)
    w.config.electrical.warmup_flux_rel = 0.0
    # at nadir the meter is 1.1 m away and faces the source head on
    assert w.illuminance_at(0, 0, t=0.0) == pytest.approx(1000 / (4 * math.pi) / 1.1**2, rel=1e-12)


def test_trapezoidal_profile():
    m = ServoMotion(0.0, ServoDynamics(settle_amplitude_ticks=0.0))
    m.start(2000.0, 0.0, v_units=100, a_units=20)
    v = 100 * 0.229 / 60 * 4096
    a = 20 * 214.577 / 3600 * 4096
    assert m.t_total == pytest.approx(2 * v / a + (2000 - v * v / a) / v)
    pos, vel, ongoing = m.state(m.t_total / 2)
    assert pos == pytest.approx(1000.0) and vel == pytest.approx(v) and ongoing
    assert m.state(m.t_total + 1)[:2] == (2000.0, 0.0)


@settings(max_examples=60, deadline=None)
@given(
    moves=st.lists(
        st.tuples(
            st.floats(-3000, 3000),  # goal, ticks
            st.floats(0.0, 3.0),  # when, after the previous move (s)
            st.integers(0, 400),  # Profile Velocity units
            st.integers(0, 200),  # Profile Acceleration units
            st.booleans(),  # frozen a quarter second later (torque off)
        ),
        min_size=1,
        max_size=8,
    ),
    amplitude=st.sampled_from([0.0, 3.0]),
)
def test_the_vectorised_path_is_the_shafts_position_at_every_time(moves, amplitude):
    # a meter window's path (ServoMotion.positions) against the scalar position it vectorises, at
    # times before, within and after every segment, the history's earlier segments included
    m = ServoMotion(100.0, ServoDynamics(settle_amplitude_ticks=amplitude))
    t = 0.0
    for goal, gap, v, a, frozen in moves:
        t += gap
        m.start(goal, t, v, a)
        if frozen:  # rig time only runs forward
            t += 0.25
            m.freeze(t)
    times = np.linspace(-1.0, t + 5.0, 701)
    want = np.array([m.position(tk) for tk in times])
    np.testing.assert_allclose(m.positions(times), want, rtol=0, atol=1e-9 * (1 + np.abs(want).max()))


def test_backlash_depends_on_the_direction_of_approach():
    cfg = WorldConfig()
    cfg.axes["elevation"] = AxisMechanics(servo_id=2, zero_offset_deg=90.0, backlash_deg=0.4, start_deg=30.0)
    clock = Clock(1.0)
    w = World(config=cfg, clock=clock)
    m, mech = w.motion[2], cfg.axes["elevation"]
    m.start(mech.to_ticks(40.0), 0.0, 0, 0)
    up = w.arm_deg(2, t=100.0)
    m.start(mech.to_ticks(30.0), 100.0, 0, 0)
    m.start(mech.to_ticks(40.0), 200.0, 0, 0)
    assert w.arm_deg(2, t=300.0) == pytest.approx(up)
    m.start(mech.to_ticks(50.0), 300.0, 0, 0)
    m.start(mech.to_ticks(40.0), 400.0, 0, 0)  # approached from above
    assert w.arm_deg(2, t=500.0) - up == pytest.approx(0.4)


def test_seed_gives_the_same_readings():
    def readings(seed):
        clock = ManualClock()
        w = World(clock=clock, seed=seed)
        out = []
        for _ in range(20):
            clock.advance(0.1)
            out.append(w.read_meter().lux)
        return out

    assert readings(5) == readings(5)
    assert readings(5) != readings(6)


def test_meter_noise_range_and_resolution():
    cfg = WorldConfig(meter=MeterOptics(noise_rel=0.01, noise_abs_lx=0.0, max_lx=1000.0, significant_digits=3))
    w = World(luminaire=WarnSpot(1000.0, s=8.0), config=cfg, clock=ManualClock(1e6), seed=1)
    samples = [w.read_meter() for _ in range(400)]
    truth = samples[-1].true_lux
    vals = np.array([s.lux for s in samples])
    assert np.std(vals) / truth == pytest.approx(0.01, rel=0.15)
    assert all(s.over_range for s in samples)  # ~1475 lx > 1000 lx range
    assert all(v == float(f"{v:.3g}") for v in vals)


def test_warmup_drift_and_power():
    w = World(clock=Clock(1.0))
    e = w.config.electrical
    assert w.flux_factor(0.0) == pytest.approx(1 + e.warmup_flux_rel)
    assert w.flux_factor(1e6) == pytest.approx(1.0)
    assert w.power_w(0.0) == pytest.approx(e.power_w * (1 + e.warmup_power_rel))
    assert w.energy_kwh(3600.0 * 100) == pytest.approx(e.power_w * 100 / 1000, rel=1e-3)


def test_response_time_lags_a_step():
    cfg = WorldConfig(meter=MeterOptics(response_s=1.0, noise_rel=0.0, noise_abs_lx=0.0, significant_digits=12))
    clock = ManualClock()
    w = World(config=cfg, clock=clock)
    before = w.read_meter().lux
    w.motion[2].start(w.config.axes["elevation"].to_ticks(60.0), clock.now(), 0, 0)  # fast move away
    clock.advance(1.0)  # the move takes ~0.2 s; then one time constant has passed
    after = w.read_meter()
    assert after.true_lux < after.lux < before  # still lagging behind the new, lower value
    clock.advance(20.0)
    # converged, up to the lag behind the slow warm-up drift (τ·dE/dt ≈ 5e-5 of E)
    assert w.read_meter().lux == pytest.approx(w.read_meter().true_lux, rel=1e-4)
