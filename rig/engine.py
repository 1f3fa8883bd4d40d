"""The run engine: executes a plan point by point — move, settle, verify, read, record — with one
committed transaction per point, drift references, a stabilisation gate, an explicit fault policy,
and safe interruption (DESIGN §4).

Fault policy:
- transient protocol errors are retried inside the drivers (bounded) and every retry is logged;
- a point whose read-back angle is off target, or whose arm moved while reading, is re-measured up
  to ``scan.point_retries`` times; if it is still off it is stored flagged ``off_position`` with no
  good samples: a reading taken off-position is never stored as good;
- a device that stops answering (timeout or protocol error after the driver's retries) pauses the
  scan, and it is reconnected with exponential back-off up to ``scan.reconnect_attempts`` times;
- a hardware fault (servo overload, overheating, meter head off …) stops the scan safely: the
  faulted servo has cut its torque, the other axis holds; the run is marked ``failed``.

Interruption: the first Ctrl-C (or any SIGTERM) lets the point in progress finish and commit, then
parks the arm and marks the run ``interrupted`` (exit 130). A second Ctrl-C stops the motion at
once; the point in progress is not stored. ``rig resume`` measures only the missing indices.
"""

from __future__ import annotations

import math
import signal
import statistics
import threading
from collections.abc import Callable
from dataclasses import dataclass

from drivers.base import DeviceError, HardwareFault, ProtocolError, SettleTimeout
from rig.config import RigConfig
from rig.devices import ROLES, Devices, section_of
from rig.plan import DARK, REFERENCE, Plan, Point
from rig.stability import GateReading, judge, readings_needed
from rig.store import GateRow, PointRecord, Sample, Store


class Interrupted(Exception):
    """The run stopped on request (first Ctrl-C / SIGTERM after the point, or a second Ctrl-C at once)."""


class ScanFailed(DeviceError):
    """A fault ended the scan (exit 1); the run is marked failed and can be resumed."""


class Interrupts:
    """SIGINT/SIGTERM handling: the first asks to stop after the point; a second SIGINT stops now."""

    def __init__(self) -> None:
        self.stop_requested = False
        self.presses = 0
        self.motion = True  # a second Ctrl-C raises only while the arm may be moving
        self._old: dict = {}

    def install(self) -> Interrupts:
        if threading.current_thread() is threading.main_thread():
            self._old = {s: signal.signal(s, self._handler) for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def uninstall(self) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)
        self._old = {}

    def _handler(self, signum, frame) -> None:
        self.presses += 1
        first = not self.stop_requested
        self.stop_requested = True
        if signum == signal.SIGINT and not first and self.motion:
            raise KeyboardInterrupt


class Display:
    """What the engine tells a person; every method may fail without harming the run."""

    def start(self, total: int, done: int) -> None: ...

    def point(self, rec: PointRecord, done: int, total: int, faults: int) -> None: ...

    def message(self, text: str) -> None: ...

    def gate(self, text: str) -> None:
        """The warm-up gate's state: elapsed time, the last change and the limit."""

    def stop(self) -> None: ...


@dataclass
class Outcome:
    status: str
    points_done: int
    points_planned: int
    rig_time_s: float


