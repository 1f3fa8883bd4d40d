"""The windows of a free-running meter on the rig's clock.

A free-running meter (the T-10A, KMSE A58U-CS.01.02E pp. 6, 26: it measures about every 500 ms and a read
returns the last completed measurement; that the windows are back to back is UNVERIFIED against
Konica's document) measures in windows [φ + kT, φ + (k+1)T) of T = ``photometer.sample_interval_s``.
A reply at time t carries the window k = ⌊(t − φ)/T⌋ − 1, the last one completed.

The phase φ is found once, at rest: the meter is polled until its value has changed several times;
each change puts a window boundary between two polls, and the phase is the one that most of these
intervals (modulo T, widened by the reply latency of 1 % of T) contain, the middle of that run.
Four changes (``CHANGES``) are gathered within at most 32 windows; a failed poll is skipped (the change after it is
bracketed by the last good poll, a wider interval).

The phase is known to ±``u_phase`` (half the width of the phases every change allows, plus the
latency): waits for a boundary add it, so a window said to begin after a time surely does.

Once φ is known, a reading from a window that began at rest costs at most 2T after the arm settled
(the wait to the next boundary, then the window), T + T/2 on average, instead of a blind 2T.
"""

from __future__ import annotations

import math

import numpy as np

from goniorig.drivers.base import FreeRunningPhotometer
from goniorig.errors import ScanFailed

#: a reply this close to a boundary (as a fraction of T) cannot say which window it carries
EDGE = 0.02
#: how long after a boundary a read is sent so that its reply carries the window just completed
AFTER = 0.04
#: the value changes gathered to lock the phase
CHANGES = 4


def free_running(ctx) -> bool:
    """Whether the context's meter measures back to back and reports the last completed window (a
    :class:`goniorig.drivers.base.FreeRunningPhotometer` that says so)."""
    m = ctx.photometer
    return ctx.provides(m, FreeRunningPhotometer) and bool(m.free_running)


def read_reply(ctx):
    """One reply of the context's free-running meter, to be placed in its windows: the driver's
    ``read_window`` where it has one (it never reads a later window in place of the one asked, e.g.
    after a range change: such a reading comes back flagged ``range_changed``), else ``read``."""
    m = ctx.photometer
    return m.read_window() if ctx.provides(m, FreeRunningPhotometer) else m.read()


#: a reading the meter says to discard (the T-10A's range change): its window is not used
DISCARDED = "range_changed"


def prime(ctx, windows: MeterWindows, b: float) -> None:
    """Read, and set aside, the window that ends at boundary ``b`` (the one before a window to be
    used). After a move the meter may have changed range while the arm travelled, unread; the
    T-10A discards a reading whose range differs from the previous one's (KMSE A58U-CS.01.02E p.
    27), so without this read the window at rest would be discarded for a change it did not hold.
    With it, only a range change within that window itself discards it."""
    ctx.clock.sleep(max(0.0, b + windows.read_delay - ctx.clock.now()))
    if ctx.clock.now() < b + windows.period - windows.read_delay:  # not yet into the window's own end
        read_reply(ctx)


