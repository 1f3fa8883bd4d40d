"""The device contract and registry: protocols, roles on errors, a meter registered from a test."""

from typing import Literal

import pytest

from goniorig.config import PhotometerSection, from_dict
from goniorig.drivers.base import DeviceError, OpenContext, Photometer, Positioner, PowerMeter, ProtocolError, Reading
from goniorig.errors import UsageError
from goniorig.scanning.devices import PHOTOMETER, DeviceKind, Guarded, register, unregister
from goniorig.scanning.runner import execute
from goniorig.store import Store


class FakeLuxConfig(PhotometerSection):
    driver: Literal["fake-lux"] = "fake-lux"
    gain: float = 1.0


class FakeLux:
    """A photometer that is the T-10A behind a gain: it reaches the rig only through the registry."""

    opened: list = []

    def __init__(self, section, ctx):
        from goniorig.drivers import t10a

        inner = {"range": "auto", "head": 0, "range_policy": "flag", "low_battery": "flag"}
        inner.update(timeout_s=section.timeout_s, retries=section.retries, port=section.port)
        self.meter = t10a.open_from_config(type("S", (), inner), ctx)
        self.gain = section.gain
        self.reads = 0
        FakeLux.opened.append(self)

    def read(self) -> Reading:
        self.reads += 1
        r = self.meter.read()
        return Reading(r.value * self.gain, r.ok, r.flags, r.t, r.range)

    def describe(self) -> dict:
        return {"driver": "fake-lux", "gain": self.gain}

    def close(self) -> None:
        self.meter.close()


@pytest.fixture
def fake_lux():
    kind = register(DeviceKind(PHOTOMETER, "fake-lux", FakeLux, sim_port="t10a", section=FakeLuxConfig))
    FakeLux.opened = []
    yield kind
    unregister(PHOTOMETER, "fake-lux")


def test_a_meter_registered_from_a_test_measures_a_scan(tmp_path, fake_lux, no_leaks):
    cfg = from_dict(
        {
            "photometer": {"driver": "fake-lux", "gain": 2.0},
            "scan": {"grid": "30x10", "stabilisation": {"enabled": False}},
            "sim": {"speedup": 200, "warmup_flux_rel": 0.0},
        }
    )
    assert isinstance(cfg.photometer, FakeLuxConfig) and cfg.as_dict()["photometer"]["gain"] == 2.0
    with Store(tmp_path / "runs.sqlite") as st:
        result = execute(st, None, cfg, sim=True)
    assert result.outcome.status == "complete"
    (meter,) = FakeLux.opened
    assert meter.reads >= result.outcome.points_planned
    assert result.flux.flux_lm == pytest.approx(2 * 1000.0, rel=0.05)  # the gain, seen end to end


def test_an_unregistered_driver_is_refused_with_the_known_ones():
    with pytest.raises(UsageError, match="photometer.driver: must be one of t10a, modbus-lux, cl200a, got 'fake-lux'"):
        from_dict({"photometer": {"driver": "fake-lux"}})


def test_every_registered_driver_satisfies_its_protocol(tmp_path, no_leaks):
    from contextlib import ExitStack

    from goniorig.scanning.devices import POSITIONER, POWER, open_device, sim_ports
    from goniorig.scanning.simrig import parse_luminaire, start_sim

    with ExitStack() as stack:
        services = start_sim(parse_luminaire("spot:flux=1000,s=8"), stack, speedup=100)
        for photometer in ("t10a", "modbus-lux"):
            cfg = from_dict({"photometer": {"driver": photometer}, "power": {}})
            ports = sim_ports(cfg, services.port_map())
            for role, proto in ((POSITIONER, Positioner), (PHOTOMETER, Photometer), (POWER, PowerMeter)):
                dev = open_device(cfg, role, OpenContext(services.world.clock, ports[role]))
                try:
                    assert isinstance(dev.device, proto), (role, type(dev.device))
                    assert dev.describe()["driver"]
                finally:
                    dev.close()


def test_errors_carry_the_role_of_the_device_that_raised_them():
    class Broken:
        def read(self):
            raise ProtocolError("no reply")

    g = Guarded(PHOTOMETER, Broken())
    with pytest.raises(DeviceError) as info:
        g.read()
    assert info.value.role == PHOTOMETER
