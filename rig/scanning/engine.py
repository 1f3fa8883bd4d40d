"""The run executor: runs a plan against open devices — the loop, one committed transaction per
point, drift references, the warm-up gate, an explicit fault policy and safe interruption
(docs/reference.md, "The run: exactly once, never lost").
How a point is measured is a strategy's job (:mod:`rig.strategies`; stop-and-go by default).

Fault policy:
- transient protocol errors are retried inside the drivers (bounded) and every retry is logged;
- a point whose read-back angle is off target, or whose arm moved while reading, is re-measured by
  the strategy up to ``scan.point_retries`` times, then stored flagged ``off_position`` with no good
  samples: a reading taken off-position is never stored as good;
- a device that stops answering (timeout or protocol error after the driver's retries) pauses the
  scan; the device named by the error's role (every device, if it names none) is reconnected with
  exponential back-off up to ``scan.reconnect_attempts`` times, and the points of the group not yet
  recorded are measured again;
- a hardware fault (servo overload, overheating, meter head off …) stops the scan safely: the
  faulted servo has cut its torque, the other axis holds; the run is marked ``failed``.

- an I/O error on a port (the device unplugged: ``OSError``, ``termios.error``, pyserial's
  ``SerialException``) is a lost device, handled as above;
- a store that cannot be written (locked past its busy timeout, disk full, I/O error) is retried by
  the store with back-off while the arm holds its position, each retry shown; then the arm is
  parked and the run marked ``failed`` (where the store takes that write; otherwise it is listed as
  ``stale``, and ``rig resume`` takes it over);
- anything else that goes wrong after the run exists marks it ``failed``, with the cause as an event.
A run that could not be parked says so (``Outcome.parked``; the CLI's exit code is then 1).

Interruption: the first Ctrl-C (or any SIGTERM or SIGHUP: a closed SSH session) lets the point in
progress finish and commit, then parks the arm and marks the run ``interrupted`` (exit 130). A
second Ctrl-C stops the motion at once; the point in progress is not stored. ``rig resume``
measures only the missing indices.

Each session (the scan, each resume) numbers its points; the rig clock continues from the latest
time the run stored, so a run's times never go backwards.
"""

from __future__ import annotations

import itertools
import signal
import termios
import threading
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, replace
from typing import Any, TypeVar

from goniorig.config import RigConfig
from goniorig.drivers.base import DeviceError, HardwareFault, ProtocolError
from goniorig.errors import Interrupted, ScanFailed
from goniorig.scanning import strategies
from goniorig.scanning.display import Display
from goniorig.scanning.gate import stabilise
from goniorig.scanning.plan import DARK, MEASURE, REFERENCE, ZERO_KINDS, Plan
from goniorig.scanning.strategies.base import Context, Strategy
from goniorig.store import PointRecord, Store, StoreError

__all__ = ["Engine", "Executor", "Interrupted", "Interrupts", "Outcome", "ScanFailed", "Display"]

#: the signals that ask a run to stop after its point (SIGHUP: the terminal or SSH session closed)
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

#: what a lost device raises: a protocol timeout or error after the driver's retries, or an I/O error
#: on its port (pyserial's SerialException is an OSError; termios.error is not)
LOST = (ProtocolError, TimeoutError, OSError, termios.error)


class Interrupts:
    """SIGINT/SIGTERM/SIGHUP handling: the first asks to stop after the point; a second SIGINT stops now."""

    def __init__(self) -> None:
        self.stop_requested = False
        self.presses = 0
        self.motion = True  # a second Ctrl-C raises only while the arm may be moving
        self._old: dict = {}

    def install(self) -> Interrupts:
        if threading.current_thread() is threading.main_thread():
            self._old = {s: signal.signal(s, self._handler) for s in STOP_SIGNALS}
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


@dataclass
class Outcome:
    status: str
    points_done: int
    points_planned: int
    rig_time_s: float
    parked: bool | None = True  # None: stopped where it was on request (a second Ctrl-C)
    park_error: str | None = None


