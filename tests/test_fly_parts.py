"""The parts of the on-the-fly strategy that are pure: ring layout, meter windows, the cruise line,
the single-reading reference error, and the ring's one-transaction commit."""

from __future__ import annotations

import sqlite3

import numpy as np
import pytest

from goniorig.analysis.reduction import single_reading_se
from goniorig.scanning.plan import MEASURE, Point
from goniorig.scanning.strategies.fly import RUN_UP_MARGIN_DEG, cruise_line, layout
from goniorig.scanning.strategies.windows import EDGE, MeterWindows


def ring(step: float = 15.0, gamma: float = 30.0, skip: tuple[float, ...] = ()) -> list[Point]:
    cs = [k * step for k in range(int(round(360 / step))) if k * step not in skip]
    return [Point(i, MEASURE, c, gamma) for i, c in enumerate(cs)]


def test_under_limits_of_a_turn_c0_is_read_at_rest_at_the_end_nearer_the_arm():
    margin = 7.5 + 0.15 + RUN_UP_MARGIN_DEG  # half a step and the run-up
    up = layout(ring(), 15.0, (0.0, 360.0), margin, here=2.0)
    assert [x for _, x in up.swept] == [15.0 * k for k in range(1, 24)] and up.sign == 1.0
    assert [(p.c, x) for p, x in up.before] == [(0.0, 0.0)] and up.after == []
    down = layout(ring(), 15.0, (0.0, 360.0), margin, here=354.0)
    assert [x for _, x in down.swept] == [15.0 * k for k in range(23, 0, -1)] and down.sign == -1.0
    assert [(p.c, x) for p, x in down.before] == [(0.0, 360.0)]  # C0 as 360°, next to the sweep's start


def test_with_room_beyond_a_turn_the_whole_ring_is_swept():
    lay = layout(ring(), 15.0, (-30.0, 390.0), 8.15, here=-20.0)
    xs = [x for _, x in lay.swept]
    assert len(xs) == 24 and lay.before == [] and lay.after == []
    assert np.allclose(np.diff(xs), 15.0) and -30.0 <= xs[0] - 8.15 and xs[-1] + 8.15 <= 390.0


def test_a_partial_ring_on_resume_keeps_each_point_at_its_own_angle():
    pts = ring(skip=(45.0, 60.0, 200.0 - 5.0))
    lay = layout(pts, 15.0, (0.0, 360.0), 8.15, here=0.0)
    for p, x in lay.swept + lay.before + lay.after:
        assert x % 360.0 == pytest.approx(p.c)  # never shifted onto a neighbour's node
    assert {p.index for p, _ in lay.swept + lay.before + lay.after} == {p.index for p in pts}


def test_narrow_limits_leave_the_ends_at_rest():
    pts = [p for p in ring() if p.c <= 180.0]  # C0…C180 under limits 0–180
    lay = layout(pts, 15.0, (0.0, 180.0), 8.15, here=0.0)
    assert [p.c for p, _ in lay.before] == [0.0] and [p.c for p, _ in lay.after] == [180.0]
    assert [x for _, x in lay.swept] == [15.0 * k for k in range(1, 12)]


def test_meter_windows_place_a_reply_only_when_no_boundary_fell_in_its_exchange():
    w = MeterWindows(0.5)
    w.phase = 0.1
    assert w.next_boundary(0.35) == pytest.approx(0.6) and w.next_boundary(0.6) == pytest.approx(0.6)
    assert w.window_of(0.70, 0.72) == 0  # answered in [0.6, 1.1): the window [0.1, 0.6] had completed
    assert w.bounds(0) == pytest.approx((0.1, 0.6))
    assert w.window_of(0.58, 0.62) is None  # the boundary at 0.6 fell inside the exchange
    assert w.window_of(0.6 + 0.5 * EDGE * 0.5, 0.7) is None  # too close to say
    assert w.window_of(1.3, 1.35) == 1


