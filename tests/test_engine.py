"""The executor against in-memory devices that satisfy the protocols (no emulator, no pty, no thread):
the interrupt rules, the fault policy, references, the gate and resume, in milliseconds.

The fakes are instant: a positioner that is where it was sent (plus an error the test sets), a
photometer whose illuminance follows the inverse-square law of an isotropic source and a lamp
that may drift, all on a ManualClock. The emulator tests (test_scan, test_gantry, test_t10a …)
stay as they are; these check the executor's rules alone.
"""

from __future__ import annotations

import math
import signal

import pytest

from goniorig.config import from_dict
from goniorig.drivers.base import HardwareFault, ManualClock, Photometer, Positioner, PowerMeter, ProtocolError, Reading
from goniorig.errors import ScanFailed
from goniorig.scanning import strategies
from goniorig.scanning.engine import Executor, Interrupts
from goniorig.scanning.plan import REFERENCE, build
from goniorig.scanning.runner import new_run, resume_config
from goniorig.scanning.strategies.step import StepStrategy
from goniorig.store import Store

INTENSITY_CD = 100.0
DISTANCE_M = 2.0


class Arm:
    """A positioner that is instantly where it was sent, plus ``error`` (ΔC, Δγ) in degrees."""

    def __init__(self, clock: ManualClock):
        self.clock = clock
        self.at = (0.0, 0.0)
        self.error = (0.0, 0.0)
        self.moves: list[tuple[float, float]] = []
        self.stopped = 0
        self.on_move = None  # called with (c, γ) before each move; may raise

    def home(self) -> dict[str, float]:
        self.move_to(0.0, 0.0)
        return {"azimuth": self.at[0], "elevation": self.at[1]}

    def move_to(self, c: float, gamma: float) -> tuple[float, float]:
        if self.on_move:
            self.on_move(c, gamma)
        self.clock.advance(0.5)
        self.moves.append((c, gamma))
        self.at = (c + self.error[0], gamma + self.error[1])
        return self.at

    def positions(self) -> tuple[float, float]:
        return self.at

    def stop(self) -> None:
        self.stopped += 1

    def describe(self) -> dict:
        return {"driver": "fake-arm"}

    def close(self) -> None:
        pass


class Meter:
    """E = I/d² of an isotropic lamp whose output is ``lamp(t)`` × 1; ``on_read(n)`` may raise."""

    def __init__(self, clock: ManualClock, lamp=lambda t: 1.0):
        self.clock = clock
        self.lamp = lamp
        self.reads = 0
        self.on_read = None

    def read(self) -> Reading:
        self.reads += 1
        if self.on_read:
            self.on_read(self.reads)
        t = self.clock.now()
        return Reading(INTENSITY_CD / DISTANCE_M**2 * self.lamp(t), True, (), t)

    def describe(self) -> dict:
        return {"driver": "fake-meter"}

    def close(self) -> None:
        pass


class Power:
    def read_power(self) -> dict[str, float]:
        return {"power_w": 10.0, "voltage_v": 230.0}

    def describe(self) -> dict:
        return {"driver": "fake-power"}

    def close(self) -> None:
        pass


class Rig:
    """The devices of a rig as the executor sees them: gantry, photometer, power, clock, reopen."""

    def __init__(self, power: bool = False, lamp=lambda t: 1.0):
        self.clock = ManualClock(0.0)
        self.gantry = Arm(self.clock)
        self.photometer = Meter(self.clock, lamp)
        self.power = Power() if power else None
        self.reopened: list[str] = []

    def roles(self) -> list[str]:
        return ["positioner", "photometer"] + (["power"] if self.power else [])

    def reopen(self, role: str) -> None:
        self.reopened.append(role)


def config(power: bool = False, **scan):
    scan = {"grid": "90x30", "reference_every": 4, "stabilisation": {"enabled": False}} | scan
    data = {"scan": scan, "photometer": {"samples": 2}} | ({"power": {"every_points": 2}} if power else {})
    return from_dict(data, "test")


@pytest.fixture
def store(tmp_path):
    with Store(tmp_path / "runs.sqlite") as s:
        yield s


def start(store, cfg, rig: Rig, interrupts=None, strategy=None):
    plan = build(cfg)
    run_id = new_run(store, cfg, {"file": None, "overrides": {}, "sim": False}, plan)
    return run_id, Executor(cfg, plan, store, run_id, rig, interrupts=interrupts, strategy=strategy)


def kinds(store, run_id) -> list[str]:
    return [e["kind"] for e in store.events(run_id)]


def test_the_fakes_satisfy_the_device_protocols():
    rig = Rig(power=True)
    assert isinstance(rig.gantry, Positioner)
    assert isinstance(rig.photometer, Photometer)
    assert isinstance(rig.power, PowerMeter)
    assert isinstance(StepStrategy(), strategies.Strategy)