class Executor:
    """Runs (or resumes) one run of a plan against open devices, recording into the store.

    ``devices`` has ``gantry``, ``photometer``, ``power`` (None when absent), ``clock``,
    ``roles()`` and ``reopen(role)`` (:class:`rig.devices.Devices`, or in-memory fakes). Times are
    rig seconds on the devices' clock, which a resumed run starts at the run's stored rig time, so
    the times of all sessions of a run line up (and drift references interpolate). The strategy is
    the config's ``scan.mode`` unless one is given.
    """

    def __init__(
        self,
        cfg: RigConfig,
        plan: Plan,
        store: Store,
        run_id: str,
        devices,
        interrupts: Interrupts | None = None,
        display: Display | None = None,
        light_switch: Callable[[str], None] | None = None,
        strategy: Strategy | None = None,
    ):
        self.cfg = cfg
        self.plan = plan
        self.store = store
        self.run_id = run_id
        self.dev = devices
        self.clock = devices.clock
        self.interrupts = interrupts or Interrupts()
        self.display = display or Display()
        self.strategy = strategy or strategies.get(cfg.scan.mode)
        self.ctx = Context(cfg, devices, self.clock, self.event, lambda: self.interrupts.stop_requested, light_switch)
        self.faults = 0
        self.first_reference: float | None = None
        self.drift = 1.0
        self._power_count = 0
        self.session: int | None = None
        self.parked: bool | None = False  # None: stopped where it was on request (a second Ctrl-C)
        self.park_error: str | None = None
        self.store_broken = False  # after a StoreError, events go to the display only

    # ---------------------------------------------------------------- helpers
    def event(self, kind: str, message: str, **data) -> None:
        if kind in ("fault", "pause", "reconnect", "stabilisation", "interrupt"):
            self._safely(self.display.message, f"{kind}: {message}")
        if self.store_broken:
            return
        self.store.event(self.run_id, kind, message, t=self.clock.now(), data=data or None)

    def retry_logged(self, message: str) -> None:
        """Drivers call this for every retry: it is logged as an event."""
        self.faults += 1
        try:
            self.event("retry", message)
        except Exception:  # noqa: BLE001 - never let logging break a transaction in progress
            pass

    def note_logged(self, message: str) -> None:
        """Drivers call this for a re-read that is a device's normal working (a meter's range change):
        logged as a ``meter`` event, not counted as a fault."""
        try:
            self.event("meter", message)
        except Exception:  # noqa: BLE001 - never let logging break a transaction in progress
            pass

    @staticmethod
    def _safely(fn, *args) -> None:
        try:
            fn(*args)
        except Exception:  # noqa: BLE001 - a failing display never kills a run
            pass

    # ---------------------------------------------------------------- run
    def run(self) -> Outcome:
        done = self.store.done_indices(self.run_id)
        todo = [p for p in self.plan.points if p.index not in done]
        self._restore_drift()
        self.store.set_status(self.run_id, "running")
        self.event(
            "start" if not done else "resume",
            f"{len(todo)} of {len(self.plan.points)} points to measure ({self.strategy.name} strategy)",
            strategy=self.strategy.name,
        )
        self.session = self.store.sessions(self.run_id)
        self.store.on_write_retry = lambda message: self._safely(self.display.message, f"store: {message}")
        self._safely(self.display.start, len(self.plan.points), len(done))
        self.interrupts.install()
        try:
            status = self._loop(todo, done)
            # from here on nothing moves: further presses are noted, not raised
            if status == "interrupted":
                self.event("interrupt", f"stopped on request after {len(done)} of {len(self.plan.points)} points")
            self._finish(status)
        finally:
            self.interrupts.uninstall()
            self.store.on_write_retry = None
            self._safely(self.display.stop)
        return Outcome(status, len(done), len(self.plan.points), self.clock.now(), self.parked, self.park_error)

    def _loop(self, todo, done: set[int]) -> str:  # noqa: C901 (the executor's loop: each interrupt and fault rule at the point where it applies, read top to bottom)
        """Measure the points; returns the status. Faults mark the run failed and raise ScanFailed."""
        try:
            self._prepare()
            # dark points at the plan's start are read before the warm-up: switching a stabilised
            # luminaire off for them would undo its stabilisation
            # (only those before the plan's first other point: a resumed run's last dark and
            # shadowed points come after the scan, as planned)
            first = min((p.index for p in self.plan.points if p.kind not in ZERO_KINDS), default=-1)
            lead = list(itertools.takewhile(lambda p: p.kind == DARK and p.index < first, todo))
            for p in lead:
                if self.interrupts.stop_requested:
                    break
                self._measure_group([p], done)
            todo = todo[len(lead) :]
            if not self.interrupts.stop_requested:
                if lead and self.ctx.light_switch is not None:
                    self.ctx.light_switch(MEASURE)  # the luminaire on (and warming) for the gate
                self._stabilised()
            while True:
                for group in self.strategy.groups(todo):
                    if self.interrupts.stop_requested:
                        break
                    self._measure_group(group, done)
                if self.interrupts.stop_requested or len(done) < len(self.plan.points):
                    break
                todo = self._next_round()  # an adaptive run's next round, stored before it is measured
                if not todo:
                    break
            status = "complete" if len(done) == len(self.plan.points) else "interrupted"
            if status == "complete":
                self._electrical("after the scan")
            self._park()
            self.interrupts.motion = False
            return status
        except Interrupted:
            self._park()
            self.interrupts.motion = False
            return "interrupted"
        except KeyboardInterrupt:
            self.interrupts.motion = False
            self._stop_now()
            self.parked, self.park_error = None, "motion stopped where it was by a second Ctrl-C"
            self.event("interrupt", "second Ctrl-C: motion stopped at once; the point in progress was not stored")
            return "interrupted"
        except HardwareFault as exc:
            self._fail(f"hardware fault, scan stopped: {exc}", str(exc), park=False)
        except ScanFailed as exc:
            self._fail(str(exc), str(exc), park=True)
        except StoreError as exc:
            self.store_broken = True
            self._fail(f"store: {exc}", f"{exc}; the points stored so far are intact and the run is resumable")
        except LOST as exc:
            self._fail(f"device lost: {exc}", f"device lost and not recovered: {_describe(exc)}")
        except DeviceError as exc:
            self._fail(f"device fault: {exc}", str(exc))
        except Exception as exc:  # noqa: BLE001 - whatever it was, the run ends in a stated state
            self._fail(
                f"unexpected {type(exc).__name__}: {exc}",
                f"unexpected {type(exc).__name__}: {exc}",
                trace=traceback.format_exc(limit=8),
            )
        raise AssertionError("unreachable")  # pragma: no cover

    def _next_round(self) -> list:
        """An adaptive run's next points (:mod:`rig.scanning.adaptive`), appended to the plan and
        stored before any is measured; none for a uniform plan, or once the refinement is done."""
        if not self.cfg.scan.adaptive.enabled:
            return []
        from goniorig.scanning import adaptive  # deferred: would load scipy

        try:
            nxt = adaptive.next_points(self.store.run(self.run_id), self.store.points(self.run_id), self.plan, self.cfg)
        except adaptive.PlanMismatch as exc:
            raise ScanFailed(f"run {self.run_id}: its adaptive plan does not replay from its readings: {exc}") from None
        first_index = len(self.plan.points)
        if nxt.points:
            self.store.extend_plan(self.run_id, [asdict(p) for p in nxt.points])
            self.plan = Plan(self.plan.points + tuple(nxt.points), self.plan.grid, self.plan.coverage)
        d = nxt.decision
        if d is not None:  # a decision made now (not one replayed)
            what = f"round {nxt.rounds}: {len(d.directions)} points" if d.directions else "refinement done"
            self.event(
                "adaptive",
                f"{what} ({d.reason})",
                round=nxt.rounds,
                points=len(d.directions),
                first_index=first_index,
                e_lm=d.e_lm,
                target_lm=d.target_lm,
                open_edges=d.open_edges,
            )
        return nxt.points

    def _fail(self, event: str, message: str, park: bool = True, trace: str | None = None) -> None:
        """End the run ``failed`` after a fault: park (unless a servo faulted: it has cut its torque and
        the other axis holds), log the cause, mark the run, and raise ScanFailed naming it."""
        self.interrupts.motion = False
        if park:
            self._park()
        else:
            self.park_error = "a servo faulted; its torque is off and the other axis holds"
        self.event("fault", event, **({"traceback": trace} if trace else {}))
        try:
            self._finish("failed")
        except StoreError as exc:
            self.store_broken = True
            message += f" (the run could not be marked failed: {exc}; it is listed as stale)"
        failed = ScanFailed(message + ("" if self.parked else f"; not parked: {self.park_error}"))
        failed.run_id = self.run_id
        failed.parked = self.parked
        raise failed from None

    def _finish(self, status: str) -> None:
        self.store.set_status(self.run_id, status, rig_time_s=self.clock.now())
        self.event("end", f"run {status}")

    def _prepare(self) -> None:
        self.dev.gantry.home()
        r = self.dev.photometer.read()
        self.event(
            "check", f"photometer answers: {'ok' if r.ok else ', '.join(r.flags)}", lux=r.value if r.ok else None
        )

    def _stabilised(self) -> None:
        """The warm-up gate (when enabled), then the electrical reading before the scan."""
        if self.cfg.scan.stabilisation.enabled:
            stabilise(self.ctx, self.store, self.run_id, lambda text: self._safely(self.display.gate, text))
        self._electrical("before the scan")

    def _electrical(self, when: str) -> None:
        """With a power meter, its whole reading (V, A, W, PF, Hz, kWh) as an ``electrical`` event: the
        test report's electrical data (IES LM-79)."""
        if self.dev.power is None:
            return
        e = self.dev.power.read_power()
        units = (
            ("voltage_v", "V"),
            ("current_a", "A"),
            ("power_w", "W"),
            ("power_factor", "PF"),
            ("frequency_hz", "Hz"),
        )
        shown = ", ".join(f"{e[k]:.4g} {u}" for k, u in units if e.get(k) is not None)
        self.event("electrical", f"{when}: {shown or 'no readings'}", when=when, **e)

    def _park(self) -> None:
        try:
            c, g = self.cfg.scan.park_deg
            self.dev.gantry.move_to(c, g)
            self.parked, self.park_error = True, None
        except Exception as exc:  # noqa: BLE001 - a lost or closed positioner cannot park, and says so
            self.parked, self.park_error = False, _describe(exc) if self.dev.gantry is not None else "not connected"
            self.event("fault", f"could not park: {self.park_error}")

    def _stop_now(self) -> None:
        try:
            self.dev.gantry.stop()
        except Exception as exc:  # noqa: BLE001 - best effort while stopping
            self.event("fault", f"could not stop the axes: {exc}")

    def _restore_drift(self) -> None:
        refs = [r for r in self.store.points(self.run_id) if r.kind == REFERENCE and r.lux_mean]
        if refs:
            self.first_reference = refs[0].lux_mean
            self.drift = refs[-1].lux_mean / refs[0].lux_mean

    # ---------------------------------------------------------------- one group
    def _measure_group(self, group, done: set[int]) -> None:
        """Measure one group, committing each record; reconnect and measure again what is missing.

        A lost device is reopened after a back-off (doubling each attempt); the group is measured
        again only once every suspect device has reopened. After ``scan.reconnect_attempts`` the
        run fails (ScanFailed).
        """
        sc = self.cfg.scan
        lost: list[str] = []  # the roles to reopen before measuring again
        why = ""
        where = ""
        for attempt in range(sc.reconnect_attempts + 1):
            missing = [p for p in group if p.index not in done]
            where = f"point {missing[0].index}" if len(missing) == 1 else f"points {missing[0].index}…"
            if lost:
                wait = sc.reconnect_backoff_s * 2 ** (attempt - 1)
                self.event(
                    "pause", f"{where}: {why}; reconnecting in {wait:g} s (attempt {attempt}/{sc.reconnect_attempts})"
                )
                self.clock.sleep(wait)
                try:
                    for role in lost:
                        self.dev.reopen(role)
                except Exception as again:  # noqa: BLE001 - a port that is gone fails in many ways
                    why = _describe(again)
                    self.event("fault", f"reconnect failed: {why}")
                    continue
                self.event("reconnect", f"reconnected; re-measuring {where}")
                lost = []
            try:
                with _closed(iter(self.strategy.measure(self.ctx, missing))) as records:
                    for rec in records:
                        self._commit(rec if isinstance(rec, list) else [rec], done)
                        if self.interrupts.stop_requested and len(group) > 1:
                            return  # a group is left between records; the rest are measured on resume
                return
            except HardwareFault:
                raise
            except LOST as exc:
                lost, why = self._suspects(exc), _describe(exc)
        raise ScanFailed(f"{where}: device lost and not recovered: {why}")

    def _suspects(self, exc: Exception) -> list[str]:
        """The devices to reconnect: the one whose role the error carries (every device, if none)."""
        role = getattr(exc, "role", None)
        return [role] if role is not None else list(self.dev.roles())

    def _commit(self, recs: list[PointRecord], done: set[int]) -> None:
        """The executor's part of each record (reference drift, power), then one transaction for all."""
        out = []
        for rec in recs:
            if rec.kind == REFERENCE and rec.lux_mean:
                if self.first_reference is None:
                    self.first_reference = rec.lux_mean
                self.drift = rec.lux_mean / self.first_reference
                self.event(
                    "reference",
                    f"reference at point {rec.index}: {rec.lux_mean:.5g} lx, drift {100 * (self.drift - 1):+.3f} %",
                    lux=rec.lux_mean,
                    drift=self.drift,
                )
            out.append(replace(rec, power_w=self._power(), drift=self.drift, session=self.session))
        self.store.record_points(self.run_id, out)
        self._flush_write_log()
        for rec in out:
            done.add(rec.index)
            self._safely(self.display.point, rec, len(done), len(self.plan.points), self.faults)

    def _flush_write_log(self) -> None:
        """The store's write retries, shown while they happened, are logged as events once it writes again."""
        while self.store.write_log:
            self.event("store", self.store.write_log.pop(0))

    def _power(self) -> float | None:
        if self.dev.power is None:
            return None
        self._power_count += 1
        every = self.cfg.power.every_points if self.cfg.power is not None else 1
        if (self._power_count - 1) % every:
            return None
        return self.dev.power.read_power()["power_w"]


_It = TypeVar("_It", bound=Iterator[Any])


@contextmanager
def _closed(it: _It) -> Iterator[_It]:
    """``it``, closed on the way out where it can be (a strategy's generator left early runs its
    cleanup: a sweep's velocity restored); a plain iterator has nothing to close."""
    try:
        yield it
    finally:
        close = getattr(it, "close", None)
        if close is not None:
            close()


def _describe(exc: BaseException) -> str:
    """One line for an error, with its kind where the message alone says little (an I/O error)."""
    if isinstance(exc, termios.error | OSError) and not isinstance(exc, DeviceError) and len(exc.args) >= 2:
        return f"I/O error on a port ({exc.args[1]}): the device is unplugged or gone"
    text = str(exc) or type(exc).__name__
    return text if isinstance(exc, (DeviceError, TimeoutError)) else f"{type(exc).__name__}: {text}"


#: the name the executor had before the strategies were split out
Engine = Executor
