"""The stabilised level of a run the gate did not show stable (issue 24): a warm-up model fitted to
the references and averaged over τ (rig.warmup), held to known exponential warm-ups."""

import math

import numpy as np
import pytest

from goniorig.scanning.warmup import MIN_NODES, extrapolate


def _trials(tau_over_span, amp, n, noise, count, seed, span=920.0):
    """(A − truth)/u of ``count`` noisy warm-ups v = 1000 (1 + amp e^(−t/τ)) on n references over
    ``span`` s, and how many of them declined to extrapolate."""
    rng = np.random.default_rng(seed)
    t = np.linspace(6.0, span, n)
    z, declined = [], 0
    for _ in range(count):
        v = 1000.0 * (1 + amp * np.exp(-t / (tau_over_span * span))) * (1 + noise * rng.standard_normal(n))
        e = extrapolate(t, v, np.full(n, 1000.0 * noise), t[-1])
        if e is None:  # no curvature seen: the run keeps its bound (rig.analysis.stabilisation_u)
            declined += 1
            continue
        z.append((e.level - 1000.0) / e.u)
    return np.array(z), declined


@pytest.mark.parametrize(
    "tau_over_span, amp, n, noise, span",
    [
        (0.11, 0.03, 19, 0.0023, 920.0),  # warmed up within the run
        (0.65, 0.03, 19, 0.0023, 920.0),  # the simulator's lamp (τ 600 s) on a default hemisphere scan
        (0.65, 0.03, 38, 0.0023, 1840.0),  # the same lamp on a sphere scan (twice the references and time)
        (1.3, 0.03, 19, 0.0023, 920.0),  # slower than the run
        (3.3, 0.05, 19, 0.0023, 920.0),  # much slower: the run sees nearly a straight line
        (5.1, 0.03, 6, 0.005, 117.0),  # a short run (a 45 x 15 grid): six references in two minutes
        (0.65, -0.02, 19, 0.0023, 920.0),  # a lamp that brightens as it warms
        (0.65, 0.01, 19, 0.001, 920.0),  # a small drift, quieter references
        (0.65, 0.0, 19, 0.0023, 920.0),  # a lamp already stable (the run could not show it)
    ],
)
def test_the_stabilised_levels_interval_holds_the_truth_as_often_as_it_says(tau_over_span, amp, n, noise, span):
    z, declined = _trials(tau_over_span, amp, n, noise, 60, seed=int(1000 * tau_over_span) + n, span=span)
    assert declined == 0
    assert np.mean(np.abs(z) <= 2.0) >= 0.9, np.sort(np.abs(z))[-8:]
    assert 0.4 <= math.sqrt(np.mean(z**2)) <= 1.3, math.sqrt(np.mean(z**2))


def test_a_noise_free_warm_up_is_extrapolated_to_its_level():
    t = np.linspace(0.0, 1800.0, 30)
    v = 500.0 * (1 + 0.04 * np.exp(-t / 400.0))
    e = extrapolate(t, v, np.full(t.size, 0.5), t[-1])
    assert e.level == pytest.approx(500.0, rel=2e-3) and abs(e.level - 500.0) <= 2 * e.u
    assert e.tau_s == pytest.approx(400.0, rel=0.5)
    assert e.remaining_rel == pytest.approx(0.04 * math.exp(-1800.0 / 400.0), abs=1e-3)


def test_a_stable_lamp_keeps_its_level():
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 900.0, 19)
    v = 800.0 * (1 + 0.002 * rng.standard_normal(t.size))
    e = extrapolate(t, v, np.full(t.size, 1.6), t[-1])
    assert abs(e.level - 800.0) <= 2 * e.u and e.u_rel < 0.01  # a slow warm-up is not ruled out


def test_too_few_references_or_no_time_between_them_give_no_extrapolation():
    t = np.linspace(0.0, 100.0, MIN_NODES - 1)
    assert extrapolate(t, np.full(t.size, 10.0), np.ones(t.size), t[-1]) is None
    t = np.zeros(MIN_NODES + 2)
    assert extrapolate(t, np.full(t.size, 10.0), np.ones(t.size), 0.0) is None
