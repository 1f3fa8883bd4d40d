"""The zero level's readings: who switches the luminaire off and places the baffle, and when.

A dark point (``scan.dark_points``) is read with the luminaire off: the meter then sees the room's
own light and its zero offset. A shadowed point (``scan.shadow_points``) is read with the luminaire
on and a baffle between it and the head: the direct light is blocked, the light the room reflects
(stray light) still arrives. Both are read at rest at the park position (:mod:`rig.plan`).

:class:`LightControl` is what the strategies call before each point with the point's kind. It acts
only when the state the point needs (light on or off, baffle in or out) differs from the present
one, so a row of dark points is one prompt. Who acts:

- the simulated rig's switch (``world.light_on``, ``world.baffle``);
- a Modbus relay in the luminaire's supply (``[relay]``, :mod:`drivers.modbus_relay`), for the light;
- the operator, asked at the terminal (``ask``: a function that shows the instruction and returns
  once the operator has answered; on the simulator the answer also switches the simulated
  luminaire, standing in for the operator's hand).

The luminaire is assumed on and unbaffled when a session starts (a resumed run asks again if the
next point needs otherwise).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

from goniorig.errors import ScanFailed, UsageError
from goniorig.scanning.plan import DARK, SHADOW


class LightControl:
    """Switch the luminaire and the baffle for each point's kind (see the module).

    ``light_by`` and ``baffle_by``: who acts, "world" (the simulator's switch and baffle),
    "operator" (``ask``; on the simulator, ``world`` follows the answer) or, for the light,
    "relay" (``relay()``: the open relay device, :mod:`drivers.modbus_relay`; on the simulator its
    emulator switches the world). A relay's state is not assumed: its first call switches it.
    """

    def __init__(
        self,
        world=None,
        ask: Callable[[str], None] | None = None,
        park: tuple[float, float] = (0.0, 0.0),
        relay: Callable[[], Any] | None = None,
        light_by: str | None = None,
        baffle_by: str | None = None,
    ):
        self.world = world
        self.ask = ask
        self.park = park
        self.relay = relay
        self.light_by = light_by or ("operator" if ask is not None else "world")
        self.baffle_by = baffle_by or ("operator" if ask is not None else "world")
        self.light: bool | None = None if self.light_by == "relay" else True
        self.baffle = False
        self.prompts = 0  # how many times the operator was asked
        self.log: Callable[[str], None] | None = None  # told each change (the run's ``light`` events)

    def __call__(self, kind: str) -> None:
        light, baffle = kind != DARK, kind == SHADOW
        if (light, baffle) == (self.light, self.baffle):
            return
        steps = self.steps(light, baffle)
        if steps:  # only an operator's steps: then there is someone to ask
            assert self.ask is not None
            self.ask(self.instruction(light, baffle, steps))
            self.prompts += 1
        if light != self.light and self.light_by == "relay":
            assert self.relay is not None  # a relay's light has its device
            self.relay().set_light(light)
        if self.world is not None:
            if self.light_by != "relay":
                self.world.light_on = light
            self.world.baffle = baffle
        if self.log is not None:
            by = {"world": "the simulator", "operator": "the operator", "relay": "the relay"}
            parts = []
            if light != self.light:
                parts.append(f"luminaire {'on' if light else 'off'} ({by[self.light_by]})")
            if baffle != self.baffle:
                parts.append(f"baffle {'in' if baffle else 'out'} ({by[self.baffle_by]})")
            self.log(f"{kind} point: " + ", ".join(parts))
        self.light, self.baffle = light, baffle

    def steps(self, light: bool, baffle: bool) -> list[str]:
        """What the operator is to do to go from the present state to (light, baffle)."""
        out = []
        mine = self.baffle_by == "operator"
        if mine and self.baffle and not baffle:
            out.append("remove the baffle")
        if self.light_by == "operator" and self.light != light:
            out.append(f"switch the luminaire {'ON' if light else 'OFF'}")
        if mine and baffle and not self.baffle:
            out.append("place the baffle between the luminaire and the meter's head (the luminaire ON)")
        return out

    def instruction(self, light: bool, baffle: bool, steps: list[str] | None = None) -> str:
        """The operator's prompt for going from the present state to (light, baffle)."""
        steps = self.steps(light, baffle) if steps is None else steps
        where = f"the arm rests at C{self.park[0]:g}° γ{self.park[1]:g}°"
        what = "dark reading" if not light else ("shadowed reading (stray light)" if baffle else "the scan")
        return f"{what}: {', then '.join(steps)} ({where}); press Enter when done"


def control_for(
    cfg,
    sim: bool,
    world=None,
    ask: Callable[[str], None] | None = None,
    show: Callable[[str], None] | None = None,
    relay: Callable[[], object] | None = None,
) -> LightControl | None:
    """The run's light control, or None when its plan has no dark or shadowed points.

    ``scan.light_switch``: "auto" is the ``[relay]`` where the config has one, else the simulator's
    switch in a simulated run and the operator on real hardware; "relay" without a ``[relay]``,
    and "simulator" on real hardware, are refused (the rig has no such switch). The baffle of a
    shadowed point is the operator's on real hardware (and with "operator"), the simulator's in a
    simulated run. ``relay``: returns the open relay device (it opens with the other devices).
    """
    sc = cfg.scan
    has_relay = getattr(cfg, "relay", None) is not None
    if not (sc.dark_count(sim, has_relay) or sc.shadow_points):
        return None
    how = sc.light_switch
    if how == "simulator" and not sim:
        raise UsageError(
            'scan.light_switch = "simulator": real hardware has no luminaire switch the rig can work; '
            'use "operator" (a prompt at the terminal), "relay" (a [relay] section) or "auto"'
        )
    if how == "relay" and not has_relay:
        raise UsageError('scan.light_switch = "relay": the config has no [relay] section (port, unit, coil)')
    if how == "relay" or (how == "auto" and has_relay):
        light_by = "relay"
    elif how == "operator" or (how == "auto" and not sim):
        light_by = "operator"
    else:
        light_by = "world"
    baffle_by = "operator" if (how == "operator" or not sim) else "world"
    if "operator" in (light_by, baffle_by) and ask is None:

        def ask(text: str) -> None:
            terminal_ask(text, show)

    operator = "operator" in (light_by, baffle_by)
    return LightControl(
        world if sim else None, ask if operator else None, tuple(sc.park_deg), relay, light_by, baffle_by
    )


class NoOperator(ScanFailed):
    """The operator prompt got no answer: standard input is closed (the run fails parked, resumable)."""


def terminal_ask(text: str, show: Callable[[str], None] | None = None, answers=None) -> None:
    """Show ``text`` (through ``show``, else on stderr) and wait for a line on stdin (or ``answers``);
    :class:`NoOperator` at the end of input."""

    if show is None:
        print(f"operator: {text}", file=sys.stderr, flush=True)
    else:
        show(f"operator: {text}")
    if not (answers or sys.stdin).readline():
        raise NoOperator(
            "the operator prompt got no answer (standard input is closed): dark and shadowed readings need "
            "someone at the terminal, or set scan.dark_points and scan.shadow_points to 0"
        )