class Engine:
    """Runs (or resumes) one run of a plan against open devices, recording into the store.

    Times are rig seconds on the devices' clock, which a resumed run starts at the run's stored
    rig time, so the times of all sessions of a run line up (and drift references interpolate).
    """

    def __init__(
        self,
        cfg: RigConfig,
        plan: Plan,
        store: Store,
        run_id: str,
        devices: Devices,
        interrupts: Interrupts | None = None,
        display: Display | None = None,
        light_switch: Callable[[bool], None] | None = None,
    ):
        self.cfg = cfg
        self.plan = plan
        self.store = store
        self.run_id = run_id
        self.dev = devices
        self.clock = devices.clock
        self.interrupts = interrupts or Interrupts()
        self.display = display or Display()
        self.light_switch = light_switch
        self.faults = 0
        self.first_reference: float | None = None
        self.drift = 1.0
        self.last_lux: float | None = None
        self._power_count = 0

    # ---------------------------------------------------------------- helpers
    def event(self, kind: str, message: str, **data) -> None:
        self.store.event(self.run_id, kind, message, t=self.clock.now(), data=data or None)
        if kind in ("fault", "pause", "reconnect", "stabilisation", "interrupt"):
            self._show(f"{kind}: {message}")

    def retry_logged(self, message: str) -> None:
        """Drivers call this for every retry: it is logged as an event."""
        self.faults += 1
        try:
            self.event("retry", message)
        except Exception:  # noqa: BLE001 - never let logging break a transaction in progress
            pass

    def _show(self, text: str) -> None:
        try:
            self.display.message(text)
        except Exception:  # noqa: BLE001 - a failing display never kills a run
            pass

    # ---------------------------------------------------------------- run
    def run(self) -> Outcome:
        done = self.store.done_indices(self.run_id)
        todo = [p for p in self.plan.points if p.index not in done]
        self._restore_drift(done)
        self.store.set_status(self.run_id, "running")
        self.event("start" if not done else "resume", f"{len(todo)} of {len(self.plan.points)} points to measure")
        try:
            self.display.start(len(self.plan.points), len(done))
        except Exception:  # noqa: BLE001
            pass
        self.interrupts.install()
        try:
            status = self._loop(todo, done)
            # from here on nothing moves: further presses are noted, not raised
            if status == "interrupted":
                self.event("interrupt", f"stopped on request after {len(done)} of {len(self.plan.points)} points")
            self._finish(status, self.clock.now())
        finally:
            self.interrupts.uninstall()
            try:
                self.display.stop()
            except Exception:  # noqa: BLE001
                pass
        return Outcome(status, len(done), len(self.plan.points), self.clock.now())

    def _loop(self, todo: list[Point], done: set[int]) -> str:
        """Measure the points; returns the status. Faults mark the run failed and raise ScanFailed."""
        try:
            self._prepare()
            for p in todo:
                if self.interrupts.stop_requested:
                    break
                rec = self._measure_with_recovery(p)
                self.store.record_point(self.run_id, rec)
                done.add(p.index)
                try:
                    self.display.point(rec, len(done), len(self.plan.points), self.faults)
                except Exception:  # noqa: BLE001
                    pass
            status = "complete" if len(done) == len(self.plan.points) else "interrupted"
            self._park()
            self.interrupts.motion = False
            return status
        except Interrupted:
            # a stop request during the warm-up gate: nothing was measured yet; park and stop
            self._park()
            self.interrupts.motion = False
            return "interrupted"
        except KeyboardInterrupt:
            self.interrupts.motion = False
            self._stop_now()
            self.event("interrupt", "second Ctrl-C: motion stopped at once; the point in progress was not stored")
            return "interrupted"
        except HardwareFault as exc:
            self.interrupts.motion = False
            self.event("fault", f"hardware fault, scan stopped: {exc}")
            self._finish("failed", self.clock.now())
            failed = ScanFailed(str(exc))
            failed.run_id = self.run_id
            raise failed from None
        except ScanFailed as exc:
            self.interrupts.motion = False
            self.event("fault", str(exc))
            self._finish("failed", self.clock.now())
            exc.run_id = self.run_id
            raise

    def _finish(self, status: str, rig_time: float) -> None:
        self.store.set_status(self.run_id, status, rig_time_s=rig_time)
        self.event("end", f"run {status}")

    def _prepare(self) -> None:
        g = self.dev.gantry
        g.home()
        r = self.dev.read_light()
        self.event(
            "check", f"photometer answers: {'ok' if r.ok else ', '.join(r.flags)}", lux=r.value if r.ok else None
        )
        st = self.cfg.scan.stabilisation
        if st.enabled:
            self._stabilise(st)

    def _stabilise(self, st) -> None:
        """The warm-up gate (:mod:`rig.stability`): averaged readings at the reference direction.

        Every gate reading is stored (the stabilisation record); the one that passes is the run's
        normalisation epoch for the drift correction. Raises Interrupted on a stop request.
        """
        c, g = self.cfg.scan.reference_deg
        self.dev.gantry.move_to(c, g)
        session = self.store.sessions(self.run_id)
        ph = self.cfg.photometer
        self.clock.sleep(ph.settle_s + ph.sample_interval_s)
        _, scatter = self._averaged(10, with_power=False)
        n = readings_needed(scatter, st.max_spread_pct, st.se_fraction, 10, st.max_average)
        self.event(
            "stabilisation",
            f"waiting for the luminaire to stabilise: readings every {st.spacing_s:g} s, each the mean of {n} "
            f"(meter scatter {100 * scatter:.3f} %); stable when the change over {st.window_s:g} s "
            f"is below {st.max_spread_pct:g} %" + (" for light and power" if self.dev.power is not None else ""),
            n=n,
        )
        t0 = self.clock.now()
        readings: list[GateReading] = []
        while True:
            started = self.clock.now()
            reading, _ = self._averaged(n, with_power=True)
            readings.append(reading)
            verdict = judge(readings, st.window_s, st.max_spread_pct, st.spacing_s, st.readings)
            elapsed = self.clock.now() - t0
            timed_out = not verdict.stable and elapsed + st.spacing_s > st.timeout_s
            state = "stable" if verdict.stable else ("timeout" if timed_out else "waiting")
            light = verdict.light
            self.store.record_gate(
                self.run_id,
                GateRow(
                    session,
                    reading.t,
                    reading.lux,
                    reading.lux_se,
                    reading.n,
                    reading.power_w,
                    reading.power_se,
                    light.change_pct if light else None,
                    light.change_u_pct if light else None,
                    light.spread_pct if light else None,
                    state,
                ),
            )
            self._gate_display(f"stabilising: {elapsed / 60:.0f} min, {verdict.reason}")
            if verdict.stable:
                self.event(
                    "stabilisation",
                    f"stable after {elapsed / 60:.1f} min: {verdict.reason}; the drift correction refers to "
                    f"this reading ({reading.lux:.5g} lx ± {reading.lux_se:.2g} at {reading.t:.0f} s)",
                    lux=reading.lux,
                    lux_se=reading.lux_se,
                    t=reading.t,
                )
                return
            if timed_out:
                msg = f"not stable within {st.timeout_s:g} s ({verdict.reason})"
                if st.on_timeout == "fail":
                    raise ScanFailed(f"stabilisation gate: {msg}")
                self.event("stabilisation", f"{msg}; continuing as configured: the run is unstabilised")
                return
            rest = started + st.spacing_s - self.clock.now()
            while rest > 0:  # in steps, so that a stop request is seen within a second of wall time
                if self.interrupts.stop_requested:
                    raise Interrupted
                self.clock.idle(min(rest, self.clock.speedup))  # ≤ 1 s of wall time a step
                rest = started + st.spacing_s - self.clock.now()

    def _averaged(self, n: int, with_power: bool) -> tuple[GateReading, float]:
        """The mean of n good meter readings (bad ones are retried, up to n more), and of power;
        with the readings' relative scatter."""
        ph = self.cfg.photometer
        values, times, tries = [], [], 0
        while len(values) < n and tries < 2 * n:
            if self.interrupts.stop_requested:
                raise Interrupted
            if tries:
                self.clock.sleep(ph.sample_interval_s)
            tries += 1
            r = self.dev.read_light()
            if r.ok:
                values.append(r.value)
                times.append(self.clock.now())
        if len(values) < max(2, n // 2):
            raise ScanFailed(f"stabilisation gate: only {len(values)} of {tries} meter readings were good")
        mean = statistics.fmean(values)
        sd = statistics.stdev(values)
        powers = []
        if with_power and self.dev.power is not None:
            powers = [self.dev.power.read_power()["power_w"] for _ in range(3)]
        reading = GateReading(
            t=statistics.fmean(times),
            lux=mean,
            lux_se=sd / math.sqrt(len(values)),
            n=len(values),
            power_w=statistics.fmean(powers) if powers else None,
            power_se=statistics.stdev(powers) / math.sqrt(len(powers)) if powers else None,
        )
        return reading, (sd / mean if mean > 0 else 0.0)

    def _gate_display(self, text: str) -> None:
        try:
            self.display.gate(text)
        except Exception:  # noqa: BLE001 - a failing display never kills a run
            pass

    def _park(self) -> None:
        try:
            c, g = self.cfg.scan.park_deg
            self.dev.gantry.move_to(c, g)
        except DeviceError as exc:
            self.event("fault", f"could not park: {exc}")

    def _stop_now(self) -> None:
        try:
            self.dev.gantry.stop()
        except Exception as exc:  # noqa: BLE001 - best effort while stopping
            self.event("fault", f"could not stop the axes: {exc}")

    def _restore_drift(self, done: set[int]) -> None:
        refs = [r for r in self.store.points(self.run_id) if r.kind == REFERENCE and r.lux_mean]
        if refs:
            self.first_reference = refs[0].lux_mean
            self.drift = refs[-1].lux_mean / refs[0].lux_mean

    # ---------------------------------------------------------------- one point
    def _measure_with_recovery(self, p: Point) -> PointRecord:
        sc = self.cfg.scan
        for attempt in range(sc.reconnect_attempts + 1):
            try:
                return self._measure(p)
            except HardwareFault:
                raise
            except (ProtocolError, TimeoutError) as exc:
                if attempt >= sc.reconnect_attempts:
                    raise ScanFailed(f"point {p.index}: device lost and not recovered: {exc}") from None
                wait = sc.reconnect_backoff_s * 2**attempt
                self.event(
                    "pause",
                    f"point {p.index}: {exc}; reconnecting in {wait:g} s "
                    f"(attempt {attempt + 1}/{sc.reconnect_attempts})",
                )
                self.clock.sleep(wait)
                try:
                    for name in self._suspects(exc):
                        self.dev.reopen(name)
                    self.event("reconnect", f"reconnected; re-measuring point {p.index}")
                except DeviceError as again:
                    self.event("fault", f"reconnect failed: {again}")
        raise AssertionError("unreachable")

    def _suspects(self, exc: Exception) -> list[str]:
        """The devices to reconnect: the one whose role the error carries (every device, if none)."""
        role = getattr(exc, "role", None)
        if role is not None:
            return [role]
        return [r for r in ROLES if section_of(self.cfg, r) is not None]

    def _measure(self, p: Point) -> PointRecord:
        ph, sc = self.cfg.photometer, self.cfg.scan
        g = self.dev.gantry
        az_tol = self.cfg.axes.azimuth.tolerance_deg
        el_tol = self.cfg.axes.elevation.tolerance_deg
        t_start = self.clock.now()
        flags: list[str] = []
        samples: list[Sample] = []
        ranges: list[str] = []
        rb = (None, None)
        if self.light_switch is not None:
            self.light_switch(p.kind != DARK)
        for attempt in range(sc.point_retries + 1):
            try:
                rb = g.move_to(p.c, p.gamma)
            except SettleTimeout as exc:
                if attempt >= sc.point_retries:
                    raise ScanFailed(f"point {p.index}: {exc}") from None
                self.event("retry", f"point {p.index}: {exc}; moving again")
                continue
            if not _near(rb, (p.c, p.gamma), az_tol, el_tol):
                self.event(
                    "retry",
                    f"point {p.index}: read back C{rb[0]:.2f} γ{rb[1]:.2f}, target C{p.c:g} γ{p.gamma:g}; moving again",
                )
                continue
            # the first reading must come from a measurement that started after the arm settled
            self.clock.sleep(ph.settle_s + ph.sample_interval_s)
            samples, ranges, seen = [], [], [rb]
            for k in range(ph.samples):
                if k:
                    self.clock.sleep(ph.sample_interval_s)
                r = self.dev.read_light()
                samples.append(Sample(r.value if r.ok else None, r.ok, tuple(r.flags), r.t))
                if r.range is not None and r.range not in ranges:
                    ranges.append(r.range)
                seen.append(g.positions())  # where the arm is during the readings
            after = seen[-1]
            if all(_near(q, (p.c, p.gamma), az_tol, el_tol) for q in seen[1:]):
                rb = _median_position(seen)  # the encoder's noise is a tick at most: the median is robust
                break
            self.event(
                "retry",
                f"point {p.index}: the arm moved while reading (C{after[0]:.2f} γ{after[1]:.2f}); measuring again",
            )
        else:
            flags.append("off_position")
            samples = [Sample(None, False, ("off_position", *s.flags), s.t) for s in samples]
            self.event(
                "fault",
                f"point {p.index}: still off position after {sc.point_retries + 1} tries; "
                "stored flagged, without good samples",
            )
        if self.light_switch is not None and p.kind == DARK:
            self.light_switch(True)
        good = [s.lux for s in samples if s.ok and s.lux is not None]
        for s in samples:
            for f in s.flags:
                if f not in flags:
                    flags.append(f)
        if not good and "off_position" not in flags:
            flags.append("no_valid_sample")
        mean = statistics.fmean(good) if good else None
        std = statistics.stdev(good) if len(good) > 1 else (0.0 if good else None)
        if p.kind == REFERENCE and mean:
            if self.first_reference is None:
                self.first_reference = mean
            self.drift = mean / self.first_reference
            self.event(
                "reference",
                f"reference at point {p.index}: {mean:.5g} lx, drift {100 * (self.drift - 1):+.3f} %",
                lux=mean,
                drift=self.drift,
            )
        power = self._power()
        self.last_lux = mean
        return PointRecord(
            index=p.index,
            kind=p.kind,
            target_c=p.c,
            target_gamma=p.gamma,
            c=rb[0],
            gamma=rb[1],
            t_start=t_start,
            t_end=self.clock.now(),
            lux_mean=mean,
            lux_std=std,
            n_ok=len(good),
            samples=samples,
            range=",".join(ranges) or None,
            flags=tuple(flags),
            power_w=power,
            drift=self.drift,
        )

    def _power(self) -> float | None:
        if self.dev.power is None:
            return None
        self._power_count += 1
        if (self._power_count - 1) % self.cfg.power.every_points:
            return None
        return self.dev.power.read_power()["power_w"]


def _median_position(seen: list[tuple[float, float]]) -> tuple[float, float]:
    """The median of read-back (C, γ) positions in degrees, C taken across the 0/360 seam."""
    c0 = seen[0][0]
    dc = [(q[0] - c0 + 180.0) % 360.0 - 180.0 for q in seen]
    return (c0 + statistics.median(dc), statistics.median(q[1] for q in seen))


def _near(got, want, az_tol: float, el_tol: float) -> bool:
    if got[0] is None or got[1] is None:
        return False
    d_c = abs((got[0] - want[0] + 180.0) % 360.0 - 180.0)
    at_pole = want[1] in (0.0, 180.0)
    return (at_pole or d_c <= az_tol) and abs(got[1] - want[1]) <= el_tol and math.isfinite(got[1])
