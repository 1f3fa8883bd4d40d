"""The drift correction across a run's sessions (a run killed and resumed): each session's levels
are smoothed on their own, the epoch's level is the smoothed one, each session's level error is
counted on its share of the flux, and a resumed simulated session draws new meter noise."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from goniorig.analysis.reduction import DriftModel, drift_model, drift_u
from goniorig.scanning.plan import REFERENCE
from goniorig.scanning.simrig import session_seed
from goniorig.store import GateRow, PointRecord


def ref(k: int, lux: float, t: float, session: int, sd: float = 1.0, n: int = 4) -> PointRecord:
    """A reference point read ``n`` times with scatter ``sd`` (its level's se is sd/√n)."""
    return PointRecord(k, REFERENCE, 0.0, 0.0, 0.0, 0.0, t, t + 1.0, lux, sd, n, session=session)


def run_with(gates) -> SimpleNamespace:
    """What drift_model reads of a run: its gate record."""
    return SimpleNamespace(gate=gates)


def test_a_gate_reading_that_passed_high_does_not_tilt_the_drift_correction():
    """The gate stops on the reading that makes the light look stable, so the passing one can sit
    high: here 1002 lx (se 1) among references at 1000 ± 0.5. A run of one session is corrected by a
    line (not a constant a test failed to reject, rig.analysis._discrepancy_spline); its slope is the
    references' own least-squares slope, so the correction between any two times is the same
    whether the gate passed high or at the references' level (the line's level cancels in r(t))."""
    refs = [ref(k, 1000.0 + d, 10.0 * (k + 1), 1) for k, d in enumerate((0.5, -0.5, 0.4, -0.4))]
    high = drift_model(run_with([GateRow(1, 0.0, 1002.0, 1.0, 20, verdict="stable")]), refs)
    level = drift_model(run_with([GateRow(1, 0.0, 1000.0, 1.0, 20, verdict="stable")]), refs)
    for m in (high, level):
        t = m.t[~m.gate_nodes]
        slope = np.polyfit(t, [1000.5, 999.5, 1000.4, 999.6], 1)[0]  # the references' se are equal
        assert np.diff(m.v) / np.diff(m.t) == pytest.approx(np.full(4, slope), rel=1e-9)
    assert high.at(40.0, 1) / high.at(10.0, 1) == pytest.approx(level.at(40.0, 1) / level.at(10.0, 1), rel=1e-6)
    assert high.epoch_se < 1.0  # the smoothed level's error, below the one reading's


def test_a_short_session_is_smoothed_to_a_constant_where_its_noise_allows():
    """Two nodes of a resumed session (its gate and one reference) that differ by their noise alone
    give one level, not a step from one to the other."""
    gate = [GateRow(1, 0.0, 1000.0, 0.5, 20, verdict="stable"), GateRow(2, 100.0, 1000.5, 0.5, 20, verdict="stable")]
    refs = [ref(0, 999.5, 110.0, 2)]  # session 2: the gate at 1001 ± 0.5 and a reference at 999.5 ± 0.5
    m = drift_model(run_with(gate), refs)
    two = m.v[m.sessions == 2]
    assert two[0] == pytest.approx(two[1]) == pytest.approx(1000.0)


def test_each_sessions_level_error_is_counted_on_its_share_of_the_flux():
    """Two sessions, each normalised by its own two nodes of se 1 lx (its level's error 1/√2 lx):
    with the flux shared equally, √((½·1/√2)² + (½·1/√2)²) = ½ lx; with all of it measured in one
    session, that session's 1/√2 lx. (The old rule pooled every node, 1/√4 = ½ lx, whatever the
    shares.) The epoch's own error adds to both."""
    gate = [GateRow(1, 0.0, 1000.0, 1.0, 20, verdict="stable"), GateRow(2, 100.0, 1000.0, 1.0, 20, verdict="stable")]
    refs = [ref(0, 1000.0, 10.0, 1, sd=2.0), ref(1, 1000.0, 110.0, 2, sd=2.0)]  # se 2/√4 = 1
    m = drift_model(run_with(gate), refs)
    epoch_rel = m.epoch_se / m.epoch_lux
    equal = drift_u(m, [1, 2], [1.0, 1.0])
    assert equal == pytest.approx(math.hypot(epoch_rel, math.hypot(0.5 / math.sqrt(2), 0.5 / math.sqrt(2)) / 1000.0))
    one = drift_u(m, [2, 2], [1.0, 1.0])  # all of the flux measured in session 2
    assert one == pytest.approx(math.hypot(epoch_rel, (1.0 / math.sqrt(2)) / 1000.0))
    assert one > equal


def test_a_resumed_simulated_session_draws_new_meter_noise():
    """The simulated meter's noise of a resumed session is a stream of its own, drawn from (seed,
    session): not the first session's noise again, and the same for the same session."""
    from goniorig.drivers.base import ManualClock
    from goniorig.sim.world import World

    def noise(seed: int) -> list[float]:
        w = World(clock=ManualClock(0.0), seed=seed)
        return [w.read_window(k, k + 0.5).lux for k in range(5)]

    assert session_seed(3, 0) == 3 and session_seed(3, 1) == session_seed(3, 1) != session_seed(3, 2)
    first, again, resumed = noise(session_seed(3, 0)), noise(session_seed(3, 0)), noise(session_seed(3, 1))
    assert first == again and first != resumed


def test_a_flat_or_straight_drift_carries_only_its_slopes_error():
    """Points divided by r(t) = s(t)/s(t_e) with s a line through the references: the line's level
    cancels in the ratio, its slope's error σ_b = 1/√Σ w (t − t̄)² does not, times the flux-weighted
    lever |mean(t − t_e)|. Ten references 1 lx apart in noise at 1000 lx, t = 0…9 s, the epoch at 0
    and the points at 10 s: σ_b = 1/√82.5 lx/s and u = 10 σ_b / 1000. A curved drift keeps the
    general term."""
    t = np.arange(10.0)
    se = np.ones(10)
    for v in (np.full(10, 1000.0), 1000.0 + 0.5 * t):
        m = DriftModel(0.0, t, v, se, 0.0, float(v[0]), 1.0, True, "gate", None, 0.001, v)
        assert drift_u(m, None, [1.0, 1.0], [10.0, 10.0]) == pytest.approx(10 / math.sqrt(82.5) / v[0], rel=1e-9)
    curved = 1000.0 + 0.05 * t**2
    m = DriftModel(0.0, t, curved, se, 0.0, 1000.0, 1.0, True, "gate", None, 0.001, curved)
    assert drift_u(m, None, [1.0, 1.0], [10.0, 10.0]) == drift_u(m)
