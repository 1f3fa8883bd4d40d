"""A Modbus RTU relay board that switches the luminaire for dark readings (Modbus Application
Protocol V1.1b3: FC05 Write Single Coil, 0xFF00 closes and 0x0000 opens the contact, the reply
echoing the request; FC01 Read Coils).

Boards of this kind (the Waveshare "Modbus RTU Relay", eight channels, coils 0x0000–0x0007) come at
9600 baud 8N1, unit 1, by their maker's documentation; everything is configurable. How the
luminaire is wired to the contact is the lab's: ``closed_is_on`` True when closing the relay
switches it on (a normally-open contact in its supply).

Every switch is read back (FC01): a coil that does not show the state written is a
:class:`drivers.base.ProtocolError`, so a dark reading is never taken with the light that was meant
to be off left on by a relay that did not act.
"""

from __future__ import annotations

from goniorig.drivers.base import ProtocolError
from goniorig.drivers.modbus_link import ModbusLink, SerialSettings, open_link

DEFAULT_LINE = SerialSettings(9600, "N")


class ModbusRelay:
    """One relay channel (a coil) on a Modbus link, switching the luminaire."""

    def __init__(self, link: ModbusLink, unit: int = 1, coil: int = 0, closed_is_on: bool = True):
        self.link = link
        self.unit = unit
        self.coil = coil
        self.closed_is_on = closed_is_on

    def close(self) -> None:
        self.link.close()

    def describe(self) -> dict:
        return {"driver": "modbus-relay", "port": self.link.port, "unit": self.unit, "coil": self.coil}

    def light_is_on(self) -> bool:
        """Whether the luminaire's supply is switched on, from the coil's state."""
        (closed,) = self.link.read_coils(self.unit, self.coil, 1, f"read relay coil {self.coil}")
        return closed == self.closed_is_on

    def set_light(self, on: bool) -> None:
        """Switch the luminaire on or off, and read the coil back."""
        closed = on == self.closed_is_on
        what = f"{'close' if closed else 'open'} relay coil {self.coil} (luminaire {'on' if on else 'off'})"
        self.link.write_coil(self.unit, self.coil, closed, what)
        if self.light_is_on() != on:
            raise ProtocolError(
                f"Modbus unit {self.unit} on {self.link.port}: relay coil {self.coil} does not read back "
                f"{'closed' if closed else 'open'} after the write: the luminaire may still be {'off' if on else 'on'}"
            )


def open_from_config(section, ctx) -> ModbusRelay:
    """A relay from a rig's ``[relay]`` section, its link opened."""

    link = open_link(section, ctx, DEFAULT_LINE)
    return ModbusRelay(link, section.unit, section.coil, section.closed_is_on)
