"""Eastron SDM120-Modbus and SDM230-Modbus energy meters (Eastron's SDM120/SDM230 Modbus protocol documents).

Input registers (FC04), each quantity an IEEE-754 float32 over two registers, high word first
("ABCD"): voltage 0x0000, current 0x0006, active power 0x000C, power factor 0x001E, frequency 0x0046,
import active energy 0x0048, total active energy 0x0156. A power read is three requests (0x0000×32,
0x0046×4, 0x0156×2), the fewest bytes on the wire.

Line defaults: SDM120 2400 baud 8N1, address 1 (Eastron manual V2.6 as cited); SDM230 defaults
conflict between sources (2400 N1 / 9600 E1, address 1 / 45): UNVERIFIED, so everything is
configurable.
"""

from __future__ import annotations

import struct

from goniorig.drivers.base import ConfigError
from goniorig.drivers.modbus_link import ModbusLink, SerialSettings, open_link

MODELS = {"sdm120": SerialSettings(2400, "N"), "sdm230": SerialSettings(2400, "N")}

VOLTAGE, CURRENT, ACTIVE_POWER, POWER_FACTOR = 0x0000, 0x0006, 0x000C, 0x001E
FREQUENCY, IMPORT_ENERGY, TOTAL_ENERGY = 0x0046, 0x0048, 0x0156


def registers_to_float(regs: list[int]) -> float:
    """float32 from two registers, high word first, big-endian bytes."""
    return struct.unpack(">f", struct.pack(">HH", regs[0], regs[1]))[0]


def float_to_registers(value: float) -> list[int]:
    return list(struct.unpack(">HH", struct.pack(">f", value)))


class SDM:
    """One Eastron meter on a Modbus link."""

    def __init__(self, link: ModbusLink, model: str = "sdm120", unit: int = 1):
        if model not in MODELS:
            raise ConfigError(f"power meter model must be one of {', '.join(MODELS)}, got '{model}'")
        self.link = link
        self.model = model
        self.unit = unit

    def close(self) -> None:
        self.link.close()

    def describe(self) -> dict:
        return {
            "driver": self.model,
            "model": f"Eastron {self.model.upper()}",
            "port": self.link.port,
            "unit": self.unit,
        }

    def read_power(self) -> dict[str, float]:
        """Voltage (V), current (A), active power (W), power factor, frequency (Hz), energy (kWh)."""
        a = self.link.read_registers(self.unit, 4, VOLTAGE, 32, "read voltage … power factor")
        b = self.link.read_registers(self.unit, 4, FREQUENCY, 4, "read frequency and import energy")
        c = self.link.read_registers(self.unit, 4, TOTAL_ENERGY, 2, "read total energy")

        def at(regs, base, addr):
            return registers_to_float(regs[addr - base : addr - base + 2])

        return {
            "voltage_v": at(a, VOLTAGE, VOLTAGE),
            "current_a": at(a, VOLTAGE, CURRENT),
            "power_w": at(a, VOLTAGE, ACTIVE_POWER),
            "power_factor": at(a, VOLTAGE, POWER_FACTOR),
            "frequency_hz": at(b, FREQUENCY, FREQUENCY),
            "import_energy_kwh": at(b, FREQUENCY, IMPORT_ENERGY),
            "energy_kwh": at(c, TOTAL_ENERGY, TOTAL_ENERGY),
        }


def open_from_config(section, ctx) -> SDM:
    """An SDM meter from a rig's ``[power]`` section, its link opened."""

    base = MODELS[section.driver]
    link = open_link(section, ctx, SerialSettings(base.baud, base.parity))
    return SDM(link, section.driver, unit=section.unit)
