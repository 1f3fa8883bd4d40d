"""Open the rig's devices from its configuration: the gantry, the photometer and the power meter.

``ports`` overrides the configured port of a device ("dynamixel", "photometer", "power"); the
simulated rig uses it to point the same drivers at its emulators without changing the stored
configuration. Each device can be closed and re-opened, which the engine does when a device is lost.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from drivers.base import Clock, Reading
from drivers.dynamixel import AxisConfig, DynamixelBus, Gantry
from drivers.modbus_link import ModbusLink, SerialSettings
from rig.config import AxisSection, RigConfig


def axis_config(name: str, s: AxisSection) -> AxisConfig:
    return AxisConfig(
        name=name,
        servo_id=s.id,
        zero_offset_deg=s.zero_offset_deg,
        gear_ratio=s.gear_ratio,
        direction=s.direction,
        limits_deg=tuple(s.limits_deg),
        mode=s.mode,
        profile_velocity_rpm=s.velocity_rpm,
        profile_acceleration_rpm2=s.acceleration_rpm2,
        tolerance_deg=s.tolerance_deg,
        dwell_s=s.dwell_s,
        timeout_s=s.timeout_s,
        home_deg=s.home_deg,
    )


@dataclass
class Devices:
    """The open devices of one rig, with what it takes to re-open each."""

    cfg: RigConfig
    clock: Clock
    ports: dict[str, str] = field(default_factory=dict)
    on_retry: Callable[[str], None] | None = None
    bus: DynamixelBus | None = None
    gantry: Gantry | None = None
    photometer: object | None = None
    power: object | None = None
    _closers: dict[str, Callable[[], None]] = field(default_factory=dict)

    def open(self) -> Devices:
        try:
            self.open_gantry()
            self.open_photometer()
            if self.cfg.power is not None:
                self.open_power()
        except BaseException:
            self.close()
            raise
        return self

    def close(self) -> None:
        for name in list(self._closers):
            self._close(name)

    def __enter__(self) -> Devices:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def _close(self, name: str) -> None:
        closer = self._closers.pop(name, None)
        if closer is not None:
            try:
                closer()
            except Exception:  # noqa: BLE001 - closing must not hide the real error
                pass

    def reopen(self, name: str) -> None:
        """Close and open one device again ("gantry", "photometer" or "power")."""
        self._close(name)
        {"gantry": self.open_gantry, "photometer": self.open_photometer, "power": self.open_power}[name]()

    def open_gantry(self) -> None:
        a = self.cfg.axes
        port = self.ports.get("dynamixel", a.azimuth.port)
        bus = DynamixelBus(
            port, baud=a.azimuth.baud, retries=a.azimuth.retries, clock=self.clock, on_retry=self.on_retry
        ).open()
        self._closers["gantry"] = bus.close
        self.bus = bus
        self.gantry = Gantry.two_axis(bus, axis_config("azimuth", a.azimuth), axis_config("elevation", a.elevation))
        for axis in self.gantry.axes.values():
            bus.ping(axis.cfg.servo_id)
        self.gantry.configure()

    def open_photometer(self) -> None:
        ph = self.cfg.photometer
        port = self.ports.get("photometer", ph.port)
        if ph.driver == "t10a":
            from drivers.t10a import T10A, T10AConfig

            rng = 0 if ph.range == "auto" else int(ph.range)
            meter = T10A(
                T10AConfig(
                    port,
                    heads=(ph.head,),
                    range=rng,
                    over_range=ph.range_policy,
                    low_battery=ph.low_battery,
                    timeout_s=ph.timeout_s,
                    retries=ph.retries,
                ),
                clock=self.clock,
            )
            meter.on_retry = self.on_retry
            meter.open()
            self._closers["photometer"] = meter.close
            self.photometer = meter
        else:
            from drivers.modbus_lux import PRESETS, ModbusLux

            regmap = PRESETS[ph.map]
            link = self._modbus(
                "photometer",
                port,
                SerialSettings(ph.baud or regmap.baud, ph.parity or regmap.parity),
                ph.timeout_s,
                ph.retries,
            )
            self.photometer = ModbusLux(link, regmap, unit=ph.unit, over_range=ph.range_policy, clock=self.clock)

    def open_power(self) -> None:
        from drivers.sdm import MODELS, SDM

        pw = self.cfg.power
        base = MODELS[pw.driver]
        port = self.ports.get("power", pw.port)
        link = self._modbus(
            "power", port, SerialSettings(pw.baud or base.baud, pw.parity or base.parity), pw.timeout_s, pw.retries
        )
        self.power = SDM(link, pw.driver, unit=pw.unit)

    def _modbus(self, name: str, port: str, settings: SerialSettings, timeout_s: float, retries: int) -> ModbusLink:
        link = ModbusLink(port, settings, timeout_s=timeout_s, retries=retries).open()
        link.on_retry = self.on_retry
        self._closers[name] = link.close
        return link

    def read_light(self) -> Reading:
        return self.photometer.read()