def test_the_cruise_line_averages_out_jittered_time_stamps_and_refuses_a_stall():
    rng = np.random.default_rng(1)
    t = np.sort(rng.uniform(0.0, 10.0, 200))
    c = 5.0 + 30.0 * t
    jitter = rng.uniform(-0.05, 0.05, t.size)  # stamps off by up to 50 ms (slow exchanges)
    stream = [(tk + j, ck, 30.0) for tk, ck, j in zip(t, c, jitter, strict=True)]
    run_up = 0.15 + RUN_UP_MARGIN_DEG  # the acceleration's 0.15° and the margin
    slope, offset, (t_a, t_b) = cruise_line(stream, 5.0, 305.0, 1.0, 30.0, run_up)
    assert slope == pytest.approx(30.0, rel=2e-3) and offset == pytest.approx(5.0, abs=0.2)
    assert t_a == pytest.approx(0.15 / 30.0, abs=0.02) and t_b == pytest.approx(10.0 - 0.005, abs=0.02)
    stalled = [(tk, 5.0 + 30.0 * min(tk, 4.0) + 20.0 * max(tk - 4.0, 0.0), 30.0) for tk in t]
    assert cruise_line(stalled, 5.0, 305.0, 1.0, 30.0, run_up) is None  # not the sweep's velocity


def test_single_reading_reference_error_is_the_noise_not_the_drift():
    rng = np.random.default_rng(4)
    t = np.arange(40.0)
    levels = 1000.0 * (1 + 0.002 * t) + rng.normal(0.0, 5.0, t.size)  # a drifting lamp, 5 lx noise
    assert single_reading_se(list(levels)) == pytest.approx(5.0, rel=0.35)
    assert single_reading_se(list(1000.0 + 3.0 * t)) == pytest.approx(0.0, abs=1e-9)  # drift alone
    assert single_reading_se([1.0, 2.0]) == 0.0


def test_a_ring_is_committed_all_or_none(tmp_path):
    from goniorig.store import PointRecord, Store, content_hash

    with Store(tmp_path / "r.sqlite") as st:
        plan = [{"index": k} for k in range(6)]
        run_id = st.create_run({"a": 1}, content_hash({"a": 1}), {"file": None}, plan, "lum", "op", "v")
        recs = [
            PointRecord(
                index=k,
                kind=MEASURE,
                target_c=0.0,
                target_gamma=5.0,
                c=0.0,
                gamma=5.0,
                t_start=k,
                t_end=k + 0.5,
                lux_mean=1.0,
                lux_std=0.0,
                n_ok=1,
            )
            for k in (3, 4, 4)  # the last one is a duplicate
        ]
        with pytest.raises(sqlite3.IntegrityError):
            st.record_points(run_id, recs)
        assert st.points(run_id) == []
        st.record_points(run_id, recs[:2])
        assert [p.index for p in st.points(run_id)] == [3, 4]


def test_a_direction_a_hair_off_the_horizon_is_weighted_as_on_it():
    """A fly window's mean γ on the γ 90° ring reads 90° ± 1e-7: mirrored across the horizon for
    the hemisphere's Voronoi weights, it would duplicate itself. It counts as on the horizon."""
    from goniorig.analysis.reduction import solid_angles
    from goniorig.geometry import direction

    c = np.arange(0.0, 360.0, 30.0)
    g = np.full(c.size, 90.0 - 1e-6)
    dirs = np.vstack([direction(c, g), direction(np.array([0.0]), np.array([45.0]))])
    w = solid_angles(dirs, "hemisphere")
    assert np.all(np.isfinite(w)) and w.sum() == pytest.approx(2 * np.pi, rel=1e-6)


