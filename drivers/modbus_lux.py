"""RS-485 Modbus lux transmitters (RTU, or Modbus TCP) with a configurable register map.

Cheap transmitters differ in register address, width, word order, scale and default line settings
(their datasheets and public integrations, named per preset below), so every one is a :class:`LuxRegisterMap`. Presets:

=================== ======== ========= ====== ======= ================ =========== ===========
preset              function registers width  scale   status           line        checked
=================== ======== ========= ====== ======= ================ =========== ===========
``s-light-01``      03/04    0x0000/1  32 (hi) 1 lx   0x0002 b0 over,  9600 8N1    datasheet
                                                      b1 sensor error
``sen0644``         03       0x0002/3  32 (hi) 0.001  —                9600 8N1    UNVERIFIED scale
``rs-gz-n01``       03       0x0007/8  32 (hi) 1 lx   —                4800 8N1    UNVERIFIED map
=================== ======== ========= ====== ======= ================ =========== ===========

A reading at or above the map's full scale, or with its over-range bit set, is never returned as a
plain number: ``ok=False, flags=("over_range",)`` (or :class:`OverRange`, by policy). A sensor-error
bit raises :class:`SensorError`.
"""

from __future__ import annotations

from dataclasses import dataclass

from goniorig.drivers.base import Clock, ConfigError, HardwareFault, Reading
from goniorig.drivers.modbus_link import ModbusLink, SerialSettings, open_link, registers_to_uint


@dataclass(frozen=True)
class LuxRegisterMap:
    name: str
    function: int = 3
    address: int = 0
    width: int = 32
    word_order: str = "big"
    scale: float = 1.0  # lux per count
    status_address: int | None = None
    over_range_bit: int | None = None
    error_bit: int | None = None
    full_scale_lx: float = 200_000.0
    baud: int = 9600
    parity: str = "N"
    unit: int = 1
    verified: bool = False
    note: str = ""

    def __post_init__(self) -> None:
        if self.width not in (16, 32):
            raise ConfigError(f"{self.name}: width must be 16 or 32 bits")
        if self.word_order not in ("big", "little"):
            raise ConfigError(f"{self.name}: word order must be big or little")
        if self.function not in (3, 4):
            raise ConfigError(f"{self.name}: function must be 3 or 4")
        if not self.scale > 0:
            raise ConfigError(f"{self.name}: scale must be positive")

    @property
    def count(self) -> int:
        return self.width // 16


PRESETS = {
    "s-light-01": LuxRegisterMap(
        "s-light-01",
        function=3,
        address=0x0000,
        width=32,
        scale=1.0,
        status_address=0x0002,
        over_range_bit=0,
        error_bit=1,
        full_scale_lx=200_000.0,
        baud=9600,
        verified=True,
        note="Seeed SenseCAP S-Light-01: register map from its datasheet",
    ),
    "sen0644": LuxRegisterMap(
        "sen0644",
        function=3,
        address=0x0002,
        width=32,
        scale=0.001,
        full_scale_lx=200_000.0,
        baud=9600,
        verified=False,
        note="DFRobot SEN0644: scale raw/1000 from a third-party integration, UNVERIFIED",
    ),
    "rs-gz-n01": LuxRegisterMap(
        "rs-gz-n01",
        function=3,
        address=0x0007,
        width=32,
        scale=1.0,
        full_scale_lx=200_000.0,
        baud=4800,
        verified=False,
        note="generic RS-GZ-N01 (0–200 klx model): register map UNVERIFIED across vendors",
    ),
}


class OverRange(HardwareFault):
    """Over range, raised only with ``over_range="error"``."""


class SensorError(HardwareFault):
    """The transmitter reports a sensor error."""


class ModbusLux:
    """One lux transmitter on a Modbus link."""

    def __init__(
        self,
        link: ModbusLink,
        regmap: LuxRegisterMap,
        unit: int | None = None,
        over_range: str = "flag",
        clock: Clock | None = None,
    ):
        if over_range not in ("flag", "error"):
            raise ConfigError("over_range policy is 'flag' or 'error'")
        self.link = link
        self.map = regmap
        self.unit = regmap.unit if unit is None else unit
        self.over_range = over_range
        self.clock = clock or Clock(1.0)

    def close(self) -> None:
        self.link.close()

    def describe(self) -> dict:
        return {"driver": "modbus-lux", "map": self.map.name, "port": self.link.port, "unit": self.unit}

    def read(self) -> Reading:
        m = self.map
        who = f"lux transmitter (unit {self.unit})"
        status = 0
        if m.status_address is not None and m.status_address == m.address + m.count:
            regs = self.link.read_registers(self.unit, m.function, m.address, m.count + 1, "read lux and status")
            value_regs, status = regs[: m.count], regs[m.count]
        else:
            value_regs = self.link.read_registers(self.unit, m.function, m.address, m.count, "read lux")
            if m.status_address is not None:
                status = self.link.read_registers(self.unit, m.function, m.status_address, 1, "read status")[0]
        raw = registers_to_uint(value_regs, m.word_order)
        lux = raw * m.scale
        t = self.clock.now()
        if m.error_bit is not None and status >> m.error_bit & 1:
            raise SensorError(f"{who}: sensor error (status 0x{status:04x})", device=who, bits=("sensor error",))
        over = (m.over_range_bit is not None and status >> m.over_range_bit & 1) or lux >= m.full_scale_lx
        if over:
            if self.over_range == "error":
                raise OverRange(f"{who}: over range", device=who, bits=("over range",))
            return Reading(float("nan"), ok=False, flags=("over_range",), t=t)
        return Reading(lux, ok=True, t=t)


def open_from_config(section, ctx) -> ModbusLux:
    """A lux transmitter from a rig's ``[photometer]`` section (driver "modbus-lux"), its link opened."""

    regmap = PRESETS[section.map]
    link = open_link(section, ctx, SerialSettings(regmap.baud, regmap.parity))
    return ModbusLux(link, regmap, unit=section.unit, over_range=section.range_policy, clock=ctx.clock)
