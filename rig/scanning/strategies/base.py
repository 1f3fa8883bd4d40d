"""The contract between the executor and a point strategy."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

from goniorig.config import RigConfig
from goniorig.drivers.base import Clock, Photometer, Positioner, PowerMeter
from goniorig.records import PointRecord
from goniorig.scanning.plan import Point


class RigDevices(Protocol):
    """The open devices a strategy and the gate use: :class:`goniorig.scanning.devices.Devices`, or the
    tests' in-memory rigs. What more a device can do is asked of it by its capability protocols
    (:class:`goniorig.drivers.base.MovingPositioner`, ``SweepingPositioner``,
    ``FreeRunningPhotometer``)."""

    gantry: Positioner | None
    photometer: Photometer | None
    power: PowerMeter | None
    clock: Clock


@dataclass
class Context:
    """What a strategy may use.

    ``devices`` has ``gantry`` (a :class:`drivers.base.Positioner`), ``photometer``
    (:class:`drivers.base.Photometer`) and ``power`` (:class:`drivers.base.PowerMeter` or None);
    ``event(kind, message, **data)`` logs to the run; ``stop_requested()`` is True once a stop was
    asked for (a strategy checks it only inside long waits: the executor stops between records);
    ``light_switch(kind)``, called before each point with its kind, switches the luminaire and places
    the baffle as a dark or shadowed point needs, and back (:class:`rig.darkroom.LightControl`).
    """

    cfg: RigConfig
    devices: RigDevices
    clock: Clock
    event: Callable[..., None]
    stop_requested: Callable[[], bool]
    light_switch: Callable[[str], None] | None = None
    _asked: dict[type, tuple[object, bool]] = field(default_factory=dict, init=False, repr=False)

    def provides(self, device: object, protocol: type) -> bool:
        """``isinstance(device, protocol)`` for a capability protocol, remembered for this device
        object (a device reopened after a fault is a new object, and is asked again). A
        runtime-checkable protocol's isinstance looks up each of its members on the device, through
        the executor's role wrapper; the strategies ask per reading."""
        known = self._asked.get(protocol)
        if known is not None and known[0] is device:
            return known[1]
        answer = isinstance(device, protocol)
        self._asked[protocol] = (device, answer)
        return answer

    @property
    def gantry(self) -> Positioner:
        """The positioner (an open rig always has one)."""
        g = self.devices.gantry
        assert g is not None, "the rig's positioner is not open"
        return g

    @property
    def photometer(self) -> Photometer:
        """The photometer (an open rig always has one)."""
        m = self.devices.photometer
        assert m is not None, "the rig's photometer is not open"
        return m


@runtime_checkable
class Strategy(Protocol):
    """How points are measured.

    ``groups`` splits the points still to measure into the groups measured together (one point
    each for stop-and-go; a ring for a sweep). ``measure`` yields one record per point of a group,
    in any order, each as soon as it is known: the executor commits it before asking for the next.
    A strategy may yield a list of records instead, committed in one transaction (all or none: a
    ring swept on the fly).
    A record's ``drift`` and ``power_w`` are the executor's to fill. A device error propagates; the
    executor reconnects and calls ``measure`` again with the points of the group not yet recorded.
    """

    name: str

    def groups(self, todo: list[Point]) -> Iterable[list[Point]]: ...

    def measure(self, ctx: Context, group: list[Point]) -> Iterator[PointRecord | list[PointRecord]]: ...
