"""The device contract reaches the strategies (issue 26): a positioner that is not a Dynamixel
gantry, offering only the capability protocols of ``drivers/base.py``, fly-scans.

The fakes are kinematics on a ManualClock, no emulator: an arm whose axes run at a set velocity
toward their goals (:class:`drivers.base.SweepingPositioner`), and a free-running meter
(:class:`drivers.base.FreeRunningPhotometer`) whose window k reports the illuminance averaged over
the arm's path during [φ + kT, φ + (k+1)T), of a Warn spot I₀ cosˢγ at the arm's distance.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from goniorig.analysis.reduction import run_flux
from goniorig.config import from_dict
from goniorig.drivers.base import (
    FreeRunningPhotometer,
    ManualClock,
    MovingPositioner,
    Positioner,
    Reading,
    SoftLimitError,
    SweepingPositioner,
)
from goniorig.scanning.engine import Executor
from goniorig.scanning.plan import MEASURE, build
from goniorig.scanning.runner import new_run
from goniorig.scanning.strategies.fly import FlyStrategy
from goniorig.store import Store

I0_CD, S = 1000.0, 4.0
DISTANCE_M = 1.0
PERIOD_S = 0.5
PHASE_S = 0.137  # where the meter's windows begin (the strategy finds it)
EXCHANGE_S = 0.002  # one exchange with either fake


def intensity(c_deg: float, gamma_deg: float) -> float:
    g = math.radians(gamma_deg)
    return I0_CD * max(math.cos(g), 0.0) ** S


class SweepingArm:
    """Two axes, each at its set velocity toward its goal (no acceleration to speak of): the path
    is kept as segments, so where the arm was at any past time is known."""

    LIMITS = {"azimuth": (-200.0, 560.0), "elevation": (-5.0, 185.0)}
    DEFAULT_DEG_S = 40.0

    def __init__(self, clock: ManualClock):
        self.clock = clock
        self.velocity = {a: self.DEFAULT_DEG_S for a in self.LIMITS}
        self.segments: dict[str, list[tuple[float, float, float, float]]] = {
            a: [(-1e9, 0.0, 0.0, 1.0)] for a in self.LIMITS
        }

    def _at(self, axis: str, t: float) -> float:
        """The axis's angle at rig time t: the last segment begun by then, run toward its goal."""
        seg = [s for s in self.segments[axis] if s[0] <= t][-1]
        t0, p0, goal, v = seg
        step = v * (t - t0)
        return goal if abs(goal - p0) <= step else p0 + math.copysign(step, goal - p0)

    def at(self, t: float) -> tuple[float, float]:
        return self._at("azimuth", t), self._at("elevation", t)

    def _moving(self, t: float) -> bool:
        return any(self._at(a, t) != self.segments[a][-1][2] for a in self.LIMITS)

    # Positioner
    def home(self) -> dict[str, float]:
        c, g = self.move_to(0.0, 0.0)
        return {"azimuth": c, "elevation": g}

    def move_to(self, c_deg: float, gamma_deg: float) -> tuple[float, float]:
        self.start_move({"azimuth": c_deg, "elevation": gamma_deg})
        while self._moving(self.clock.now()):
            self.clock.advance(0.01)
        self.clock.advance(0.05)  # settled
        return self.positions()

    def positions(self) -> tuple[float, float]:
        self.clock.advance(EXCHANGE_S)
        return self.at(self.clock.now())

    def stop(self) -> None:
        self.start_move(dict(zip(("azimuth", "elevation"), self.at(self.clock.now()), strict=True)))

    def describe(self) -> dict:
        return {"driver": "fake-sweeper"}

    def close(self) -> None:
        pass

    # MovingPositioner
    def start_move(self, targets: dict[str, float]) -> None:
        for axis, goal in targets.items():
            lo, hi = self.LIMITS[axis]
            if not lo <= goal <= hi:
                raise SoftLimitError(f"{axis} {goal:g}° is outside [{lo:g}, {hi:g}]°")
        t = self.clock.now()
        for axis, goal in targets.items():
            self.segments[axis].append((t, self._at(axis, t), float(goal), self.velocity[axis]))
        self.clock.advance(EXCHANGE_S)

    def sample(self) -> tuple[float, dict[str, float], bool]:
        t = self.clock.now() + EXCHANGE_S / 2
        self.clock.advance(EXCHANGE_S)
        c, g = self.at(t)
        return t, {"azimuth": c, "elevation": g}, self._moving(t)

    # SweepingPositioner
    def velocity_range(self, axis: str) -> tuple[float, float]:
        return 0.01, 200.0

    def achievable_velocity(self, axis: str, deg_s: float) -> float:
        return round(deg_s, 3)

    def acceleration(self, axis: str) -> float:
        return 1e6

    def set_velocity(self, axis: str, deg_s: float) -> float:
        self.velocity[axis] = self.achievable_velocity(axis, deg_s)
        return self.velocity[axis]

    def restore_velocity(self, axis: str) -> None:
        self.velocity[axis] = self.DEFAULT_DEG_S