def test_a_complete_run_records_every_point_once_with_drift_and_power(store):
    rig = Rig(power=True, lamp=lambda t: 1.0 - 1e-4 * t)  # the lamp dims 0.01 % per rig second
    cfg = config(power=True)
    run_id, ex = start(store, cfg, rig)
    out = ex.run()
    points = store.points(run_id)
    plan = build(cfg)
    assert out.status == "complete" and out.points_done == len(plan.points) == len(points)
    assert sorted(p.index for p in points) == [p.index for p in plan.points]
    refs = [p for p in points if p.kind == REFERENCE]
    assert len(refs) >= 3
    # the executor's drift is the reference's ratio to the first, carried by every later record
    for r in refs:
        assert r.drift == pytest.approx(r.lux_mean / refs[0].lux_mean)
    assert refs[-1].drift < 1.0
    assert [p.power_w for p in points] == [10.0 if i % 2 == 0 else None for i in range(len(points))]
    assert all(p.n_ok == 2 and not p.flags for p in points)
    assert kinds(store, run_id).count("reference") == len(refs)
    assert rig.gantry.moves[-1] == tuple(cfg.scan.park_deg)  # parked at the end
    assert store.run(run_id).status == "complete"


def test_a_stop_request_finishes_the_point_parks_and_resume_measures_only_the_rest(store):
    rig = Rig()
    interrupts = Interrupts()
    cfg = config()
    run_id, ex = start(store, cfg, rig, interrupts)
    stop_at = 9  # meter reads: 1 check + 2 per point → the stop comes during the 4th point

    def press(n):
        if n == stop_at:
            interrupts.stop_requested = True

    rig.photometer.on_read = press
    out = ex.run()
    assert out.status == "interrupted" and store.run(run_id).status == "interrupted"
    done = store.done_indices(run_id)
    assert len(done) == 4  # the point in progress finished and was committed
    assert rig.gantry.moves[-1] == tuple(cfg.scan.park_deg) and rig.gantry.stopped == 0
    assert "interrupt" in kinds(store, run_id)
    # resume: the same executor rules on the stored run measure only the missing indices
    cfg2, sim = resume_config(store, run_id, None)
    rig.photometer.on_read = None
    plan = build(cfg2)
    again = Executor(cfg2, plan, store, run_id, rig).run()
    assert again.status == "complete" and not sim
    points = store.points(run_id)
    assert len(points) == len(plan.points) and len({p.index for p in points}) == len(points)
    assert "resume" in kinds(store, run_id)


def test_a_second_ctrl_c_stops_the_motion_at_once_and_stores_nothing_in_progress(store):
    rig = Rig()
    interrupts = Interrupts()
    run_id, ex = start(store, config(), rig, interrupts)
    moves = {"n": 0}

    def double_press(c, g):
        moves["n"] += 1
        if moves["n"] == 4:  # during the third point's move
            interrupts._handler(signal.SIGINT, None)
            interrupts._handler(signal.SIGINT, None)

    rig.gantry.on_move = double_press
    out = ex.run()
    assert out.status == "interrupted" and rig.gantry.stopped == 1
    assert len(store.done_indices(run_id)) == 2  # the third was not stored
    assert any("second Ctrl-C" in e["message"] for e in store.events(run_id))


@pytest.mark.parametrize("role", ["photometer", None])
def test_a_lost_device_is_reconnected_by_the_role_its_error_carries(store, role):
    rig = Rig(power=True)
    run_id, ex = start(store, config(power=True), rig)

    def drop(n):
        if n in (5, 6):  # twice in a row: the second is the re-measure after the first reconnect
            exc = ProtocolError("no reply")
            exc.role = role
            raise exc

    rig.photometer.on_read = drop
    out = ex.run()
    assert out.status == "complete"
    expected = ["photometer", "photometer"] if role else 2 * ["positioner", "photometer", "power"]
    assert rig.reopened == expected
    ks = kinds(store, run_id)
    assert ks.count("pause") == 2 and ks.count("reconnect") == 2
    # the back-off doubles: 1 s, then 2 s of rig time between the pauses and the reconnects
    pauses = [e for e in store.events(run_id) if e["kind"] == "pause"]
    assert "reconnecting in 1 s" in pauses[0]["message"] and "reconnecting in 2 s" in pauses[1]["message"]
    points = store.points(run_id)
    assert len(points) == len(build(config()).points) and all(not p.flags for p in points)


def test_a_device_that_stays_lost_fails_the_run_which_then_resumes(store):
    rig = Rig()
    cfg = config(reconnect_attempts=2, reconnect_backoff_s=0.5)
    run_id, ex = start(store, cfg, rig)

    def dead(n):
        if n > 4:
            raise TimeoutError("meter silent")

    rig.photometer.on_read = dead
    with pytest.raises(ScanFailed, match="device lost and not recovered") as info:
        ex.run()
    assert info.value.run_id == run_id and store.run(run_id).status == "failed"
    assert len(rig.reopened) == 2 * 2  # two attempts, both devices each time (no role on the error)
    done = len(store.done_indices(run_id))
    rig.photometer.on_read = None
    cfg2, _ = resume_config(store, run_id, None)
    assert Executor(cfg2, build(cfg2), store, run_id, rig).run().status == "complete"
    assert done < len(store.done_indices(run_id)) == len(build(cfg).points)


