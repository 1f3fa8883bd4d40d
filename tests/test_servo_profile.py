"""A servo set too slow must never run at full speed (issue 29): Profile Velocity (112) and Profile
Acceleration (108) hold whole units of 0.229 rpm and 214.577 rev/min², 0 … 32,767 (ROBOTIS e-Manual,
X-series control table), and 0 means *no limit*. A value below one unit is refused at the config
check, in the driver and before any byte is sent; the emulator records every profile it receives."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st
from typer.testing import CliRunner

from goniorig.cli import app
from goniorig.drivers.base import ConfigError
from goniorig.drivers.dxl_units import (
    PROFILE_MAX_UNITS,
    RPM2_PER_UNIT,
    RPM_PER_UNIT,
    ProfileError,
    acceleration_units,
    profile_time,
    velocity_units,
)
from goniorig.drivers.dynamixel import AxisConfig, DynamixelBus, Gantry, default_azimuth, default_elevation, open_gantry
from goniorig.sim.dynamixel import DynamixelBusEmulator
from goniorig.sim.virtual import VirtualClock
from goniorig.sim.world import World

pytestmark = pytest.mark.usefixtures("no_leaks")


@given(st.floats(min_value=RPM_PER_UNIT, max_value=PROFILE_MAX_UNITS * RPM_PER_UNIT))
def test_a_velocity_of_one_unit_or_more_is_the_nearest_whole_unit(rpm):
    units = velocity_units(rpm)
    assert 1 <= units <= PROFILE_MAX_UNITS
    assert abs(units * RPM_PER_UNIT - rpm) <= RPM_PER_UNIT / 2 + 1e-9


@given(st.floats(min_value=-1e6, max_value=RPM_PER_UNIT * 0.999) | st.sampled_from([float("nan"), float("inf")]))
def test_a_velocity_below_one_unit_is_refused_never_zero(rpm):
    with pytest.raises(ProfileError):
        velocity_units(rpm)


@pytest.mark.parametrize("rpm2", [0.0, 107.0, 214.0, 1e12])
def test_an_acceleration_outside_the_register_is_refused(rpm2):
    with pytest.raises(ProfileError, match="Profile Acceleration"):
        acceleration_units(rpm2)
    assert acceleration_units(RPM2_PER_UNIT) == 1


@pytest.mark.parametrize(
    ("section", "key", "value", "resolution"),
    [
        ("axes.azimuth", "velocity_rpm", 0.05, "0.229 rpm"),
        ("axes.elevation", "velocity_rpm", 0.1, "0.229 rpm"),
        ("axes.azimuth", "acceleration_rpm2", 100, "214.577 rev/min²"),
        ("axes.elevation", "acceleration_rpm2", 0, "0 would mean no limit"),
    ],
)
def test_config_check_refuses_a_profile_that_would_be_written_as_zero(tmp_path, section, key, value, resolution):
    cfg = tmp_path / "rig.toml"
    cfg.write_text(f"[{section}]\n{key} = {value}\n")
    r = CliRunner().invoke(app, ["config", "check", str(cfg)])
    assert r.exit_code == 2, r.output
    line = r.output.strip()
    assert "\n" not in line and "Traceback" not in line
    assert f"{section}.{key}" in line and resolution in line


def test_the_driver_refuses_a_too_slow_axis_before_any_byte():
    with pytest.raises(ConfigError, match="0.229 rpm"):
        AxisConfig(name="azimuth", servo_id=1, mode=4, limits_deg=(0.0, 360.0), profile_velocity_rpm=0.05)
    with pytest.raises(ConfigError, match="214.577"):
        AxisConfig(name="elevation", servo_id=2, profile_acceleration_rpm2=100.0)
    with pytest.raises(ConfigError, match="0 would mean no limit"):
        AxisConfig(name="elevation", servo_id=2, profile_acceleration_rpm2=0.0)
    clock = VirtualClock(0.0)
    with (
        DynamixelBusEmulator(World(clock=clock, seed=1), transport="virtual") as emu,
        DynamixelBus(emu.port, clock=clock, port_handler=emu.port_handler()) as bus,
    ):
        g = Gantry.two_axis(bus, default_azimuth(), default_elevation())
        g.configure()
        before = list(emu.servo(1).profile_writes)
        emu.log_packets = True
        with pytest.raises(ConfigError, match="Profile Velocity 0.05 rpm"):
            g.axes["azimuth"].set_velocity(0.05)  # a sweep asked slower than the servo can go
        assert emu.received == [] and emu.servo(1).profile_writes == before


def _move_time(g, clock, deg: float) -> float:
    g.move_to(0.0, 90.0)
    t0 = clock.now()
    g.move_to(deg, 90.0)
    return clock.now() - t0


@pytest.mark.parametrize("rpm", [RPM_PER_UNIT, 1.0, 30.0])
def test_every_profile_the_emulator_receives_is_the_one_asked_and_never_zero(rpm):
    """Every path that writes a profile (configure, a sweep's velocity, its restore, recovery after a
    reboot) writes the asked units, and a 30° jog then takes the profile's time, not full speed."""
    clock = VirtualClock(0.0)  # the rig's own clock: a move takes its profile's time, whatever the host
    world = World(clock=clock, seed=4)
    az = AxisConfig(
        name="azimuth", servo_id=1, mode=4, limits_deg=(0.0, 360.0), profile_velocity_rpm=rpm, timeout_s=400.0
    )
    with DynamixelBusEmulator(world, transport="virtual") as emu:
        g = open_gantry(DynamixelBus(emu.port, clock=clock, port_handler=emu.port_handler()), az, default_elevation())
        try:
            sweep = g.axes["azimuth"].set_velocity(5.0)
            g.axes["azimuth"].restore_velocity()
            g.axes["azimuth"].recover()  # REBOOT clears RAM; the profile is written again
            assert sweep == pytest.approx(5.038)  # 22 units
            writes = emu.servo(1).profile_writes + emu.servo(2).profile_writes
            assert writes and all(v >= 1 for _, v in writes)
            units = round(rpm / RPM_PER_UNIT)
            assert [v for a, v in emu.servo(1).profile_writes if a == 112] == [units, 22, units, units]
            assert emu.servo(1).get(112) == units and emu.servo(1).get(108) == round(10_000 / RPM2_PER_UNIT)
            if rpm == 1.0:  # a 30° jog at 1 rpm takes its profile's 5.5 s, never full speed's 0.35 s
                took = _move_time(g, clock, 30.0)
                asked = profile_time(30.0 / 360.0 * 4096, units * RPM_PER_UNIT, 10_000.0)
                assert asked == pytest.approx(5.464, abs=0.01)
                # the profile, then the settle: the dwell (50 ms) and a few polls of the bus
                assert asked <= took <= asked + 0.2, (asked, took)
        finally:
            g.close()