class WindowMeter:
    """Windows [φ + kT, φ + (k+1)T) back to back; a read returns the last one completed: E = I/d²
    averaged over the arm's path in it, with a deterministic 0.1 % scatter per window (a meter's
    last digit), so the phase can be found at rest."""

    free_running = True

    def __init__(self, clock: ManualClock, arm: SweepingArm):
        self.clock, self.arm = clock, arm

    def _window(self, k: int) -> float:
        t0 = PHASE_S + k * PERIOD_S
        ts = t0 + (np.arange(50) + 0.5) / 50 * PERIOD_S
        e = np.mean([intensity(*self.arm.at(float(t))) for t in ts]) / DISTANCE_M**2
        return float(e * (1.0 + 1e-3 * np.random.default_rng(k + 10**6).standard_normal()))

    def read_window(self) -> Reading:
        t = self.clock.now() + EXCHANGE_S / 2
        self.clock.advance(EXCHANGE_S)
        k = math.floor((t - PHASE_S) / PERIOD_S) - 1
        return Reading(self._window(k), True, (), t)

    def read(self) -> Reading:
        return self.read_window()

    def describe(self) -> dict:
        return {"driver": "fake-window-meter"}

    def close(self) -> None:
        pass


class Rig:
    """The devices as the executor sees them."""

    def __init__(self):
        self.clock = ManualClock(0.0)
        self.gantry = SweepingArm(self.clock)
        self.photometer = WindowMeter(self.clock, self.gantry)
        self.power = None

    def roles(self) -> list[str]:
        return ["positioner", "photometer"]

    def reopen(self, role: str) -> None:
        pass


def test_the_fakes_have_the_capabilities_and_nothing_of_a_dynamixel():
    rig = Rig()
    assert isinstance(rig.gantry, Positioner) and isinstance(rig.gantry, MovingPositioner)
    assert isinstance(rig.gantry, SweepingPositioner) and isinstance(rig.photometer, FreeRunningPhotometer)
    assert not hasattr(rig.gantry, "axes") and not hasattr(rig.gantry, "bus")


def test_a_gantry_with_only_the_capability_protocols_fly_scans(tmp_path):
    cfg = from_dict(
        {
            "scan": {"grid": "30x10", "mode": "fly", "reference_every": 0, "stabilisation": {"enabled": False}},
            "arm": {"distance_m": DISTANCE_M},
            "photometer": {"sample_interval_s": PERIOD_S},
        },
        "test",
    )
    rig = Rig()
    plan = build(cfg)
    with Store(tmp_path / "runs.sqlite") as store:
        run_id = new_run(store, cfg, {"file": None, "overrides": {}, "sim": False}, plan)
        out = Executor(cfg, plan, store, run_id, rig, strategy=FlyStrategy()).run()
        points = store.points(run_id)
        run = store.run(run_id)
        events = store.events(run_id)
    assert out.status == "complete" and len(points) == len(plan.points)
    measured = [p for p in points if p.kind == MEASURE]
    on_the_fly = [p for p in measured if "fly" in p.flags]
    assert len(on_the_fly) >= 0.8 * len(measured), [e["message"] for e in events if e["kind"] == "retry"][:5]
    assert any("meter windows locked" in e["message"] for e in events)
    truth = 2 * math.pi * I0_CD / (S + 1)  # Φ of I₀ cosˢγ over the lower hemisphere
    rf = run_flux(run, points)
    assert rf.flux_lm == pytest.approx(truth, rel=0.01), (rf.flux_lm, truth)