def test_a_hardware_fault_stops_the_scan_and_marks_the_run_failed(store):
    rig = Rig()
    run_id, ex = start(store, config(), rig)

    def overload(c, g):
        if len(rig.gantry.moves) == 3:
            raise HardwareFault("servo 2: overload", "elevation", ("overload",))

    rig.gantry.on_move = overload
    with pytest.raises(ScanFailed, match="overload") as info:
        ex.run()
    assert info.value.run_id == run_id and store.run(run_id).status == "failed"
    assert rig.reopened == []  # a hardware fault is not reconnected: the servo has cut its torque
    assert any(e["kind"] == "fault" and "hardware fault" in e["message"] for e in store.events(run_id))


def test_an_arm_off_position_is_stored_flagged_without_good_samples(store):
    rig = Rig()
    cfg = config(point_retries=1)
    run_id, ex = start(store, cfg, rig)
    rig.gantry.error = (0.0, 1.0)  # 1° off in γ, beyond the elevation tolerance
    out = ex.run()
    assert out.status == "complete"
    points = store.points(run_id)
    assert all("off_position" in p.flags and p.n_ok == 0 and p.lux_mean is None for p in points)
    assert all(not s.ok for p in points for s in p.samples)
    assert kinds(store, run_id).count("retry") >= len(points)


def test_an_arm_that_moves_while_reading_is_measured_again(store):
    rig = Rig()
    run_id, ex = start(store, config(), rig)
    arm, shaken = rig.gantry, {"done": False}
    real_positions = arm.positions

    def positions():
        if len(arm.moves) == 3 and not shaken["done"]:
            shaken["done"] = True
            return (arm.at[0], arm.at[1] + 2.0)
        return real_positions()

    arm.positions = positions
    assert ex.run().status == "complete"
    assert any("the arm moved while reading" in e["message"] for e in store.events(run_id))
    assert all(not p.flags for p in store.points(run_id))


def test_the_gate_waits_for_a_warming_lamp_and_a_stop_during_it_interrupts(store):
    tau = 600.0
    rig = Rig(lamp=lambda t: 1.0 - 0.05 * math.exp(-t / tau))
    cfg = config(stabilisation={"enabled": True, "spacing_s": 300, "window_s": 900, "timeout_s": 20000})
    run_id, ex = start(store, cfg, rig)
    assert ex.run().status == "complete"
    gate = store.run(run_id).gate
    assert gate[-1].verdict == "stable" and all(g.verdict == "waiting" for g in gate[:-1])
    assert gate[-1].t > 3 * tau  # 5 % × e^(−t/τ) changes less than the limit only after a few τ
    # a stop request while the gate waits: nothing measured, parked, interrupted
    interrupts = Interrupts()
    rig2 = Rig(lamp=lambda t: 1.0 - 0.05 * math.exp(-t / tau))
    run2, ex2 = start(store, cfg, rig2, interrupts)
    rig2.photometer.on_read = lambda n: setattr(interrupts, "stop_requested", n > 40)
    assert ex2.run().status == "interrupted"
    assert store.done_indices(run2) == set() and rig2.gantry.moves[-1] == tuple(cfg.scan.park_deg)


class Twice(StepStrategy):
    """A strategy registered from a test: stop-and-go that measures each point with double samples."""

    name = "twice"

    def measure_point(self, ctx, p, nxt=None):
        rec = super().measure_point(ctx, p, nxt)
        return rec.__class__(**{**rec.__dict__, "flags": (*rec.flags, "twice")})


def test_the_strategy_is_stored_with_the_run_and_resume_uses_it(store):
    strategies.register("twice", Twice)
    try:
        rig = Rig()
        interrupts = Interrupts()
        cfg = config(mode="twice")
        run_id, ex = start(store, cfg, rig, interrupts)
        assert ex.strategy.name == "twice"
        rig.photometer.on_read = lambda n: setattr(interrupts, "stop_requested", n == 5)
        assert ex.run().status == "interrupted"
        assert store.run(run_id).config["scan"]["mode"] == "twice"
        cfg2, _ = resume_config(store, run_id, None)
        rig.photometer.on_read = None
        again = Executor(cfg2, build(cfg2), store, run_id, rig)
        assert again.strategy.name == "twice" and again.run().status == "complete"
        assert all("twice" in p.flags for p in store.points(run_id))
        starts = [e for e in store.events(run_id) if e["kind"] in ("start", "resume")]
        assert all("twice strategy" in e["message"] for e in starts)
    finally:
        strategies.STRATEGIES.pop("twice", None)


def test_an_unknown_strategy_is_refused_by_name():
    from goniorig.errors import UsageError

    with pytest.raises(UsageError, match="scan.mode: must be one of fly, step, got 'fly-by'"):
        config(mode="fly-by")