def test_references_are_grouped_in_pairs_at_ring_ends_the_first_with_the_pole():
    from goniorig.config import from_dict
    from goniorig.scanning.plan import REFERENCE, build
    from goniorig.scanning.strategies.fly import REFS_PER_TRIP, FlyStrategy

    plan = build(from_dict({"scan": {"grid": "15x5", "reference_every": 25}}))
    groups = FlyStrategy().groups(list(plan.points))
    refs = [p for p in plan.points if p.kind == REFERENCE]
    assert sorted(p.index for g in groups for p in g) == sorted(p.index for p in plan.points)  # each once
    assert [p.kind for p in groups[0]] == [MEASURE, REFERENCE] and groups[0][0].gamma == 0.0
    trips = [sum(p.kind == REFERENCE for p in g) for g in groups[1:]]
    assert sum(trips) == len(refs) - 1 and set(trips) - {0} == {REFS_PER_TRIP}
    for g in groups[1:]:  # references only at the end of a ring, after all its points
        kinds = [p.kind for p in g]
        assert kinds == sorted(kinds, key=lambda k: k == REFERENCE)
    # as often as the plan had them, the trips spread evenly over the rings, the last after the last ring
    with_refs = [k for k, g in enumerate(groups[1:]) if any(p.kind == REFERENCE for p in g)]
    assert with_refs == list(range(1, 18, 2))
    # a resumed run: what is left is spread again, a trip after its last ring
    left = [p for p in plan.points if p.gamma >= 62.0 or (p.kind == REFERENCE and p.index > 300)]
    rest = FlyStrategy().groups(left)
    assert sum(p.kind == REFERENCE for g in rest for p in g) == sum(p.kind == REFERENCE for p in left)
    assert rest[-1][-1].kind == REFERENCE


def _refs(levels, times, width=0.5):
    from goniorig.scanning.plan import REFERENCE
    from goniorig.store import PointRecord

    def one(k, v, t):
        return PointRecord(k, REFERENCE, 0.0, 0.0, 0.0, 0.0, t, t + width, float(v), 0.0, 1, flags=("fly",), session=1)

    return [one(k, v, t) for k, (v, t) in enumerate(zip(levels, times, strict=True))]


def test_references_read_back_to_back_give_their_noise_whatever_the_drift():
    from goniorig.analysis.reduction import reference_noise

    rng = np.random.default_rng(7)
    times = [x for k in range(12) for x in (30.0 * k, 30.0 * k + 0.5)]  # pairs, windows back to back
    drift = 1000.0 * (1 + 0.01 * np.sin(np.array(times) / 40.0))  # a wavering lamp, 1 % (10 lx)
    sigma, dof = reference_noise(_refs(drift + rng.normal(0.0, 2.0, len(times)), times))
    assert sigma == pytest.approx(2.0, rel=0.3) and dof == 12 + 0.5 * 22
    apart = [30.0 * k for k in range(24)]  # the same count, none back to back: second differences only
    sigma, dof = reference_noise(_refs(1000.0 + rng.normal(0.0, 2.0, 24), apart))
    assert sigma == pytest.approx(2.0, rel=0.35) and dof == 11.0


def test_a_low_noise_estimate_does_not_turn_noise_into_drift():
    """The references of a simulated fly scan (seed 3, no drift, the meter's noise 0.5 % = 7.2 lx): their
    second differences happened to give 4.4 lx, below the 6.8 lx scatter, and the χ² test then took the
    noise for a drift; the spline that followed it set the epoch 0.4 % low (the flux with it). With the
    back-to-back pairs in the estimate and its own scatter in the test (F), the level is constant."""
    from goniorig.analysis.reduction import drift_model

    levels = [1440, 1435, 1436, 1437, 1435, 1429, 1429, 1437, 1434, 1435, 1441, 1426, 1420, 1429, 1433, 1431, 1440]
    levels += [1441, 1416]
    times = [4.049] + [x for k in range(9) for x in (31.549 + 29.0 * k, 32.049 + 29.0 * k)]
    m = drift_model(None, _refs(levels, times))
    assert np.ptp(m.v) < 1e-9 and m.v[0] == pytest.approx(np.mean(levels))
    # the run is unstabilised (no gate): its epoch is the stabilised level a warm-up model extrapolates
    # (rig.warmup), which a constant lamp's mean lies within
    assert m.extrapolation is not None and abs(m.epoch_lux - np.mean(levels)) <= 2 * m.extrapolation.u