class MeterWindows:
    """The boundaries t = φ + kT of a free-running meter's windows (rig s)."""

    def __init__(self, period: float):
        self.period = period
        self.phase: float | None = None
        self.u_phase = 0.0  # s: half the width of the phases that fit every change seen (and the latency)

    @property
    def locked(self) -> bool:
        return self.phase is not None

    def lock(self, ctx) -> float:
        """Find φ by polling the meter at rest (ScanFailed when its value hardly changes)."""
        period = self.period
        spans: list[tuple[float, float]] = []
        t_last = ctx.clock.now()  # when the last good poll was sent: the meter answered it after this
        last = read_reply(ctx)
        deadline = ctx.clock.now() + 32 * period
        while ctx.clock.now() < deadline and len(spans) < CHANGES:
            t_ask = ctx.clock.now()
            r = read_reply(ctx)
            t = ctx.clock.now()
            if not r.ok:
                continue  # a failed poll: the next change is bracketed by the last good one (a wider span)
            if last.ok and r.value != last.value:
                # the meter answered the previous poll after it was sent and this one before its reply
                # came: a boundary lies between, however slow either exchange was
                spans.append((t_last, t))
            last, t_last = r, t_ask
        if len(spans) < 3:
            raise ScanFailed("the meter's value hardly changes, so its window phase cannot be found")
        grid = np.linspace(0.0, period, 1000, endpoint=False)
        margin = 0.01 * period
        count = np.zeros(grid.size)
        for a, b in spans:
            rel = (grid - (a - margin)) % period
            count += rel <= (b - a) + 2 * margin
        best = grid[count == count.max()]
        # the middle of the best-covered run, minding the wrap at T
        centre = np.angle(np.mean(np.exp(2j * np.pi * best / period))) / (2 * np.pi) * period
        self.phase = float(centre % period)
        offsets = (best - self.phase + 0.5 * period) % period - 0.5 * period
        self.u_phase = float(np.max(np.abs(offsets))) + margin + period / grid.size
        return self.phase

    def next_boundary(self, t: float) -> float:
        """The first boundary at or after ``t``."""
        assert self.phase is not None
        return self.phase + math.ceil((t - self.phase) / self.period) * self.period

    @property
    def read_delay(self) -> float:
        """How long after a boundary a read is sent so that its reply surely carries the window just
        completed: ``AFTER``·T, or more when the phase is less certain than that (past the boundary's
        uncertainty and the edge :meth:`window_of` refuses)."""
        return max(AFTER * self.period, max(EDGE * self.period, self.u_phase) + 0.01 * self.period)

    def safe_boundary(self, t: float) -> float:
        """The first boundary that surely (within the phase's uncertainty) lies after ``t``."""
        return self.next_boundary(t + self.u_phase)

    def window_of(self, t_ask: float, t_reply: float) -> int | None:
        """The index k of the window carried by a reply to a read sent at ``t_ask`` and received at
        ``t_reply`` (the window spans [φ + kT, φ + (k+1)T)): the meter answered in between, so when a
        boundary (widened by ``EDGE``·T) falls in [t_ask, t_reply] it cannot be told (None)."""
        assert self.phase is not None
        pad = max(EDGE * self.period, self.u_phase)
        first = math.floor((t_ask - pad - self.phase) / self.period)
        last = math.floor((t_reply + pad - self.phase) / self.period)
        if first != last:
            return None
        return first - 1

    def bounds(self, k: int) -> tuple[float, float]:
        """[t_start, t_end] of window k (rig s)."""
        assert self.phase is not None
        t0 = self.phase + k * self.period
        return t0, t0 + self.period

    def read_after(self, ctx, t: float, boundary: bool = False, at_end=None):
        """A reading of a window that began at or after ``t``: waits for the next boundary b ≥ t and
        then for the window [b, b + T] to complete. Returns (reading, t_start, t_end), the window the
        reply carries (a later one when the reply was late); a reply that cannot be placed (its
        exchange spanned a boundary) is asked again, up to three times, then None is returned for
        the bounds. ``boundary``: ``t`` is itself a boundary (the end of the window just read), so
        the window that begins there is the next one, back to back; otherwise b surely (within the
        phase's uncertainty) lies after ``t``. ``at_end``: called once the window has surely ended,
        before the read (a stop-and-go scan checks the arm and sends it on to the next point then);
        after it only that window will do, so a reply that cannot be placed is not asked again."""
        assert self.phase is not None
        b = self.phase + round((t - self.phase) / self.period) * self.period if boundary else self.safe_boundary(t)
        after = self.read_delay
        if not boundary:  # the first window after a move: the meter's range as it is now, first
            prime(ctx, self, b)
        if at_end is not None:
            ctx.clock.sleep(max(0.0, b + self.period + self.u_phase - ctx.clock.now()))
            at_end()
        ctx.clock.sleep(max(0.0, b + self.period + after - ctx.clock.now()))
        for _ in range(1 if at_end is not None else 3):
            t_ask = ctx.clock.now()
            r = read_reply(ctx)
            k = self.window_of(t_ask, ctx.clock.now())
            if k is not None and self.bounds(k)[0] >= b - 1e-9 and (at_end is None or self.bounds(k)[0] < b + 1e-9):
                return (r, *self.bounds(k))
            ctx.clock.sleep(max(0.0, self.next_boundary(ctx.clock.now()) + after - ctx.clock.now()))
        return r, None, None
