"""The warm-up gate (IES LM-79 §5, CIE S 025): wait at the reference direction until the light
(and, with a power meter, the electrical power) has stopped changing; see :mod:`rig.stability`.

Every gate reading is stored (the run's stabilisation record); the one that passes is the run's
normalisation epoch for the drift correction.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable

from goniorig.errors import Interrupted, ScanFailed
from goniorig.scanning.stability import GateReading, judge, readings_needed
from goniorig.scanning.strategies.base import Context
from goniorig.store import GateRow, Store


def stabilise(ctx: Context, store: Store, run_id: str, show: Callable[[str], None]) -> None:
    """Run the gate; ``show`` gets its state as text. Raises Interrupted on a stop request, and
    ScanFailed on a timeout when ``on_timeout`` is "fail"."""
    st = ctx.cfg.scan.stabilisation
    c, g = ctx.cfg.scan.reference_deg
    ctx.gantry.move_to(c, g)
    session = store.sessions(run_id)
    ph = ctx.cfg.photometer
    ctx.clock.sleep(ph.settle_s + ph.sample_interval_s)
    _, scatter = averaged(ctx, 10, with_power=False)
    n = readings_needed(scatter, st.max_spread_pct, st.se_fraction, 10, st.max_average)
    ctx.event(
        "stabilisation",
        f"waiting for the luminaire to stabilise: readings every {st.spacing_s:g} s, each the mean of {n} "
        f"(meter scatter {100 * scatter:.3f} %); stable when the change over {st.window_s:g} s "
        f"is below {st.max_spread_pct:g} %" + (" for light and power" if ctx.devices.power is not None else ""),
        n=n,
    )
    t0 = ctx.clock.now()
    readings: list[GateReading] = []
    while True:
        started = ctx.clock.now()
        reading, _ = averaged(ctx, n, with_power=True)
        readings.append(reading)
        verdict = judge(readings, st.window_s, st.max_spread_pct, st.spacing_s, st.readings)
        elapsed = ctx.clock.now() - t0
        timed_out = not verdict.stable and elapsed + st.spacing_s > st.timeout_s
        state = "stable" if verdict.stable else ("timeout" if timed_out else "waiting")
        light = verdict.light
        store.record_gate(
            run_id,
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
        show(f"stabilising: {elapsed / 60:.0f} min, {verdict.reason}")
        if verdict.stable:
            ctx.event(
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
            ctx.event("stabilisation", f"{msg}; continuing as configured: the run is unstabilised")
            return
        rest = started + st.spacing_s - ctx.clock.now()
        while rest > 0:  # in steps, so that a stop request is seen within a second of wall time
            if ctx.stop_requested():
                raise Interrupted
            ctx.clock.idle(min(rest, ctx.clock.speedup))  # ≤ 1 s of wall time a step
            rest = started + st.spacing_s - ctx.clock.now()


def averaged(ctx: Context, n: int, with_power: bool) -> tuple[GateReading, float]:
    """The mean of n good meter readings (bad ones are retried, up to n more), and of power;
    with the readings' relative scatter."""
    ph = ctx.cfg.photometer
    values: list[float] = []
    times: list[float] = []
    tries = 0
    while len(values) < n and tries < 2 * n:
        if ctx.stop_requested():
            raise Interrupted
        if tries:
            ctx.clock.sleep(ph.sample_interval_s)
        tries += 1
        r = ctx.photometer.read()
        if r.ok:
            values.append(r.value)
            times.append(ctx.clock.now())
        elif "over_range" in r.flags:
            c, g = ctx.cfg.scan.reference_deg
            raise ScanFailed(
                f"stabilisation gate: the reference direction (C{c:g} γ{g:g}) reads over the meter's range: "
                "the luminaire's stability cannot be judged, nor its drift normalised; measure further away "
                "(arm.distance_m) or choose a reference direction within the meter's range (scan.reference_deg)"
            )
    if len(values) < max(2, n // 2):
        raise ScanFailed(f"stabilisation gate: only {len(values)} of {tries} meter readings were good")
    mean = statistics.fmean(values)
    sd = statistics.stdev(values)
    powers = []
    if with_power and ctx.devices.power is not None:
        powers = [ctx.devices.power.read_power()["power_w"] for _ in range(3)]
    reading = GateReading(
        t=statistics.fmean(times),
        lux=mean,
        lux_se=sd / math.sqrt(len(values)),
        n=len(values),
        power_w=statistics.fmean(powers) if powers else None,
        power_se=statistics.stdev(powers) / math.sqrt(len(powers)) if powers else None,
    )
    return reading, (sd / mean if mean > 0 else 0.0)
