"""The semi-analytic guard location of ``flows`` against an independent reference: the
state from the matrix exponential, sampled densely, first sign change refined by brentq."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import brentq

from hyforce_mj.reduced.crossing import critical_times, first_crossing, guard_crossing
from hyforce_mj.reduced.flows import Flow, LinearGuard


def _g_ref(a0: float, a1: float, b0: float, g: LinearGuard, x1: float, x2: float):
    m = np.array([[0.0, 1.0, 0.0], [-a0, -a1, b0], [0.0, 0.0, 0.0]])
    z0 = np.array([x1, x2, 1.0])

    def gv(t: float) -> float:
        z = expm(m * t) @ z0
        return g.c1 * z[0] + g.c2 * z[1] + g.d

    return gv


def _first_root_ref(gv, horizon: float, n: int = 4000) -> float | None:
    """First crossing to g >= 0 from below on a dense grid (incl. grazing maxima found by
    a finer local search), refined by brentq."""
    ts = np.linspace(0.0, horizon, n + 1)
    vs = np.array([gv(t) for t in ts])
    for k in range(n):
        if vs[k] < 0.0 <= vs[k + 1]:
            return brentq(gv, ts[k], ts[k + 1], xtol=1e-15, rtol=4 * np.finfo(float).eps)
        if vs[k] < 0.0 and vs[k + 1] < 0.0 and k + 2 <= n and vs[k + 1] > vs[k] and vs[k + 1] > vs[k + 2]:
            fine = np.linspace(ts[k], ts[k + 2], 401)
            fv = np.array([gv(t) for t in fine])
            for i in range(400):
                if fv[i] < 0.0 <= fv[i + 1]:
                    return brentq(gv, fine[i], fine[i + 1], xtol=1e-15)
    return None


CASES = [
    # a0, a1, b0, guard (c1, c2, d), x0, horizon
    (2.0, 0.5, 3.17, (1.0, 0.0, 0.0), (-1.0, 0.0), 10.0),              # free flight to contact
    (400.4, 12.01, 200.2, (-10.0, -0.3, 0.61), (0.6, 3.0), 5.0),        # force loop, fc <= g1
    (400.4, 0.24, 200.0, (-1.0, 0.0, 0.0), (0.3, 20.0), 5.0),           # lightly damped release
    (502.0, 0.8, 0.0014, (500.0, 0.3, -1.0), (0.0, 2.5), 2.0),          # stiff contact, fc >= g2
    (0.5, 30.0, -2.0, (-1.0, 0.0, -3.0), (0.0, 1.0), 50.0),             # strongly over-damped
    (1.0, 2.0, 0.5, (0.0, 1.0, -0.1), (-1.0, 0.0), 20.0),               # critically damped
    (1.0, 2.0 + 1e-9, 1.0, (1.0, 0.3, -0.9), (-1.0, 0.5), 20.0),        # almost critical
    (0.0, 0.5, 1.0, (1.0, 0.0, -3.0), (0.0, 0.0), 30.0),                # a0 = 0
    (0.0, 0.0, -4.0, (0.0, -1.0, -2.0), (0.0, 1.0), 3.0),               # constant acceleration
    (-3.0, 0.1, 0.0, (1.0, 0.0, -5.0), (0.1, 0.0), 5.0),                # unstable saddle
    (4.0, -0.2, 0.0, (1.0, 0.0, -3.0), (1.0, 0.0), 40.0),               # growing oscillation
    (4.0, 0.0, 0.0, (1.0, 0.0, -(1.0 - 1e-7)), (-1.0, 0.0), 3.0),       # grazing maximum
    (2.0, 0.5, 0.0, (1.0, 0.0, -0.9), (-1.0, 0.0), 30.0),               # never reached
]


@pytest.mark.slow
@pytest.mark.parametrize(("a0", "a1", "b0", "gc", "x0", "horizon"), CASES)
def test_crossing_matches_dense_reference(a0, a1, b0, gc, x0, horizon) -> None:
    g = LinearGuard(*gc)
    gv = _g_ref(a0, a1, b0, g, *x0)
    ref = _first_root_ref(gv, horizon)
    got = guard_crossing(Flow(a0, a1, b0), x0[0], x0[1], g, horizon)
    if ref is None:
        assert got is None
        assert first_crossing(Flow(a0, a1, b0), x0[0], x0[1], [g], horizon) == (horizon, -1)
    else:
        assert got is not None
        assert abs(got - ref) <= 1e-12 * max(1.0, ref), (got, ref)
        # the returned time is on the closed set of the guard (computed g >= 0)
        f = Flow(a0, a1, b0)
        y1, y2 = f.at(x0[0], x0[1], got)
        assert g.value(y1, y2) >= 0.0


@pytest.mark.slow
def test_random_flows_against_reference() -> None:
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(60):
        a0 = float(rng.choice([-1.0, 1.0, 1.0, 1.0]) * 10 ** rng.uniform(-1, 2.5))
        a1 = float(rng.choice([-1.0, 1.0, 1.0, 1.0]) * 10 ** rng.uniform(-2, 1.5))
        b0 = float(rng.normal() * 5)
        g = LinearGuard(float(rng.normal()), float(rng.normal()) * 0.1, float(rng.normal()))
        x1, x2 = float(rng.normal()), float(rng.normal())
        if g.value(x1, x2) >= 0.0:
            continue
        f = Flow(a0, a1, b0)
        horizon = 3.0
        y1, y2 = f.state(x1, x2, np.linspace(0.0, horizon, 50))
        if not np.all(np.abs(y1) < 1e6) or not np.all(np.abs(y2) < 1e6):
            continue  # keep the reference well conditioned
        gv = _g_ref(a0, a1, b0, g, x1, x2)
        ref = _first_root_ref(gv, horizon, n=3000)
        got = guard_crossing(f, x1, x2, g, horizon)
        if ref is None:
            assert got is None, (a0, a1, b0, g, x1, x2)
        else:
            assert got is not None and abs(got - ref) <= 1e-11 * max(1.0, ref), (got, ref)
        checked += 1
    assert checked >= 30


@pytest.mark.parametrize(("a0", "a1"), [(2.0, 0.5), (400.0, 0.24), (0.5, 30.0), (1.0, 2.0),
                                        (0.0, 0.5), (0.0, 0.0), (-3.0, 0.1), (4.0, -0.2)])
def test_critical_times_are_zeros_of_the_rate(a0: float, a1: float) -> None:
    """g' solves u'' + a1 u' + a0 u = 0: its zeros from critical_times against brentq on a
    dense grid of the closed-form solution."""
    f = Flow(a0, a1, 0.0)
    for r0, v0 in ((1.0, -3.0), (-0.5, 2.0), (0.0, 1.0), (2.0, 0.5)):
        t1, period = critical_times(f, r0, v0)

        def u(t: float, r0: float = r0, v0: float = v0) -> float:
            return _u(f, r0, v0, t)

        ts = np.linspace(1e-9, 20.0, 20001)
        us = np.array([u(t) for t in ts])
        zeros = [brentq(u, ts[k], ts[k + 1], xtol=1e-15) for k in range(len(ts) - 1)
                 if us[k] * us[k + 1] < 0.0]
        if not zeros:
            assert t1 > 20.0
            continue
        assert abs(t1 - zeros[0]) < 1e-9 * max(1.0, zeros[0])
        if math.isfinite(period):
            for k, z in enumerate(zeros[:5]):
                assert abs(t1 + k * period - z) < 1e-9 * max(1.0, z)
        else:
            assert len(zeros) == 1


def _u(f: Flow, r0: float, v0: float, t: float) -> float:
    """u(t) with u(0) = r0, u'(0) = v0 for u'' + a1 u' + a0 u = 0 (impulse-response form)."""
    phi, dphi, _ = f.basis1(t)
    return r0 * (dphi + f.a1 * phi) + v0 * phi


def test_ties_go_to_the_lowest_index_and_duplicates_agree() -> None:
    f = Flow(2.0, 0.5, 3.17)
    g = LinearGuard(1.0, 0.0, 0.0)
    t, i = first_crossing(f, -1.0, 0.0, [g, LinearGuard(1.0, 0.0, 0.0)], 10.0)
    assert i == 0
    t2, i2 = first_crossing(f, -1.0, 0.0, [LinearGuard(0.0, 1.0, -1e9), g], 10.0)
    assert i2 == 1 and t2 == t


def test_overflow_is_reported_before_a_late_crossing() -> None:
    f = Flow(-400.0, -5.0, 0.0)  # fast saddle: overflows after a few seconds
    t, i = first_crossing(f, 1.0, 0.0, [LinearGuard(-1.0, 0.0, -1.0)], 100.0)
    assert i == -2 and 0.0 < t < 100.0
    y1, y2 = f.at(1.0, 0.0, t)
    assert math.isfinite(y1) and math.isfinite(y2)
